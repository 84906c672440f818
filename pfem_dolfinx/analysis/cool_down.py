"""The cool-down of a workpiece after the load is gone (docs/surface.md): relax and cool.

:func:`cool_down` marches one mesh (no remeshing: the motions are elastic springback and thermal
contraction, far below a cell) with the same staggered step as the cut: the mechanical
equilibrium at the converged temperature T_n (the return map with the same material and its
dislocation density), then backward-Euler heat on the configuration of t_{n+1} with free
convection β (T − T₀) on the whole boundary (the lumped nodal conductance of the tool exchange),
then the commit, whose thermal strain (with ``physics.thermal_expansion``) the next mechanical
step lets the body contract into. Δt starts at ``dt0`` and grows by ``growth`` per step (the
cooling time constant ρ c A / (h P) of a workpiece is minutes, its first relaxation is
immediate); a step that does not converge is repeated with half the Δt. Once the hottest node
is at most ``tolerance_K`` above T₀ (at once without heat), one more mechanical step at that
temperature (no heat step) lets the body take the thermal strain of the last heat step (the
staggering lags it by one step) and leaves it in equilibrium, and the march ends; or
after ``max_steps`` steps. Δt is not grown further than that: at hours of Δt the rate-dependent
flow stress would let the residual stresses creep, which is not what a cool-down is.
"""

from __future__ import annotations

import dataclasses
import logging
from collections.abc import Sequence
from typing import Any

import numpy as np
from dolfinx import fem
from mpi4py import MPI

from pfem_dolfinx.fe.snes import ConvergenceError

__all__ = ["CoolDownResult", "cool_down"]

log = logging.getLogger("pfem_dolfinx")


@dataclasses.dataclass
class CoolDownResult:
    """How a cool-down went.

    Attributes:
        status: ``"cooled"`` (both criteria met), ``"max_steps"`` (not met after the most
            steps) or ``"failed"`` (a step did not converge after all cut-backs).
        steps: Accepted steps.
        time_s: Simulated time of the cool-down (s).
        cutbacks: Halvings of Δt.
        max_excess_K: The hottest node above T₀ at the end (K); 0 without heat.
        last_motion_m: Largest nodal displacement of the last step (m), the equilibrating one.
        newton_iterations: Newton iterations of every accepted step.
    """

    status: str
    steps: int = 0
    time_s: float = 0.0
    cutbacks: int = 0
    max_excess_K: float = 0.0
    last_motion_m: float = float("nan")
    newton_iterations: list[int] = dataclasses.field(default_factory=list)


def cool_down(
    mesh: Any,
    bcs: Sequence[fem.DirichletBC],
    *,
    T0_K: float,
    h_W_per_m2K: float,
    tolerance_K: float,
    max_steps: int,
    dt0: float = 1e-4,
    growth: float = 1.5,
    max_cutbacks: int = 10,
) -> CoolDownResult:
    """Relax and cool ``mesh`` (a :class:`~pfem_dolfinx.pfem.mesh_context.MeshContext` whose
    heat forms have the Robin term, when it carries heat) under the conditions ``bcs`` alone.

    Returns:
        What the march did; the mesh holds the final state (committed steps only).
    """
    comm = mesh.domain.comm
    if mesh.heat is not None:
        if mesh.robin is None:
            raise ValueError("cool_down: the heat forms need the Robin term (robin=True)")
        beta, T_far = mesh.robin
        beta.x.array[:] = 0.0
        beta.x.array[mesh.block_to_T[mesh.boundary_blocks]] = h_W_per_m2K
        T_far.x.array[:] = T0_K
        if mesh.heat_in is not None:
            mesh.heat_in.x.array[:] = 0.0  # no friction heat without the tool
        mesh.heat.set_nodal_power(None)  # nor any self-contact exchange once released
    mesh.velocity = None
    step = mesh.step
    stress = float(np.max(np.abs(step.state_n.tau_dev), initial=0.0))
    stress += float(np.max(np.abs(step.p_n.x.array), initial=0.0))
    step.hold_residual_floor(comm.allreduce(stress, op=MPI.MAX))
    step.build(bcs, None)
    out = CoolDownResult(status="max_steps")
    dt, failures, cool = dt0, 0, False
    while out.steps < max_steps:
        mesh.begin_attempt()
        mesh.step.reject()
        try:
            info = mesh.step.solve(dt)
            if mesh.heat is not None and not cool:  # the last step holds the temperature
                mesh.solve_heat_at_end(lambda h=dt: mesh.heat.solve(h))
        except ConvergenceError as err:
            mesh.restore()
            failures += 1
            out.cutbacks += 1
            if failures > max_cutbacks:
                log.warning("cool-down: step %d did not converge (%s)", out.steps + 1, str(err))
                out.status = "failed"
                return out
            dt *= 0.5
            continue
        failures = 0
        du = mesh.step.displacement_increment()
        motion = comm.allreduce(float(np.max(np.linalg.norm(du, axis=1), initial=0.0)), MPI.MAX)
        mesh.commit()
        out.steps += 1
        out.time_s += dt
        out.newton_iterations.append(int(info.iterations))
        out.last_motion_m = motion
        if mesh.heat is not None:
            out.max_excess_K = mesh.heat.max_temperature() - T0_K
        if cool:  # the equilibrating step at the final temperature is done
            out.status = "cooled"
            break
        cool = out.max_excess_K <= tolerance_K
        if not cool:
            dt *= growth
    log.info(
        "cool-down: %s after %d steps, %.4g s (hottest node %.3g K above T0, last motion %.3g m)",
        out.status, out.steps, out.time_s, out.max_excess_K, out.last_motion_m,
    )  # fmt: skip
    return out
