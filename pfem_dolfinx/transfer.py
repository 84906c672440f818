"""The new dolfinx mesh at each remesh, and the transfer of fields onto it (SPEC §7, steps 1, 5, 6).

* :func:`build_mesh` builds the mesh from ``(points, cells)`` given on rank 0 (other ranks pass
  empty arrays) and lets dolfinx partition and distribute it.
* :class:`NodeMap` maps the P1 dofs of a space to the input point order (``input_global_indices``
  of the geometry, paired to the dofmap cell by cell, never assuming that dofs and geometry nodes
  share a numbering). Input point ``i`` is particle ``i`` of the cloud the mesh was built from, so
  :func:`scatter_nodal` / :func:`gather_nodal` copy nodal fields **exactly by particle**.
* :func:`transfer_cell_data` projects cell (DG0) internal variables with
  ``fem.create_interpolation_data`` / ``Function.interpolate_nonmatching``: each new cell takes the
  value of the old cell containing its centroid, so an unchanged cell keeps its value bit for bit.
  Centroids outside the old mesh (dolfinx would return 0 there) take the value of the nearest old
  cell, found by an explicit search over all ranks, and are counted. The point search runs on the
  two geometries scaled by a power of two (:func:`_unit_scaled`): dolfinx 0.11 accepts a point
  within an *absolute* distance of about 1e-8 of a cell as inside it (FEniCS/dolfinx#4450), which
  at metre coordinates and micrometre cells is a fraction 1e-3 of a cell, so a centroid near an old
  edge could take the neighbour's value, and on 2 ranks a different neighbour than in serial.
* :func:`compile_forms` / :func:`forms_on_mesh`: forms compiled once (``fem.compile_form``) and
  instantiated on each new mesh (``fem.create_form``): no JIT per remesh.
* :func:`communicator_probe` and :func:`resident_memory_bytes`: leak checks for long runs.

Lifetime: nothing here caches a mesh, a space or a function. The caller holds the per-mesh objects
in one context that it drops at the next remesh; then ``gc.collect()`` frees their communicators
(each ``IndexMap`` / scatterer holds MPI communicators, and MPICH allows about 2000).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import resource
from collections.abc import Iterator, Mapping, Sequence

import basix.ufl
import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)
import numpy as np
import numpy.typing as npt
import ufl
from dolfinx import fem, geometry
from dolfinx import mesh as dmesh
from mpi4py import MPI

__all__ = [
    "CellTransferStats",
    "NodeMap",
    "build_mesh",
    "communicator_probe",
    "compile_forms",
    "forms_on_mesh",
    "gather_cell_data",
    "gather_nodal",
    "gather_positions",
    "reference_domain",
    "resident_memory_bytes",
    "scatter_nodal",
    "set_positions",
    "transfer_cell_data",
]


def reference_domain(*, gdim: int = 2) -> ufl.Mesh:
    """The UFL domain of every mesh of the run (affine triangles), used to write forms once."""
    return ufl.Mesh(basix.ufl.element("Lagrange", "triangle", 1, shape=(gdim,)))


def build_mesh(
    comm: MPI.Intracomm,
    points: npt.ArrayLike,
    cells: npt.ArrayLike,
    *,
    domain: ufl.Mesh | None = None,
) -> dmesh.Mesh:
    """Build a distributed triangle mesh from data held on rank 0.

    Args:
        comm: Communicator of the mesh.
        points: Node coordinates ``(n, 2)`` on rank 0, an empty ``(0, 2)`` array elsewhere.
        cells: Counter-clockwise triangles ``(m, 3)`` indexing ``points`` on rank 0, empty
            elsewhere.
        domain: UFL domain to attach (default: a new :func:`reference_domain`).

    Returns:
        The mesh, partitioned by dolfinx (no ghost cells).
    """
    x = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    c = np.asarray(cells, dtype=np.int64).reshape(-1, 3)
    if comm.rank != 0 and (x.shape[0] or c.shape[0]):
        raise ValueError("only rank 0 may pass points and cells")
    partitioner = dmesh.create_cell_partitioner(dmesh.GhostMode.none, 2) if comm.size > 1 else None
    return dmesh.create_mesh(comm, c, domain or reference_domain(), x, partitioner)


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


@dataclasses.dataclass(frozen=True)
class CellTransferStats:
    """Counts of one cell-data transfer (global over ranks).

    Attributes:
        n_cells: Cells of the new mesh.
        n_carried: Cells copied from an unchanged parent cell (bit for bit).
        n_interpolated: Cells filled by non-matching interpolation.
        n_outside: Interpolated cells whose centroid lies outside the old mesh (filled from the
            nearest old cell).
        max_outside_distance: Largest distance from such a centroid to the old mesh.
    """

    n_cells: int
    n_carried: int
    n_interpolated: int
    n_outside: int
    max_outside_distance: float


def transfer_cell_data(
    f_old: fem.Function | Sequence[fem.Function],
    f_new: fem.Function | Sequence[fem.Function],
    *,
    parent: npt.ArrayLike | None = None,
    padding: float = 1e-12,
    root: int = 0,
) -> CellTransferStats:
    """Project DG0 cell variables from an old mesh to a new one.

    A new cell with an unchanged parent (``parent >= 0``, see
    :attr:`pfem_dolfinx.remesh.RemeshResult.parent`) takes its parent's value, copied. Every other
    cell takes the value of the old function at its centroid (the DG0 interpolation point) through
    ``fem.create_interpolation_data`` / ``Function.interpolate_nonmatching``; centroids outside the
    old mesh take the value of the nearest old cell. One interpolation-data object serves every
    function pair (all old functions on one mesh, all new ones on another; block sizes may differ
    between pairs but not within one).

    Args:
        f_old: DG0 function(s) on the old mesh.
        f_new: DG0 function(s) on the new mesh, overwritten.
        parent: On ``root``: per new input cell, the old input cell it copies, or -1; ``None``
            (on every rank) to interpolate every cell.
        padding: Bounding-box padding of the point search (absolute, in metres).
        root: Rank holding ``parent`` (the rank that built the meshes).

    Returns:
        The counts of the transfer.
    """
    olds = [f_old] if isinstance(f_old, fem.Function) else list(f_old)
    news = [f_new] if isinstance(f_new, fem.Function) else list(f_new)
    if len(olds) != len(news):
        raise ValueError("as many old as new functions are needed")
    V_new = news[0].function_space
    msh_new = V_new.mesh
    comm = msh_new.comm
    tdim = msh_new.topology.dim
    n_new = msh_new.topology.index_map(tdim).size_local
    n_global = comm.allreduce(n_new, op=MPI.SUM)
    have_parent = comm.bcast(parent is not None if comm.rank == root else None, root=root)
    if have_parent:
        par = np.empty(n_global, dtype=np.int64)
        if comm.rank == root:
            par[:] = np.asarray(parent, dtype=np.int64)
        comm.Bcast(par, root=root)
        oci = np.asarray(msh_new.topology.original_cell_index[:n_new], dtype=np.int64)
        local_parent = par[oci]
        carried = np.flatnonzero(local_parent >= 0).astype(np.int32)
        for fo, fn in zip(olds, news, strict=True):
            old_vals = gather_cell_data(fo, root=root)
            bs = fn.function_space.dofmap.index_map_bs
            buf = np.empty((n_global, bs), dtype=fn.x.array.dtype)
            if comm.rank == root:
                p = np.maximum(par, 0)
                buf[:] = np.asarray(old_vals).reshape(-1, bs)[p]
            comm.Bcast(buf, root=root)
            dofs = fn.function_space.dofmap.list[carried, 0]
            fn.x.array.reshape(-1, bs)[dofs] = buf[oci[carried]]
        cells = np.flatnonzero(local_parent < 0).astype(np.int32)
    else:
        carried = np.zeros(0, np.int32)
        cells = np.arange(n_new, dtype=np.int32)
    n_interp = comm.allreduce(cells.size, op=MPI.SUM)
    n_out_global = 0
    max_dist = 0.0
    if n_interp:
        msh_old = olds[0].function_space.mesh
        with _unit_scaled((msh_old, msh_new)) as scale:
            data = fem.create_interpolation_data(
                V_new, olds[0].function_space, cells, padding=padding * scale
            )
        for fo, fn in zip(olds, news, strict=True):
            fn.interpolate_nonmatching(fo, cells, data)
        # the DG0 interpolation point of a cell is its centroid, sent in the order of `cells`
        outside = cells[np.asarray(data.src_owner) < 0]
        del data
        n_out_global = comm.allreduce(outside.size, op=MPI.SUM)
        if n_out_global:
            max_dist = _fill_from_nearest(olds, news, outside)
    for fn in news:
        fn.x.scatter_forward()
    return CellTransferStats(
        n_cells=n_global,
        n_carried=comm.allreduce(carried.size, op=MPI.SUM),
        n_interpolated=n_interp,
        n_outside=n_out_global,
        max_outside_distance=max_dist,
    )


@contextlib.contextmanager
def _unit_scaled(meshes: Sequence[dmesh.Mesh]) -> Iterator[float]:
    """Scale the geometries of ``meshes`` in place so that their shortest cell edge is in [1, 2).

    The factor is a power of two, so the scaling and its undoing are exact: the coordinates are
    bit for bit the same afterwards. Yields the factor.
    """
    h = math.inf
    for msh in meshes:
        tdim = msh.topology.dim
        n = msh.topology.index_map(tdim).size_local
        X = msh.geometry.x[msh.geometry.dofmaps[0][:n]]
        if n:
            e = np.linalg.norm(X - np.roll(X, 1, axis=1), axis=2)
            h = min(h, float(e.min()))
    h = meshes[0].comm.allreduce(h, op=MPI.MIN)
    scale = 2.0 ** (-math.floor(math.log2(h))) if 0.0 < h < math.inf else 1.0
    for msh in meshes:
        msh.geometry.x[:] *= scale
    try:
        yield scale
    finally:
        for msh in meshes:
            msh.geometry.x[:] /= scale


def _fill_from_nearest(
    olds: list[fem.Function], news: list[fem.Function], outside: npt.NDArray[np.int32]
) -> float:
    """Give new cells whose centroid is outside the old mesh the value of the nearest old cell."""
    msh_new = news[0].function_space.mesh
    msh_old = olds[0].function_space.mesh
    comm = msh_new.comm
    tdim = msh_new.topology.dim
    pts_local = dmesh.compute_midpoints(msh_new, tdim, outside)
    pts_all = comm.allgather(pts_local)
    pts = np.concatenate(pts_all) if pts_all else np.zeros((0, 3))
    n_old = msh_old.topology.index_map(tdim).size_local
    if n_old:
        old_cells = np.arange(n_old, dtype=np.int32)
        tree = geometry.bb_tree(msh_old, tdim, entities=old_cells)
        mid_tree = geometry.create_midpoint_tree(msh_old, tdim, old_cells)
        closest = geometry.compute_closest_entity(tree, mid_tree, msh_old, pts)
        dist2 = geometry.squared_distance(msh_old, tdim, closest, pts)
    else:
        closest = np.zeros(pts.shape[0], np.int32)
        dist2 = np.full(pts.shape[0], np.inf)
    all_d2 = np.asarray(comm.allgather(dist2))  # (ranks, n_points)
    winner = np.argmin(all_d2, axis=0)
    counts = [p.shape[0] for p in pts_all]
    start = int(np.sum(counts[: comm.rank]))
    mine = slice(start, start + counts[comm.rank])
    for fo, fn in zip(olds, news, strict=True):
        bs_o = fo.function_space.dofmap.index_map_bs
        dof_old = fo.function_space.dofmap.list[closest, 0]
        vals = fo.x.array.reshape(-1, bs_o)[dof_old]
        vals = np.where((winner == comm.rank)[:, None], vals, 0.0)
        # exactly one rank contributes a nonzero row per point: a sum is the selection
        total = np.zeros_like(vals)
        comm.Allreduce(np.ascontiguousarray(vals), total, op=MPI.SUM)
        bs_n = fn.function_space.dofmap.index_map_bs
        dof_new = fn.function_space.dofmap.list[outside, 0]
        fn.x.array.reshape(-1, bs_n)[dof_new] = total[mine]
    return float(np.sqrt(np.max(np.min(all_d2, axis=0)))) if pts.shape[0] else 0.0


# --------------------------------------------------------------------------------------------
# compiled forms, reused across meshes
# --------------------------------------------------------------------------------------------


def compile_forms(
    comm: MPI.Intracomm, forms: Mapping[str, ufl.Form], *, jit_options: dict | None = None
) -> dict[str, fem.CompiledForm]:
    """JIT-compile UFL forms once for the whole run.

    The forms are written on :func:`reference_domain` with symbolic spaces
    (``ufl.FunctionSpace(domain, element)``), coefficients and constants, independent of any mesh.

    Args:
        comm: Communicator (compilation happens on rank 0, the others wait).
        forms: UFL forms by name.
        jit_options: Passed to ``fem.compile_form``.

    Returns:
        Compiled forms by name.
    """
    return {k: fem.compile_form(comm, f, jit_options=jit_options) for k, f in forms.items()}


def forms_on_mesh(
    compiled: fem.CompiledForm,
    msh: dmesh.Mesh,
    *,
    spaces: Sequence[fem.FunctionSpace] = (),
    coefficients: Mapping[ufl.Coefficient, fem.Function] | None = None,
    constants: Mapping[ufl.Constant, fem.Constant] | None = None,
) -> fem.Form:
    """Instantiate a compiled form on a mesh (no JIT).

    Args:
        compiled: From :func:`compile_forms`.
        msh: The mesh to integrate over.
        spaces: Spaces of the arguments, in the order of the form's arguments.
        coefficients: Symbolic coefficient of the compiled form -> function on ``msh``.
        constants: Symbolic constant of the compiled form -> constant on ``msh``.

    Returns:
        The dolfinx form.
    """
    return fem.create_form(
        compiled,
        list(spaces),
        msh,
        {},
        dict(coefficients or {}),
        dict(constants or {}),
    )


# --------------------------------------------------------------------------------------------
# leak checks
# --------------------------------------------------------------------------------------------


def communicator_probe(comm: MPI.Comm = MPI.COMM_WORLD) -> int:
    """Slot number that a freshly duplicated communicator gets (it is freed again).

    MPI hands out communicator handles from a pool, lowest free slot first; while communicators
    leak, the pool grows and so does this number. A run whose probe stays bounded leaks none (an
    exact count of live communicators is not available through MPI). For MPICH the handle is
    decoded (kind bits 31-30; direct handles: index in bits 25-0; indirect handles: block in bits
    25-12, index in bits 11-0), other MPI libraries return the Fortran handle, already a slot.

    Args:
        comm: Communicator to duplicate.

    Returns:
        The slot number (direct MPICH slots first, then ``2**26 + 4096 · block + index``).
    """
    dup = comm.Dup()
    try:
        h = int(dup.py2f()) & 0xFFFFFFFF
    finally:
        dup.Free()
    if not _IS_MPICH:
        return h
    kind = h >> 30
    if kind == 2:  # direct
        return h & 0x03FFFFFF
    if kind == 3:  # indirect
        return 2**26 + ((h >> 12) & 0x3FFF) * 4096 + (h & 0xFFF)
    return h


_IS_MPICH = "MPICH" in MPI.Get_library_version()


def resident_memory_bytes() -> int:
    """Current resident set size of this process in bytes (Linux ``/proc``, else peak RSS)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * resource.getpagesize()
    except OSError:
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
