"""Usui's tool wear law and the slip speed it reads (docs/wear.md).

- The law on given fields against its closed form dw/dt = A σ_n v_s exp(−B/T) to round-off,
  on both branches and at the switch temperature (the hot branch from ``switch_K`` on).
- Its structure: linear in σ_n and in v_s (doubling either doubles the rate), nothing for a
  node pulled off the tool (σ_n ≤ 0) or not sliding, the sign of v_s irrelevant, Arrhenius in T:
  ln(rate) against 1/T is a line of slope −B on each branch.
- The default constants: the two branches nearly meet at the switch (within a factor 1.5: the
  published fit is one curve broken in two, so a mix-up of the pairs or a units slip in one
  would show as a jump of orders of magnitude), and the rate of the demo's contact (1.5 GPa,
  0.2 m/s, 500 °C) lies between 1e-4 and 3 µm/min: a bound on the units, not a validation (a
  carbide tool of 15 min life grows a crater of about 0.1 mm, some 7 µm/min at most).
- The slip speed of the contact law: |v_T| of a node that slides over a moving flat tool equals
  the tangential part of its velocity relative to the tool, and the friction power is
  |f_T| · |v_T| (the law puts f_T along −v_T).
"""

import math

import numpy as np
import pytest

from pfem_dolfinx import config
from pfem_dolfinx.contact.bodies import Platen
from pfem_dolfinx.contact.penalty import ContactParameters, NodalContact
from pfem_dolfinx.contact.wear import UsuiWear

LAW = UsuiWear(A_per_Pa=2e-15, B_K=5000.0, A_hot_per_Pa=3e-9, B_hot_K=2.0e4, switch_K=1100.0)


def test_closed_form_on_both_branches():
    sigma = np.array([1e9, 5e8, 2e9, 1e9])
    v = np.array([0.5, 3.0, 1.0, 2.0])
    T = np.array([700.0, 1099.9, 1100.0, 1400.0])
    expected = [
        2e-15 * 1e9 * 0.5 * math.exp(-5000.0 / 700.0),
        2e-15 * 5e8 * 3.0 * math.exp(-5000.0 / 1099.9),
        3e-9 * 2e9 * 1.0 * math.exp(-2.0e4 / 1100.0),  # the hot branch from switch_K on
        3e-9 * 1e9 * 2.0 * math.exp(-2.0e4 / 1400.0),
    ]
    np.testing.assert_allclose(LAW.rate(sigma, v, T), expected, rtol=1e-14)


def test_linear_in_stress_and_slip_and_zero_without_either():
    T = np.full(3, 900.0)
    base = LAW.rate(np.full(3, 1e9), np.full(3, 1.0), T)
    np.testing.assert_allclose(LAW.rate(np.full(3, 2e9), np.full(3, 1.0), T), 2 * base)
    np.testing.assert_allclose(LAW.rate(np.full(3, 1e9), np.full(3, 2.0), T), 2 * base)
    np.testing.assert_allclose(LAW.rate(np.full(3, 1e9), np.full(3, -1.0), T), base)
    assert np.all(LAW.rate(np.array([0.0, -1e8, 1e9]), np.array([1.0, 1.0, 0.0]), T) == 0.0)


@pytest.mark.parametrize("temperatures, B", [((600.0, 800.0, 1000.0), 5000.0),
                                             ((1150.0, 1300.0, 1500.0), 2.0e4)])  # fmt: skip
def test_arrhenius_slope_on_each_branch(temperatures, B):
    T = np.array(temperatures)
    rate = LAW.rate(np.full(3, 1e9), np.full(3, 1.0), T)
    slope = np.polyfit(1.0 / T, np.log(rate), 1)[0]
    assert slope == pytest.approx(-B, rel=1e-10)


def test_default_constants_meet_at_the_switch_and_give_micrometres_per_minute():
    law = UsuiWear.from_scene(config.Scene().wear)
    below = law.rate(1e9, 1.0, np.nextafter(law.switch_K, 0.0))
    at = law.rate(1e9, 1.0, law.switch_K)
    assert 1 / 1.5 < at / below < 1.5
    demo = float(law.rate(1.5e9, 0.2, 773.15))  # m/s
    assert 1e-4 < demo * 6e7 < 3.0  # µm/min


def test_slip_speed_of_the_contact_law():
    platen = Platen(point=(0.0, 0.0), normal=(0.0, 1.0), velocity=(0.3, 0.0))
    contact = NodalContact(platen, ContactParameters(1e15, friction=0.4,
                                                     slip_regularization_m_per_s=0.01))  # fmt: skip
    dt = 1e-5
    x_n = np.array([[0.0, 1e-7], [1e-4, 2e-7], [2e-4, 5e-8]])
    du = np.array([[3e-6, -2e-7], [-1e-6, -3e-7], [0.0, -1e-7]])  # all end inside the platen
    res = contact.evaluate(x_n, du, np.full(3, 1e-4), t_next=dt, dt=dt)
    assert np.all(res.active)
    expected = np.abs(du[:, 0] / dt - 0.3)  # tangential = x here; the tool moves at 0.3 m/s
    np.testing.assert_allclose(res.slip_speed, expected, rtol=1e-12)
    f_t = np.abs(res.force[:, 0])
    np.testing.assert_allclose(res.friction_power, f_t * res.slip_speed, rtol=1e-12)
