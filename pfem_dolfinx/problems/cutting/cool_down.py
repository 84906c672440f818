"""After the cut (``cut.cool_down``): the tool withdrawn, the clamps released, the workpiece
relaxed and cooled, then the residual-stress profile below the machined surface
(docs/surface.md, docs/model.md §9.11)."""

from __future__ import annotations

import logging
from typing import Any

import numpy as np

from pfem_dolfinx.analysis import plots
from pfem_dolfinx.analysis.problem import Component
from pfem_dolfinx.config import Scene
from pfem_dolfinx.config.schema import RESIDUAL_STRESS_MARGIN_FEEDS
from pfem_dolfinx.problems.cutting.setup import CutSetup
from pfem_dolfinx.units import kelvin

__all__ = ["CoolDown"]

log = logging.getLogger("pfem_dolfinx")


class CoolDown(Component):
    """The stage after a cut that reached its end (nothing without ``cut.cool_down``).

    Args:
        scene: The scene.
        setup: The cut.
        comm: Communicator of the run.
    """

    def __init__(self, scene: Scene, setup: CutSetup, comm: Any) -> None:
        self.scene, self.setup, self.comm = scene, setup, comm

    def after_march(self, run: Any, output: Any, steady: Any) -> dict[str, Any]:
        """``cut.cool_down``: the tool is withdrawn, the clamps are released (the bottom rests
        on rollers, u_y = 0, and its left corner is pinned, u_x = 0: statically determinate, so
        the residual stresses are those of the free part), the workpiece relaxes and cools
        (:func:`~pfem_dolfinx.analysis.cool_down.cool_down`); then the residual-stress profile
        below the machined surface of the steady part of the cut (docs/surface.md)."""
        cut, setup = self.scene.cut, self.setup
        if not cut.cool_down:
            return {}
        from pfem_dolfinx.analysis.cool_down import cool_down

        mesh, t_end = run.mesh, run.history[-1]["time_s"]
        x, tol = mesh.positions(), 1e-6 * setup.tip
        bottom = np.flatnonzero(x[:, 1] <= tol)
        corner = np.flatnonzero((x[:, 0] <= tol) & (x[:, 1] <= tol))
        bcs = [mesh.dirichlet(bottom, 1, 0.0), mesh.dirichlet(corner, 0, 0.0)]
        T0 = kelvin(self.scene.initial.temperature_C)
        done = cool_down(
            mesh, bcs, T0_K=T0, h_W_per_m2K=cut.cool_down_h_W_per_m2K,
            tolerance_K=cut.cool_down_tolerance_K, max_steps=cut.cool_down_max_steps,
        )  # fmt: skip
        out: dict[str, Any] = {
            "cool_down_status": done.status, "cool_down_steps": done.steps,
            "cool_down_time_s": done.time_s, "cool_down_cutbacks": done.cutbacks,
            "cool_down_max_excess_K": done.max_excess_K,
        }  # fmt: skip
        if done.status != "cooled":
            log.warning("cool-down %s: the residual stresses are those of its last step",
                        done.status)  # fmt: skip
        out.update(self._residual_profile(run, output, steady, t_end))
        return out

    def _residual_profile(self, run: Any, output: Any, steady: Any, t_end: float):
        """residual_stress.csv/png over a stretch of machined surface behind the tool's final
        position, and the figures of the profile; the force across the section through the
        stretch's middle (zero in equilibrium, docs/surface.md)."""
        from pfem_dolfinx.analysis import residual_stress as rs

        setup, cut = self.setup, self.scene.cut
        g = plots.gather_mesh(run.mesh)  # collective
        internal = run.mesh.step.model.internal_variables
        out: dict[str, Any] = {}
        if self.comm.rank == 0:
            # the stretch: cut.steady_window_m of surface, 2 f + r_β behind the
            # lowest point where the tool stopped (clear of the stress field under it)
            margin = RESIDUAL_STRESS_MARGIN_FEEDS * setup.feed + self.scene.tool.edge_radius_m
            x_a = setup.edge_centre(t_end)[0] + margin
            x_b = x_a + cut.steady_window_m
            travel = setup.v * t_end - margin - cut.steady_window_m, setup.v * t_end - margin
            h = run.history
            tr, Fc = np.array([r["tool_travel_m"] for r in h]), np.array([r["Fc_N"] for r in h])
            when = (tr >= travel[0]) & (tr <= travel[1])
            out["residual_stretch_m"] = [x_a, x_b]
            out["residual_stretch_travel_m"] = list(travel)
            # cut in the steady state: the mean F_c while it was cut within the steady rule's
            # tolerance of the steady mean
            out["residual_stretch_steady"] = bool(
                travel[0] > 0.0 and when.any()
                and abs(np.mean(Fc[when]) - steady.Fc_mean)
                <= cut.steady_tolerance * abs(steady.Fc_mean)
            )  # fmt: skip
            sigma = rs.cell_stress(g.cells, g.state.tau_dev, g.p)
            columns = rs.profile_columns(tuple(v.column for v in internal))
            values = np.column_stack([sigma[:, 0], sigma[:, 1], sigma[:, 3],
                                      *(g.state.internal[v.name] for v in internal),
                                      g.state.eps_p])  # fmt: skip
            band = (0.5 * setup.height, setup.height - 0.5 * setup.feed)
            surface = rs.surface_height(g.x, run.cloud.boundary_index(), (x_a, x_b), band)
            profile = rs.depth_profile(g.x, g.cells, values, surface, depth=cut.residual_depth_m,
                                       bin_width=setup.tip, columns=columns[1:])  # fmt: skip
            out.update(rs.profile_summary(profile))
            # the transverse (out-of-plane) stress of plane strain at the surface: what an X-ray
            # measurement across the cutting direction reads
            zz = rs.depth_profile(g.x, g.cells, sigma[:, 2:3], surface, depth=setup.tip,
                                  bin_width=setup.tip)  # fmt: skip
            out["residual_sigma_zz_surface_Pa"] = float(zz.values[0, 0]) if zz.depth.size else None
            force, scale = rs.section_resultant(g.x, g.cells, sigma, 0.5 * (x_a + x_b))
            out["residual_section_force_rel"] = abs(force) / scale if scale > 0 else None
            if profile.depth.size:
                self._write_profile(output.directory, profile, x_a, x_b, internal)
        return self.comm.bcast(out, root=0)

    def _write_profile(self, directory: Any, profile: Any, x_a: float, x_b: float,
                       internal: tuple = ()) -> None:  # fmt: skip
        """residual_stress.csv and, with output.png, residual_stress.png (rank 0; the picture
        draws the first of the model's ``internal`` variables beside ε̄_p)."""

        np.savetxt(directory / "residual_stress.csv",
                   np.column_stack([profile.depth, profile.values]), delimiter=",",
                   header=",".join(("depth_m", *profile.columns)), comments="",
                   fmt="%.9g")  # fmt: skip
        if self.scene.output.png:
            plots.plot_residual_stress(
                directory / "residual_stress.png", profile.depth,
                {"σ_xx (cutting direction)": profile.column("sigma_xx_Pa"),
                 "σ_yy (normal)": profile.column("sigma_yy_Pa"),
                 "σ_xy": profile.column("sigma_xy_Pa")},
                ((internal[0].label, profile.column(internal[0].column)) if internal
                 else None), profile.column("eps_p"),
                title=f"{self.scene.case.description or self.scene.case.name}"
                      f"\nresidual stresses over x = {1e3 * x_a:.2f}–{1e3 * x_b:.2f} mm",
            )  # fmt: skip
