"""Numba kernels of the per-cell kinematics of the mechanical step (P1 triangles, plane strain).

At every residual evaluation the return map needs, per cell, the incremental gradient
f = 1 + ∇Δu, the incremental Almansi strain of f and the push-forward W dev(f τ fᵀ) of the
stress at the start of the step (docs/model.md §5.6). Written as numpy array expressions these
cost three times the stress update's own kernel on a test-2 mesh (temporaries and batched 2×2
products); here each is one loop over the cells, run on the threads of
:func:`pfem_dolfinx.materials.set_threads` (the cells are independent).

Layouts: gradients (n, 2, 2) as ``f[c, i, j]`` = ∂x_i/∂X_j; Voigt vectors (n, 4) =
``[xx, yy, zz, xy]`` for stresses and ``[xx, yy, zz, 2 xy]`` for strains and pushed stresses.
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["almansi_voigt", "deformation_gradients", "pushed_stress_voigt"]


@numba.njit(cache=True, parallel=True)
def deformation_gradients(du: np.ndarray, cells: np.ndarray, jinv: np.ndarray) -> np.ndarray:
    """f = 1 + ∇Δu per cell, (n, 2, 2), from the nodal Δu (m, 2) of the cells' three nodes
    ``cells`` (n, 3) and the inverse Jacobians (n, 2, 2) of the cells' maps from the reference
    triangle: ∇Δu = [Δu₁ − Δu₀, Δu₂ − Δu₀] J⁻¹."""
    n = cells.shape[0]
    f = np.empty((n, 2, 2))
    for c in numba.prange(n):
        a, b, d = cells[c, 0], cells[c, 1], cells[c, 2]
        for i in range(2):
            g0 = du[b, i] - du[a, i]
            g1 = du[d, i] - du[a, i]
            f[c, i, 0] = g0 * jinv[c, 0, 0] + g1 * jinv[c, 1, 0]
            f[c, i, 1] = g0 * jinv[c, 0, 1] + g1 * jinv[c, 1, 1]
        f[c, 0, 0] += 1.0
        f[c, 1, 1] += 1.0
    return f


@numba.njit(cache=True, parallel=True)
def almansi_voigt(f: np.ndarray) -> np.ndarray:
    """Incremental Almansi strain e = ½(1 − f⁻ᵀ f⁻¹) of in-plane gradients f (n, 2, 2).

    Returns:
        ``[e_xx, e_yy, e_zz = 0, 2 e_xy]`` (engineering shear), shape (n, 4).
    """
    n = f.shape[0]
    out = np.zeros((n, 4))
    for c in numba.prange(n):
        det = f[c, 0, 0] * f[c, 1, 1] - f[c, 0, 1] * f[c, 1, 0]
        # f⁻¹ = adj(f) / det
        i00, i01 = f[c, 1, 1] / det, -f[c, 0, 1] / det
        i10, i11 = -f[c, 1, 0] / det, f[c, 0, 0] / det
        # b⁻¹ = f⁻ᵀ f⁻¹: (b⁻¹)_ij = Σ_k (f⁻¹)_ki (f⁻¹)_kj
        b00 = i00 * i00 + i10 * i10
        b11 = i01 * i01 + i11 * i11
        b01 = i00 * i01 + i10 * i11
        out[c, 0] = 0.5 * (1.0 - b00)
        out[c, 1] = 0.5 * (1.0 - b11)
        out[c, 3] = -b01  # 2 e_xy = −(b⁻¹)_xy
    return out


@numba.njit(cache=True, parallel=True)
def pushed_stress_voigt(f: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """W dev(f τ fᵀ) of in-plane gradients f (n, 2, 2) and Kirchhoff stresses τ (n, 4) =
    ``[xx, yy, zz, xy]`` (plane strain, f_zz = 1): ``[xx, yy, zz, 2 xy]``, shape (n, 4), the
    value at the iterate of ``forms.surrogate.pushed_stress_voigt``."""
    n = f.shape[0]
    out = np.empty((n, 4))
    for c in numba.prange(n):
        txx, tyy, tzz, txy = tau[c, 0], tau[c, 1], tau[c, 2], tau[c, 3]
        f00, f01, f10, f11 = f[c, 0, 0], f[c, 0, 1], f[c, 1, 0], f[c, 1, 1]
        # (f τ) then (f τ) fᵀ
        a00 = f00 * txx + f01 * txy
        a01 = f00 * txy + f01 * tyy
        a10 = f10 * txx + f11 * txy
        a11 = f10 * txy + f11 * tyy
        pxx = a00 * f00 + a01 * f01
        pyy = a10 * f10 + a11 * f11
        pxy = a00 * f10 + a01 * f11
        mean = (pxx + pyy + tzz) / 3.0
        out[c, 0] = pxx - mean
        out[c, 1] = pyy - mean
        out[c, 2] = tzz - mean
        out[c, 3] = 2.0 * pxy
    return out
