"""The constitutive interface seen by the time step: the state container and the model protocol.

A model is created by :func:`pfem_dolfinx.materials.create` and used as::

    model = create("dislocation-density")                # or "johnson-cook", "linear-hardening"
    state = model.initial_state((n_cells, 1), T0_K=293.15)
    new, tangent = model.update(f_inc, state, dt, T_K, T_n_K)   # once per Newton iteration
    new = model.update_structure(new, state, dt, T_new_K, T_K)  # after the thermal solve

Array shapes: a state of shape ``S`` (e.g. ``(cells, points)`` or ``(n,)``) holds scalars of
shape ``S`` and the deviatoric Kirchhoff stress of shape ``S + (4,)`` in the order
``[xx, yy, zz, xy]`` (tensor components, plane strain). See :mod:`pfem_dolfinx.materials.j2` for
the stress update and the exact meaning of the tangent.
"""

from __future__ import annotations

import dataclasses
from typing import Protocol

import numpy as np

#: Component order of the 4-vectors (stress: tensor components; strain: engineering shear).
COMPONENTS: tuple[str, str, str, str] = ("xx", "yy", "zz", "xy")


@dataclasses.dataclass(frozen=True)
class InternalVariable:
    """An internal variable a model declares beyond ε̄_p: one scalar per point that the model
    evolves, the cell layout carries between meshes and into checkpoints, and the outputs write
    (the field series, the summary's peak, the pictures and the residual-stress profile).

    Attributes:
        name: Its key in :attr:`MaterialState.internal` and its field name (``"rho_i"``).
        unit: SI unit, as printed (``"1/m²"``; ``"1"`` for a fraction).
        label: Its label in pictures (``"ρ_i (1/m²)"``).
        column: Its column in tables and its summary key ``max_<column>``
            (``"rho_i_per_m2"``).
        description: One line on what it is.
    """

    name: str
    unit: str
    label: str
    column: str
    description: str


@dataclasses.dataclass(frozen=True)
class MaterialState:
    """The state at the integration points (SI units): what every model has, and the internal
    variables its model declares (:attr:`MaterialModel.internal_variables`).

    Attributes:
        tau_dev: Deviatoric Kirchhoff stress, shape ``S + (4,)``, ``[xx, yy, zz, xy]`` (Pa).
        eps_p: Effective plastic strain ε̄_p, shape ``S``.
        eps_p_rate: Effective plastic strain rate ε̇_p = Δε̄_p/Δt of the last step (1/s).
        plastic_power: dev τ : d_p = σ_y ε̇_p per unit volume (W/m³).
        sigma_y: Flow stress of the last return map (Pa); ‖dev τ‖ = √(2/3) σ_y when plastic.
        internal: The model's internal variables by name, each of shape ``S`` (the
            dislocation-density model's ``rho_i``, 1/m², and ``c_v``, the vacancy site
            fraction); empty for a model without any. Read one as ``state.internal["rho_i"]``
            or ``state.rho_i``.
    """

    tau_dev: np.ndarray
    eps_p: np.ndarray
    eps_p_rate: np.ndarray
    plastic_power: np.ndarray
    sigma_y: np.ndarray
    internal: dict[str, np.ndarray] = dataclasses.field(default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        # only called for names that are not fields: the internal variables
        if name != "internal" and name in self.__dict__.get("internal", {}):
            return self.__dict__["internal"][name]
        raise AttributeError(f"{type(self).__name__} has no field or internal variable {name!r}")

    @property
    def shape(self) -> tuple[int, ...]:
        """Point shape ``S`` (without the stress component axis)."""
        return self.eps_p.shape

    def copy(self) -> MaterialState:
        """Deep copy (independent arrays)."""
        return MaterialState(
            *(np.array(getattr(self, f)) for f in _FIELDS),
            internal={k: np.array(v) for k, v in self.internal.items()},
        )

    def reshape(self, shape: tuple[int, ...]) -> MaterialState:
        """The same data viewed with point shape ``shape``."""
        return MaterialState(
            self.tau_dev.reshape(*shape, 4),
            *(getattr(self, f).reshape(shape) for f in _FIELDS[1:]),
            internal={k: v.reshape(shape) for k, v in self.internal.items()},
        )

    def replace(self, **changes: np.ndarray) -> MaterialState:
        """A state with some fields or internal variables replaced (the others shared)."""
        fields = {f: changes.pop(f) if f in changes else getattr(self, f) for f in _FIELDS}
        unknown = set(changes) - set(self.internal)
        if unknown:
            raise KeyError(f"no field or internal variable {sorted(unknown)} in this state")
        return MaterialState(**fields, internal={**self.internal, **changes})


#: The fields every state has, in the order of :class:`MaterialState` (``internal`` aside).
_FIELDS: tuple[str, ...] = ("tau_dev", "eps_p", "eps_p_rate", "plastic_power", "sigma_y")


class MaterialModel(Protocol):
    """What the time step needs from a material; implemented by :class:`~.j2.J2Material`."""

    name: str
    #: Internal variables beyond ε̄_p, in the order the cell layout stores them (may be empty).
    internal_variables: tuple[InternalVariable, ...]

    @property
    def mu(self) -> float:
        """Shear modulus (Pa)."""
        ...

    @property
    def kappa(self) -> float:
        """Bulk modulus (Pa)."""
        ...

    def moduli(self, T_K: float | np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Shear and bulk moduli (μ(T), κ(T)) (Pa) of the elastic law at ``T_K``."""
        ...

    def initial_state(self, shape: tuple[int, ...], T0_K: float | np.ndarray) -> MaterialState:
        """Stress-free virgin state at temperature ``T0_K``."""
        ...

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
        """Stress update of docs/model.md §4 from ``state_n`` over the step with increment f."""
        ...

    def update_structure(
        self,
        state: MaterialState,
        state_n: MaterialState,
        dt: float | np.ndarray,
        T_K: float | np.ndarray,
        T_n_K: float | np.ndarray | None = None,
    ) -> MaterialState:
        """Redo the update of the internal variables of ``state`` from ``state_n`` at a new
        temperature (the dislocation-density model's (ρ_i, c_v); ``state`` itself for a model
        without any)."""
        ...

    def flow_stress(
        self,
        eps_p: float | np.ndarray,
        eps_p_rate: float | np.ndarray,
        T_K: float | np.ndarray,
        rho_i: float | np.ndarray | None = None,
    ) -> np.ndarray:
        """σ_y(ε̄_p, ε̇_p, T, ρ_i) (Pa)."""
        ...
