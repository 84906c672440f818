"""Stress update of docs/model.md §4: elastic exactness, radial-return closed form, objectivity,
tangent.

References are computed here, independently of the kernels, with 3×3 NumPy matrices.
"""

from __future__ import annotations

import numba
import numpy as np
import pytest

from pfem_dolfinx import materials

EPS = np.finfo(np.float64).eps
SQ23 = np.sqrt(2.0 / 3.0)


def _voigt_to_tensor(s: np.ndarray) -> np.ndarray:
    t = np.zeros((*s.shape[:-1], 3, 3))
    t[..., 0, 0], t[..., 1, 1], t[..., 2, 2] = s[..., 0], s[..., 1], s[..., 2]
    t[..., 0, 1] = t[..., 1, 0] = s[..., 3]
    return t


def _tensor_to_voigt(t: np.ndarray) -> np.ndarray:
    return np.stack([t[..., 0, 0], t[..., 1, 1], t[..., 2, 2], t[..., 0, 1]], axis=-1)


def _dev(t: np.ndarray) -> np.ndarray:
    return t - np.trace(t, axis1=-2, axis2=-1)[..., None, None] / 3.0 * np.eye(3)


def _f_from_almansi(e: np.ndarray) -> np.ndarray:
    """Symmetric f with ½(1 − f^{-T} f^{-1}) = e exactly: f = (1 − 2e)^{-1/2}."""
    w, v = np.linalg.eigh(np.eye(3) - 2.0 * e)
    return (v * w**-0.5) @ v.T


def _rotation(theta: float) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _state(model, n: int, t_k: float, s_n: np.ndarray | None = None, eps_p: float = 0.0):
    st = model.initial_state((n,), t_k)
    tau = np.zeros((n, 4)) if s_n is None else np.broadcast_to(s_n, (n, 4))
    return st.replace(tau_dev=np.array(tau), eps_p=st.eps_p + eps_p)


@pytest.mark.parametrize("name", ["linear-hardening", "johnson-cook", "dislocation-density"])
def test_elastic_branch_is_exact(name):
    """Below yield: s = dev(f s_n fᵀ) + 2μ dev e, ε̄_p unchanged, no plastic power."""
    model = materials.create(name)
    s_n = np.array([20e6, -35e6, 15e6, 12e6])
    f = np.array([[1.0 + 2e-4, 3e-4, 0.0], [-1e-4, 1.0 - 1e-4, 0.0], [0.0, 0.0, 1.0]])
    state = _state(model, 1, 293.15, s_n, eps_p=0.1)
    new, tan = model.update(f[None], state, 1e-3, 293.15)
    finv = np.linalg.inv(f)
    e = 0.5 * (np.eye(3) - finv.T @ finv)
    ref = _tensor_to_voigt(_dev(f @ _voigt_to_tensor(s_n) @ f.T) + 2.0 * model.mu * _dev(e))
    # round-off only: e = ½(1 − f^{-T}f^{-1}) cancels against 1, so its absolute error is a few
    # ulps of 1, i.e. the stress error is ~2μ·10·eps (plus ulps of the pushed stress)
    np.testing.assert_allclose(new.tau_dev[0], ref, rtol=0, atol=2.0 * model.mu * 20 * EPS)
    assert new.eps_p[0] == state.eps_p[0] and new.plastic_power[0] == 0.0
    p = np.eye(4)
    p[:3, :3] -= 1.0 / 3.0
    p[3, 3] = 0.5
    np.testing.assert_allclose(tan[0], 2.0 * model.mu * p, rtol=1e-15, atol=1e-4)


def test_radial_return_linear_hardening_closed_form():
    """Single plastic step from a prestrained, stress-free state: closed-form Δλ and s."""
    model = materials.create("linear-hardening")
    mu = model.mu
    sy0 = materials.parameters.value(model.data, "flow_stress", "initial_yield_stress_Pa")
    hh = materials.parameters.value(model.data, "flow_stress", "hardening_modulus_Pa")
    e = np.array([[0.004, 0.003, 0.0], [0.003, -0.002, 0.0], [0.0, 0.0, 0.0]])
    f = _f_from_almansi(e)
    eps_n = 0.05
    state = _state(model, 1, 293.15, eps_p=eps_n)
    new, _ = model.update(f[None], state, 1.0, 293.15)
    s_tr = 2.0 * mu * _dev(e)
    q = np.linalg.norm(s_tr)
    dl = (q - SQ23 * (sy0 + hh * eps_n)) / (2.0 * mu + 2.0 / 3.0 * hh)
    assert dl > 0.0
    s_ref = _tensor_to_voigt(s_tr * (1.0 - 2.0 * mu * dl / q))
    np.testing.assert_allclose(new.tau_dev[0], s_ref, rtol=1e-12)
    np.testing.assert_allclose(new.eps_p[0], eps_n + SQ23 * dl, rtol=1e-13)
    # consistency: the new stress lies on the hardened yield surface
    q_new = np.linalg.norm(_voigt_to_tensor(new.tau_dev[0]))
    np.testing.assert_allclose(q_new, SQ23 * (sy0 + hh * new.eps_p[0]), rtol=1e-12)
    np.testing.assert_allclose(new.plastic_power[0], new.sigma_y[0] * new.eps_p_rate[0], rtol=1e-14)


@pytest.mark.parametrize("name", ["johnson-cook", "dislocation-density"])
@pytest.mark.parametrize("theta", [0.3, -1.2, np.pi / 2])
def test_objectivity_rigid_rotation(name, theta):
    """f' = R f gives s' = R s Rᵀ and the same ε̄_p, ‖s‖ (plastic flow active)."""
    model = materials.create(name)
    s_n = np.array([150e6, -90e6, -60e6, 80e6])
    e = np.array([[0.006, 0.004, 0.0], [0.004, -0.003, 0.0], [0.0, 0.0, 0.0]])
    f = _f_from_almansi(e) @ np.array([[1.0, 0.02, 0], [0.0, 1.0, 0], [0, 0, 1.0]])
    rot = _rotation(theta)
    state = _state(model, 2, 773.15, s_n, eps_p=0.2)
    new, _ = model.update(np.stack([f, rot @ f]), state, 1e-5, 773.15)
    assert new.eps_p[0] > state.eps_p[0]  # plastic
    s0, s1 = _voigt_to_tensor(new.tau_dev)
    scale = np.linalg.norm(s0)
    # f τ fᵀ and e rotate exactly; only round-off of the products differs (~1e3 ulps of ‖s‖)
    np.testing.assert_allclose(s1, rot @ s0 @ rot.T, rtol=0, atol=1e3 * EPS * scale)
    np.testing.assert_allclose(np.linalg.norm(s1), scale, rtol=1e-13)
    np.testing.assert_allclose(new.eps_p[1], new.eps_p[0], rtol=1e-13)


def test_pure_rotation_carries_stress():
    """A rigid rotation alone is elastic and rotates the stress exactly."""
    model = materials.create("dislocation-density")
    s_n = 0.5 * np.array([150e6, -90e6, -60e6, 80e6])  # inside the 20 °C yield surface
    rot = _rotation(0.7)
    new, _ = model.update(rot[None], _state(model, 1, 293.15, s_n), 1e-4, 293.15)
    ref = _tensor_to_voigt(rot @ _voigt_to_tensor(s_n) @ rot.T)
    # e = ½(1 − R Rᵀ) is zero up to ulps of 1: stress error ~ 2μ·10·eps
    np.testing.assert_allclose(new.tau_dev[0], ref, rtol=0, atol=2.0 * model.mu * 20 * EPS)
    assert new.eps_p[0] == 0.0


def test_shapes_and_plane_strain_input():
    """(cells, points) states, 2×2 f equal to the embedded 3×3 f, pressure push-forward."""
    model = materials.create("dislocation-density")
    state = model.initial_state((3, 2), 600.0)
    f2 = np.broadcast_to(np.array([[1.0, 0.01], [0.0, 1.0]]), (3, 2, 2, 2))
    f3 = np.zeros((3, 2, 3, 3))
    f3[..., :2, :2] = f2
    f3[..., 2, 2] = 1.0
    a, ta = model.update(f2, state, 1e-5, 600.0)
    b, tb = model.update(f3, state, 1e-5, 600.0)
    assert a.tau_dev.shape == (3, 2, 4) and ta.shape == (3, 2, 4, 4) and a.eps_p.shape == (3, 2)
    np.testing.assert_array_equal(a.tau_dev, b.tau_dev)
    np.testing.assert_array_equal(ta, tb)
    # pressure p_n enters through dev(p_n f fᵀ) (checked against the matrix formula, elastic step)
    f = np.array([[1.0 + 1e-4, 2e-4, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])
    st1 = model.initial_state((1,), 293.15)
    c, _ = model.update(f[None], st1, 1e-3, 293.15, p_n=np.array([-500e6]))
    finv = np.linalg.inv(f)
    e = 0.5 * (np.eye(3) - finv.T @ finv)
    ref = _tensor_to_voigt(_dev(-500e6 * f @ f.T) + 2.0 * model.mu * _dev(e))
    np.testing.assert_allclose(c.tau_dev[0], ref, rtol=0, atol=2.0 * model.mu * 20 * EPS)


def _fd_tangent(model, e0: np.ndarray, state, dt: float, t_k: float, h: float) -> np.ndarray:
    """Central differences of s_{n+1} w.r.t. ε_voigt = [e_xx, e_yy, e_zz, 2 e_xy]."""
    cols = []
    for j, (a, b) in enumerate([(0, 0), (1, 1), (2, 2), (0, 1)]):
        de = np.zeros((3, 3))
        w = 0.5 if j == 3 else 1.0  # engineering shear: e_xy = γ/2
        de[a, b] += w * h
        if a != b:
            de[b, a] += w * h
        fs = np.stack([_f_from_almansi(e0 + de), _f_from_almansi(e0 - de)])
        new, _ = model.update(fs, state, dt, t_k, structure=False, tangent=False)
        cols.append((new.tau_dev[0] - new.tau_dev[1]) / (2.0 * h))
    return np.stack(cols, axis=1)


@pytest.mark.parametrize(
    ("name", "t_k", "dt", "eps_n"),
    [
        ("linear-hardening", 293.15, 1.0, 0.0),
        ("johnson-cook", 293.15, 1e-4, 0.1),  # ε̇_p ~ 1e2 1/s > ε̇_0: rate term active
        ("johnson-cook", 973.15, 1e-6, 0.5),
        ("dislocation-density", 293.15, 1e-5, 0.0),  # ε̇_p ~ 1e3
        ("dislocation-density", 973.15, 1e-3, 0.3),  # ε̇_p ~ 10
        ("dislocation-density", 1273.15, 1e-7, 0.3),  # ε̇_p ~ 1e5
    ],
)
def test_tangent_matches_finite_differences(name, t_k, dt, eps_n):
    """Consistent tangent (rate sensitivity included) vs central differences of the update.

    Step h = 1e-7 on strains of ~1e-2: truncation O(h² ∂³s) ~ 1e-14·μ and round-off
    O(eps ‖s‖/h) ~ 1e-9·μ, both far below the 1e-5 relative tolerance of the issue.
    """
    model = materials.create(name)
    state = _state(model, 2, t_k, eps_p=eps_n)
    e0 = np.array([[0.006, 0.004, 0.0], [0.004, -0.002, 0.0], [0.0, 0.0, 0.001]])
    new, tan = model.update(_f_from_almansi(e0)[None].repeat(2, 0), state, dt, t_k)
    assert new.eps_p[0] > eps_n  # plastic
    fd = _fd_tangent(model, e0, state, dt, t_k, h=1e-7)
    np.testing.assert_allclose(tan[0], tan[0].T, rtol=1e-14, atol=1e-6 * model.mu * EPS)
    assert np.linalg.norm(tan[0] - fd) <= 1e-5 * np.linalg.norm(tan[0])
    # the plastic part (the n⊗n coefficient) is small next to 2μ: check it on its own
    n = new.tau_dev[0] / np.sqrt(np.sum(new.tau_dev[0] ** 2 * [1, 1, 1, 2]))
    nn = n * [1, 1, 1, 2]  # strain-like direction with n:ε = |n|² = 1
    np.testing.assert_allclose(n @ tan[0] @ nn, n @ fd @ nn, rtol=1e-5)


def test_newton_with_tangent_converges_quadratically():
    """Newton on s_{n+1}(ε) = s* (in-plane strain unknowns) with the tangent: quadratic rate.

    s* comes from a known plastic strain ε*; from ε* + 20 % the errors must fall as
    e_{k+1} ≈ C e_k² (order ≥ 1.8 on the iterations above round-off).
    """
    model = materials.create("dislocation-density")
    state = _state(model, 1, 973.15, eps_p=0.2)
    dt, t_k = 1e-5, 973.15
    idx = [0, 1, 3]

    def evaluate(ev):
        e = np.array([[ev[0], ev[2] / 2, 0.0], [ev[2] / 2, ev[1], 0.0], [0.0, 0.0, 0.0]])
        new, tan = model.update(_f_from_almansi(e)[None], state, dt, t_k, structure=False)
        return new.tau_dev[0][idx], tan[0][np.ix_(idx, idx)]

    e_star = np.array([0.008, -0.003, 0.006])
    s_star, _ = evaluate(e_star)
    ev = 1.2 * e_star
    errs = []
    for _ in range(8):
        s, d = evaluate(ev)
        ev = ev - np.linalg.solve(d, s - s_star)
        errs.append(np.linalg.norm(ev - e_star) / np.linalg.norm(e_star))
        if errs[-1] < 1e-13:
            break
    assert errs[-1] < 1e-12
    rates = [
        np.log(errs[k + 1]) / np.log(errs[k]) for k in range(len(errs) - 1) if errs[k + 1] > 1e-13
    ]
    assert rates and min(rates) > 1.8, (errs, rates)


@pytest.mark.parametrize("name", ["dislocation-density", "johnson-cook"])
def test_threads_do_not_change_the_update(name):
    """The loop over points runs on materials.set_threads threads (numba prange); each point
    is updated alone, so 1 and 2 threads give the same bits — stress, internal variables and
    tangent."""
    model = materials.create(name)
    rng = np.random.default_rng(5)
    n = 997  # not a multiple of the thread count
    state = model.initial_state((n,), T0_K=293.15)
    f = np.eye(2)[None] + 3e-3 * rng.standard_normal((n, 2, 2))
    T = 293.15 + 700.0 * rng.random(n)
    out = []
    before = numba.get_num_threads()
    try:
        for k in (1, 2):
            materials.set_threads(k)
            new, D = model.update(f, state, 1e-7, T, T)
            out.append((new, D))
    finally:
        materials.set_threads(before)
    (a, Da), (b, Db) = out
    assert a.internal.keys() == b.internal.keys()
    for field in ("tau_dev", "eps_p", "eps_p_rate", *a.internal):
        np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
    np.testing.assert_array_equal(Da, Db)
    assert np.count_nonzero(a.eps_p) > n // 10  # plastic points among them, not only elastic
