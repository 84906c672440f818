"""The summary keys every PFEM run shares (summary.json, docs/model.md §9.6); a problem's own
keys come from its components (:meth:`~pfem_dolfinx.analysis.problem.PfemProblem.summary`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from mpi4py import MPI

from pfem_dolfinx.pfem.state import energy_ledger
from pfem_dolfinx.units import ZERO_C_IN_K

if TYPE_CHECKING:
    from pfem_dolfinx.analysis.measurements import SteadyStatistics
    from pfem_dolfinx.analysis.problem import PfemProblem
    from pfem_dolfinx.pfem.state import RunState

__all__ = ["shared_summary"]


def shared_summary(
    run: RunState,
    steady: SteadyStatistics,
    cutbacks: int | None,
    problem: PfemProblem,
    comm: MPI.Comm,
) -> dict[str, Any]:
    """The summary values every PFEM run reports: the steady means, half-widths and drifts,
    the final and extreme values, the counters and the energy ledger (docs/model.md §9.6)."""
    mesh, scene = run.mesh, problem.scene
    state = mesh.step.state_n
    h = run.history

    def peak(values: np.ndarray) -> float:
        return comm.allreduce(float(np.max(values, initial=0.0)), op=MPI.MAX)

    out: dict[str, Any] = {
        "Fc_mean_N": steady.Fc_mean,
        "Ff_mean_N": steady.Ff_mean,
        "Fc_ci95_N": steady.Fc_ci95,
        "Ff_ci95_N": steady.Ff_ci95,
        "ci95_batches": steady.batches,
        "force_correlation_length_m": steady.correlation_length,
        "Fc_std_N": steady.std(np.array([r["Fc_N"] for r in h])),
        "Ff_std_N": steady.std(np.array([r["Ff_N"] for r in h])),
        "tool_travel_m": h[-1]["tool_travel_m"],
        "Fc_final_N": h[-1]["Fc_N"],
        "Ff_final_N": h[-1]["Ff_N"],
        "steady_window_m": [steady.start, steady.end],
        "steady_reached": steady.steady,
        "steady_reason": steady.reason,
        "steady_estimator": steady.estimator,
        "steady_drift_per_mm": (
            None if steady.drift_tolerance is None else 1e-3 * steady.drift_tolerance
        ),
        "steady_drifting": list(steady.drifting),
        "steady_drift_bounded": steady.drift_bounded,
        "Fc_drift_N_per_mm": 1e-3 * steady.Fc_drift,
        "Ff_drift_N_per_mm": 1e-3 * steady.Ff_drift,
        "Fc_drift_ci95_N_per_mm": 1e-3 * steady.Fc_drift_ci95,
        "Ff_drift_ci95_N_per_mm": 1e-3 * steady.Ff_drift_ci95,
        "force_period_travel_m": steady.period,
        "segments_in_window": steady.segments,
        "end_rule": run.end_rule,
        "particles_mean": float(np.mean([r["particles"] for r in h])),
        "particles_max": int(max(r["particles"] for r in h)),
        "area_change_rel": run.counters.area_change_rel,
        "min_cell_area_m2": run.counters.min_cell_area_m2,
        "max_penetration_m": run.counters.max_penetration_m,
        "remeshes": run.counters.remeshes,
        "rebuild_reasons": dict(run.counters.rebuilds),
        "cutbacks": cutbacks,
        "newton_iterations_mean": float(np.mean([r["newton_iterations"] for r in h])),
    }
    # the peak of each internal variable of the model (max_rho_i_per_m2, max_c_v)
    out.update({f"max_{v.column}": peak(state.internal[v.name])
                for v in mesh.step.model.internal_variables})  # fmt: skip
    out["max_plastic_strain_rate_per_s"] = peak(state.eps_p_rate)
    out["tool_work_J"] = run.ledger.tool_work_J
    if mesh.heat is not None:
        out["max_temperature_C"] = run.counters.max_temperature_K - ZERO_C_IN_K
        out["final_max_temperature_C"] = mesh.heat.max_temperature() - ZERO_C_IN_K
        out["solidus_temperature_C"] = scene.material.solidus_temperature_C
        out["above_solidus"] = run.counters.solidus_travel_m is not None
        out["above_solidus_travel_m"] = run.counters.solidus_travel_m
    tool_heat = problem.scale * problem.bodies_heat() if problem.bodies else None
    out.update(
        energy_ledger(
            run.ledger, mesh, problem.scale, problem.to_workpiece, tool_heat,
            friction_heat=getattr(getattr(scene, "contact", None), "friction_heat", True),
        )
    )  # fmt: skip
    return out
