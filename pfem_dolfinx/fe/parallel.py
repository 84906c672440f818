"""Distributed meshes and fields against data on rank 0 (the particle cloud lives there).

* :func:`build_mesh` builds the mesh from ``(points, cells)`` given on rank 0 (other ranks pass
  empty arrays) and lets dolfinx partition and distribute it.
* :class:`NodeMap` maps the P1 dofs of a space to the input point order (``input_global_indices``
  of the geometry, paired to the dofmap cell by cell, never assuming that dofs and geometry nodes
  share a numbering). Input point ``i`` is particle ``i`` of the cloud the mesh was built from, so
  :func:`scatter_nodal` / :func:`gather_nodal` copy nodal fields **exactly by particle**.
* :func:`gather_positions`, :func:`gather_cell_data` and :func:`gather_cells` collect the
  geometry, cell (DG0) rows and triangles on rank 0 in input order, for remeshing, checkpoints
  and pictures.

Lifetime: nothing here caches a mesh, a space or a function.
"""

from __future__ import annotations

import dataclasses

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)
import numpy as np
import numpy.typing as npt
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from mpi4py import MPI

from pfem_dolfinx.fe.forms import reference_domain


def build_mesh(
    comm: MPI.Intracomm,
    points: npt.ArrayLike | None,
    cells: npt.ArrayLike | None,
    *,
    domain: ufl.Mesh | None = None,
) -> dmesh.Mesh:
    """Build a distributed triangle mesh from data held on rank 0.

    Args:
        comm: Communicator of the mesh.
        points: Node coordinates ``(n, 2)`` on rank 0; ignored elsewhere (None is fine).
        cells: Counter-clockwise triangles ``(m, 3)`` indexing ``points`` on rank 0; ignored
            elsewhere.
        domain: UFL domain to attach (default: a new :func:`reference_domain`).

    Returns:
        The mesh, partitioned by dolfinx (no ghost cells).
    """
    root = comm.rank == 0
    x = np.asarray(points if root else np.zeros((0, 2)), dtype=np.float64).reshape(-1, 2)
    c = np.asarray(cells if root else np.zeros((0, 3)), dtype=np.int64).reshape(-1, 3)
    partitioner = dmesh.create_cell_partitioner(dmesh.GhostMode.none, 2) if comm.size > 1 else None
    return dmesh.create_mesh(comm, c, domain or reference_domain(), x, partitioner)


def node_dofs(space: fem.FunctionSpace) -> npt.NDArray[np.int32]:
    """The dof (block, for a vector space) of a P1 space at each geometry node of its mesh
    (local nodes): the P1 geometry and the space's dofmap list the vertices of a cell in the
    same order."""
    msh = space.mesh
    cells = msh.geometry.dofmaps[0]
    out = np.empty(msh.geometry.x.shape[0], dtype=np.int32)
    out[cells.ravel()] = space.dofmap.list[: cells.shape[0]].ravel()
    return out


@dataclasses.dataclass(frozen=True)
class NodeMap:
    """Map between the P1 dofs of a space on this rank and the input points of its mesh.

    Attributes:
        input_index: For each local dof block (owned then ghost), the index of its input point.
        num_owned: Number of owned dof blocks.
        num_global: Number of input points (global).
    """

    input_index: npt.NDArray[np.int64]
    num_owned: int
    num_global: int

    @classmethod
    def from_space(cls, V: fem.FunctionSpace) -> NodeMap:
        """Build the map of a (possibly blocked) P1 space.

        Args:
            V: A Lagrange degree-1 space (scalar or blocked).

        Returns:
            The map.
        """
        msh = V.mesh
        element = V.element.basix_element
        if element.degree != 1 or element.discontinuous:
            raise ValueError("NodeMap needs a continuous P1 space")
        imap = V.dofmap.index_map
        n_local = imap.size_local + imap.num_ghosts
        gdofs = msh.geometry.dofmaps[0]
        cdofs = V.dofmap.list
        if gdofs.shape != cdofs.shape:
            raise ValueError("the space is not P1 on the mesh geometry")
        node_input = msh.geometry.input_global_indices
        idx = np.full(n_local, -1, dtype=np.int64)
        # both dofmaps list the cell's vertices in the reference order, so pair them column-wise
        idx[cdofs.ravel()] = node_input[gdofs.ravel()]
        if np.any(idx < 0):
            raise RuntimeError("a dof is not attached to any cell")
        num_global = msh.comm.allreduce(imap.size_local, op=MPI.SUM)
        return cls(input_index=idx, num_owned=imap.size_local, num_global=num_global)

    def particle_ids(
        self, ids: npt.ArrayLike | None, *, comm: MPI.Intracomm, root: int = 0
    ) -> npt.NDArray[np.int64]:
        """Particle id of every local dof block (owned then ghost).

        Args:
            ids: On ``root``, the ids of the cloud the mesh was built from (``cloud.ids``).
            comm: Communicator of the mesh.
            root: Rank holding ``ids``.

        Returns:
            Ids, one per local dof block.
        """
        buf = np.empty(self.num_global, dtype=np.int64)
        if comm.rank == root:
            buf[:] = np.asarray(ids, dtype=np.int64)
        comm.Bcast(buf, root=root)
        return buf[self.input_index]


def scatter_nodal(
    values: npt.ArrayLike | None, u: fem.Function, node_map: NodeMap, *, root: int = 0
) -> None:
    """Copy nodal values given by input point (on ``root``) into ``u``, exactly.

    Args:
        values: On ``root``, shape ``(num_global,)`` or ``(num_global, bs)`` with ``bs`` the block
            size of ``u``'s space; ignored elsewhere.
        u: Function on a P1 space whose mesh was built from those points.
        node_map: :meth:`NodeMap.from_space` of ``u``'s space.
        root: Rank holding the values.
    """
    comm = u.function_space.mesh.comm
    bs = u.function_space.dofmap.index_map_bs
    if comm.rank == root:
        buf = np.ascontiguousarray(values, dtype=u.x.array.dtype).reshape(node_map.num_global, bs)
    else:
        buf = np.empty((node_map.num_global, bs), dtype=u.x.array.dtype)
    comm.Bcast(buf, root=root)
    u.x.array[:] = buf[node_map.input_index].ravel()


def gather_nodal(u: fem.Function, node_map: NodeMap, *, root: int = 0) -> np.ndarray | None:
    """Collect the owned nodal values of ``u`` on ``root``, in input point order.

    Args:
        u: Function on a P1 space.
        node_map: :meth:`NodeMap.from_space` of its space.
        root: Receiving rank.

    Returns:
        On ``root`` an array ``(num_global, bs)`` (``(num_global,)`` if ``bs == 1``), else ``None``.
    """
    comm = u.function_space.mesh.comm
    bs = u.function_space.dofmap.index_map_bs
    n = node_map.num_owned
    own_idx = node_map.input_index[:n]
    own_val = u.x.array[: n * bs].reshape(n, bs)
    return _gather_rows(comm, own_idx, own_val, node_map.num_global, root=root, squeeze=bs == 1)


def gather_positions(msh: dmesh.Mesh, *, root: int = 0) -> np.ndarray | None:
    """Node coordinates ``(num_input_points, 2)`` of a mesh on ``root``, in input point order."""
    comm = msh.comm
    n = msh.geometry.index_map().size_local
    idx = np.asarray(msh.geometry.input_global_indices[:n], dtype=np.int64)
    num_global = comm.allreduce(n, op=MPI.SUM)
    gdim = msh.geometry.dim
    return _gather_rows(comm, idx, msh.geometry.x[:n, :gdim], num_global, root=root, squeeze=False)


def set_positions(msh: dmesh.Mesh, x: npt.ArrayLike | None, *, root: int = 0) -> None:
    """Move the mesh nodes to particle positions given by input point on ``root``.

    Args:
        msh: A mesh built by :func:`build_mesh`.
        x: On ``root``, positions ``(num_input_points, 2)``; ignored elsewhere.
        root: Rank holding the positions.
    """
    comm = msh.comm
    n = comm.allreduce(msh.geometry.index_map().size_local, op=MPI.SUM)
    buf = np.empty((n, 2), dtype=msh.geometry.x.dtype)
    if comm.rank == root:
        buf[:] = np.asarray(x).reshape(n, 2)
    comm.Bcast(buf, root=root)
    msh.geometry.x[:, :2] = buf[msh.geometry.input_global_indices]


def gather_cell_data(f: fem.Function, *, root: int = 0) -> np.ndarray | None:
    """Values of a DG0 function on ``root``, in input cell order (the ``cells`` of build_mesh)."""
    msh = f.function_space.mesh
    tdim = msh.topology.dim
    n = msh.topology.index_map(tdim).size_local
    bs = f.function_space.dofmap.index_map_bs
    dofs = f.function_space.dofmap.list[:n, 0]
    vals = f.x.array.reshape(-1, bs)[dofs]
    num_global = msh.comm.allreduce(n, op=MPI.SUM)
    idx = np.asarray(msh.topology.original_cell_index[:n], dtype=np.int64)
    return _gather_rows(msh.comm, idx, vals, num_global, root=root, squeeze=bs == 1)


def _gather_rows(
    comm: MPI.Intracomm,
    idx: npt.NDArray[np.int64],
    val: np.ndarray,
    num_global: int,
    *,
    root: int,
    squeeze: bool,
) -> np.ndarray | None:
    idx_all = comm.gather(np.ascontiguousarray(idx), root=root)
    val_all = comm.gather(np.ascontiguousarray(val), root=root)
    if comm.rank != root:
        return None
    out = np.empty((num_global, *val.shape[1:]), dtype=val.dtype)
    seen = np.zeros(num_global, dtype=bool)
    for i, v in zip(idx_all, val_all, strict=True):
        out[i] = v
        seen[i] = True
    if not np.all(seen):
        raise RuntimeError("some input points are owned by no rank")
    return out[:, 0] if squeeze and out.ndim == 2 else out


def gather_cells(domain: dmesh.Mesh) -> np.ndarray | None:
    """Cells as input point indices, in input cell order, on rank 0."""
    tdim = domain.topology.dim
    n = domain.topology.index_map(tdim).size_local
    nodes = domain.geometry.dofmaps[0][:n]
    cells = np.asarray(domain.geometry.input_global_indices, dtype=np.int64)[nodes]
    idx = np.asarray(domain.topology.original_cell_index[:n], dtype=np.int64)
    parts = domain.comm.gather((idx, cells), root=0)
    if domain.comm.rank != 0:
        return None
    out = np.empty((sum(len(i) for i, _ in parts), 3), dtype=np.int64)
    for i, c in parts:
        out[i] = c
    return out
