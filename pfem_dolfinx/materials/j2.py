"""Finite-strain plane-strain J2 stress update (docs/model.md §4) with a rate-dependent σ_y.

One step per integration point, given the incremental deformation gradient f = ∂x_{n+1}/∂x_n:

    e       = ½ (1 − f^{−T} f^{−1})                          incremental Almansi strain
    s_trial = dev(f τ_n fᵀ) + 2μ dev e,   τ_n = dev τ_n + p_n 1   (p_n optional, default 0)
    φ(Δλ)   = ‖s_trial‖ − 2μ Δλ − √(2/3) σ_y(ε̄_p,n + √(2/3)Δλ, ε̇_p = √(2/3)Δλ/Δt; ρ_i,n, T_{n+1})
    s_{n+1} = s_trial (1 − 2μΔλ/‖s_trial‖),   ε̄_p,n+1 = ε̄_p,n + √(2/3) Δλ

Elastic if φ(0) ≤ 0 (σ_y at ε̇_min); otherwise φ(Δλ) = 0 is solved by Newton safeguarded by the
bracket [0, ‖s_trial‖/(2μ)] (φ is continuous and strictly decreasing there; a step leaving the
bracket becomes a bisection), started from the rate of the previous step. Then (ρ_i, c_v) are
updated with ε̇_p = √(2/3)Δλ/Δt (dislocation-density model only, docs/model.md §3) by the same
kernel as :meth:`J2Material.evolve_structure` and the material-point driver: implicit Euler with
adaptive sub-steps (:func:`pfem_dolfinx.materials.dislocation.structure_solve`); the sub-step
counts of the last call are in :attr:`J2Material.last_substeps`.

The volumetric part κ tr e 1 of the trial stress is not returned: the pressure is the mixed field p
(docs/model.md §5) and the momentum equation uses σ = dev τ_{n+1} + p 1.

Plane strain: f has the structure [[f_xx, f_xy, 0], [f_yx, f_yy, 0], [0, 0, f_zz]] (f_zz = 1 for a
2×2 input); the out-of-plane shear entries of a 3×3 input are ignored.

Tangent (``tangent[..., i, j]``): the consistent algorithmic tangent ∂s_{n+1,i}/∂ε_j at fixed pushed
stress dev(f τ_n fᵀ) and fixed ρ_i,n, where s = [s_xx, s_yy, s_zz, s_xy] (tensor components) and
ε = [e_xx, e_yy, e_zz, γ_xy = 2 e_xy] is the incremental Almansi strain with *engineering* shear
(Voigt). It is symmetric and equals

    D = 2μ [θ P + (1 − θ − β) n nᵀ],   θ = 1 − 2μΔλ/‖s_trial‖,   β = 2μ / (2μ + √(2/3) dσ_y/dΔλ),

with P = ∂(dev e)/∂ε (I − ⅓ 11ᵀ on the normal block, ½ on the shear entry), n = s_trial/‖s_trial‖
in tensor components and dσ_y/dΔλ = √(2/3)(∂σ_y/∂ε̄_p + ∂σ_y/∂ε̇_p / Δt) (rate sensitivity
included). Elastic points get D = 2μ P. In UFL: ``dev τ = D ε_voigt(δu)`` with ``ε_voigt = [ε_xx,
ε_yy, 0, 2 ε_xy]`` for plane strain.

The kernels (:mod:`pfem_dolfinx.materials.j2_kernels`) are Numba ``njit(cache=True)`` loops over
flattened points; the Python class only reshapes and validates. The parameter vectors follow the
layouts :data:`~.layouts.DD`, :data:`~.layouts.JC` and :data:`~.layouts.LH` of
:mod:`pfem_dolfinx.materials.layouts`, all starting with :data:`~.layouts.ELASTIC`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, NamedTuple

import numpy as np

from pfem_dolfinx.materials import dislocation as _dd
from pfem_dolfinx.materials import johnson_cook as _jc
from pfem_dolfinx.materials import layouts as _l
from pfem_dolfinx.materials import parameters as _p
from pfem_dolfinx.materials.base import InternalVariable, MaterialState
from pfem_dolfinx.materials.j2_kernels import (
    DISLOCATION_DENSITY,
    JOHNSON_COOK,
    LINEAR_HARDENING,
    PLUGIN,
    drive_kernel,
    flow_kernel,
    structure_kernel,
    update_kernel,
)
from pfem_dolfinx.materials.layouts import DD, ELASTIC, LH
from pfem_dolfinx.materials.layouts import MODULUS_TABLE as _ET


def _pack_linear_hardening(data: Mapping[str, Any]) -> np.ndarray:
    """Linear-hardening data as the flat parameter vector of layout :data:`~.layouts.LH`."""
    mu, kappa = _p.elastic_moduli(data)
    sy0 = float(_p.value(data, "flow_stress", "initial_yield_stress_Pa"))
    hh = float(_p.value(data, "flow_stress", "hardening_modulus_Pa"))
    if not (sy0 >= 0.0 and hh >= 0.0):
        raise _p.InputError("linear-hardening data: expected sigma_y0 >= 0, H >= 0")
    return _l.build(LH, {"mu": mu, "kappa": kappa, "sigma_y0": sy0, "H": hh})


class KernelData(NamedTuple):
    """The arrays the Numba kernels of a :class:`J2Material` take (read-only by convention)."""

    #: Packed parameters, layout :data:`~.layouts.DD`, :data:`~.layouts.JC` or :data:`~.layouts.LH`.
    prm: np.ndarray
    #: Temperature table, rows :data:`~.layouts.TEMPERATURE_TABLE` (one dummy column without
    #: structure).
    table: np.ndarray
    #: Modulus table, rows :data:`~.layouts.MODULUS_TABLE`.
    etab: np.ndarray


def _flat(x: float | np.ndarray, n: int, shape: tuple[int, ...], what: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    try:
        arr = np.broadcast_to(arr, shape)
    except ValueError as err:
        raise ValueError(f"{what} of shape {arr.shape} does not broadcast to {shape}") from err
    return np.ascontiguousarray(arr).reshape(n)


class J2Material:
    """J2 material with one of the flow-stress laws; implements :class:`~.base.MaterialModel`.

    Args:
        name: Public model name (``"dislocation-density"``, ``"johnson-cook"``,
            ``"linear-hardening"``).
        data: Merged material data (see :func:`pfem_dolfinx.materials.parameters.load_data`).
    """

    _IDS = {
        "linear-hardening": LINEAR_HARDENING,
        "johnson-cook": JOHNSON_COOK,
        "dislocation-density": DISLOCATION_DENSITY,
    }

    def __init__(self, name: str, data: Mapping[str, Any], *, law: Any = None) -> None:
        if law is None and name not in self._IDS:
            raise _p.InputError(
                f"material model {name!r} unknown; expected one of {list(self._IDS)}"
            )
        # the stress-update and flow-stress kernels: a user's law has its own (.flow_law)
        self._update, self._flow = (
            (update_kernel, flow_kernel) if law is None else law.kernels()
        )  # fmt: skip
        self.name = name
        #: Name shown on figures: the model's, or the library entry's (:mod:`.library`).
        self.label = name
        self.data = data
        self._id = self._IDS.get(name, PLUGIN)
        #: Implicit-Euler sub-steps of each point's structure update in the last call of
        #: :meth:`update` (0 where not updated), :meth:`evolve_structure` or
        #: :meth:`drive_structure` (one entry per row); None before the first call.
        self.last_substeps: np.ndarray | None = None
        if law is not None:
            # a user's law: μ, κ of the [elastic] table, then the law's parameters (prm[2:]);
            # no structure variables, a constant modulus
            self._id = PLUGIN
            mu, kappa = _p.elastic_moduli(data)
            self._prm = np.array([mu, kappa, *law.values], dtype=np.float64)
            self._table = np.zeros((_dd.TABLE_ROWS, 1))
            self._etab = _p.modulus_table({})
            return
        if self._id == DISLOCATION_DENSITY:
            self._prm, self._table = _dd.pack(data)
        else:
            if self._id == JOHNSON_COOK:
                self._prm = _jc.pack(data)
            else:
                self._prm = _pack_linear_hardening(data)
            # the kernels take a table for every model; without structure it is never read
            self._table = np.zeros((_dd.TABLE_ROWS, 1))
        self._etab = _p.modulus_table(data)

    def kernel_data(self) -> KernelData:
        """The packed arrays ``(prm, table, etab)`` for calling the kernels of
        :mod:`pfem_dolfinx.materials.dislocation` directly (not copies: do not modify)."""
        return KernelData(self._prm, self._table, self._etab)

    @property
    def mu(self) -> float:
        """Reference shear modulus μ_20 = E_20/(2(1+ν)) (Pa); μ(T) = μ_20 r(T) (:meth:`moduli`)."""
        return float(self._prm[ELASTIC.mu])

    @property
    def kappa(self) -> float:
        """Reference bulk modulus κ_20 = E_20/(3(1−2ν)) (Pa); κ(T) = κ_20 r(T)."""
        return float(self._prm[ELASTIC.kappa])

    @property
    def modulus_law(self) -> str:
        """``"temperature-dependent"`` or ``"constant"`` (r = 1 at every T)."""
        return "constant" if self._etab.shape[1] == 1 else "temperature-dependent"

    def modulus_ratio(self, T_K: float | np.ndarray) -> np.ndarray:
        """r(T) = E(T)/E_20: linear in T between the table's columns, constant outside them."""
        t = np.asarray(T_K, dtype=np.float64)
        return np.interp(t, self._etab[_ET.T_K], self._etab[_ET.ratio])

    def moduli(self, T_K: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(μ(T), κ(T)) (Pa) at the temperatures ``T_K`` (K); ν is constant."""
        r = self.modulus_ratio(T_K)
        return self._prm[ELASTIC.mu] * r, self._prm[ELASTIC.kappa] * r

    @property
    def has_structure(self) -> bool:
        """True if ρ_i and c_v evolve (dislocation-density model)."""
        return self._id == DISLOCATION_DENSITY

    @property
    def internal_variables(self) -> tuple[InternalVariable, ...]:
        """The internal variables beyond ε̄_p: (ρ_i, c_v) of the dislocation-density model
        (:data:`~pfem_dolfinx.materials.dislocation.INTERNAL_VARIABLES`), none otherwise."""
        return _dd.INTERNAL_VARIABLES if self.has_structure else ()

    def equilibrium_vacancy_fraction(self, T_K: float | np.ndarray) -> np.ndarray:
        """c_v^eq(T) = c_v0 exp(−Q_vf/(k_B T)) (0 for models without structure)."""
        t = np.maximum(np.asarray(T_K, dtype=np.float64), 1.0)
        if not self.has_structure:
            return np.zeros_like(t)
        with np.errstate(under="ignore"):  # exp(−Q/k_B T) → 0 at low T is the physics
            prm = self._prm
            return prm[DD.c_v0] * np.exp(-prm[DD.Q_vf] / (prm[DD.k_B] * t))

    def initial_state(
        self, shape: tuple[int, ...] | int, T0_K: float | np.ndarray
    ) -> MaterialState:
        """Virgin state: zero stress and plastic strain, ρ_i = ρ_i0, c_v = c_v^eq(T0).

        Args:
            shape: Point shape ``S``, e.g. ``(cells, points)`` or ``(n,)``.
            T0_K: Initial temperature (K), scalar or broadcastable to ``S``.
        """
        shape = (shape,) if isinstance(shape, int) else tuple(shape)
        t0 = np.broadcast_to(np.asarray(T0_K, dtype=np.float64), shape)
        zeros = np.zeros(shape)
        internal = {}
        if self.has_structure:
            internal["rho_i"] = np.full(shape, self._prm[DD.rho_i0])
            internal["c_v"] = np.array(
                np.broadcast_to(self.equilibrium_vacancy_fraction(t0), shape))  # fmt: skip
        sy = self.flow_stress(zeros, zeros, t0, internal.get("rho_i"))
        return MaterialState(np.zeros((*shape, 4)), zeros, zeros.copy(), zeros.copy(), sy,
                             internal=internal)  # fmt: skip

    def update(
        self,
        f_inc: np.ndarray,
        state_n: MaterialState,
        dt: float | np.ndarray,
        T_K: float | np.ndarray,
        T_n_K: float | np.ndarray | None = None,
        *,
        p_n: np.ndarray | None = None,
        structure: bool = True,
        tangent: bool = True,
    ) -> tuple[MaterialState, np.ndarray | None]:
        """Stress update of docs/model.md §4 (module docstring) at every point.

        Args:
            f_inc: Incremental deformation gradient, shape ``S + (2, 2)`` or ``S + (3, 3)``.
            state_n: Converged state at t_n (point shape ``S``).
            dt: Δt > 0 (s), scalar or per point.
            T_K: T_{n+1} (K): flow stress and structure rates are evaluated here.
            T_n_K: T_n (K), for the equilibrium-vacancy drift; defaults to ``T_K``.
            p_n: Pressure p_n (Pa, positive in tension) pushed forward with τ_n; default 0.
            structure: Also update (ρ_i, c_v) (docs/model.md §3). The global Newton may skip it
                and call :meth:`update_structure` once after the thermal solve.
            tangent: Also return the consistent tangent.

        Returns:
            ``(state_{n+1}, D)`` with ``D`` of shape ``S + (4, 4)`` (or None): ∂ dev τ/∂ε_voigt,
            engineering shear, see the module docstring.

        Raises:
            ValueError: If shapes disagree, Δt ≤ 0, or det f ≤ 0 at some point.
        """
        shape = state_n.shape
        n = int(np.prod(shape, dtype=np.int64))
        f = np.asarray(f_inc, dtype=np.float64)
        if f.shape[-2:] == (2, 2):
            f3 = np.zeros((*f.shape[:-2], 3, 3))
            f3[..., :2, :2] = f
            f3[..., 2, 2] = 1.0
            f = f3
        if f.shape[-2:] != (3, 3):
            raise ValueError(f"f_inc has shape {f.shape}; expected S + (2, 2) or S + (3, 3)")
        f = np.ascontiguousarray(np.broadcast_to(f, (*shape, 3, 3))).reshape(n, 3, 3)
        h = _flat(dt, n, shape, "dt")
        if not np.all(h > 0.0):
            raise ValueError("dt must be > 0 at every point")
        t_k = _flat(T_K, n, shape, "T_K")
        t_n = t_k if T_n_K is None else _flat(T_n_K, n, shape, "T_n_K")
        pn = np.zeros(n) if p_n is None else _flat(p_n, n, shape, "p_n")
        s_n = np.ascontiguousarray(state_n.tau_dev, dtype=np.float64).reshape(n, 4)
        out = [np.empty((n, 4))] + [np.empty(n) for _ in range(6)]
        # a model without structure variables: ρ_i = c_v = 0 (its kernels do not read them)
        rho_n, c_v_n = ((state_n.rho_i, state_n.c_v) if self.has_structure
                        else np.broadcast_arrays(0.0, 0.0, state_n.eps_p)[:2])  # fmt: skip
        tan = np.empty((n, 4, 4)) if tangent else np.empty((1, 4, 4))
        subs = np.zeros(n, dtype=np.int64)
        bad = self._update(
            self._id,
            self._prm,
            self._table,
            self._etab,
            f,
            s_n,
            pn,
            *(
                np.ascontiguousarray(a, dtype=np.float64).reshape(n)
                for a in (state_n.eps_p, rho_n, c_v_n, state_n.eps_p_rate)
            ),
            h,
            t_k,
            t_n,
            structure,
            tangent,
            *out,
            tan,
            subs,
        )
        self.last_substeps = subs.reshape(shape)
        if bad:
            raise ValueError(f"det f_inc <= 0 (or f_zz <= 0) at {bad} point(s)")
        tau, eps, rho, c_v, rate, power, sy = out
        internal = {"rho_i": rho, "c_v": c_v} if self.has_structure else {}
        new = MaterialState(tau, eps, rate, power, sy, internal=internal).reshape(shape)
        return new, (tan.reshape(*shape, 4, 4) if tangent else None)

    def evolve_structure(
        self,
        rho_i_n: float | np.ndarray,
        c_v_n: float | np.ndarray,
        d_eps_p: float | np.ndarray,
        dt: float | np.ndarray,
        T_K: float | np.ndarray,
        T_n_K: float | np.ndarray | None = None,
    ) -> tuple[np.ndarray, np.ndarray]:
        """Implicit-Euler (ρ_i, c_v) update of docs/model.md §3.3 for given Δε̄_p over Δt.

        Models without structure return the inputs unchanged.

        Args:
            rho_i_n: ρ_i at t_n (1/m²).
            c_v_n: c_v at t_n.
            d_eps_p: Δε̄_p ≥ 0.
            dt: Δt > 0 (s).
            T_K: T_{n+1} (K).
            T_n_K: T_n (K), defaults to ``T_K``.

        Returns:
            ``(rho_i, c_v)`` at t_{n+1}, broadcast shape of the inputs.
        """
        shape = np.broadcast_shapes(*(np.shape(a) for a in (rho_i_n, c_v_n, d_eps_p, dt, T_K)))
        n = int(np.prod(shape, dtype=np.int64))
        rho = _flat(rho_i_n, n, shape, "rho_i")
        c_v = _flat(c_v_n, n, shape, "c_v")
        if not self.has_structure:
            self.last_substeps = np.zeros(shape, dtype=np.int64)
            return rho.reshape(shape), c_v.reshape(shape)
        h = _flat(dt, n, shape, "dt")
        de = _flat(d_eps_p, n, shape, "d_eps_p")
        if not (np.all(h > 0.0) and np.all(de >= 0.0) and np.all(rho > 0.0)):
            raise ValueError("evolve_structure needs dt > 0, d_eps_p >= 0 and rho_i > 0")
        t_k = _flat(T_K, n, shape, "T_K")
        t_n = t_k if T_n_K is None else _flat(T_n_K, n, shape, "T_n_K")
        out_r, out_c = np.empty(n), np.empty(n)
        subs = np.zeros(n, dtype=np.int64)
        structure_kernel(
            self._prm, self._table, self._etab, rho, c_v, de, h, t_k, t_n, out_r, out_c, subs
        )
        self.last_substeps = subs.reshape(shape)
        return out_r.reshape(shape), out_c.reshape(shape)

    def drive_structure(
        self, d_eps_p: float, dt: float, T_K: float, steps: int
    ) -> tuple[np.ndarray, np.ndarray]:
        """(ρ_i, c_v) histories of ``steps`` equal increments from the virgin state at ``T_K``.

        Equivalent to calling :meth:`evolve_structure` ``steps`` times (one compiled loop).

        Returns:
            Arrays of length ``steps + 1`` (initial row first); zeros without structure.
        """
        rho = np.zeros(steps + 1)
        c_v = np.zeros(steps + 1)
        subs = np.zeros(steps + 1, dtype=np.int64)
        if self.has_structure:
            c0 = float(self.equilibrium_vacancy_fraction(T_K))
            drive_kernel(
                self._prm,
                self._table,
                self._etab,
                self._prm[DD.rho_i0],
                c0,
                d_eps_p,
                dt,
                T_K,
                steps,
                rho,
                c_v,
                subs,
            )
        self.last_substeps = subs
        return rho, c_v

    def update_structure(
        self,
        state: MaterialState,
        state_n: MaterialState,
        dt: float | np.ndarray,
        T_K: float | np.ndarray,
        T_n_K: float | np.ndarray | None = None,
    ) -> MaterialState:
        """``state`` with (ρ_i, c_v) recomputed from ``state_n`` and Δε̄_p = ε̄_p − ε̄_p,n at T_K."""
        if not self.has_structure:
            return state
        d_eps = np.maximum(state.eps_p - state_n.eps_p, 0.0)
        rho, c_v = self.evolve_structure(state_n.rho_i, state_n.c_v, d_eps, dt, T_K, T_n_K)
        return state.replace(rho_i=rho, c_v=c_v)

    def flow_stress(
        self,
        eps_p: float | np.ndarray,
        eps_p_rate: float | np.ndarray,
        T_K: float | np.ndarray,
        rho_i: float | np.ndarray | None = None,
    ) -> np.ndarray:
        """σ_y (Pa) at the given plastic strain, rate (floored at ε̇_min), temperature and ρ_i.

        Args:
            eps_p: ε̄_p (used by Johnson–Cook and linear hardening).
            eps_p_rate: ε̇_p ≥ 0 (1/s).
            T_K: Temperature (K).
            rho_i: ρ_i (1/m², dislocation-density model; default ρ_i0).
        """
        if rho_i is None:
            rho_i = self._prm[DD.rho_i0] if self.has_structure else 0.0
        shape = np.broadcast_shapes(*(np.shape(a) for a in (eps_p, eps_p_rate, T_K, rho_i)))
        n = int(np.prod(shape, dtype=np.int64))
        out = np.empty(n)
        self._flow(
            self._id,
            self._prm,
            self._table,
            self._etab,
            _flat(eps_p, n, shape, "eps_p"),
            _flat(eps_p_rate, n, shape, "eps_p_rate"),
            _flat(T_K, n, shape, "T_K"),
            _flat(rho_i, n, shape, "rho_i"),
            out,
        )
        return out.reshape(shape)
