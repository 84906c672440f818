"""The cell-variable layout of a PFEM mesh: one DG0 block per cell.

The cell variables of a mesh (:class:`~pfem_dolfinx.materials.MaterialState`) travel between
meshes, into checkpoints and into pictures as one DG0 block per cell. Its columns are the fields
every state has and the internal variables the material model declares
(:attr:`~pfem_dolfinx.materials.MaterialModel.internal_variables`), in the order of
:meth:`CellLayout.of`; a column is addressed by name (:attr:`CellLayout.column`), never by a
number written by hand. The dislocation-density model's layout is ``tau_dev`` (4 columns),
``eps_p``, ``rho_i``, ``c_v``, ``eps_p_rate``, ``plastic_power``, ``sigma_y``; a model without
internal variables has no ``rho_i`` or ``c_v`` column.
"""

from __future__ import annotations

import dataclasses
from functools import cached_property
from typing import Any

import numpy as np

from pfem_dolfinx.materials import MaterialState

__all__ = ["HEAD", "TAIL", "CellLayout"]

#: The block's columns before the model's internal variables: (field, width).
HEAD: tuple[tuple[str, int], ...] = (("tau_dev", 4), ("eps_p", 1))
#: The block's columns after them.
TAIL: tuple[tuple[str, int], ...] = (("eps_p_rate", 1), ("plastic_power", 1), ("sigma_y", 1))


@dataclasses.dataclass(frozen=True)
class CellLayout:
    """The DG0 block of one model's cell variables.

    Attributes:
        internal: The names of the model's internal variables, one column each.
    """

    internal: tuple[str, ...] = ()

    @classmethod
    def of(cls, model: Any) -> CellLayout:
        """The layout of a material model's states."""
        return cls(tuple(v.name for v in getattr(model, "internal_variables", ())))

    @cached_property
    def fields(self) -> tuple[tuple[str, int], ...]:
        """The columns: (name of the field or internal variable, width), in order."""
        return (*HEAD, *((name, 1) for name in self.internal), *TAIL)

    @cached_property
    def column(self) -> dict[str, int]:
        """First column of each field in the block."""
        widths = [w for _, w in self.fields]
        return {name: sum(widths[:k]) for k, (name, _) in enumerate(self.fields)}

    @cached_property
    def width(self) -> int:
        """Width of the block."""
        return sum(w for _, w in self.fields)

    @property
    def output(self) -> tuple[str, ...]:
        """Cell variables written to the field series."""
        return ("eps_p", "eps_p_rate", *self.internal, "plastic_power")

    def pack(self, state: MaterialState) -> np.ndarray:
        """Cell variables as rows of the block (the DG0 block transferred between meshes)."""
        n = state.eps_p.shape[0]
        return np.column_stack([getattr(state, f).reshape(n, -1) for f, _ in self.fields])

    def unpack(self, rows: np.ndarray) -> MaterialState:
        """Inverse of :meth:`pack`."""
        out = {}
        for name, width in self.fields:
            col = self.column[name]
            block = np.ascontiguousarray(rows[:, col : col + width])
            out[name] = block if width > 1 else block[:, 0].copy()
        internal = {name: out.pop(name) for name in self.internal}
        return MaterialState(**out, internal=internal)
