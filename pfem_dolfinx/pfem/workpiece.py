"""The workpiece's remesh cycle: particles from the converged mesh, a new mesh, every field on it.

:func:`remesh_workpiece` turns the converged mesh into particles, remeshes them on rank 0
(:func:`pfem_dolfinx.pfem.remesh.remesh`), builds the new mesh and carries every field over:

- nodal p, T and the velocity of the last step by particle id (exact; inserted particles
  interpolate);
- cell variables (the DG0 block of :mod:`pfem_dolfinx.pfem.cell_layout`) with
  :func:`pfem_dolfinx.pfem.transfer.transfer_cell_data` (unchanged cells bit for bit);
- the nodal temperature is rescaled so that the stored heat ∫ ρc (T − T₀) dA is conserved
  (:func:`conserve_heat`).
"""

from __future__ import annotations

import gc
import logging
import math
from collections.abc import Callable

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import numpy as np
from dolfinx import fem
from dolfinx import mesh as dmesh

from pfem_dolfinx.fe.parallel import build_mesh, gather_cell_data, gather_nodal, gather_positions
from pfem_dolfinx.fe.timing import Timers
from pfem_dolfinx.materials import MaterialState
from pfem_dolfinx.pfem.geometry import boundary_edges, segment_crossings, signed_areas
from pfem_dolfinx.pfem.mesh_context import MeshContext
from pfem_dolfinx.pfem.particles import ParticleCloud
from pfem_dolfinx.pfem.remesh import RemeshParameters, RemeshResult, RemeshStats, remesh
from pfem_dolfinx.pfem.state import RunState
from pfem_dolfinx.pfem.transfer import transfer_cell_data

__all__ = [
    "boundary_folds",
    "conserve_heat",
    "graded_polygon_cloud",
    "initial_cloud",
    "remesh_workpiece",
]

log = logging.getLogger("pfem_dolfinx")

_GC_EVERY = 25  # remeshes between full garbage collections (bounded communicator use)

#: ``(domain, state, p_nodal, T_nodal) -> MeshContext``: the context of a new mesh, with the
#: nodal fields in particle order on rank 0 (None elsewhere).
NewMesh = Callable[[dmesh.Mesh, MaterialState, np.ndarray | None, np.ndarray | None], MeshContext]


def initial_cloud(width: float, height: float, size: float) -> tuple[ParticleCloud, np.ndarray]:
    """Particles on a structured grid of [0, width] x [0, height], and its triangles.

    Returns:
        The cloud (boundary segments counter-clockwise) and CCW triangles (indices).
    """
    nx = max(2, math.ceil(width / size))
    ny = max(2, math.ceil(height / size))
    X, Y = np.meshgrid(np.linspace(0.0, width, nx + 1), np.linspace(0.0, height, ny + 1))
    x = np.column_stack([X.ravel(), Y.ravel()])
    idx = np.arange(x.shape[0]).reshape(ny + 1, nx + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    cells = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    loop = np.concatenate([idx[0, :], idx[1:, -1], idx[-1, -2::-1], idx[-2:0:-1, 0]])
    boundary = np.column_stack([loop, np.roll(loop, -1)])
    return ParticleCloud.from_arrays(x, boundary=boundary), cells


def graded_polygon_cloud(
    corners: list[tuple[float, float]], size: Callable[[np.ndarray], np.ndarray]
) -> tuple[ParticleCloud, np.ndarray]:
    """Particles of a polygon on a gmsh mesh graded by ``size`` (points (1, 2) -> spacing).

    Args:
        corners: The polygon's corners, counter-clockwise (a corner is always a particle).
        size: Target spacing at a point.

    Returns:
        The cloud (boundary segments counter-clockwise) and its CCW triangles (indices).
    """
    import gmsh

    gmsh.initialize(interruptible=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("workpiece")
        pts = [gmsh.model.geo.addPoint(x, y, 0.0) for x, y in corners]
        lines = [gmsh.model.geo.addLine(pts[i], pts[(i + 1) % len(pts)]) for i in range(len(pts))]
        gmsh.model.geo.addPlaneSurface([gmsh.model.geo.addCurveLoop(lines)])
        gmsh.model.geo.synchronize()
        for name in ("MeshSizeExtendFromBoundary", "MeshSizeFromPoints", "MeshSizeFromCurvature"):
            gmsh.option.setNumber(f"Mesh.{name}", 0)
        gmsh.option.setNumber("Mesh.Algorithm", 6)

        def callback(dim, tag, x, y, z, lc):  # noqa: ARG001  (gmsh's callback signature)
            return float(size(np.array([[x, y]]))[0])

        gmsh.model.mesh.setSizeCallback(callback)
        gmsh.model.mesh.generate(2)
        tags, coords, _ = gmsh.model.mesh.getNodes()
        _, _, elem_nodes = gmsh.model.mesh.getElements(2)
    finally:
        gmsh.finalize()
    index = np.full(int(tags.max()) + 1, -1, dtype=np.int64)
    index[tags.astype(np.int64)] = np.arange(tags.size)
    tri = index[np.asarray(elem_nodes[0], dtype=np.int64)].reshape(-1, 3)
    used = np.unique(tri)
    renumber = np.full(tags.size, -1, dtype=np.int64)
    renumber[used] = np.arange(used.size)
    x = coords.reshape(-1, 3)[used, :2].copy()
    cells = renumber[tri]
    flip = signed_areas(x, cells) < 0
    cells[flip] = cells[flip][:, [0, 2, 1]]
    return ParticleCloud.from_arrays(x, boundary=boundary_edges(cells)), cells


def _lumped_weights(x: np.ndarray, cells: np.ndarray) -> np.ndarray:
    """∫ φ_i dA of each P1 node (a third of each incident cell's area)."""
    w = np.zeros(x.shape[0])
    np.add.at(w, cells.ravel(), np.repeat(signed_areas(x, cells) / 3.0, 3))
    return w


def conserve_heat(
    old: ParticleCloud, old_cells: np.ndarray, result: RemeshResult, T0: float
) -> None:
    """Make the nodal temperature transfer of a remesh conserve the heat ∫ ρc (T − T₀) dA.

    Copying T by particle is exact where nothing changed, but inserting, removing and smoothing
    particles and reconnecting them changes the P1 integral where T has gradients. The rise
    above the coldest old temperature is rescaled by the factor that restores the integral
    (shape and ordering of T kept, nothing pushed below the coldest value); a uniform shift is
    the fallback when there is no rise yet.

    The conserved integral is the heat above the reference temperature T₀, not ∫ T dA: a remesh
    changes the area by a little (≈ 1e-7 of it per remesh, from the boundary), and conserving
    ∫ T dA turned the reference enthalpy ρc T₀ ΔA of that area into heat in the rest of the
    body: +2–3 % of the heat generated over a cut at T₀ = 293 K (the energy ledger's residual
    before; docs/thermal.md).
    """
    new = result.cloud
    T = new.fields["T"]
    t_ref = float(np.min(old.fields["T"]))
    before = float(_lumped_weights(old.x, old_cells) @ (old.fields["T"] - T0))
    w = _lumped_weights(new.x, result.cells)
    rise = float(w @ (T - t_ref))
    target = before - (t_ref - T0) * float(w.sum())  # ∫ (T − t_ref) dA that gives `before`
    if rise > 1e-12 * float(w.sum()) * max(abs(t_ref), 1.0) and target >= 0.0:
        T[:] = t_ref + (T - t_ref) * (target / rise)
    else:
        T += (target - rise) / float(w.sum())


def boundary_folds(mesh: MeshContext, cloud: ParticleCloud | None) -> bool:
    """True when the boundary at the end of the step crosses itself (the next remesh could not
    recover it): the step is then retried with a smaller Δt. ``cloud`` (rank 0) gives the
    boundary segments of the mesh."""
    mesh.du.x.array[:] = mesh.node_increment().ravel()
    x = gather_positions(mesh.domain)
    du = gather_nodal(mesh.du, mesh.node_map_v)
    crossings = 0
    if mesh.domain.comm.rank == 0:
        crossings = segment_crossings(x + du, cloud.boundary_index())
    return bool(mesh.domain.comm.bcast(crossings, root=0))


def _project_boundary(result: RemeshResult, project: Callable[[np.ndarray], np.ndarray]) -> None:
    """Move the new boundary particles with ``project``, except where that would invert (or
    flatten below a tenth of its area) a cell: those particles keep their positions."""
    x = result.cloud.x
    b = np.flatnonzero(result.cloud.boundary_mask())
    moved = project(x[b])
    change = np.any(moved != x[b], axis=1)
    b, moved = b[change], moved[change]
    if b.size == 0:
        return
    before = signed_areas(x, result.cells)
    old = x[b].copy()
    x[b] = moved
    for _ in range(10):
        bad = signed_areas(x, result.cells) < 0.1 * before
        if not np.any(bad):
            return
        undo = np.isin(b, result.cells[bad].ravel())
        x[b[undo]] = old[undo]
    x[b] = old  # could not find a valid subset: keep the remeshed positions


def remesh_workpiece(
    run: RunState,
    params: RemeshParameters,
    new_mesh: NewMesh,
    *,
    timers: Timers,
    protect: Callable[[np.ndarray, np.ndarray], np.ndarray],
    base_size: Callable[[np.ndarray], np.ndarray] | None = None,
    project: Callable[[np.ndarray], np.ndarray] | None = None,
    insert_ok: Callable[[np.ndarray], np.ndarray] | None = None,
    split_at: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> RemeshStats | None:
    """Particles from the converged mesh, remesh on rank 0, new mesh and transferred fields.

    Args:
        run: The run state; its ``mesh``, ``cloud`` and ``cells`` are replaced and its counters
            and ledger (the stored-heat jump of the remesh) updated.
        params: Remeshing parameters.
        new_mesh: Builds the context of the new mesh.
        timers: The run's timers (the rank-0 remesh is timed as ``remesh_rank0``).
        protect: ``(positions (n, 2), on the boundary (n,)) -> bool (n,)``: particles that
            must not be removed or smoothed (on a platen, in contact with the tool), evaluated
            on rank 0.
        base_size: ``cell centroids (m, 2) -> target size (m,)`` where the plastic power does
            not ask for less (a graded mesh); ``None``: ``params.h0`` everywhere.
        project: ``boundary positions (n, 2) -> positions``: moves new boundary particles
            out of a rigid tool (a particle inserted on a boundary chord between two nodes on
            a convex tool's surface lies inside it, by the sagitta); applied on rank 0 before
            the new mesh is built.
        insert_ok: ``edge midpoints (n, 2) -> bool (n,)``: where a particle may be inserted
            (a chord across an edge sharper than the spacing has its midpoint so deep in the
            tool that no projection can bring it out without flattening its cells); ``None``:
            everywhere.
        split_at: ``boundary chords (a, b) -> points``: where a rigid tool reaches across a
            boundary segment, the point of the tool at which to split it (NaN rows: none;
            :func:`~pfem_dolfinx.pfem.remesh.remesh`); ``None``: no such split.

    Returns:
        The remesh statistics on rank 0, None elsewhere.
    """
    old = run.mesh
    comm = old.domain.comm
    root = comm.rank == 0
    T0 = old.settings.T0_K
    x = gather_positions(old.domain)
    p = gather_nodal(old.step.p_n, old.node_map_p)
    T = gather_nodal(old.heat.T_n, old.node_map_T) if old.heat is not None else None
    has_v = old.velocity is not None
    v = gather_nodal(old.du, old.node_map_v) if has_v else None  # holds the velocity
    layout = old.layout
    cell_data = old.fill_cell_data()
    rows = gather_cell_data(cell_data)
    H_old = old.stored_heat() if old.heat is not None else 0.0
    parent = None
    stats = None
    if root:
        cloud = run.cloud
        cloud.x = np.ascontiguousarray(x)
        cloud.fields = {"p": np.asarray(p)}
        if v is not None:
            cloud.fields["v"] = np.asarray(v)
        if T is not None:
            cloud.fields["T"] = np.asarray(T)
        cloud.protected = cloud.ids[protect(cloud.x, cloud.boundary_mask())]
        base = None
        if base_size is not None:
            base = base_size(cloud.x[run.cells].mean(axis=1))
        with timers("remesh_rank0"):
            result = remesh(
                cloud,
                run.cells,
                params=params,
                indicator=rows[:, layout.column["plastic_power"]],
                base_size=base,
                insert_ok=insert_ok,
                split_at=split_at,
            )
        if project is not None:
            _project_boundary(result, project)
        if T is not None:
            conserve_heat(cloud, run.cells, result, T0)
        run.cloud, run.cells, parent = result.cloud, result.cells, result.parent
        run.counters.area_change_rel += result.stats.area_change_rel
        stats = result.stats
    domain = build_mesh(comm, run.cloud.x if root else None, run.cells)
    new_data = fem.Function(fem.functionspace(domain, ("DG", 0, (layout.width,))))
    tstats = transfer_cell_data(cell_data, new_data, parent=parent)
    n_cells = domain.topology.index_map(domain.topology.dim).size_local
    dofs = new_data.function_space.dofmap.list[:n_cells, 0]
    state = layout.unpack(new_data.x.array.reshape(-1, layout.width)[dofs])
    new_cloud = run.cloud if root else None
    old_heat = old.heat is not None
    run.mesh = None
    old.destroy()  # collectively, here: not whenever each rank's garbage collector gets to it
    del old, cell_data
    if run.counters.remeshes % _GC_EVERY == 0:
        gc.collect()  # frees cycles holding old meshes' communicators; a full pass costs ~0.1 s
    run.mesh = new_mesh(
        domain,
        state,
        new_cloud.fields["p"] if root else None,
        (new_cloud.fields["T"] if root else None) if old_heat else None,
    )
    if has_v:
        run.mesh.set_velocity(new_cloud.fields["v"] if root else None)
    if old_heat:
        jump = run.mesh.stored_heat() - H_old
        run.ledger.remesh_heat_J_per_m.append(jump)
        log.debug("remesh: stored heat changed by %+.4g J/m (of %.4g J/m)", jump, H_old)
    run.counters.remeshes += 1
    run.counters.min_cell_area_m2 = min(
        run.counters.min_cell_area_m2, run.mesh.step.min_cell_area()
    )
    run.counters.area_change_rel = comm.bcast(run.counters.area_change_rel, root=0)
    log.debug("transfer: %s", tstats)
    return stats
