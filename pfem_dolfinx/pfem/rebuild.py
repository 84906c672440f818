"""When a moving mesh must be rebuilt: the criteria of ``remesh.rebuild = "on-demand"``
(docs/pfem.md, "Rebuilding on demand").

The design's PFEM rebuilds the mesh after every converged step. Between two rebuilds the mesh
can instead move with the material (updated Lagrangian: the nodes are the particles either
way): the cells keep their variables, so nothing is transferred, and the mesh keeps its dofmaps,
its bound forms, its solvers and MUMPS's analysis. :class:`RebuildCriteria` says after each
converged step whether the moved mesh is still one the remesher would keep, comparing every
cell with itself when its mesh was built:

- ``quality``: a cell's quality q = 4√3 A / Σ l² (1 for an equilateral triangle, the remesher's
  smoothing measure, docs/model.md §7) fell below ``remesh.keep_quality_ratio`` of its value at
  the build, or a cell is inverted;
- ``stretch``: an edge grew or shrank by more than ``remesh.keep_max_stretch`` since the build
  (the size metric would insert or remove particles: an edge longer than ``insert_factor`` = 1.5
  target sizes gets a particle, a node closer than ``remove_factor`` = 0.5 is removed);
- ``chord``: a rigid body reaches across a boundary segment by more than the remesher's split
  threshold (the problem's :attr:`~pfem_dolfinx.analysis.problem.RemeshPlan.split_at`): only a
  rebuild puts a particle there that contact can hold again;
- ``steps``: the mesh has been kept ``remesh.keep_max_steps`` steps.

The checks are local to each rank's owned cells and reduced over ranks; the chord check runs on
rank 0 with the gathered positions.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from mpi4py import MPI

from pfem_dolfinx.pfem.geometry import cell_quality_only, edge_lengths

__all__ = ["REASONS", "RebuildCriteria", "cell_shape"]

#: The reasons of a rebuild, in the order they are tested.
REASONS = ("steps", "quality", "stretch", "chord")


def cell_shape(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The quality q = 4√3 A / Σ l² of the remesher (:func:`~pfem_dolfinx.pfem.geometry.
    cell_quality_only`; signed: < 0 for an inverted cell) and the three edge lengths of
    triangles with node positions ``X`` (cells, 3, 2)."""
    m = X.shape[0]
    x = np.ascontiguousarray(X.reshape(3 * m, 2), dtype=np.float64)
    q = cell_quality_only(x, np.arange(3 * m, dtype=np.int64).reshape(m, 3))
    return q, edge_lengths(X)


@dataclasses.dataclass
class RebuildCriteria:
    """The on-demand rebuild test of one run (module docstring).

    Args:
        quality_ratio: ``remesh.keep_quality_ratio``.
        max_stretch: ``remesh.keep_max_stretch``.
        max_steps: ``remesh.keep_max_steps``.
        comm: The run's communicator.
    """

    quality_ratio: float
    max_stretch: float
    max_steps: int
    comm: MPI.Comm
    _mesh: object = None
    _q0: np.ndarray | None = None
    _l0: np.ndarray | None = None
    kept: int = 0

    def bound(self, mesh: object) -> bool:
        """Whether ``mesh`` is the reference already."""
        return mesh is self._mesh

    def bind(self, mesh: object, X: np.ndarray) -> None:
        """Take ``mesh`` (its cells' node positions ``X``, (cells, 3, 2)) as the reference if it
        is a new one; nothing for the mesh already bound."""
        if self.bound(mesh):
            return
        self._mesh = mesh
        self._q0, self._l0 = cell_shape(X)
        self.kept = 0

    def reason(self, X: np.ndarray, chords_crossed: Callable[[], bool] | None = None) -> str | None:
        """After a converged step that moved the bound mesh to ``X``: the first reason
        (:data:`REASONS`) to rebuild it, or None to keep it. ``chords_crossed``: the collective
        chord check (called only when no cheaper reason holds). The same answer on every
        rank."""
        self.kept += 1
        if self.kept >= self.max_steps:
            return "steps"
        q, lengths = cell_shape(X)
        worst_q = bool(np.any((q < self.quality_ratio * self._q0) | (q <= 0.0)))
        ratio = lengths / np.maximum(self._l0, 1e-300)
        stretched = bool(np.any((ratio > self.max_stretch) | (ratio < 1.0 / self.max_stretch)))
        flags = np.array([worst_q, stretched], dtype=np.int64)
        self.comm.Allreduce(MPI.IN_PLACE, flags, op=MPI.MAX)
        if flags[0]:
            return "quality"
        if flags[1]:
            return "stretch"
        if chords_crossed is not None and chords_crossed():
            return "chord"
        return None
