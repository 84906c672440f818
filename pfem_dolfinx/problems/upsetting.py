"""Plane-strain upsetting (the ``upsetting`` scene kind): a block compressed between platens.

The simplest large-deformation problem with a closed-form reference (frictionless: homogeneous
flow, F = (2/√3) σ_y b depth; :mod:`pfem_dolfinx.materials.homogeneous`). The right half of the
block is modelled (x ≥ 0, symmetry u_x = 0 on x = 0); the bottom platen stays at y = 0 and the
top one moves down at the relative speed v. Platen contact is either

- by boundary conditions (``loading.friction`` = ``frictionless`` or ``sticking``): the nodes at
  or beyond a platen plane are brought onto it at t_{n+1} (with ``sticking`` also Δu_x = 0); a
  node that would cross a platen joins the set and the step is solved again; or
- by penalty contact with regularized Coulomb friction (a numeric ``loading.friction`` or
  ``physics.contact``), the platens then optionally conducting (``physics.tool_conduction``).

Outputs (docs/model.md §9): ``Fc_N`` is the force of the block on the top platen along the
platen motion (positive in compression, both halves, times the depth), ``Ff_N`` the tangential
force on it, ``tool_travel_m`` the platen travel; the columns of :data:`COLUMNS`: ``height_m``,
``width_m`` (largest x, doubled), ``contact_width_m`` (with the top platen), ``eps_p_mean``,
``area_rel`` (area over the initial block, minus one: it includes the elastic compaction p/κ),
``mass_rel`` (the unloaded area ∫ exp(−p/κ) dA likewise: the mass error) and
``area_change_rel`` (the part caused by remeshing). ``Fc_mean_N`` is the mean over the last
5 % of the stroke (the force grows to the end: no steady state); ``Fc_final_N`` the last value.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from dolfinx import fem
from mpi4py import MPI

from pfem_dolfinx import materials
from pfem_dolfinx.analysis import plots
from pfem_dolfinx.analysis.problem import PfemProblem, RemeshPlan, StepSolve
from pfem_dolfinx.config import Scene
from pfem_dolfinx.contact.bodies import Platen
from pfem_dolfinx.contact.conduction import (
    ConductingBody,
    conducting_platen,
    solve_heat_with_bodies,
)
from pfem_dolfinx.contact.penalty import ContactParameters, NodalContact
from pfem_dolfinx.contact.solve import solve_contact
from pfem_dolfinx.errors import StepFailed
from pfem_dolfinx.pfem.remesh import RemeshParameters
from pfem_dolfinx.pfem.workpiece import initial_cloud
from pfem_dolfinx.units import ZERO_C_IN_K, effusivity, kelvin, workpiece_share, young_modulus

__all__ = ["COLUMNS", "Upsetting"]

COLUMNS = (
    "height_m", "width_m", "contact_width_m", "eps_p_mean", "area_rel", "mass_rel",
    "area_change_rel",
)  # fmt: skip
_CONTACT_PASSES = 8  # re-solves of one step while nodes join the platen contact
#: The steady-state rule of the lifecycle over windows of this fraction of the stroke, with a
#: tolerance below the force rise of such a window (the force of an upsetting grows to the end):
#: the means are those of the last window, ``steady_reached`` false.
STEADY_FRACTION = 0.05
STEADY_TOLERANCE = 0.005


class Upsetting(PfemProblem):
    """The upsetting of a scene of kind ``upsetting`` (module docstring)."""

    predictor = "previous"  # the last increment: the platen speed is constant
    limit_motion = False  # Δt follows the platen travel (time.motion_fraction of the spacing)
    rescue_after = None

    def __init__(self, scene: Scene, comm: MPI.Intracomm) -> None:
        self.scene, self.comm = scene, comm
        wp, ld = scene.workpiece, scene.loading
        self.b_half, self.h0, self.depth = wp.width_m / 2, wp.height_m, wp.depth_m
        self.v, self.size = ld.speed_m_per_s, scene.mesh.size_m
        self.end = ld.reduction * self.h0 / self.v
        self.model = materials.for_scene(scene.material)
        self.columns = COLUMNS
        self.remeshing = scene.physics.remeshing
        self.scale, self.tool_speed = 2.0 * self.depth, self.v
        self.steady_window = STEADY_FRACTION * ld.reduction * self.h0
        self.steady_tolerance = STEADY_TOLERANCE
        self.tol = 1e-6 * self.size
        friction_heat = (not isinstance(ld.friction, str)) and float(ld.friction) > 0.0
        conducting = scene.physics.tool_conduction  # validated: thermal and penalty contact
        self.heat_forms_options = {
            "source": True, "boundary_source": friction_heat or conducting, "robin": conducting,
        }  # fmt: skip
        m = scene.material
        e_work = effusivity(m.conductivity_W_per_mK, m.density_kg_per_m3, m.specific_heat_J_per_kgK)
        e_platen = effusivity(ld.platen_conductivity_W_per_mK, ld.platen_density_kg_per_m3,
                              ld.platen_specific_heat_J_per_kgK)  # fmt: skip
        # the friction heat is split by effusivity, unless the platens conduct: then it all
        # enters the block and the contact conductance carries the platens' part across
        self.to_workpiece = 1.0 if conducting else workpiece_share(e_work, e_platen)
        self.bodies: dict[str, ConductingBody] = {}
        if conducting:
            reach = 1.5 * self.b_half / (1.0 - ld.reduction)  # wider than the final contact
            for name, face, top in (("top", self.h0, True), ("bottom", 0.0, False)):
                self.bodies[name] = conducting_platen(
                    comm, x_range=(0.0, reach), face_y=face, thickness=ld.platen_thickness_m,
                    top=top, size=self.size,
                    rho_c=ld.platen_density_kg_per_m3 * ld.platen_specific_heat_J_per_kgK,
                    k=ld.platen_conductivity_W_per_mK, T0_K=kelvin(scene.initial.temperature_C),
                    petsc_options=scene.solver.petsc_heat,
                )  # fmt: skip
        self.penalty = scene.physics.contact or not isinstance(ld.friction, str)
        if self.penalty:
            cp = ContactParameters(
                ld.contact_penalty * young_modulus(self.model.mu, self.model.kappa) / self.size,
                friction=0.0 if isinstance(ld.friction, str) else float(ld.friction),
                slip_regularization_m_per_s=ld.slip_velocity_m_per_s,
            )
            self.platens = {
                "top": NodalContact(
                    Platen(point=(0.0, self.h0), normal=(0.0, -1.0), velocity=(0.0, -self.v)), cp
                ),
                "bottom": NodalContact(Platen(point=(0.0, 0.0), normal=(0.0, 1.0)), cp),
            }
        rm = scene.remesh
        self.params = RemeshParameters(
            mode=rm.mode, h0=self.size, insert_factor=rm.insert_factor,
            remove_factor=rm.remove_factor, h_min_factor=rm.min_size_factor,
        )  # fmt: skip
        self.top_nodes: np.ndarray | None = None  # V blocks in contact with the top platen

    def describe(self, particles: int) -> str:
        ld = self.scene.loading
        return (
            f"upsetting: half block {self.b_half:.4g} x {self.h0:.4g} m, {particles} particles, "
            f"{ld.friction}, {self.scene.material.model}, to {100 * ld.reduction:.0f} % reduction"
        )

    def initial_particles(self):
        return initial_cloud(self.b_half, self.h0, self.size)

    def time_span(self) -> tuple[float, float, float]:
        dt = self.scene.time.motion_fraction * self.size / self.v
        return self.end, dt, dt

    def y_top(self, t: float) -> float:
        return self.h0 - self.v * t

    def solve(self, mesh: Any, t: float, dt: float) -> StepSolve:
        return (self._penalty if self.penalty else self._conditions)(mesh, t, dt)

    def _penalty(self, mesh: Any, t: float, dt: float) -> StepSolve:
        """The platens as rigid bodies in penalty contact."""
        x = mesh.positions()
        bcs = [mesh.dirichlet(np.flatnonzero(x[:, 0] <= self.tol), 0, 0.0)]
        found = solve_contact(mesh, self.platens, bcs, t, dt, to_workpiece=self.to_workpiece)
        top = found.results["top"]
        self.top_nodes = np.zeros(x.shape[0], dtype=bool)
        self.top_nodes[found.blocks[top.active & (top.normal_force > 0)]] = True
        return StepSolve(iterations=found.iterations, contact=found)

    def _conditions(self, mesh: Any, t: float, dt: float) -> StepSolve:
        """Platens as boundary conditions; nodes that would cross a platen join the contact set
        and the step is solved again. The set only grows within a step (platens compress the
        block), so a few passes suffice; nodes land exactly on the platen: no volume is lost."""
        x, tol = mesh.positions(), self.tol
        top = x[:, 1] >= self.y_top(t) - tol
        bottom = x[:, 1] <= tol
        its = 0
        for _ in range(_CONTACT_PASSES):
            mesh.step.build(self._platen_bcs(mesh, top, bottom, t + dt))
            its += mesh.step.solve(dt).iterations
            y_new = x[:, 1] + mesh.node_increment()[:, 1]
            new_top = ~top & (y_new > self.y_top(t + dt) + tol)
            new_bottom = ~bottom & (y_new < -tol)
            if not self.comm.allreduce(bool(new_top.any() or new_bottom.any()), op=MPI.LOR):
                self.top_nodes = top
                return StepSolve(iterations=its)
            top |= new_top
            bottom |= new_bottom
        raise StepFailed(f"contact set still growing after {_CONTACT_PASSES} passes")

    def _platen_bcs(self, mesh: Any, top: np.ndarray, bottom: np.ndarray, t_next: float):
        """Dirichlet conditions of a step ending at t_next for the given contact node sets; the
        probes of the top-platen reaction are set on the top nodes."""
        x = mesh.positions()
        platen = np.flatnonzero(top | bottom)
        target = np.where(top[platen], self.y_top(t_next), 0.0)
        bcs = [
            mesh.dirichlet(platen, 1, target - x[platen, 1]),
            mesh.dirichlet(np.flatnonzero(x[:, 0] <= self.tol), 0, 0.0),
        ]
        if self.scene.loading.friction == "sticking":
            bcs.append(mesh.dirichlet(platen, 0, 0.0))
        for c, probe in enumerate(mesh.probe):
            probe.x.array[:] = 0.0
            probe.x.array.reshape(-1, 2)[top, c] = 1.0
        return bcs

    def solve_heat(self, mesh: Any, solved: StepSolve, t: float, dt: float) -> int:
        if not self.bodies:
            return mesh.heat.solve(dt)
        found = solved.contact
        s_face = {name: found.x_end[:, 0] for name in self.bodies}  # s = x along the faces
        h_c = self.scene.loading.contact_conductance_W_per_m2K
        return solve_heat_with_bodies(mesh, found, self.bodies, s_face, dt, h_c=h_c)

    def forces(self, mesh: Any, solved: StepSolve) -> tuple[float, float]:
        if solved.contact is not None:  # the force of the block on the top platen
            R = list(solved.contact.force["top"])
        else:  # the discrete reaction at the top-platen nodes (virtual work)
            R = [self.comm.allreduce(fem.assemble_scalar(f), op=MPI.SUM) for f in mesh.probe_forms]
        return -2.0 * R[1] * self.depth, -2.0 * R[0] * self.depth

    def after_commit(self, run: Any, solved: StepSolve, t: float, dt: float) -> None:
        if "top" in self.bodies:
            self.bodies["top"].translate(0.0, -self.v * dt)

    def measure(self, run: Any, solved: StepSolve, t: float, row: dict[str, float]):
        mesh, comm = run.mesh, self.comm
        n_local = mesh.step.n_cells
        eps_sum = comm.allreduce(float(np.sum(mesh.step.state_n.eps_p[:n_local])), op=MPI.SUM)
        n_cells = comm.allreduce(n_local, op=MPI.SUM)
        x_max = comm.allreduce(float(np.max(mesh.domain.geometry.x[:, 0])), op=MPI.MAX)
        top_x = mesh.positions()[self.top_nodes, 0]
        contact = comm.allreduce(float(np.max(top_x, initial=0.0)), op=MPI.MAX)
        area0 = self.b_half * self.h0
        return dict(
            height_m=self.y_top(t), width_m=2.0 * x_max, contact_width_m=2.0 * contact,
            eps_p_mean=eps_sum / n_cells, area_rel=mesh.step.area() / area0 - 1.0,
            mass_rel=mesh.step.mass_area() / area0 - 1.0,
            area_change_rel=run.counters.area_change_rel,
        )  # fmt: skip

    def remesh_plan(self, t: float, *, rescue: bool) -> RemeshPlan:
        top_y, tol = self.y_top(t), self.tol

        def on_platen(x: np.ndarray, on_boundary: np.ndarray) -> np.ndarray:
            return (x[:, 1] >= top_y - tol) | (x[:, 1] <= tol)

        return RemeshPlan(self.params, on_platen)

    def summary(self, run: Any, steady: Any) -> dict[str, Any]:
        mesh, comm, area0 = run.mesh, self.comm, self.b_half * self.h0
        out: dict[str, Any] = {
            "area_final_rel": (mesh.step.area() - area0) / area0,
            "mass_change_rel": run.history[-1]["mass_rel"],
        }
        if mesh.heat is not None:
            T = mesh.heat.T_n.x.array[: mesh.heat.space.dofmap.index_map.size_local]
            out["min_temperature_C"] = (
                comm.allreduce(float(T.min(initial=np.inf)), op=MPI.MIN) - ZERO_C_IN_K
            )
            n_nodes = comm.allreduce(T.size, op=MPI.SUM)
            out["mean_temperature_C"] = (
                comm.allreduce(float(T.sum()), op=MPI.SUM) / n_nodes - ZERO_C_IN_K
            )
        return out

    def write_files(self, run: Any, output: Any, steady: Any, *, pictures: bool) -> None:
        """fields.png of the final state: ε̄_p and the model's first internal variable (ρ_i) per
        cell, p per node (and T)."""
        if not pictures:
            return
        g = plots.gather_mesh(run.mesh)
        if g is None:
            return
        panels = [
            ("effective plastic strain", g.x, g.cells, g.state.eps_p),
            *(
                (v.label, g.x, g.cells, g.state.internal[v.name])
                for v in run.mesh.step.model.internal_variables[:1]
            ),
            ("pressure p (Pa, + tension)", g.x, g.cells, g.p),
        ]
        if g.T_C is not None:
            panels.append(("temperature (°C)", g.x, g.cells, g.T_C))
        plots.plot_fields(
            output.directory / "fields.png", panels, title=self.scene.case.description
        )
