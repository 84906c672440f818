"""Time marching with cut-back (docs/model.md §5): halve Δt on failure, retry from the last
converged state.

The driver of a scene supplies three callables:

- ``attempt(t, dt) -> StepResult``: try the step from ``t`` to ``t + dt``; raise
  :class:`~pfem_dolfinx.errors.StepFailed` (or let a
  :class:`~pfem_dolfinx.fe.snes.ConvergenceError` through) when it does not converge;
- ``restore()``: put every field back to the last converged state;
- ``accept(t_new, dt, result)``: commit the converged step (output rows, fields, history).

The marcher owns the policy: at most ``max_cutbacks`` halvings in a row, and never below
``dt_min`` (a run whose steps converge only at ever smaller Δt — one success, one failure, a
halving — would otherwise crawl on at 1e-17 s without ever stopping); Δt grows back by
``growth`` (capped at ``dt_max``) after a step that took at most ``easy_iterations`` Newton
iterations; the last step is shortened to land on ``end_time`` exactly. When the halvings are
exhausted it raises :class:`~pfem_dolfinx.errors.RunFailed` with the time, Δt and the reason, and
the driver's outputs stay as written. With ``time.error_tolerance`` the driver also caps Δt by
the local time error of the response
(:func:`~pfem_dolfinx.pfem.mesh_context.error_estimate`, :func:`error_limited_step`).
"""

from __future__ import annotations

import logging
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pfem_dolfinx.errors import RunFailed, StepFailed
from pfem_dolfinx.fe.snes import ConvergenceError
from pfem_dolfinx.pfem.geometry import edge_lengths

log = logging.getLogger("pfem_dolfinx")


#: Safety factor of the error-controlled Δt, and the largest shrink of one step.
ERROR_SAFETY = 0.9
ERROR_SHRINK = 0.2


def error_limited_step(dt: float, error: float, tolerance: float) -> float:
    """The next Δt that brings the local error to the tolerance: the error is first order in Δt,
    so ``h tol / e`` times :data:`ERROR_SAFETY`, shrinking by at most :data:`ERROR_SHRINK` per
    step (the growth is the march's ``time.growth``)."""
    if error <= 0.0:
        return math.inf
    return dt * max(ERROR_SHRINK, ERROR_SAFETY * tolerance / error)


def motion_ratio(
    du: np.ndarray,
    X: np.ndarray,
    dt: float,
    *,
    relative: bool = False,
    absolute_at: np.ndarray | None = None,
) -> float:
    """max over cells of (motion of its nodes per unit time) / (its mean edge), the rate the
    motion limit of docs/model.md §5.7 divides ``time.motion_fraction`` by: the next Δt is
    ``fraction / ratio``.

    Args:
        du: The nodes' displacement over the step, per cell, shape (cells, 3, 2).
        X: The nodes' positions, per cell, shape (cells, 3, 2).
        dt: The step (s).
        relative: Measure each node's displacement relative to the mean of its cell's (the
            motion that distorts or turns the cell; ``time.motion_limit = "relative"``) instead
            of the whole displacement (``"absolute"``).
        absolute_at: With ``relative``, the cells (a mask) whose whole displacement counts
            all the same: those at a body, whose nodes slide along it.
    """
    d = du - du.mean(axis=1, keepdims=True) if relative else du
    if relative and absolute_at is not None:
        d = np.where(np.asarray(absolute_at, dtype=bool)[:, None, None], du, d)
    speed = np.linalg.norm(d, axis=2).max(axis=1) / dt
    return float(np.max(speed / mean_edge(X), initial=0.0))


def mean_edge(X: np.ndarray) -> np.ndarray:
    """The mean edge length of each triangle, ``X`` its nodes' positions, shape (cells, 3, 2)."""
    lengths = edge_lengths(X)
    return (lengths[:, 0] + lengths[:, 1] + lengths[:, 2]) / 3.0


@dataclass(frozen=True)
class StepResult:
    """What a converged attempt reports to the marcher."""

    iterations: int


@dataclass(frozen=True)
class MarchStats:
    steps: int
    cutbacks: int
    t_end: float


def march(
    *,
    end_time: float,
    dt: float,
    attempt: Callable[[float, float], StepResult],
    restore: Callable[[], None],
    accept: Callable[[float, float, StepResult], None],
    max_cutbacks: int = 6,
    growth: float = 1.5,
    dt_max: float | None = None,
    easy_iterations: int = 4,
    progress: Callable[[int, float, float], None] | None = None,
    start_time: float = 0.0,
    start_step: int = 0,
    dt_limit: Callable[[], float] | None = None,
    after_step: Callable[[int, float, float], None] | None = None,
    stop: Callable[[], bool] | None = None,
    dt_min: float = 0.0,
) -> MarchStats:
    """Advance from t = 0 to ``end_time``.

    Args:
        end_time: Final time (s).
        dt: Initial time step (s).
        attempt: Tries one step; raises StepFailed/ConvergenceError when it fails.
        restore: Restores the last converged state after a failed attempt.
        accept: Commits a converged step.
        max_cutbacks: Consecutive halvings allowed before the run stops.
        growth: Growth factor of Δt after an easy step.
        dt_max: Largest Δt (defaults to ``dt``).
        easy_iterations: A step with at most this many Newton iterations is "easy".
        progress: Called after each converged step with (step, t, dt).
        start_time: Time to start from (a restart); ``dt`` is then the step to try first.
        start_step: Number of steps already done (a restart).
        dt_limit: Called after each converged step: the largest admissible next Δt (e.g. a
            particle may move at most a fraction of its spacing); the next Δt is capped by it.
        after_step: Called after each converged step with (step, t, next Δt), once the next
            Δt is decided (checkpoints: a restart from (t, Δt) continues the same history).
        stop: Called last after each converged step: True ends the march there, before
            ``end_time`` (a stopping rule of the driver).
        dt_min: Smallest Δt to try: a failed step whose halved Δt would fall below it stops
            the run (0: no floor).

    Returns:
        Counts of steps and cut-backs.

    Raises:
        RunFailed: When a step fails after ``max_cutbacks`` halvings, or when its halved Δt
            would fall below ``dt_min``.
    """
    dt_max = dt if dt_max is None else dt_max
    t, step, cutbacks, in_a_row = start_time, start_step, 0, 0
    # Relative slack so that roundoff in t never creates a sliver of a last step.
    eps = 1e-12 * end_time
    while t < end_time - eps:
        h = min(dt, end_time - t)
        try:
            result = attempt(t, h)
        except (StepFailed, ConvergenceError) as err:
            restore()
            in_a_row += 1
            cutbacks += 1
            if in_a_row > max_cutbacks:
                raise RunFailed(
                    f"step {step + 1} at t = {t:.6g} s did not converge after {max_cutbacks} "
                    f"cut-backs (last dt = {h:.3g} s): {err}"
                ) from err
            dt = h / 2
            if dt < dt_min:
                raise RunFailed(
                    f"step {step + 1} at t = {t:.6g} s: the time step collapsed (a retry would "
                    f"need dt = {dt:.3g} s < {dt_min:.3g} s, the floor): {err}"
                ) from err
            # the message as text: a record that a handler keeps must not keep the failed
            # attempt alive through the exception's traceback (its mesh and communicators)
            log.warning(
                "step at t = %.6g s failed (%s); retrying with dt = %.3g s", t, str(err), dt
            )
            continue
        t = end_time if end_time - (t + h) <= eps else t + h
        step += 1
        in_a_row = 0
        accept(t, h, result)
        if progress is not None:
            progress(step, t, h)
        if result.iterations <= easy_iterations:
            dt = min(dt_max, dt * growth)
        if dt_limit is not None:
            dt = min(dt, dt_limit())
        if after_step is not None:
            after_step(step, t, dt)
        if stop is not None and stop():
            break
    return MarchStats(steps=step, cutbacks=cutbacks, t_end=t)
