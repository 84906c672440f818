"""The cut's outputs of the run as a whole: the run's own columns of each row, the mechanical
balance and the travel in contact, and the pictures of the final state (fields.png,
forces.png; docs/model.md §9.2, §9.6, §9.7)."""

from __future__ import annotations

from typing import Any

import numpy as np

from pfem_dolfinx.analysis import plots
from pfem_dolfinx.analysis.problem import Component
from pfem_dolfinx.config import Scene
from pfem_dolfinx.problems.cutting.setup import CutSetup
from pfem_dolfinx.units import ZERO_C_IN_K

__all__ = ["CutOutputs"]


class CutOutputs(Component):
    """The columns the run's counters and ledger give, two summary keys of the run, and the
    pictures.

    Args:
        scene: The scene.
        setup: The cut.
        tool_panel: ``t -> panel or None``: the deflected tool's panel of fields.png
            (collective), or None for a rigid tool.
    """

    columns = ("max_temperature_C", "tool_work_J", "area_change_rel")

    def __init__(self, scene: Scene, setup: CutSetup, tool_panel: Any = None) -> None:
        self.scene, self.setup, self.tool_panel = scene, setup, tool_panel

    # -- component hooks ----------------------------------------------------------------------
    def measure(self, run: Any, solved: Any, t: float, row: dict[str, Any]) -> dict[str, float]:
        return {
            "max_temperature_C": run.counters.max_temperature_K - ZERO_C_IN_K,
            "tool_work_J": run.ledger.tool_work_J,
            "area_change_rel": run.counters.area_change_rel,
        }

    def after_remesh(self, run: Any, t: float) -> dict[str, float]:
        return {"area_change_rel": run.counters.area_change_rel}

    def summary(self, run: Any, steady: Any) -> dict[str, Any]:
        """The mechanical balance (the tool's work against the plastic and friction work; the
        rest is the elastic energy left in chip and workpiece) and the travel in contact."""
        h, ledger = run.history, run.ledger
        work = ledger.tool_work_J
        dissipated = ledger.plastic_work_J + ledger.friction_work_J
        Fc = np.array([r["Fc_N"] for r in h])
        travel = np.array([r["tool_travel_m"] for r in h])
        touched = np.flatnonzero(Fc > 1e-3 * max(float(np.max(Fc)), 0.0))
        return {
            "mechanical_residual_rel": (work - dissipated) / work if work > 0 else None,
            "contact_travel_m": float(travel[-1] - travel[touched[0]]) if touched.size else 0.0,
        }

    def write_files(self, run: Any, output: Any, steady: Any, *, pictures: bool) -> None:
        """fields.png (T, ε̇_p and the model's internal variables, ρ_i and c_v, with the chip
        outline and the tool) and forces.png
        (the histories, the window, the segments and the trends)."""
        if not pictures:
            return
        setup, t = self.setup, run.history[-1]["time_s"]
        tool_panel = self.tool_panel(t) if self.tool_panel is not None else None  # collective
        g = plots.gather_mesh(run.mesh)
        if g is None:
            return
        panels = [("effective plastic strain rate (1/s)", g.state.eps_p_rate)] + [
            (v.label, g.state.internal[v.name]) for v in run.mesh.step.model.internal_variables
        ]
        if g.T_C is not None:
            panels.insert(0, ("temperature (°C)", g.T_C))
        c, f = setup.edge_centre(t), setup.feed
        name = self.scene.case.description or self.scene.case.name
        box = (c[0] - 6 * f - 0.4e-3, c[0] + 2 * f + 0.2e-3,
               setup.height - 4 * f - 0.2e-3, setup.height + 6 * f + 0.3e-3)  # fmt: skip
        plots.plot_cut(output.directory / "fields.png", g.x, g.cells, panels,
                       tool=setup.tool.outline(t), box=box,
                       title=f"{name}: travel {1e3 * setup.v * t:.3f} mm",
                       tool_panel=tool_panel)  # fmt: skip
        h = run.history
        plots.plot_forces(
            output.directory / "forces.png", np.array([r["tool_travel_m"] for r in h]),
            {"F_c": [r["Fc_N"] for r in h], "F_f": [r["Ff_N"] for r in h]},
            window=(steady.start, steady.end), steady=steady.steady, title=name,
            ci95={"F_c": steady.Fc_ci95, "F_f": steady.Ff_ci95},
            means={"F_c": steady.Fc_mean, "F_f": steady.Ff_mean},
            trends={"F_c": steady.Fc_drift, "F_f": steady.Ff_drift},
            segments=steady.blocks.edges if steady.estimator == "segments" else None,
        )  # fmt: skip
