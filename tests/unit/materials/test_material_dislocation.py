"""Dislocation-density / vacancy model (docs/model.md §2–3): flow stress, structure update, hard
inputs.

The reference formulas are written here again from docs/model.md §2–3 (not imported from the
package), and
the ODE reference is scipy's LSODA at rtol 1e-11. The structure update is implicit Euler with
adaptive sub-steps (docs/material.md, "Accuracy"); ``structure_max_substeps = 1`` is one
implicit-Euler step per increment (docs/model.md §3 literally).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from pfem_dolfinx import materials
from pfem_dolfinx.materials.parameters import value

# docs/model.md §2 constants, restated
KB, MT, B, RATE_REF, QVF, CHI, OM0 = 1.38e-23, 3.06, 2.58e-10, 1e6, 2.46e-19, 0.1, 1.21e-29
G, ALPHA, RHO0, P, Q, CG, QVM, DVM0, CV0, DV0 = (
    90e-6,
    0.4,
    1e12,
    0.333,
    1.902,
    0.0275,
    2.38e-19,
    1.37e-5,
    2.7183,
    37e-6,
)
MU20 = 201e9 / (2.0 * 1.3)  # μ at 20 °C (E_20 = 201 GPa, ν = 0.3)
# the modulus law E(T)/E_20 (docs/model.md §2), restated
E_T = np.array([20.0, 200, 400, 600, 800, 1000]) + 273.15
E_R = np.array([1.00, 0.95, 0.88, 0.80, 0.71, 0.62])
LAWS = ("temperature-dependent", "constant")


def _mu(t_k, law="temperature-dependent"):
    """μ(T): linear in T between the table's columns, constant outside (or μ_20 at every T)."""
    return MU20 * (float(np.interp(t_k, E_T, E_R)) if law == LAWS[0] else 1.0)


def _with_law(law, options=None):
    data = {"elastic": {"modulus": law}}
    if options:
        data["options"] = options
    return materials.create("dislocation-density", data)


T_TAB = np.array([20.0, 200, 400, 600, 700, 800, 900, 1100, 1300]) + 273.15
KC_TAB = np.array([59.73, 32.64, 56.09, 48.15, 45.69, 45.69, 55.13, 121.1, 200.0])
TAU_TAB = np.array(
    [0.010390, 0.010000, 0.007392, 0.005643, 0.006256, 0.0007939, 0.005409, 0.032410, 0.050000]
)
DF_TAB = np.array([0.5056, 0.8609, 0.9117, 0.9913, 0.9297, 0.7789, 0.6795, 0.6242, 0.6615])
OM_TAB = np.array([4.499, 7.329, 10.58, 10.29, 13.68, 13.54, 13.05, 14.73, 28.62])


def _tab(t_k, tab):
    return np.interp(t_k, T_TAB, tab)  # linear, constant beyond the ends (docs/model.md §2)


def _sigma_y(rho, rate, t_k, tau_tab=TAU_TAB, law=LAWS[0]):
    mu = _mu(t_k, law)
    x = KB * t_k / (_tab(t_k, DF_TAB) * mu * B**3) * math.log(RATE_REF / max(rate, 1e-4))
    x = min(max(x, 0.0), 1.0)
    return MT * ALPHA * mu * B * math.sqrt(rho) + _tab(t_k, tau_tab) * mu * (1 - x ** (1 / Q)) ** (
        1 / P
    )


def _rates(rho, c, rate, t_k, law=LAWS[0]):
    """(ρ̇_i, ċ_v) of docs/model.md §3 at constant T (ċ_v^eq = 0)."""
    mu = _mu(t_k, law)
    kc, om = _tab(t_k, KC_TAB), _tab(t_k, OM_TAB)
    ceq = CV0 * math.exp(-QVF / (KB * t_k))
    dv = DV0 * math.exp(-(QVF + QVM) / (KB * t_k))
    dvm = DVM0 * math.exp(-QVM / (KB * t_k))
    drho = (
        MT / B * (math.sqrt(rho) / kc + 1 / G) * rate
        - om * rho * rate
        - 2 * CG * dv / ceq * mu * B**3 / (KB * t_k) * (rho**2 - RHO0**2) * c
    )
    dc = CHI * OM0 * _sigma_y(rho, rate, t_k, law=law) / QVF * rate - dvm * (
        rho / kc**2 + 1 / G**2
    ) * (c - ceq)
    return drho, dc


def test_data_matches_spec_tables():
    """The packaged TOML carries the docs/model.md §2 numbers (data, not code)."""
    data = materials.create("dislocation-density").data
    np.testing.assert_array_equal(value(data, "temperature_table", "tau_hat"), TAU_TAB)
    np.testing.assert_array_equal(value(data, "temperature_table", "Omega"), OM_TAB)
    assert value(data, "constants", "barrier_exponent_q") == Q
    for section in ("constants", "closure", "temperature_table"):
        assert all("source" in entry for entry in data[section].values())


@pytest.mark.parametrize("t_c", [0.0 - 273.15, 20.0, 150.0, 750.0, 1000.0, 1300.0, 1600.0])
@pytest.mark.parametrize("rate", [0.0, 1e-3, 1e3, 1e5, 1e8])
@pytest.mark.parametrize("corrected", [False, True])
@pytest.mark.parametrize("law", LAWS)
def test_flow_stress_closed_form(t_c, rate, corrected, law):
    """σ_y = σ_G + σ* with x clamped, table interpolated linearly and constant beyond its ends,
    μ = μ(T) (or μ_20 with the constant modulus)."""
    model = _with_law(law, {"use_corrected_tau_hat_800C": corrected})
    tau = TAU_TAB.copy()
    if corrected:
        tau[5] = 0.007939
    t_k = t_c + 273.15
    for rho in (1e9, 1e13, 1e17):
        ref = _sigma_y(rho, rate, t_k, tau, law)
        got = float(model.flow_stress(0.0, rate, t_k, rho))
        np.testing.assert_allclose(got, ref, rtol=1e-12)  # same formula, round-off only
        assert got > 0.0


def test_tau_hat_misprint_option_is_a_factor_ten_at_800C():
    """At ε̇ ≥ ε̇_ref, σ* = τ̂ μ: the two τ̂(800 °C) readings differ by exactly 10× in σ*."""
    printed = materials.create("dislocation-density")
    fixed = materials.create(
        "dislocation-density", {"options": {"use_corrected_tau_hat_800C": True}}
    )
    mu = _mu(1073.15)
    sig_g = MT * ALPHA * mu * B * 1e6  # √ρ = 1e6
    s1 = printed.flow_stress(0.0, 1e7, 1073.15, 1e12) - sig_g
    s2 = fixed.flow_stress(0.0, 1e7, 1073.15, 1e12) - sig_g
    np.testing.assert_allclose([s1, s2], [0.0007939 * mu, 0.007939 * mu], rtol=1e-9)


def _reference(t_k, rate, strain, steps, law=LAWS[0]):
    ceq = CV0 * math.exp(-QVF / (KB * t_k))
    eps = np.linspace(0.0, strain, steps + 1)

    def rhs(e, y):  # independent variable: plastic strain, d/dε = (d/dt)/ε̇
        dr, dc = _rates(y[0], y[1], rate, t_k, law)
        return [dr / rate, dc / rate]

    sol = solve_ivp(
        rhs, (0.0, strain), [RHO0, ceq], method="LSODA", rtol=1e-11, atol=[1e-2, 1e-30], t_eval=eps
    )
    assert sol.success
    return sol.y


#: Increments Δε̄_p of the accuracy criterion (issue: within 0.5 % for Δε̄_p ≤ 0.005).
ACCURACY_INCREMENTS = (5e-3, 2.5e-3, 1e-3, 2.5e-4)
ACCURACY_STRAIN = 1.0  # beyond the 95 % saturation strain of every case except 20 °C (1.58)


def _curve_errors(model, t_k, rate, strain, steps, law=LAWS[0]):
    """Max relative errors of (ρ_i, c_v, σ_y) of the driver against LSODA, over all rows."""
    curve = materials.driver.flow_curve(model, rate_per_s=rate, T_K=t_k, strain=strain, steps=steps)
    rho_ref, c_ref = _reference(t_k, rate, strain, steps, law)
    sig_ref = np.array([_sigma_y(r, rate, t_k, law=law) for r in rho_ref])
    return (
        float(np.max(np.abs(curve.rho_i_per_m2 / rho_ref - 1.0))),
        float(np.max(np.abs(curve.c_v / c_ref - 1.0))),
        float(np.max(np.abs(curve.sigma_y_Pa / sig_ref - 1.0))),
    )


@pytest.mark.parametrize("t_c", [20.0, 300.0, 700.0, 1000.0])
@pytest.mark.parametrize("rate", [1e-3, 1e3, 1e5])
def test_implicit_update_against_solve_ivp(t_c, rate):
    """The issue's criterion: (ρ_i, c_v) and σ_y within 0.5 % of a tight LSODA integration.

    Constant-rate histories from the virgin state to ε̄_p = 1 with increments Δε̄_p = 0.005,
    0.0025, 0.001 and 0.00025; the maximum relative error over every row of the history. The
    update is implicit Euler with the adaptive sub-step rule (docs/material.md, "Accuracy").
    """
    model = materials.create("dislocation-density")
    t_k = t_c + 273.15
    for d_eps in ACCURACY_INCREMENTS:
        steps = round(ACCURACY_STRAIN / d_eps)
        e_rho, e_c, e_sig = _curve_errors(model, t_k, rate, ACCURACY_STRAIN, steps)
        assert e_rho < 5e-3 and e_c < 5e-3 and e_sig < 5e-3, (d_eps, e_rho, e_c, e_sig)
        assert np.max(model.last_substeps) <= 64


@pytest.mark.parametrize(("t_c", "rate"), [(20.0, 1e3), (700.0, 1e-3), (1000.0, 1e5)])
def test_single_step_is_first_order_and_substeps_cure_it(t_c, rate):
    """Without sub-steps (``structure_max_substeps = 1``, docs/model.md §3 literally) the update is
    first
    order: error ratio 4 ± 1 from Δε̄_p = 1e-3 to 2.5e-4 and 3–5.5 from 1e-3 to 5e-3, above
    1.5 % at Δε̄_p = 0.005. With the sub-step rule the error at Δε̄_p = 0.005 is at least 10×
    smaller."""
    single = materials.create("dislocation-density", {"options": {"structure_max_substeps": 1}})
    t_k = t_c + 273.15
    e_mid = _curve_errors(single, t_k, rate, 0.6, 600)
    e_fine = _curve_errors(single, t_k, rate, 0.6, 2400)
    assert 3.0 < e_mid[0] / e_fine[0] < 5.0
    e_coarse = _curve_errors(single, t_k, rate, 0.6, 120)
    assert max(e_coarse[:2]) > 1.5e-2  # one step per Δε̄_p = 0.005 is visibly inaccurate ...
    # ... by a first-order error: 5× the increment, ≤ 5× the error (below 5 where it saturates)
    assert 3.0 < max(e_coarse[:2]) / max(e_mid[:2]) < 5.5
    e_sub = _curve_errors(materials.create("dislocation-density"), t_k, rate, 0.6, 120)
    assert max(e_sub) < 0.1 * max(e_coarse)


def test_substep_count_rule():
    """m = 1 in developed flow and for tiny increments, m > 1 early, never above the cap."""
    model = materials.create("dislocation-density")
    curve = materials.flow_curve(model, rate_per_s=1e3, T_K=293.15, strain=1.0, steps=200)
    m = model.last_substeps
    assert m[0] == 0 and np.all(m[1:] >= 1) and np.all(m <= 64)
    assert m[1] == 64 and np.all(np.diff(m[1:]) <= 0)  # decreasing as the flow develops
    assert np.all(m[101:] == 1)  # ε̄_p > 0.5
    rho, c = curve.rho_i_per_m2[100], curve.c_v[100]
    model.evolve_structure(rho, c, 1e-6, 1e-9, 293.15)
    assert model.last_substeps == 1
    capped = materials.create("dislocation-density", {"options": {"structure_max_substeps": 8}})
    materials.flow_curve(capped, rate_per_s=1e3, T_K=293.15, strain=0.1, steps=20)
    assert capped.last_substeps.max() == 8
    for bad in ({"structure_max_substeps": 0}, {"structure_substep_tolerance": -1.0}):
        with pytest.raises(materials.parameters.InputError):
            materials.create("dislocation-density", {"options": bad})


def test_update_paths_share_the_substepped_kernel():
    """J2Material.update, update_structure and evolve_structure give the same (ρ_i, c_v, m)."""
    model = materials.create("dislocation-density")
    n = 60
    rng = np.random.default_rng(3)
    t_k = rng.uniform(293.15, 1273.15, n)
    d_gam = rng.uniform(1e-3, 1e-2, n)
    dt = d_gam / 10.0 ** rng.uniform(-3.0, 5.0, n)
    f = np.zeros((n, 2, 2))
    f[:, 0, 0] = f[:, 1, 1] = 1.0
    f[:, 0, 1] = d_gam
    state = model.initial_state((n,), t_k)
    for _ in range(3):
        state, _ = model.update(f, state, dt, t_k)
    t_new = t_k + 20.0
    new, _ = model.update(f, state, dt, t_new, t_k)
    m_update = model.last_substeps.copy()
    assert np.all(new.eps_p > state.eps_p) and np.max(m_update) > 1
    redo = model.update_structure(new, state, dt, t_new, t_k)
    m_redo = model.last_substeps.copy()
    rho, c = model.evolve_structure(state.rho_i, state.c_v, new.eps_p - state.eps_p, dt, t_new, t_k)
    np.testing.assert_array_equal(m_redo, m_update)
    np.testing.assert_array_equal(model.last_substeps, m_update)
    # σ* is taken from the return map in update(), recomputed from Δε̄_p/Δt otherwise
    np.testing.assert_allclose(redo.rho_i, new.rho_i, rtol=1e-10)
    np.testing.assert_allclose(redo.c_v, new.c_v, rtol=1e-10)
    np.testing.assert_array_equal(rho, redo.rho_i)
    np.testing.assert_array_equal(c, redo.c_v)


def _h_residuals(rho, c, rho_n, c_n, d_eps, dt, t_k, t_n_k, sqrt_form):
    """Scaled residuals of the implicit-Euler equations (docs/model.md §3) at the returned (ρ_i,
    c_v)."""
    rate = d_eps / dt
    tk = max(t_k, 1.0)
    kc, om = _tab(t_k, KC_TAB), _tab(t_k, OM_TAB)
    ceq = CV0 * math.exp(-QVF / (KB * tk))
    ceq_n = CV0 * math.exp(-QVF / (KB * max(t_n_k, 1.0)))
    dv_ceq = DV0 / CV0 * math.exp(-QVM / (KB * tk))
    dvm = DVM0 * math.exp(-QVM / (KB * tk))
    drho = (
        MT / B * (math.sqrt(rho) / kc + 1 / G) * rate
        - om * rho * rate
        - 2 * CG * dv_ceq * _mu(tk) * B**3 / (KB * tk) * (rho**2 - RHO0**2) * c
    )
    sy = (
        _sigma_y(rho, rate, t_k)
        if t_k > 0
        else MT * ALPHA * _mu(0.0) * B * math.sqrt(rho) + (TAU_TAB[0] * _mu(0.0))
    )
    gen = CHI * OM0 * sy / QVF * d_eps
    ann = dt * dvm * (rho / kc**2 + 1 / G**2)
    h2 = (c - c_n - gen + ann * (c - ceq) - (ceq - ceq_n)) / max(c, c_n + gen + ceq, 1e-300)
    s, s_n = math.sqrt(rho), math.sqrt(rho_n)
    if sqrt_form:
        h1 = (s - s_n - dt * drho / (2 * s)) / s
    else:
        h1 = (rho - rho_n - dt * drho) / max(rho, rho_n)
    return h1, h2


HARD_D_EPS = [0.0, 1e-9, 1e-4, 1e-2, 0.3, 1.0]
HARD_DT = [1e-12, 1e-8, 1e-4, 1e-1, 1.0]
HARD_T_K = [0.0, 1.0, 120.0, 293.15, 1073.15, 1573.15, 1873.15]
HARD_RHO = [1e9, 1e12, 1e15, 1e17]


@pytest.mark.parametrize("variable", ["sqrt_rho", "rho"])
def test_structure_update_hard_inputs(variable):
    """Finite, positive, quiet, and a chain of roots of H over the hard-input grid of the issue.

    Grid: Δε̄_p ∈ [0, 1], Δt ∈ [1e-12, 1] s (so ε̇_p from 0 to 1e12), T ∈ [0 K, 1600 °C],
    ρ_i,n ∈ [1e9, 1e17], T_n = T ± 50 K. The sub-stepped result must equal m implicit-Euler steps
    of Δε̄_p/m, Δt/m (the ċ_v^eq Δt drift spread evenly: added to c_v before each step at T_n = T),
    and every one of those steps must satisfy docs/model.md §3's equations, evaluated here, to ≤
    1e-8 (the
    tolerance of docs/model.md §3.3). The single-step model is checked the same way with m = 1.
    """
    opts = {"structure_variable": variable}
    model = materials.create("dislocation-density", {"options": opts})
    single = materials.create(
        "dislocation-density", {"options": {**opts, "structure_max_substeps": 1}}
    )
    de, dt, tk, rho_n = (a.ravel() for a in np.meshgrid(HARD_D_EPS, HARD_DT, HARD_T_K, HARD_RHO))
    t_n = np.maximum(tk + np.where(np.arange(tk.size) % 2, 50.0, -50.0), 0.0)
    c_n = 2.0 * model.equilibrium_vacancy_fraction(t_n) + 1e-6 * (rho_n > 1e14)
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        rho, c = model.evolve_structure(rho_n, c_n, de, dt, tk, t_n)
        rho1, c1 = single.evolve_structure(rho_n, c_n, de, dt, tk, t_n)
    m = model.last_substeps
    for r, cc in ((rho, c), (rho1, c1)):
        assert np.all(np.isfinite(r)) and np.all(np.isfinite(cc))
        assert np.all(r > 0.0) and np.all(cc >= 0.0)
    assert np.all((m >= 1) & (m <= 64)) and np.any(m == 64) and np.any(m == 1)
    worst = 0.0
    for i in range(rho1.size):
        h1, h2 = _h_residuals(
            rho1[i], c1[i], rho_n[i], c_n[i], de[i], dt[i], tk[i], t_n[i], variable == "sqrt_rho"
        )
        worst = max(worst, abs(h1), abs(h2))
    assert worst <= 1e-8
    # the sub-step chain, replayed with the single-step model
    drift = (model.equilibrium_vacancy_fraction(tk) - model.equilibrium_vacancy_fraction(t_n)) / m
    r_j, c_j = rho_n.copy(), c_n.copy()
    worst = 0.0
    with np.errstate(under="ignore"):
        for j in range(int(m.max())):
            act = j < m
            c_in = np.where(act, c_j + drift, c_j)
            r_new, c_new = single.evolve_structure(r_j, c_in, de / m, dt / m, tk, tk)
            for i in np.flatnonzero(act):
                h1, h2 = _h_residuals(
                    r_new[i],
                    c_new[i],
                    r_j[i],
                    c_in[i],
                    de[i] / m[i],
                    dt[i] / m[i],
                    tk[i],
                    tk[i],
                    variable == "sqrt_rho",
                )
                worst = max(worst, abs(h1), abs(h2))
            r_j, c_j = np.where(act, r_new, r_j), np.where(act, c_new, c_j)
    assert worst <= 1e-8
    # the same chain up to round-off, amplified by at most m steps solved to 1e-8 each
    np.testing.assert_allclose(rho, r_j, rtol=1e-7)
    np.testing.assert_allclose(c, c_j, rtol=1e-7, atol=1e-300)


def test_naive_newton_in_rho_walks_away_but_bracketed_update_does_not():
    """Δε̄_p = 1 from ρ_i,n = 1e9 at 20 °C: ∂H₁/∂ρ_i < 0 at ρ_i,n, Newton in ρ_i fails there."""
    t_k, d_eps, rho_n = 293.15, 1.0, 1e9
    kc, om = _tab(t_k, KC_TAB), _tab(t_k, OM_TAB)

    def h1(r):  # climb is 0 at 20 °C (exp(−Q_vm/k_B T) ~ 1e-26)
        return r - rho_n - MT / B * (math.sqrt(r) / kc + 1 / G) * d_eps + om * r * d_eps

    def dh1(r):
        return 1.0 - MT / B / (2.0 * kc * math.sqrt(r)) * d_eps + om * d_eps

    assert dh1(rho_n) < 0.0
    r = rho_n
    for _ in range(5):
        r = r - h1(r) / dh1(r)
        if r <= 0.0:
            break
    assert r < 0.0  # the naive iteration leaves the physical domain (√ρ_i undefined)
    opts = {"structure_variable": "rho", "structure_max_substeps": 1}  # one implicit-Euler step
    model = materials.create("dislocation-density", {"options": opts})
    rho, _ = model.evolve_structure(rho_n, 0.0, d_eps, 1e-3, t_k, t_k)
    # exact root of the climb-free quadratic in √ρ
    a, beta, gam = 1 + om * d_eps, MT / (B * kc) * d_eps, rho_n + MT / (B * G) * d_eps
    s = (beta + math.sqrt(beta**2 + 4 * a * gam)) / (2 * a)
    np.testing.assert_allclose(rho, s * s, rtol=1e-12)


def test_stress_update_hard_inputs():
    """Full update with shear increments up to Δε̄_p ~ 1 in one step, Δt 1e-12..1 s, T 0..1873 K."""
    model = materials.create("dislocation-density")
    gam = np.array([0.0, 1e-6, 1e-3, 0.05, 0.5, 1.7])  # Δε̄_p ≈ γ/√3 up to ~1
    dts = np.array(HARD_DT)
    temps = np.array(HARD_T_K)
    g, dt, tk = (a.ravel() for a in np.meshgrid(gam, dts, temps))
    n = g.size
    f = np.zeros((n, 2, 2))
    f[:, 0, 0] = f[:, 1, 1] = 1.0
    f[:, 0, 1] = g
    with warnings.catch_warnings(), np.errstate(all="raise"):
        warnings.simplefilter("error")
        state = model.initial_state((n,), tk)
        for rho0 in (1e9, 1e17):
            st = state.replace(rho_i=np.full(n, rho0))
            new, tan = model.update(f, st, dt, tk)
            again, _ = model.update(f, new, dt, tk)  # from a flowing state with a prior rate
            for s in (new, again):
                for arr in (
                    s.tau_dev,
                    s.eps_p,
                    s.rho_i,
                    s.c_v,
                    s.eps_p_rate,
                    s.plastic_power,
                    s.sigma_y,
                    tan,
                ):
                    assert np.all(np.isfinite(arr))
                assert np.all(s.rho_i > 0) and np.all(s.c_v >= 0) and np.all(s.sigma_y >= 0)
                assert np.all(s.plastic_power >= 0) and np.all(s.eps_p >= 0)
                # on or inside the yield surface: ‖s‖ ≤ √(2/3) σ_y (σ_y of the return map)
                q = np.sqrt(np.sum(s.tau_dev**2 * [1, 1, 1, 2], axis=1))
                assert np.all(q <= np.sqrt(2 / 3) * s.sigma_y * (1 + 1e-12) + 1e-6)
        assert np.max(new.eps_p) > 0.9  # a Δε̄_p ~ 1 step really happened
    rates = np.array([0.0, 1e-6, 1.0, 1e6, 1e8])
    with np.errstate(all="raise"):
        sig = model.flow_stress(
            0.0, rates[:, None, None], temps[None, :, None], np.array(HARD_RHO)[None, None, :]
        )
    assert np.all(np.isfinite(sig)) and np.all(sig > 0)


@pytest.mark.parametrize("t_c", [20.0, 200.0])
def test_glide_saturation_closed_form(t_c):
    """Without climb (≤ 200 °C), ρ_i saturates where Ω ρ = (m/b)(√ρ/K_c + 1/g).

    The fixed point of implicit Euler is the ODE's fixed point, so the driver reaches it to the
    Newton tolerance once the transient has decayed (exp(−Ω ε̄_p/2) < 1e-9 at ε̄_p = 10).
    """
    t_k = t_c + 273.15
    kc, om = _tab(t_k, KC_TAB), _tab(t_k, OM_TAB)
    a_, b_ = MT / (B * kc), MT / (B * G)
    s_sat = (a_ + math.sqrt(a_**2 + 4 * om * b_)) / (2 * om)
    model = materials.create("dislocation-density")
    curve = materials.flow_curve(model, rate_per_s=1e3, T_K=t_k, strain=10.0, steps=2000)
    # 1e-8: the Newton tolerance of docs/model.md §3.3; climb adds ~1e-9 at 200 °C (exp(−Q_vm/k_B
    # T) ~ 1e-16)
    np.testing.assert_allclose(curve.rho_i_per_m2[-1], s_sat**2, rtol=1e-8)


# --------------------------------------------------------------------------------------------
# The temperature-dependent modulus (docs/model.md §2)
# --------------------------------------------------------------------------------------------

DATA = Path(__file__).resolve().parents[2] / "data"


@pytest.mark.parametrize("name", ["dislocation-density", "johnson-cook"])
def test_modulus_law(name):
    """μ(T) = μ_20 r(T) at the table's columns, linear between them, constant outside; κ/μ fixed
    by ν = 0.3; the constant law is μ_20 = 77.3 GPa at every T."""
    model = materials.create(name)
    assert model.modulus_law == "temperature-dependent"
    mid = 0.5 * (E_T[:-1] + E_T[1:])
    t = np.concatenate([E_T, mid, [0.0, 200.0, 1500.0, 3000.0]])
    mu, kappa = model.moduli(t)
    expected = np.concatenate([E_R, 0.5 * (E_R[:-1] + E_R[1:]), [1.0, 1.0, 0.62, 0.62]]) * MU20
    np.testing.assert_allclose(mu, expected, rtol=1e-14)
    np.testing.assert_allclose(kappa / mu, 2.0 * 1.3 / (3.0 * 0.4), rtol=1e-14)
    const = materials.create(name, {"elastic": {"modulus": "constant"}})
    assert const.modulus_law == "constant"
    np.testing.assert_allclose(const.moduli(t)[0], MU20, rtol=1e-15)
    with pytest.raises(materials.parameters.InputError, match="elastic.modulus"):
        materials.create(name, {"elastic": {"modulus": "linear"}})


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("t_c", [20.0, 500.0, 900.0, 1200.0])
def test_elastic_predictor_uses_the_modulus_at_the_update_temperature(law, t_c):
    """A small elastic simple shear f = [[1, γ], [0, 1]] from rest: the incremental Almansi shear
    is γ/2 exactly, so τ_xy = μ(T) γ, and the tangent's shear entry is μ(T)."""
    model = _with_law(law)
    gam = 1e-6
    f = np.array([[[1.0, gam], [0.0, 1.0]]])
    t_k = t_c + 273.15
    new, tan = model.update(f, model.initial_state((1,), t_k), 1e-3, t_k)
    assert new.eps_p[0] == 0.0  # elastic
    mu = _mu(t_k, law)
    np.testing.assert_allclose(new.tau_dev[0, 3], mu * gam, rtol=1e-9)
    np.testing.assert_allclose(tan[0, 3, 3], mu, rtol=1e-14)


def test_constant_modulus_reproduces_the_curves_before_the_modulus_law():
    """``modulus = "constant"`` gives the flow curves the code gave before E(T) existed.

    ``tests/data/constant_modulus_curves.csv`` was written by the code of the commit before the
    modulus law (f9d3663, which had μ = μ_20 everywhere): 4 temperatures × 3 rates × 11 rows."""
    ref = np.loadtxt(DATA / "constant_modulus_curves.csv", delimiter=",", skiprows=1)
    model = _with_law("constant")
    for t_c in np.unique(ref[:, 0]):
        for rate in np.unique(ref[:, 1]):
            rows = ref[(ref[:, 0] == t_c) & (ref[:, 1] == rate)]
            c = materials.flow_curve(
                model, rate_per_s=rate, T_K=t_c + 273.15, strain=1.0, steps=100
            )
            got = np.column_stack([c.sigma_y_Pa, c.rho_i_per_m2, c.c_v])[::10]
            np.testing.assert_allclose(got, rows[:, 3:], rtol=1e-12, atol=0.0)


@pytest.mark.parametrize(
    ("name", "key"), [("dislocation-density", "dislocation"), ("johnson-cook", "johnson_cook")]
)
def test_constant_modulus_reproduces_the_stress_updates_before_the_modulus_law(name, key):
    """Two stress updates of a fixed random batch (20–1200 °C, Δt 1e-7–1e-3 s) with the constant
    modulus equal those of the code before E(T) (same commit as the curves) to 1e-12; with the
    temperature-dependent law the same batch differs (the control: the law is really on)."""
    data = np.load(DATA / "constant_modulus_updates.npz")
    f, t_k, dt, ref = data["f"], data["T_K"], data["dt"], data[key]
    n = f.shape[0]
    results = {}
    for law in LAWS:
        mod = materials.create(name, {"elastic": {"modulus": law}})
        st = mod.initial_state((n,), t_k)
        for _ in range(2):
            st, tan = mod.update(f, st, dt, t_k)
        # the reference holds ρ_i = c_v = 0 for a model without them (it has none since)
        rho, c_v = (st.internal.get(k, np.zeros(n)) for k in ("rho_i", "c_v"))
        results[law] = np.column_stack([st.tau_dev, st.eps_p, rho, c_v, tan.reshape(n, 16)])
    scale = np.max(np.abs(ref), axis=0)
    np.testing.assert_allclose(results["constant"], ref, rtol=1e-12, atol=1e-12 * scale.max())
    assert np.max(np.abs(results[LAWS[0]][:, :4] - ref[:, :4])) > 1e-3 * scale[:4].max()
