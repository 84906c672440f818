"""Dislocation-density / vacancy model of AISI 316L (docs/model.md §2–3): flow stress, structure.

Flow stress ``σ_y = σ_G + σ*`` with ``σ_G = m α μ b √ρ_i`` and the thermally activated part
``σ* = τ̂ μ [1 − x^(1/q)]^(1/p)``, ``x = k_B T / (ΔF μ b³) · ln(ε̇_ref / max(ε̇_p, ε̇_min))``
clamped to [0, 1]. The structure variables (ρ_i, c_v) follow the ODEs of docs/model.md §3.2,
integrated by implicit Euler at fixed ε̇_p = Δε̄_p/Δt and T_{n+1}, with adaptive sub-steps: an
increment whose estimated local error is too large is redone as m ≤ 64 implicit-Euler sub-steps of
Δε̄_p/m, Δt/m (:func:`structure_solve`; docs/model.md §3.4; docs/material.md, "Accuracy").

Implicit Euler is applied either to s = √ρ_i (default, ``options.structure_variable =
"sqrt_rho"``: ṡ = ρ̇_i/(2s)) or to ρ_i itself (``"rho"``, the form printed in the paper,
docs/model.md §3.4). Both are first-order implicit Euler of the same ODEs; the √ρ_i form is exact
for the linear early growth of √ρ_i and is about 2× more accurate on ρ_i and σ_y at equal Δε̄_p
(docs/material.md). After multiplication by 2s (resp. 1) the first equation reads, in both forms,

    H₁ = a s² − β s − γ + Δt A_climb (s⁴ − ρ_eq²) c_v = 0,   a, β, γ ≥ 0,

(√ρ_i form: a = 2 + ΩΔε̄_p, β = 2√ρ_i,n + mΔε̄_p/(bK_c), γ = mΔε̄_p/(bg); ρ_i form: a = 1 + ΩΔε̄_p,
β = mΔε̄_p/(bK_c), γ = ρ_i,n + mΔε̄_p/(bg)).

Solution of the implicit 2×2 system H(ρ_i, c_v) = 0 (:func:`structure_solve`): H₂ is *linear* in
c_v, so c_v is eliminated exactly, c_v = N(s)/M(s), and Newton runs on the Schur complement
G(s) = H₁(s, c_v(s)) with its analytic derivative (the condensed analytic Jacobian of the 2×2
system). The glide part of G is a convex quadratic in s with G(0) < 0 and the climb part is ≥ 0
for ρ_i ≥ ρ_eq, so the root is bracketed by [0, max(s_q, √ρ_eq)] with s_q the root of the
quadratic. Newton starts at the upper end (the exact answer when climb is negligible) and any
step leaving the bracket becomes a bisection: the iteration cannot walk away from the root, unlike
Newton in ρ_i started from ρ_i,n, for which ∂H₁/∂ρ_i < 0 at large increments. Iterates stay
positive by construction; Newton stops when its step is ≤ 1e-8 s (the tolerance of docs/model.md
§3.3) and returns the updated iterate, and is skipped altogether when the climb term at the upper
end is below round-off (the climb-free root is then the answer).

Arrhenius factors use max(T, 1 K) (they underflow to exactly 0 far above 1 K, so 0 K is safe) and
D_v/c_v^eq is evaluated as (D_v0/c_v0) exp(−Q_vm/k_B T) to avoid 0/0 at low temperature.

The parameters are packed into a flat array (:func:`pack`) in the order of
:data:`pfem_dolfinx.materials.layouts.DD`, the temperature table into the rows of
:data:`~pfem_dolfinx.materials.layouts.TEMPERATURE_TABLE`; the kernels index both by name.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numba
import numpy as np

from pfem_dolfinx.materials import layouts as _l
from pfem_dolfinx.materials import parameters as _p
from pfem_dolfinx.materials.base import InternalVariable
from pfem_dolfinx.materials.layouts import DD
from pfem_dolfinx.materials.layouts import MODULUS_TABLE as _ET
from pfem_dolfinx.materials.layouts import TEMPERATURE_TABLE as _TT
from pfem_dolfinx.materials.parameters import NUMBA_FASTMATH as _FM
from pfem_dolfinx.units import ZERO_C_IN_K

#: The model's internal variables beyond ε̄_p (docs/model.md §3), in the cell layout's order.
INTERNAL_VARIABLES: tuple[InternalVariable, ...] = (
    InternalVariable("rho_i", "1/m²", "ρ_i (1/m²)", "rho_i_per_m2",
                     "immobile dislocation density"),
    InternalVariable("c_v", "1", "c_v (vacancy concentration)", "c_v", "vacancy site fraction"),
)  # fmt: skip
#: Number of rows of the packed temperature table (:data:`~.layouts.TEMPERATURE_TABLE`).
TABLE_ROWS = len(_TT)
#: Default tolerance of the sub-step rule (relative local error per unit plastic strain).
DEFAULT_SUBSTEP_TOLERANCE = 0.015
#: Default cap on the number of implicit-Euler sub-steps of one structure increment.
DEFAULT_MAX_SUBSTEPS = 64
#: Default δ₀ of the sub-step rule: error per unit (Δε̄_p + δ₀), so pure-Δt increments are checked.
DEFAULT_SUBSTEP_FLOOR = 1e-4

#: Data-file entry (section, key) of each field of :data:`~.layouts.DD` read from the file.
_DATA_KEYS: dict[str, tuple[str, str]] = {
    "k_B": ("constants", "boltzmann_constant_J_per_K"),
    "m": ("constants", "taylor_factor"),
    "b": ("constants", "burgers_vector_m"),
    "rate_ref": ("constants", "reference_strain_rate_per_s"),
    "Q_vf": ("constants", "vacancy_formation_energy_J"),
    "chi": ("constants", "vacancy_work_fraction"),
    "Omega_0": ("constants", "atomic_volume_m3"),
    "zeta": ("constants", "jog_neutralization_factor"),
    "g": ("constants", "grain_size_m"),
    "alpha": ("constants", "taylor_alpha"),
    "rho_i0": ("constants", "initial_dislocation_density_per_m2"),
    "p": ("constants", "barrier_exponent_p"),
    "q": ("constants", "barrier_exponent_q"),
    "c_gamma": ("constants", "climb_parameter"),
    "Q_vm": ("constants", "vacancy_migration_energy_J"),
    "D_vm0": ("constants", "vacancy_migration_prefactor_m2_per_s"),
    "c_v0": ("constants", "equilibrium_vacancy_prefactor"),
    "D_v0": ("constants", "self_diffusion_prefactor_m2_per_s"),
    "rho_eq": ("closure", "equilibrium_dislocation_density_per_m2"),
    "c_j": ("closure", "jog_concentration"),
    "rate_min": ("closure", "strain_rate_floor_per_s"),
}


def pack(data: Mapping[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """Pack dislocation-model data into the flat parameter vector and the temperature table.

    The parameter vector has the layout :data:`~.layouts.DD`: the data-file constants, then
    ``sqrt_form`` = 1 for implicit Euler on √ρ_i and 0 on ρ_i (``options.structure_variable``)
    and the sub-step rule of :func:`structure_solve` (``options.structure_substep_tolerance``,
    ``options.structure_max_substeps``, ``options.structure_substep_floor``; m_max = 1 is a
    single step per increment). The table has the rows of :data:`~.layouts.TEMPERATURE_TABLE`.

    Args:
        data: Merged data of ``ss316l_dislocation.toml``. With
            ``options.use_corrected_tau_hat_800C = true`` the τ̂ entry of the 800 °C row is replaced
            by ``options.tau_hat_800C_corrected`` (probable misprint, docs/model.md §2.5).

    Returns:
        ``(prm, table)`` as float64 arrays.
    """
    mu, kappa = _p.elastic_moduli(data)
    prm = {"mu": mu, "kappa": kappa}
    prm.update({name: float(_p.value(data, s, k)) for name, (s, k) in _DATA_KEYS.items()})
    variable = data.get("options", {}).get("structure_variable", "sqrt_rho")
    if variable not in ("sqrt_rho", "rho"):
        raise _p.InputError(
            f"options.structure_variable {variable!r}; expected 'sqrt_rho' or 'rho'"
        )
    prm["sqrt_form"] = 1.0 if variable == "sqrt_rho" else 0.0
    opts = data.get("options", {})
    tol, m_max, floor = (
        v["value"] if isinstance(v, Mapping) else v
        for v in (
            opts.get("structure_substep_tolerance", DEFAULT_SUBSTEP_TOLERANCE),
            opts.get("structure_max_substeps", DEFAULT_MAX_SUBSTEPS),
            opts.get("structure_substep_floor", DEFAULT_SUBSTEP_FLOOR),
        )
    )
    for key, val in (("tolerance", tol), ("floor", floor)):
        if isinstance(val, bool) or not (isinstance(val, int | float) and 0.0 < val < 1.0):
            raise _p.InputError(f"options.structure_substep_{key} {val!r}; expected 0 < x < 1")
    if isinstance(m_max, bool) or not isinstance(m_max, int) or not 1 <= m_max <= 4096:
        raise _p.InputError(
            f"options.structure_max_substeps {m_max!r}; expected an integer in [1, 4096]"
        )
    prm.update(substep_tol=float(tol), max_substeps=float(m_max), substep_floor=float(floor))
    t_c = np.asarray(_p.value(data, "temperature_table", "temperature_C"), dtype=np.float64)
    rows = {"T_K": t_c + ZERO_C_IN_K}
    for key in ("K_c", "tau_hat", "delta_F", "Omega"):  # rows named as their data keys
        row = np.asarray(_p.value(data, "temperature_table", key), dtype=np.float64)
        if row.shape != t_c.shape:
            raise _p.InputError(f"temperature_table.{key} has {row.size} rows; expected {t_c.size}")
        rows[key] = row.copy()
    if bool(data.get("options", {}).get("use_corrected_tau_hat_800C", False)):
        i800 = np.flatnonzero(np.isclose(t_c, 800.0))
        if i800.size != 1:
            raise _p.InputError("temperature_table.temperature_C must contain 800 for the τ̂ option")
        rows["tau_hat"][i800[0]] = float(_p.value(data, "options", "tau_hat_800C_corrected"))
    table = _l.stack(_TT, rows)
    if np.any(np.diff(table[_TT.T_K]) <= 0.0):
        raise _p.InputError("temperature_table.temperature_C must increase strictly")
    if np.any(np.delete(table, _TT.T_K, axis=0) <= 0.0):
        raise _p.InputError("temperature_table entries K_c, tau_hat, delta_F, Omega must be > 0")
    return _l.build(DD, prm), table


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def interpolate(table: np.ndarray, t_k: float) -> tuple[float, float, float, float]:
    """(K_c, τ̂, ΔF, Ω) at ``t_k`` (K): linear between columns, constant beyond the ends."""
    tt = table[_TT.T_K]
    n = tt.shape[0]
    kc, th, df, om = _TT.K_c, _TT.tau_hat, _TT.delta_F, _TT.Omega
    if not t_k > tt[0]:  # also catches NaN
        return table[kc, 0], table[th, 0], table[df, 0], table[om, 0]
    if t_k >= tt[n - 1]:
        return table[kc, n - 1], table[th, n - 1], table[df, n - 1], table[om, n - 1]
    i = 0
    while tt[i + 1] < t_k:
        i += 1
    w = (t_k - tt[i]) / (tt[i + 1] - tt[i])
    return (
        table[kc, i] + w * (table[kc, i + 1] - table[kc, i]),
        table[th, i] + w * (table[th, i + 1] - table[th, i]),
        table[df, i] + w * (table[df, i + 1] - table[df, i]),
        table[om, i] + w * (table[om, i + 1] - table[om, i]),
    )


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def modulus_ratio(etab: np.ndarray, t_k: float) -> float:
    """r(T) = E(T)/E_20 of the modulus table (rows :data:`~.layouts.MODULUS_TABLE`): linear
    between the columns, constant beyond the ends (:func:`.parameters.modulus_table`)."""
    tt = etab[_ET.T_K]
    r = _ET.ratio
    n = tt.shape[0]
    if not t_k > tt[0]:  # also catches NaN
        return etab[r, 0]
    if t_k >= tt[n - 1]:
        return etab[r, n - 1]
    i = 0
    while tt[i + 1] < t_k:
        i += 1
    w = (t_k - tt[i]) / (tt[i + 1] - tt[i])
    return etab[r, i] + w * (etab[r, i + 1] - etab[r, i])


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def sigma_star(
    rate: float,
    tau_mu: float,
    cx: float,
    rate_ref: float,
    rate_min: float,
    inv_p: float,
    inv_q: float,
) -> tuple[float, float]:
    """Thermal flow stress σ* and dσ*/dε̇_p (Pa, Pa·s).

    Args:
        rate: Effective plastic strain rate ε̇_p ≥ 0 (1/s).
        tau_mu: τ̂ μ (Pa).
        cx: k_B T / (ΔF μ b³) (dimensionless, ≥ 0).
        rate_ref: ε̇_ref (1/s).
        rate_min: ε̇_min (1/s).
        inv_p: 1/p.
        inv_q: 1/q.
    """
    r = rate if rate > rate_min else rate_min
    if r >= rate_ref or cx <= 0.0:
        return tau_mu, 0.0
    x = cx * np.log(rate_ref / r)
    if x >= 1.0:
        return 0.0, 0.0
    if x <= 0.0:
        return tau_mu, 0.0
    y = np.exp(inv_q * np.log(x))
    z = 1.0 - y
    if z <= 0.0:
        return 0.0, 0.0
    zp = np.exp(inv_p * np.log(z))
    s = tau_mu * zp
    if rate <= rate_min:
        return s, 0.0
    # dσ*/dx = −τ̂μ (1/p) z^(1/p−1) (1/q) y/x ;  dx/dε̇ = −cx/ε̇
    ds_dx = -s * inv_p / z * inv_q * y / x
    return s, ds_dx * (-cx / r)


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def flow_coefficients(
    prm: np.ndarray, table: np.ndarray, etab: np.ndarray, t_k: float, rho_i: float
) -> tuple:
    """Per-point constants of σ_y at fixed T and ρ_i: (σ_G, τ̂μ, cx, ε̇_ref, ε̇_min, 1/p, 1/q),
    with μ = μ(T) of the modulus table ``etab``."""
    mu = prm[DD.mu] * modulus_ratio(etab, t_k)
    b = prm[DD.b]
    _, tau_hat, d_f, _ = interpolate(table, t_k)
    t_pos = t_k if t_k > 0.0 else 0.0
    sig_g = prm[DD.m] * prm[DD.alpha] * mu * b * np.sqrt(rho_i)
    cx = prm[DD.k_B] * t_pos / (d_f * mu * b * b * b)
    inv_p, inv_q = 1.0 / prm[DD.p], 1.0 / prm[DD.q]
    return sig_g, tau_hat * mu, cx, prm[DD.rate_ref], prm[DD.rate_min], inv_p, inv_q


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def structure_update(
    prm: np.ndarray,
    table: np.ndarray,
    etab: np.ndarray,
    rho_n: float,
    c_n: float,
    d_eps: float,
    dt: float,
    t_k: float,
    t_n_k: float,
) -> tuple[float, float, int, int]:
    """Implicit-Euler update of (ρ_i, c_v) over one step (docs/model.md §3.3), bracketed Newton.

    σ* is evaluated at ε̇_p = Δε̄_p/Δt (floored at ε̇_min) and T_{n+1}, σ_G at the new ρ_i.

    Args:
        prm: Packed parameters (:func:`pack`).
        table: Packed temperature table.
        etab: Modulus table ``[T (K); E(T)/E_20]``; μ = μ(T_{n+1}) throughout.
        rho_n: ρ_i at t_n (1/m², > 0).
        c_n: c_v at t_n (≥ 0).
        d_eps: Δε̄_p ≥ 0 over the step.
        dt: Δt > 0 (s).
        t_k: T_{n+1} (K), at which the rates are evaluated.
        t_n_k: T_n (K), for ċ_v^eq = (c_v^eq(T_{n+1}) − c_v^eq(T_n))/Δt.

    Returns:
        ``(ρ_i, c_v, iterations, substeps)`` at t_{n+1} (see :func:`structure_solve`).
    """
    mu = prm[DD.mu] * modulus_ratio(etab, t_k)
    b = prm[DD.b]
    _, tau_hat, d_f, _ = interpolate(table, t_k)
    t_pos = t_k if t_k > 0.0 else 0.0
    cx = prm[DD.k_B] * t_pos / (d_f * mu * b * b * b)
    inv_p, inv_q = 1.0 / prm[DD.p], 1.0 / prm[DD.q]
    s_star, _ = sigma_star(
        d_eps / dt, tau_hat * mu, cx, prm[DD.rate_ref], prm[DD.rate_min], inv_p, inv_q
    )
    return structure_solve(prm, table, etab, rho_n, c_n, d_eps, dt, t_k, t_n_k, s_star)


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def _ie_step(
    sqrt_form: bool,
    rho_n: float,
    s_n: float,
    c_n: float,
    d_eps: float,
    dt: float,
    src: float,
    co: tuple,
) -> tuple[float, float, int]:
    """One implicit-Euler step of (ρ_i, c_v): bracketed Newton on the condensed equation G(s).

    Args:
        sqrt_form: Implicit Euler on s = √ρ_i (True) or on ρ_i (False).
        rho_n, s_n: ρ_i and √ρ_i at the start of the step.
        c_n: c_v at the start of the step.
        d_eps: Δε̄_p of the step.
        dt: Δt of the step (s).
        src: The part of the c_v increment that does not depend on the new ρ_i: generation by σ*
            and jogs, plus the equilibrium drift ċ_v^eq Δt.
        co: Step-independent constants at T_{n+1} (built by :func:`structure_solve`):
            ``(Ω, m/(bK_c), m/(bg), climb, D_vm, c_v^eq, n_σ, 1/K_c², 1/g², ρ_eq, √ρ_eq)`` with
            climb = 2 c_γ (D_v/c_v^eq) μb³/(k_B T) and n_σ = χ Ω₀ m α μ b / Q_vf.

    Returns:
        ``(s, c_v, iterations)`` at the end of the step, s = √ρ_i; 0 iterations when the climb
        term is below round-off at the root of the climb-free quadratic (that root is then the
        solution and Newton is skipped).
    """
    omega, ck, cg, climb, d_vm, c_eq, n_sig, inv_kc2, inv_g2, rho_eq, s_eq = co
    # H1 = a s² − β s − γ + D (s⁴ − ρ_eq²) c ;  c = N(s)/M(s)
    if sqrt_form:  # implicit Euler on s = √ρ_i: ds/dt = ρ̇_i/(2s), multiplied by 2s
        a = 2.0 + omega * d_eps
        beta = 2.0 * s_n + ck * d_eps
        gam = cg * d_eps
    else:  # implicit Euler on ρ_i (the form printed in the paper, docs/model.md §3.4)
        a = 1.0 + omega * d_eps
        beta = ck * d_eps
        gam = rho_n + cg * d_eps
    dcl = dt * climb
    n0 = c_n + src
    n1 = d_eps * n_sig  # coefficient of s in N
    ann = dt * d_vm
    root = np.sqrt(beta * beta + 4.0 * a * gam)
    s_q = (beta + root) / (2.0 * a)
    if s_q >= s_eq:
        # The climb-free root is the answer if the climb term D (s⁴ − ρ_eq²) c at s_q (c ≤ N since
        # M ≥ 1) is below 1e-9 s_q G'(s_q), G'(s_q) ≈ √(β² + 4aγ): Newton would move s by less
        # than 1e-9 s (inside the tolerance 1e-8 of docs/model.md §3.3), and c = N(s_q)/M(s_q)
        # is exact at s_q.
        s2 = s_q * s_q
        q2 = ann * (s2 * inv_kc2 + inv_g2)
        nn = n0 + n1 * s_q + q2 * c_eq
        nn = nn if nn > 0.0 else 0.0
        if dcl * (s2 * s2 - rho_eq * rho_eq) * nn <= 1e-9 * s_q * root:
            return s_q, nn / (1.0 + q2), 0
    hi = s_q if s_q > s_eq else s_eq
    lo = 0.0
    s = hi
    c = 0.0
    it = 0
    while it < 200:
        it += 1
        s2 = s * s
        q2 = ann * (s2 * inv_kc2 + inv_g2)
        inv_mm = 1.0 / (1.0 + q2)
        nn = n0 + n1 * s + q2 * c_eq
        dn = n1 + ann * 2.0 * s * inv_kc2 * c_eq
        if nn < 0.0:
            nn = 0.0
            dn = 0.0
        dm = ann * 2.0 * s * inv_kc2
        c = nn * inv_mm
        dc = (dn - c * dm) * inv_mm
        w = s2 * s2 - rho_eq * rho_eq
        gg = a * s2 - beta * s - gam + dcl * w * c
        dg = 2.0 * a * s - beta + dcl * (4.0 * s2 * s * c + w * dc)
        if gg > 0.0:
            hi = s
        elif gg < 0.0:
            lo = s
        else:
            break
        if dg > 0.0:
            step = gg / dg
            if abs(step) <= 1e-8 * s:
                # converged (docs/model.md §3.3: 1e-8). The Newton update leaves an error
                # O(step²); c_v follows it to first order, c(s − step) = c − c'(s) step + O(step²).
                s_new = min(max(s - step, lo), hi)
                c = c + dc * (s_new - s)
                c = c if c > 0.0 else 0.0
                return s_new, c, it
            s_new = s - step
            if not (lo < s_new < hi):
                s_new = 0.5 * (lo + hi)
        else:
            s_new = 0.5 * (lo + hi)
        s = s_new
        if hi - lo <= 1e-15 * hi:  # bracket exhausted (round-off): c_v at the final s
            s2 = s * s
            q2 = ann * (s2 * inv_kc2 + inv_g2)
            nn = n0 + n1 * s + q2 * c_eq
            c = (nn if nn > 0.0 else 0.0) / (1.0 + q2)
            return s, c, it
    if it >= 200:  # iteration cap (not reached in the tests): c_v consistent with the last s
        s2 = s * s
        q2 = ann * (s2 * inv_kc2 + inv_g2)
        nn = n0 + n1 * s + q2 * c_eq
        c = (nn if nn > 0.0 else 0.0) / (1.0 + q2)
    return s, c, it


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def _substeps(err: float, scale: float, tol: float, m_max: int) -> int:
    """Smallest m ≤ m_max with err/m ≤ tol·scale (1 if already met; no division by 0)."""
    lim = tol * scale
    if not err > lim:  # also NaN
        return 1
    if err >= m_max * lim:
        return m_max
    return int(np.ceil(err / lim))


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def structure_solve(
    prm: np.ndarray,
    table: np.ndarray,
    etab: np.ndarray,
    rho_n: float,
    c_n: float,
    d_eps: float,
    dt: float,
    t_k: float,
    t_n_k: float,
    s_star: float,
) -> tuple[float, float, int, int]:
    """:func:`structure_update` with the thermal stress σ*(Δε̄_p/Δt, T_{n+1}) already known.

    Sub-step rule. One implicit-Euler step over the whole increment first. Its local error is
    estimated by E = ½ Δt |f(y_{n+1}) − f(y_n)| (the difference between the implicit and the
    explicit Euler increment; ½ Δt² |ÿ| to leading order), for y = s = √ρ_i (resp. ρ_i in the ρ
    form) and y = c_v. The step is accepted if E ≤ tol (Δε̄_p + δ₀) |y_{n+1}| for both, i.e. an
    error per unit plastic strain (δ₀ covers increments driven by Δt alone, static recovery).
    Otherwise the increment is redone as m = min(⌈E / (tol (Δε̄_p + δ₀) |y_{n+1}|)⌉, m_max)
    implicit-Euler sub-steps of Δε̄_p/m and Δt/m at the same ε̇_p and T_{n+1} (the error of m
    sub-steps is ≈ E/m); the ċ_v^eq Δt drift is spread evenly over the sub-steps. tol, m_max, δ₀
    are ``prm[DD.substep_tol]``, ``prm[DD.max_substeps]``, ``prm[DD.substep_floor]``; m_max = 1
    switches the rule off (one step per increment).

    Returns:
        ``(ρ_i, c_v, iterations, m)``: total Newton iterations over all solves, and the number of
        sub-steps m of the accepted result (1: the single step).
    """
    mu = prm[DD.mu] * modulus_ratio(etab, t_k)
    k_b = prm[DD.k_B]
    m_t = prm[DD.m]
    b = prm[DD.b]
    q_vf = prm[DD.Q_vf]
    om0 = prm[DD.Omega_0]
    g = prm[DD.g]
    rho_eq = prm[DD.rho_eq]
    sqrt_form = prm[DD.sqrt_form] > 0.0
    k_c, _, _, omega = interpolate(table, t_k)
    kt = k_b * (t_k if t_k > 1.0 else 1.0)
    c_eq = prm[DD.c_v0] * np.exp(-q_vf / kt)
    if t_n_k == t_k:
        c_eq_n = c_eq
    else:
        c_eq_n = prm[DD.c_v0] * np.exp(-q_vf / (k_b * (t_n_k if t_n_k > 1.0 else 1.0)))
    arr_m = np.exp(-prm[DD.Q_vm] / kt)
    d_vm = prm[DD.D_vm0] * arr_m
    dv_over_ceq = prm[DD.D_v0] / prm[DD.c_v0] * arr_m  # D_v/c_v^eq without 0/0 at low T
    climb = 2.0 * prm[DD.c_gamma] * dv_over_ceq * mu * b * b * b / kt
    ck = m_t / (b * k_c)
    cg = m_t / (b * g)
    n_sig = prm[DD.chi] * om0 / q_vf * m_t * prm[DD.alpha] * mu * b
    inv_kc2 = 1.0 / (k_c * k_c)
    inv_g2 = 1.0 / (g * g)
    co = (omega, ck, cg, climb, d_vm, c_eq, n_sig, inv_kc2, inv_g2, rho_eq, np.sqrt(rho_eq))
    src = (c_eq - c_eq_n) + d_eps * (
        prm[DD.chi] * om0 / q_vf * s_star + prm[DD.zeta] * prm[DD.c_j] * om0 / (4.0 * b**3)
    )
    s_n = np.sqrt(rho_n)
    s1, c1, it = _ie_step(sqrt_form, rho_n, s_n, c_n, d_eps, dt, src, co)
    rho1 = s1 * s1
    m_max = int(prm[DD.max_substeps])
    if m_max <= 1:
        return rho1, c1, it, 1
    # Δt (f(y_{n+1}) − f(y_n)) = Δy_IE − Δt f(y_n), from Δt ρ̇_i(y_n); the σ*, jog and drift
    # sources of ċ_v are constant over the step and cancel.
    h_rho_n = (ck * s_n + cg - omega * rho_n) * d_eps - dt * climb * (
        rho_n * rho_n - rho_eq * rho_eq
    ) * c_n
    if sqrt_form:
        e_r = 0.5 * abs(s1 - s_n - 0.5 * h_rho_n / s_n)
        y_r = s1
    else:
        e_r = 0.5 * abs(rho1 - rho_n - h_rho_n)
        y_r = rho1
    ann = dt * d_vm
    e_c = 0.5 * abs(
        d_eps * n_sig * (s1 - s_n)
        - ann
        * ((rho1 * inv_kc2 + inv_g2) * (c1 - c_eq) - (rho_n * inv_kc2 + inv_g2) * (c_n - c_eq))
    )
    tol = prm[DD.substep_tol]
    prog = d_eps + prm[DD.substep_floor]
    m = _substeps(e_r, prog * y_r, tol, m_max)
    k = _substeps(e_c, prog * c1, tol, m_max)
    m = k if k > m else m
    if m == 1:
        return rho1, c1, it, 1
    inv_m = 1.0 / m
    de = d_eps * inv_m
    h = dt * inv_m
    sr = src * inv_m
    s = s_n
    rho = rho_n
    c = c_n
    # sub-step invariants of the climb-free shortcut of _ie_step (same arithmetic, hoisted)
    a = (2.0 if sqrt_form else 1.0) + omega * de
    inv_2a = 0.5 / a
    four_a = 4.0 * a
    beta0 = ck * de
    gam0 = cg * de
    n1 = de * n_sig
    ann = h * d_vm
    dcl = h * climb
    s_eq = co[10]
    for _j in range(m):
        if sqrt_form:
            beta = 2.0 * s + beta0
            gam = gam0
        else:
            beta = beta0
            gam = rho + gam0
        root = np.sqrt(beta * beta + four_a * gam)
        s_q = (beta + root) * inv_2a
        if s_q >= s_eq:
            s2 = s_q * s_q
            q2 = ann * (s2 * inv_kc2 + inv_g2)
            nn = c + sr + n1 * s_q + q2 * c_eq
            nn = nn if nn > 0.0 else 0.0
            if dcl * (s2 * s2 - rho_eq * rho_eq) * nn <= 1e-9 * s_q * root:
                s = s_q
                c = nn / (1.0 + q2)
                rho = s2
                continue
        s, c, k = _ie_step(sqrt_form, rho, s, c, de, h, sr, co)
        rho = s * s
        it += k
    return rho, c, it, m


@numba.njit(cache=True, error_model="numpy", fastmath=_FM)
def structure_rates(
    prm: np.ndarray,
    table: np.ndarray,
    etab: np.ndarray,
    rho: float,
    c_v: float,
    rate: float,
    t_k: float,
) -> tuple[float, float]:
    """Right-hand sides (ρ̇_i, ċ_v) of docs/model.md §3.2 at constant T (ċ_v^eq = 0), for references.

    Args:
        prm: Packed parameters (:func:`pack`).
        table: Packed temperature table.
        etab: Modulus table (μ = μ(T)).
        rho: ρ_i (1/m², > 0).
        c_v: c_v (≥ 0).
        rate: ε̇_p ≥ 0 (1/s); σ* uses max(ε̇_p, ε̇_min).
        t_k: T (K).
    """
    mu = prm[DD.mu] * modulus_ratio(etab, t_k)
    b = prm[DD.b]
    k_c, tau_hat, d_f, omega = interpolate(table, t_k)
    t_pos = t_k if t_k > 0.0 else 0.0
    cx = prm[DD.k_B] * t_pos / (d_f * mu * b * b * b)
    inv_p, inv_q = 1.0 / prm[DD.p], 1.0 / prm[DD.q]
    s_star, _ = sigma_star(rate, tau_hat * mu, cx, prm[DD.rate_ref], prm[DD.rate_min], inv_p, inv_q)
    s = np.sqrt(rho)
    m_t = prm[DD.m]
    om0 = prm[DD.Omega_0]
    q_vf = prm[DD.Q_vf]
    sig_y = m_t * prm[DD.alpha] * mu * b * s + s_star
    kt = prm[DD.k_B] * (t_k if t_k > 1.0 else 1.0)
    c_eq = prm[DD.c_v0] * np.exp(-q_vf / kt)
    arr_m = np.exp(-prm[DD.Q_vm] / kt)
    climb = 2.0 * prm[DD.c_gamma] * prm[DD.D_v0] / prm[DD.c_v0] * arr_m * mu * b * b * b / kt
    rho_eq = prm[DD.rho_eq]
    g = prm[DD.g]
    d_rho = (
        m_t / b * (s / k_c + 1.0 / g) * rate
        - omega * rho * rate
        - climb * (rho * rho - rho_eq * rho_eq) * c_v
    )
    d_c = (
        prm[DD.chi] * om0 * sig_y / q_vf + prm[DD.zeta] * prm[DD.c_j] * om0 / (4.0 * b**3)
    ) * rate - (prm[DD.D_vm0] * arr_m * (rho / (k_c * k_c) + 1.0 / (g * g)) * (c_v - c_eq))
    return d_rho, d_c
