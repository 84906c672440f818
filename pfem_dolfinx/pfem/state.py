"""The state of a PFEM run: the run state, the energy ledger, the counters.

**Run state.** :class:`RunState` is everything the lifecycle of a run carries from step to step
besides the compiled forms: the mesh context, the particle cloud and its triangles (rank 0), the
energy :class:`Ledger`, the :class:`Counters` and the history of rows; checkpoints write its
scalar parts (:meth:`RunState.scalars`) and restore them.
"""

from __future__ import annotations

import dataclasses
import math
from typing import TYPE_CHECKING, Any

import numpy as np

from pfem_dolfinx.units import TAYLOR_QUINNEY

if TYPE_CHECKING:
    from pfem_dolfinx.pfem.mesh_context import MeshContext
    from pfem_dolfinx.pfem.particles import ParticleCloud

__all__ = ["Counters", "Ledger", "RunState", "energy_ledger"]


@dataclasses.dataclass
class Ledger:
    """Energy of a run (J, scaled to the reported width of cut or depth).

    Attributes:
        plastic_work_J: Σ_steps ∫ dev τ : d_p dA Δt on the converged configurations.
        friction_work_J: Σ_steps friction power Δt.
        tool_work_J: Σ_steps F_c v Δt, the work of the tool (cutting).
        remesh_heat_J_per_m: The change of the stored heat at each remesh (J per m of the model,
            unscaled): what the transfer fails to conserve.
    """

    plastic_work_J: float = 0.0
    friction_work_J: float = 0.0
    tool_work_J: float = 0.0
    remesh_heat_J_per_m: list[float] = dataclasses.field(default_factory=list)


@dataclasses.dataclass
class Counters:
    """What a run counts and the extremes it meets.

    Attributes:
        remeshes: Remeshes done.
        area_change_rel: Accumulated relative area change of the remeshes.
        min_cell_area_m2: Smallest signed cell area met (≤ 0: an inverted cell).
        max_penetration_m: Largest contact penetration met.
        max_temperature_K: Highest temperature met (the initial one without heat).
        solidus_travel_m: Tool travel at which the temperature first exceeded the solidus.
        failures_in_a_row: Failed attempts of the current step.
        rebuilds: With ``remesh.rebuild = "on-demand"``, the rebuilds by their reason
            (:data:`~pfem_dolfinx.pfem.rebuild.REASONS`).
    """

    remeshes: int = 0
    area_change_rel: float = 0.0
    min_cell_area_m2: float = math.inf
    max_penetration_m: float = 0.0
    max_temperature_K: float = math.nan
    solidus_travel_m: float | None = None
    failures_in_a_row: int = 0
    rebuilds: dict[str, int] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass
class RunState:
    """The state a PFEM run carries from step to step.

    Attributes:
        mesh: Context of the current mesh.
        cloud: The particle cloud the mesh was built from (rank 0; None elsewhere).
        cells: Its triangles (rank 0).
        ledger: Energy ledger.
        counters: Counters and extremes.
        history: One row per converged step (the forces.csv columns).
        t: Time of the last converged step (s).
        dt_limit: Largest admissible next Δt from the motion of the last step (s).
        dt_error: Largest next Δt of the error control (``time.error_tolerance``; s).
        stop: The problem's stopping rule has ended the run at this step.
        remeshed_last: The last step ended with a remesh (a checkpoint can be written).
        end_rule: Which rule ended the run.
        lu_time_s: Wall time of one LU factorization + solve of the last mechanical system,
            by MUMPS with its defaults (the yardstick of the speed figures).
        lu_own_time_s: The same with the mechanical solve's own MUMPS controls.
    """

    mesh: MeshContext
    cloud: ParticleCloud | None
    cells: np.ndarray | None
    ledger: Ledger = dataclasses.field(default_factory=Ledger)
    counters: Counters = dataclasses.field(default_factory=Counters)
    history: list[dict[str, float]] = dataclasses.field(default_factory=list)
    t: float = 0.0
    dt_limit: float = math.inf
    dt_error: float = math.inf
    stop: bool = False
    remeshed_last: bool = False
    end_rule: str = "end time"
    lu_time_s: float | None = None
    lu_own_time_s: float | None = None

    def scalars(self) -> dict[str, Any]:
        """The ledger and the counters as plain values (checkpoints)."""
        return {
            "ledger": dataclasses.asdict(self.ledger),
            "counters": dataclasses.asdict(self.counters),
        }

    def restore_scalars(self, values: dict[str, Any]) -> None:
        """Inverse of :meth:`scalars`."""
        self.ledger = Ledger(**values["ledger"])
        self.counters = Counters(**values["counters"])


def energy_ledger(
    ledger: Ledger,
    mesh: MeshContext,
    scale: float,
    to_workpiece: float,
    tool_heat: float | None = None,
    friction_heat: bool = True,
) -> dict[str, Any]:
    """The energy ledger of a run as summary values (J): work, heat generated and stored.

    Args:
        ledger: The run's ledger (work already scaled).
        mesh: The last mesh (its stored heat).
        scale: Turns per-m-depth model values into the reported ones (depth, times 2 for a half
            model).
        to_workpiece: Share of the friction heat that enters the workpiece.
        tool_heat: Heat stored in conducting bodies (J, scaled); without them the bodies take the
            effusivity share ``1 − to_workpiece`` of the friction work (docs/model.md §6).
        friction_heat: False: the friction work is not turned into heat (an effects study).
    """
    work = ledger.plastic_work_J
    friction = ledger.friction_work_J
    jumps = np.asarray(ledger.remesh_heat_J_per_m, dtype=np.float64) * scale
    out: dict[str, Any] = {
        "plastic_work_J": work,
        "friction_work_J": friction,  # 0 with boundary-condition platens (no slip under friction)
        "heat_generated_J": None,
        "heat_stored_workpiece_J": None,
        "heat_stored_tool_J": None,
        "energy_residual_rel": None,
        "friction_heat_to_workpiece_fraction": to_workpiece if friction > 0 else None,
        "tool_conduction": tool_heat is not None,
        "remesh_heat_change_J": float(jumps.sum()),
        "remesh_heat_change_abs_J": float(np.abs(jumps).sum()),
    }
    if mesh.heat is not None:
        # all friction work becomes heat (docs/model.md §1)
        heat_of_friction = friction if friction_heat else 0.0
        generated = TAYLOR_QUINNEY * work + heat_of_friction
        stored = scale * mesh.stored_heat()
        to_tool = tool_heat if tool_heat is not None else (1.0 - to_workpiece) * heat_of_friction
        out["heat_generated_J"] = generated
        out["heat_stored_workpiece_J"] = stored
        out["heat_stored_tool_J"] = to_tool
        residual = generated - stored - to_tool
        out["energy_residual_rel"] = residual / generated if generated > 0 else 0.0
    return out
