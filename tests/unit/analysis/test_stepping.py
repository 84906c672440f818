"""Cut-back policy of the time marcher (docs/model.md §5): halve on failure, restore, grow, stop
cleanly."""

import pytest

from pfem_dolfinx.analysis.stepping import StepResult, march
from pfem_dolfinx.errors import RunFailed, StepFailed


class Model:
    """A step converges only when dt <= dt_ok; it counts restores and accepted steps."""

    def __init__(self, dt_ok: float):
        self.dt_ok = dt_ok
        self.restores = 0
        self.accepted: list[tuple[float, float]] = []

    def attempt(self, t, dt):
        if dt > self.dt_ok * (1 + 1e-12):
            raise StepFailed(f"dt {dt} too large")
        return StepResult(iterations=2)

    def restore(self):
        self.restores += 1

    def accept(self, t, dt, result):
        self.accepted.append((t, dt))


def test_cutback_then_growth_lands_on_end_time():
    m = Model(dt_ok=0.3)
    stats = march(
        end_time=1.0,
        dt=1.0,
        attempt=m.attempt,
        restore=m.restore,
        accept=m.accept,
        max_cutbacks=4,
        growth=1.5,
    )
    assert m.accepted[-1][0] == 1.0  # lands exactly on the end time
    assert sum(dt for _, dt in m.accepted) == pytest.approx(1.0, rel=1e-14)
    assert all(dt <= 0.3 * (1 + 1e-12) for _, dt in m.accepted)
    assert m.restores == stats.cutbacks > 0  # every failure restored the last converged state


def test_exhausted_cutbacks_raise_run_failed():
    m = Model(dt_ok=1e-6)
    with pytest.raises(RunFailed, match="did not converge after 3 cut-backs"):
        march(
            end_time=1.0,
            dt=0.5,
            attempt=m.attempt,
            restore=m.restore,
            accept=m.accept,
            max_cutbacks=3,
        )
    assert m.accepted == [] and m.restores == 4


class Alternating(Model):
    """Every other attempt fails whatever dt, and the converged ones are hard (no growth): the
    livelock of a run that converges only at ever smaller steps."""

    def __init__(self):
        super().__init__(dt_ok=1.0)
        self.calls = 0

    def attempt(self, t, dt):
        self.calls += 1
        if self.calls % 2 == 0:
            raise StepFailed("out of balance at any dt")
        return StepResult(iterations=20)


def test_collapsing_time_step_stops_at_the_floor():
    """One success, one failure, a halving: without the floor Δt shrinks for ever (the march
    would run 1e3 steps to reach dt = 1e-300); with it the run stops once a retry would go below
    dt_min, after log2(dt/dt_min) halvings, and says why."""
    m = Alternating()
    with pytest.raises(RunFailed, match="time step collapsed"):
        march(end_time=1.0, dt=1e-3, attempt=m.attempt, restore=m.restore, accept=m.accept,
              max_cutbacks=6, dt_min=1e-8)  # fmt: skip
    dts = [dt for _, dt in m.accepted]
    assert min(dts) >= 1e-8 and len(dts) == 17  # 1e-3 / 2^16 ≥ 1e-8 > 1e-3 / 2^17
    assert sum(dts) < 2e-3  # the run made no real progress: it had to stop


def test_error_estimate_is_the_weighted_relative_change_of_the_flow_stress():
    from pfem_dolfinx.pfem.mesh_context import error_estimate

    new, old = [110.0, 200.0, 50.0], [100.0, 200.0, 0.0]
    # weights: the third cell does no plastic work (it does not count, however it changed)
    assert error_estimate(new, old, [1.0, 3.0, 0.0]) == pytest.approx((10.0 / 110.0) / 4.0)
    assert error_estimate(new, old, [0.0, 0.0, 0.0]) == 0.0  # nothing flows: no error


def test_error_limited_step_is_first_order_with_safety_and_a_shrink_floor():
    from pfem_dolfinx.analysis.stepping import (
        ERROR_SAFETY,
        ERROR_SHRINK,
        error_limited_step,
    )

    assert error_limited_step(1.0, 0.0, 1e-2) == float("inf")
    assert error_limited_step(2.0, 1e-2, 1e-2) == pytest.approx(2.0 * ERROR_SAFETY)
    assert error_limited_step(2.0, 0.5e-2, 1e-2) == pytest.approx(4.0 * ERROR_SAFETY)
    assert error_limited_step(2.0, 1.0, 1e-2) == pytest.approx(2.0 * ERROR_SHRINK)


def test_error_control_holds_a_lagged_saturating_hardening_at_its_tolerance():
    """The PFEM stress update uses the structure of the step before, so its flow stress lags by
    its change over one step. A Voce law σ(ε) = σ_s − (σ_s − σ_0) e^{−ε/ε_c} under a constant
    strain rate, updated the same lagged way and marched with the error control
    (time.error_tolerance), keeps the lag (σ(ε_{n+1}) − σ(ε_n))/σ(ε_{n+1}) near the tolerance at
    every step after the first two (≤ 1.5 tol: the step is chosen from the last step's error, and
    the march may grow Δt by 1.5 before the cap; the first step, a tenth of Δt_max, knows no
    error yet, and the next may shrink by at most 5×), with steps that grow as the hardening
    saturates: fewer than a third of the uniform steps that hold the same bound at the steep
    start."""
    import math

    from pfem_dolfinx.analysis.stepping import error_limited_step
    from pfem_dolfinx.pfem.mesh_context import error_estimate

    s0, ss, ec, rate, tol = 200e6, 600e6, 0.05, 1.0, 1e-2

    def sigma(e):
        return ss - (ss - s0) * math.exp(-e / ec)

    class Lagged:
        def __init__(self):
            self.eps, self.dt_error, self.lags, self.dts = 0.0, math.inf, [], []

        def attempt(self, t, dt):
            self.trial = (self.eps + rate * dt, dt)
            return StepResult(iterations=2)

        def accept(self, t, dt, result):
            e_new, _ = self.trial
            error = error_estimate([sigma(e_new)], [sigma(self.eps)], [1.0])
            self.lags.append((sigma(e_new) - sigma(self.eps)) / sigma(e_new))
            self.dt_error = error_limited_step(dt, error, tol)
            self.eps = e_new
            self.dts.append(dt)

    m = Lagged()
    end, dt_max = 1.0, 0.2
    stats = march(end_time=end, dt=0.1 * dt_max, dt_max=dt_max, attempt=m.attempt,
                  restore=lambda: None, accept=m.accept, dt_limit=lambda: m.dt_error)  # fmt: skip
    assert max(m.lags[2:]) <= 1.5 * tol
    assert m.dts[-1] > 10.0 * min(m.dts)  # small at the steep start, large once saturated
    steepest = (ss - s0) / ec / s0 * rate  # dσ/dε / σ at ε = 0, per unit time
    uniform = math.ceil(end / (tol / steepest))
    assert stats.steps < uniform / 3


def test_a_kept_log_record_of_a_failed_attempt_does_not_keep_its_objects_alive():
    """What the warning of a cut-back says is text: a handler that keeps its records (pytest's
    log capture, a user's memory handler) must not keep the failed attempt's frames — its mesh,
    spaces and solver, and their MPI communicators — alive. With the exception object as the
    record's argument they stayed alive through its traceback, one mesh per cut-back: the long
    cut under pytest ran out of MPICH's communicators after some two hundred cut-backs and
    aborted in the rescue remesh's create_mesh (MPI_Comm_rank on MPI_COMM_NULL)."""
    import gc
    import logging
    import weakref

    class Mesh:  # stands for the mesh of the failed attempt
        pass

    alive = []

    class Failing(Model):
        def attempt(self, t, dt):
            mesh = Mesh()  # a local of the failing frame
            alive.append(weakref.ref(mesh))
            return super().attempt(t, dt)

    records = []

    class Keep(logging.Handler):
        def emit(self, record):
            records.append(record)

    handler = Keep(level=logging.WARNING)
    logger = logging.getLogger("pfem_dolfinx")
    logger.addHandler(handler)
    try:
        m = Failing(dt_ok=0.25)
        march(end_time=1.0, dt=1.0, attempt=m.attempt, restore=m.restore, accept=m.accept)
    finally:
        logger.removeHandler(handler)
    gc.collect()
    assert m.restores >= 2 and len(records) == m.restores  # every cut-back logged and kept
    assert not any(isinstance(a, BaseException) for r in records for a in (r.args or ()))
    assert all(ref() is None for ref in alive)


# --- the motion limit (docs/model.md §5.7) ---------------------------------------------------
def _cells(n: int = 30, seed: int = 4):
    """Random non-degenerate triangles of 1–10 µm."""
    import numpy as np

    rng = np.random.default_rng(seed)
    c = rng.uniform(0.0, 1e-3, (n, 1, 2))
    r = rng.uniform(1e-6, 1e-5, (n, 1, 1))
    ang = rng.uniform(0, 2 * np.pi, (n, 1)) + np.array([0.0, 2.1, 4.2])[None, :]
    return c + r * np.stack([np.cos(ang), np.sin(ang)], axis=2)


def _mean_edge(X):
    import numpy as np

    return sum(np.linalg.norm(X[:, (k + 1) % 3] - X[:, k], axis=1) for k in range(3)) / 3.0


def test_a_rigid_translation_limits_only_the_absolute_motion():
    """Cells carried along without distortion: the absolute ratio is |v| / h of the smallest cell,
    the relative one 0 (no limit)."""
    import numpy as np

    from pfem_dolfinx.analysis.stepping import motion_ratio

    X, dt, v = _cells(), 1e-7, np.array([2.4, -1.8])  # |v| = 3 m/s
    du = np.broadcast_to(v * dt, X.shape).copy()
    h = _mean_edge(X)
    assert motion_ratio(du, X, dt) == pytest.approx(3.0 / h.min(), rel=1e-12)
    assert motion_ratio(du, X, dt, relative=True) == pytest.approx(0.0, abs=1e-9 * 3.0 / h.min())


def test_the_relative_motion_of_a_uniform_shear_is_the_shear_rate_times_the_reach():
    """Simple shear at rate γ̇ on top of a translation: node i moves γ̇ Δt (y_i − y̅) along x
    relative to the mean, so the relative ratio is γ̇ max_i |y_i − y̅| / h per cell — whatever
    the translation; the absolute ratio grows with it."""
    import numpy as np

    from pfem_dolfinx.analysis.stepping import motion_ratio

    X, dt, gamma = _cells(), 1e-7, 1e5
    h = _mean_edge(X)
    shear = np.zeros_like(X)
    shear[..., 0] = gamma * dt * X[..., 1]
    reach = np.abs(X[..., 1] - X[..., 1].mean(axis=1, keepdims=True)).max(axis=1)
    expected = float(np.max(gamma * reach / h))
    for v in (0.0, 3.0, 30.0):
        du = shear + np.array([v * dt, 0.0])
        assert motion_ratio(du, X, dt, relative=True) == pytest.approx(expected, rel=1e-9)
    assert motion_ratio(shear + np.array([30.0 * dt, 0.0]), X, dt) > 10 * expected


def test_cells_at_a_body_keep_the_absolute_limit_under_the_relative_one():
    """``absolute_at``: the cells at a body count their whole displacement (nodes that slide
    along the tool), the others only the relative one; so a translation limits exactly the
    marked cells."""
    import numpy as np

    from pfem_dolfinx.analysis.stepping import motion_ratio

    X, dt = _cells(), 1e-7
    h = _mean_edge(X)
    du = np.broadcast_to(np.array([3.0 * dt, 0.0]), X.shape).copy()
    at = np.zeros(len(X), dtype=bool)
    at[[3, 7]] = True
    expected = 3.0 / h[at].min()
    assert motion_ratio(du, X, dt, relative=True, absolute_at=at) == pytest.approx(
        expected, rel=1e-12
    )
    assert motion_ratio(du, X, dt, absolute_at=at) == pytest.approx(3.0 / h.min(), rel=1e-12)
