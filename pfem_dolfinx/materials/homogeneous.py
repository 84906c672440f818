"""Closed-form and material-point reference solutions used by tests, docs and benchmarks.

Homogeneous plane-strain compression (frictionless upsetting): every material point sees the same
isochoric incremental deformation gradient ``f = diag(h_n/h_{n+1}, h_{n+1}/h_n)`` (height h,
width b = b₀ h₀/h in the rigid-plastic limit), the free sides carry σ_xx = 0, and the platen force
per unit depth is ``F = |σ_yy| b``. With σ_xx = 0 the pressure is −s_xx, so
``|σ_yy| = |s_yy − s_xx|``, which the stress update of one material point gives directly
(elastic strains and the rate and temperature dependence of σ_y included). In the rigid-plastic
limit this is the textbook ``(2/√3) σ_y`` with ε̄_p = (2/√3) ln(h₀/h), ε̇_p = (2/√3) v/h.

Adiabatic coupled variant (:func:`homogeneous_compression_adiabatic`): the same point, its
temperature raised every step by ΔT = β (dev τ : d_p) Δt / (ρc) (β = 0.9, plastic heating with
adiabatic boundaries: frictionless homogeneous flow heats every point alike, so no heat flows),
in the staggered order of the PFEM driver (docs/model.md §5.5): the stress update at T_n, then the
heat step, then the (ρ_i, c_v) update at T_{n+1}.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pfem_dolfinx.materials import MaterialModel

__all__ = ["homogeneous_compression", "homogeneous_compression_adiabatic"]


def homogeneous_compression(
    model: MaterialModel,
    *,
    heights: Sequence[float],
    times: Sequence[float],
    width0: float,
    T_K: float,
) -> dict[str, np.ndarray]:
    """Homogeneous plane-strain compression of one material point along a height history.

    Args:
        model: Material model.
        heights: Block heights h_0, h_1, ... (m); h_0 is the initial height.
        times: Times of those heights (s).
        width0: Initial width b₀ (m).
        T_K: Temperature (K), constant (isothermal).

    Returns:
        Arrays over the history (index 0 = initial state): ``force_per_depth`` (N/m, positive in
        compression, for the full width b₀h₀/h), ``eps_p``, ``sigma_y``, ``stress`` (|σ_yy|,
        Pa) and each internal variable of the model by its name (``rho_i``, ``c_v``).
    """
    # the isothermal point is the adiabatic one without heating
    return homogeneous_compression_adiabatic(
        model, heights=heights, times=times, width0=width0, T0_K=T_K, rho_c=1.0, beta=0.0
    )


def homogeneous_compression_adiabatic(
    model: MaterialModel,
    *,
    heights: Sequence[float],
    times: Sequence[float],
    width0: float,
    T0_K: float,
    rho_c: float,
    beta: float = 0.9,
) -> dict[str, np.ndarray]:
    """Homogeneous plane-strain compression of one material point with adiabatic heating.

    Per step n → n+1 (the order of the upsetting driver): stress update at T_n (flow stress and
    structure rates there, ``structure=False``), T_{n+1} = T_n + β P Δt / (ρc) with the plastic
    power P = dev τ : d_p of that update, then (ρ_i, c_v) again from state_n at T_{n+1}.

    Args:
        model: Material model.
        heights: Block heights h_0, h_1, ... (m); h_0 is the initial height.
        times: Times of those heights (s).
        width0: Initial width b₀ (m).
        T0_K: Initial temperature (K).
        rho_c: Volumetric heat capacity ρc (J m⁻³ K⁻¹).
        beta: Fraction of the plastic work turned into heat.

    Returns:
        The arrays of :func:`homogeneous_compression` plus ``T_K`` (temperature) and
        ``plastic_work`` (∫ dev τ : d_p dt, J/m³), index 0 = initial state.
    """
    h = np.asarray(heights, dtype=np.float64)
    t = np.asarray(times, dtype=np.float64)
    T = float(T0_K)
    state = model.initial_state((1,), T)
    out = {k: [0.0] for k in ("force_per_depth", "stress", "eps_p", "plastic_work")}
    names = [v.name for v in model.internal_variables]
    out.update({k: [float(state.internal[k][0])] for k in names})
    out["sigma_y"] = [float(state.sigma_y[0])]
    out["T_K"] = [T]
    for n in range(1, h.size):
        dt = t[n] - t[n - 1]
        stretch = h[n] / h[n - 1]
        f = np.array([[[1.0 / stretch, 0.0], [0.0, stretch]]])
        new, _ = model.update(f, state, dt, T, T, structure=False, tangent=False)
        power = float(new.plastic_power[0])
        T_new = T + beta * power * dt / rho_c
        new = model.update_structure(new, state, dt, T_new, T)
        state, T = new, T_new
        s = state.tau_dev[0]
        stress = abs(s[1] - s[0])
        out["stress"].append(stress)
        out["force_per_depth"].append(stress * width0 * h[0] / h[n])
        out["eps_p"].append(float(state.eps_p[0]))
        for k in names:
            out[k].append(float(state.internal[k][0]))
        out["sigma_y"].append(float(state.sigma_y[0]))
        out["T_K"].append(T)
        out["plastic_work"].append(out["plastic_work"][-1] + power * dt)
    return {k: np.asarray(v) for k, v in out.items()}
