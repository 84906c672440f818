"""A converged step whose temperature is beyond any state the model can represent is cut back
(``check_temperature``, docs/model.md §5.7): from twice the solidus in kelvin on, and for a
non-finite temperature; the range between the solidus and the ceiling (warned, no melting in the
model) still passes."""

from __future__ import annotations

import math

import pytest

from pfem_dolfinx.analysis.lifecycle import TEMPERATURE_CEILING, check_temperature
from pfem_dolfinx.errors import StepFailed
from pfem_dolfinx.units import ZERO_C_IN_K

SOLIDUS_C = 1375.0  # 316L (docs/model.md §2)


def test_the_ceiling_is_twice_the_solidus_in_kelvin():
    ceiling = TEMPERATURE_CEILING * (SOLIDUS_C + ZERO_C_IN_K)
    assert ceiling - ZERO_C_IN_K == pytest.approx(3023.15, abs=1e-9)  # above iron's boiling point
    check_temperature(ceiling, SOLIDUS_C)  # at the ceiling: passes
    with pytest.raises(StepFailed, match="beyond 3023 °C"):
        check_temperature(ceiling * (1.0 + 1e-12), SOLIDUS_C)


@pytest.mark.parametrize("T_C", [20.0, 1375.0, 1500.0, 2900.0])
def test_physical_and_warned_temperatures_pass(T_C):
    check_temperature(T_C + ZERO_C_IN_K, SOLIDUS_C)


@pytest.mark.parametrize("T_K", [4.5e9, math.inf, math.nan])
def test_absurd_or_non_finite_temperatures_fail_the_step(T_K):
    with pytest.raises(StepFailed, match="not a solution of the step"):
        check_temperature(T_K, SOLIDUS_C)
