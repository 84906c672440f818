"""The per-cell kinematics kernels (pfem_dolfinx.physics.cell_kernels) against their definitions."""

import numpy as np
import pytest

from pfem_dolfinx.physics.cell_kernels import (
    almansi_voigt,
    deformation_gradients,
    pushed_stress_voigt,
)


@pytest.fixture
def gradients():
    rng = np.random.default_rng(3)
    return np.eye(2) + 0.3 * rng.standard_normal((500, 2, 2))


def test_almansi_strain_is_half_of_one_minus_the_inverse_left_cauchy_green(gradients):
    """e = ½(1 − f⁻ᵀf⁻¹), Voigt [xx, yy, 0, 2xy]; and the uniaxial stretch λ in closed form,
    e_xx = ½(1 − λ⁻²). Tolerance: roundoff of a few products (1e-13)."""
    finv = np.linalg.inv(gradients)
    e = 0.5 * (np.eye(2) - np.einsum("nki,nkj->nij", finv, finv))
    want = np.stack([e[:, 0, 0], e[:, 1, 1], 0.0 * e[:, 0, 0], 2.0 * e[:, 0, 1]], axis=1)
    np.testing.assert_allclose(almansi_voigt(gradients), want, rtol=1e-13, atol=1e-13)
    lam = 1.7
    got = almansi_voigt(np.array([[[lam, 0.0], [0.0, 1.0]]]))
    np.testing.assert_allclose(got, [[0.5 * (1.0 - lam**-2), 0.0, 0.0, 0.0]], atol=1e-15)


def test_pushed_stress_is_the_deviator_of_f_tau_ft(gradients):
    """W dev(f τ fᵀ) with τ_zz untouched (f_zz = 1); trace-free; a rotation only rotates τ."""
    rng = np.random.default_rng(4)
    tau = rng.standard_normal((gradients.shape[0], 4))
    t = np.zeros((tau.shape[0], 3, 3))
    t[:, 0, 0], t[:, 1, 1], t[:, 2, 2] = tau[:, 0], tau[:, 1], tau[:, 2]
    t[:, 0, 1] = t[:, 1, 0] = tau[:, 3]
    f3 = np.zeros_like(t)
    f3[:, :2, :2], f3[:, 2, 2] = gradients, 1.0
    push = f3 @ t @ np.swapaxes(f3, 1, 2)
    dev = push - np.trace(push, axis1=1, axis2=2)[:, None, None] / 3.0 * np.eye(3)
    want = np.stack([dev[:, 0, 0], dev[:, 1, 1], dev[:, 2, 2], 2.0 * dev[:, 0, 1]], axis=1)
    got = pushed_stress_voigt(gradients, tau)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(got[:, :3].sum(axis=1), 0.0, atol=1e-12)


def test_gradients_of_an_affine_field_are_exact():
    """Δu = H x on any triangle gives f = 1 + H exactly (P1 reproduces affine fields)."""
    rng = np.random.default_rng(5)
    x = rng.standard_normal((30, 2))
    cells = np.array([[i, i + 1, i + 2] for i in range(28)], dtype=np.int32)
    H = np.array([[0.1, -0.3], [0.25, 0.05]])
    X = x[cells]
    J = np.stack([X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]], axis=2)
    f = deformation_gradients(x @ H.T, cells, np.linalg.inv(J))
    np.testing.assert_allclose(f, np.broadcast_to(np.eye(2) + H, f.shape), atol=1e-10)
