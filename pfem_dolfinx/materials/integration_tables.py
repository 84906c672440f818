"""Accuracy and cost of the integration of the material update: the structure ODEs against
LSODA, sub-step counts, Newton iterations, CPU time per solve, and the Newton check of the
consistent tangent (docs/material.md, docs/model.md §3).

The ``print_*`` functions print the tables the page quotes. Re-exported by
:mod:`pfem_dolfinx.materials.tables`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from pfem_dolfinx.materials.driver import flow_curve
from pfem_dolfinx.materials.flow_tables import dislocation_model
from pfem_dolfinx.materials.j2 import J2Material
from pfem_dolfinx.materials.layouts import DD
from pfem_dolfinx.materials.parameters import MODULUS_LAWS  # default law first
from pfem_dolfinx.units import ZERO_C_IN_K


def substep_accuracy(
    model: J2Material, rate_per_s: float, T_K: float, *, strain: float, steps: int
) -> dict[str, np.ndarray]:
    """Driver history against a tight LSODA integration of the same ODEs (docs/model.md §3.2).

    The reference integrates dρ_i/dε̄_p = ρ̇_i/ε̇_p, dc_v/dε̄_p = ċ_v/ε̇_p with scipy's LSODA at
    rtol 1e-11 from the driver's initial state. Uses the model's own rates
    (:func:`~pfem_dolfinx.materials.dislocation.structure_rates`).

    Returns:
        ``strain``, relative errors ``rho``, ``c_v``, ``sigma_y`` per row, and ``substeps`` (the
        sub-step count of each increment, 0 for the initial row).
    """
    from scipy.integrate import solve_ivp

    from pfem_dolfinx.materials.dislocation import structure_rates

    c = flow_curve(model, rate_per_s=rate_per_s, T_K=T_K, strain=strain, steps=steps)
    subs = np.array(model.last_substeps)
    prm, table, etab = model.kernel_data()

    def rhs(_e: float, y: np.ndarray) -> list[float]:
        dr, dc = structure_rates(prm, table, etab, y[0], y[1], rate_per_s, T_K)
        return [dr / rate_per_s, dc / rate_per_s]

    y0 = [c.rho_i_per_m2[0], c.c_v[0]]
    sol = solve_ivp(
        rhs, (0.0, strain), y0, method="LSODA", rtol=1e-11, atol=[1e-2, 1e-30], t_eval=c.strain
    )
    if not sol.success:
        raise RuntimeError(sol.message)
    sig_ref = model.flow_stress(c.strain, rate_per_s, T_K, sol.y[0])
    return {
        "strain": c.strain,
        "rho": c.rho_i_per_m2 / sol.y[0] - 1.0,
        "c_v": c.c_v / sol.y[1] - 1.0,
        "sigma_y": c.sigma_y_Pa / sig_ref - 1.0,
        "substeps": subs,
    }


def accuracy_table(
    model: J2Material,
    increments: Sequence[float] = (5e-3, 2.5e-3, 1e-3, 2.5e-4),
    *,
    temperatures_C: Sequence[float] = (20.0, 300.0, 700.0, 1000.0),
    rates_per_s: Sequence[float] = (1e-3, 1e3, 1e5),
    strain: float = 1.0,
) -> list[tuple[float, float, float, float, float, int]]:
    """Worst relative errors against LSODA over a (T, ε̇_p) grid, per increment Δε̄_p.

    The default grid is that of the accuracy statement of docs/model.md §3.4 (20–1000 °C,
    1e-3–1e5 1/s).

    Returns:
        Rows ``(Δε̄_p, max |err ρ_i|, max |err c_v|, max |err σ_y|, mean m, max m)``, the maxima
        over every row of every history of the grid (ε̄_p from 0 to ``strain``).
    """
    rows = []
    for d_eps in increments:
        steps = round(strain / d_eps)
        worst = np.zeros(3)
        subs = []
        for t_c in temperatures_C:
            for rate in rates_per_s:
                r = substep_accuracy(model, rate, t_c + ZERO_C_IN_K, strain=strain, steps=steps)
                worst = np.maximum(worst, [np.max(np.abs(r[k])) for k in ("rho", "c_v", "sigma_y")])
                subs.append(r["substeps"][1:])
        m = np.concatenate(subs)
        rows.append((d_eps, *map(float, worst), float(np.mean(m)), int(np.max(m))))
    return rows


def print_accuracy_table() -> None:
    """Print :func:`accuracy_table` for the default model and for one step per increment."""
    from pfem_dolfinx.materials import create

    for label, opts in (
        ("one implicit-Euler step per increment", {"structure_max_substeps": 1}),
        ("adaptive sub-steps (default)", {}),
    ):
        print(label)
        model = create("dislocation-density", {"options": opts} if opts else None)
        for d_eps, e_r, e_c, e_s, m_mean, m_max in accuracy_table(model):
            print(
                f"  d_eps_p={d_eps:<7g} rho {100 * e_r:6.3f} %  c_v {100 * e_c:6.3f} %  "
                f"sigma_y {100 * e_s:6.3f} %  substeps mean {m_mean:5.2f} max {m_max}"
            )


def structure_newton_iterations(
    model: J2Material,
    temperatures_C: Sequence[float] = (20.0, 300.0, 500.0, 600.0, 700.0, 800.0, 900.0, 1000.0),
    *,
    points: int = 2000,
    early_steps: int = 5,
    seed: int = 0,
) -> list[tuple[float, float, float]]:
    """Newton iterations per implicit-Euler solve of the structure update, early state.

    The benchmark's distribution (``benchmarks/material.py``): per point Δε̄_p uniform in
    [1e-3, 1e-2] and ε̇_p log-uniform in [1e2, 1e5] 1/s, at each temperature; ``early_steps``
    driver increments from the virgin state, then one more increment is counted. A solve is the
    single step plus each sub-step (m + 1 solves when m > 1); 0 iterations = the climb-free root.

    Returns:
        Rows ``(T °C, mean iterations per solve, mean sub-steps m)``.
    """
    from pfem_dolfinx.materials import dislocation as dd

    kernel = model.kernel_data()
    rows = []
    for t_c in temperatures_C:
        rho, c_v, d_eps, dt, t_k = _early_points(model, t_c, points, early_steps, seed)
        its, solves, subs = 0, 0, 0
        for i in range(points):
            _, _, it, m = dd.structure_update(
                *kernel, rho[i], c_v[i], d_eps[i], dt[i], t_k[i], t_k[i]
            )
            its += it
            solves += 1 if m == 1 else m + 1
            subs += m
        rows.append((t_c, its / solves, subs / points))
    return rows


def print_structure_newton_iterations() -> None:
    """Print :func:`structure_newton_iterations` for both modulus laws."""
    for law in MODULUS_LAWS:
        print(f"modulus {law}: T_C, Newton iterations per solve, mean sub-steps (early state)")
        for t_c, it, m in structure_newton_iterations(dislocation_model(law)):
            print(f"  {t_c:6.0f}  {it:5.2f}  {m:5.1f}")


def tangent_newton_errors(modulus: str = MODULUS_LAWS[0]) -> list[float]:
    """Relative errors of Newton with the consistent tangent on s_{n+1}(ε) = s* at 700 °C.

    The check of ``tests/test_material_j2.py::test_newton_with_tangent_converges_quadratically``:
    ε̄_p,n = 0.2, Δt = 1e-5 s, in-plane strain unknowns, from 1.2 ε*.
    """
    model = dislocation_model(modulus)
    t_k, dt = 973.15, 1e-5
    st = model.initial_state((1,), t_k)
    state = st.replace(eps_p=st.eps_p + 0.2)
    idx = [0, 1, 3]

    def evaluate(ev: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        e = np.array([[ev[0], ev[2] / 2, 0.0], [ev[2] / 2, ev[1], 0.0], [0.0, 0.0, 0.0]])
        w, v = np.linalg.eigh(np.eye(3) - 2.0 * e)  # f = (1 − 2e)^(−1/2): Almansi strain e
        f = (v * w**-0.5) @ v.T
        new, tan = model.update(f[None], state, dt, t_k, structure=False)
        return new.tau_dev[0][idx], tan[0][np.ix_(idx, idx)]

    e_star = np.array([0.008, -0.003, 0.006])
    s_star, _ = evaluate(e_star)
    ev = 1.2 * e_star
    errs = []
    for _ in range(8):
        s, d = evaluate(ev)
        ev = ev - np.linalg.solve(d, s - s_star)
        errs.append(float(np.linalg.norm(ev - e_star) / np.linalg.norm(e_star)))
        if errs[-1] < 1e-13:
            break
    return errs


def _early_points(model: J2Material, t_c: float, points: int, early_steps: int, seed: int):
    """The benchmark's early state at one temperature: (ρ_i, c_v, Δε̄_p, Δt, T) per point."""
    rng = np.random.default_rng(seed)
    d_eps = rng.uniform(1e-3, 1e-2, points)
    dt = d_eps / 10.0 ** rng.uniform(2.0, 5.0, points)
    t_k = np.full(points, t_c + ZERO_C_IN_K)
    state = model.initial_state((points,), t_k)
    rho, c_v = state.rho_i, state.c_v
    for _ in range(early_steps):
        rho, c_v = model.evolve_structure(rho, c_v, d_eps, dt, t_k)
    return rho, c_v, d_eps, dt, t_k


def substep_cost(
    model: J2Material,
    temperatures_C: Sequence[float] = (20.0, 400.0, 700.0, 1000.0),
    *,
    points: int = 100_000,
    early_steps: int = 5,
    repeats: int = 5,
    seed: int = 0,
) -> list[tuple[float, float, float]]:
    """CPU time per implicit-Euler solve of the structure update (one thread), early state.

    The points of :func:`structure_newton_iterations`; :meth:`J2Material.evolve_structure` is
    timed (process time, best of ``repeats``) and divided by the number of solves (the single
    step plus each sub-step). Run with ``NUMBA_NUM_THREADS=1``; figures vary by ~10 % on a
    loaded machine.

    Returns:
        Rows ``(T °C, ns per solve, mean sub-steps m)``.
    """
    import time

    rows = []
    for t_c in temperatures_C:
        rho, c_v, d_eps, dt, t_k = _early_points(model, t_c, points, early_steps, seed)
        best = np.inf
        for _ in range(repeats):
            t0 = time.process_time()
            model.evolve_structure(rho, c_v, d_eps, dt, t_k)
            best = min(best, time.process_time() - t0)
        m = np.asarray(model.last_substeps)
        solves = float(np.sum(np.where(m > 1, m + 1, 1)))
        rows.append((t_c, 1e9 * best / solves, float(np.mean(m))))
    return rows


def print_substep_cost() -> None:
    """Print :func:`substep_cost` for both modulus laws."""
    for law in MODULUS_LAWS:
        print(f"modulus {law}: T_C, ns per implicit-Euler solve, mean sub-steps (early state)")
        for t_c, ns, m in substep_cost(dislocation_model(law)):
            print(f"  {t_c:6.0f}  {ns:5.1f}  {m:5.1f}")


def substep_profile(
    model: J2Material,
    cases: Sequence[tuple[float, float]] = (
        (20.0, 1e5),
        (300.0, 1e-3),
        (700.0, 1e-3),
        (1000.0, 1e3),
    ),
    *,
    strain: float = 1.0,
    steps: int = 200,
) -> list[tuple[float, float, int, int, float]]:
    """Sub-step counts of the driver along a history (the right panel of the accuracy figure).

    Returns:
        Rows ``(T °C, ε̇_p, increments at the cap m_max, m at ε̄_p = 0.05, last ε̄_p with m > 1)``.
    """
    rows = []
    m_max = int(model.kernel_data().prm[DD.max_substeps])
    for t_c, rate in cases:
        flow_curve(model, rate_per_s=rate, T_K=t_c + ZERO_C_IN_K, strain=strain, steps=steps)
        m = np.asarray(model.last_substeps)[1:]
        eps = strain / steps * np.arange(1, steps + 1)
        above = np.nonzero(m > 1)[0]
        last = float(eps[above[-1]]) if above.size else 0.0
        at_005 = int(m[int(np.argmin(np.abs(eps - 0.05)))])
        rows.append((t_c, rate, int(np.sum(m == m_max)), at_005, last))
    return rows
