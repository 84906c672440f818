"""Cut-back policy of the time marcher (docs/model.md §5): halve on failure, restore, grow, stop
cleanly."""

import pytest

from pfem_dolfinx.analysis.stepping import StepFailed, StepResult, march
from pfem_dolfinx.errors import RunFailed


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
