"""Remeshing of the particle cloud (docs/model.md §7, steps 2-4): refine, reconnect, check quality.

The pipeline, in the order of Kratos' DelaunayMeshingApplication (refine -> reconnect -> quality):

1. **size metric**: a target size ``h`` per cell that equidistributes an indicator ``w`` (plastic
   power per volume): ``w h² = w_ref h0²`` where ``w > w_ref``, ``h = h0`` elsewhere, and
   ``h >= h_min``;
2. **removal** of crowding particles: a particle whose neighbour is closer than
   ``remove_factor · h`` goes (interior first; a boundary particle only if it is not protected,
   its two boundary neighbours stay, and the area it takes away, the triangle it forms with its
   neighbours, fits in the boundary area budget);
3. **insertion** at the midpoints of the edges of the old mesh longer than ``insert_factor · h``;
   boundary segments are split, so the boundary polygon, hence the area, is unchanged; nodal
   fields of the new particles are the P1 interpolant of the old mesh (the mean of the two ends);
4. **reconnection**: a constrained Delaunay triangulation (Shewchuk's Triangle, ``p`` switch) with
   the previous boundary segments (mode ``"cdt"``, the paper's choice and the default), or a
   Delaunay triangulation pruned by an α criterion relative to the local spacing (mode
   ``"alpha"``), after which the boundary is re-extracted from the mesh;
5. **smoothing**: Laplacian smoothing of interior, unprotected nodes of poor cells, a move being
   kept only if no incident cell gets worse; fields of moved particles are interpolated (P1) from
   the old mesh at their new position;
6. **rejection of slivers and inverted cells**: the particle that makes a sliver (the vertex
   opposite its longest edge) is removed and the cloud reconnected, instead of deleting the cell,
   so that no hole opens and the area is kept (an interior particle even when protected);
7. **statistics**: :class:`RemeshStats`, logged at INFO level.
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Callable

import numpy as np
import numpy.typing as npt
import triangle

from pfem_dolfinx.pfem.geometry import (
    boundary_edges,
    ccw_cells,
    cell_quality,
    match_cells,
    polygon_area,
    segment_crossings,
    signed_areas,
    unique_edges,
)
from pfem_dolfinx.pfem.particles import ParticleCloud
from pfem_dolfinx.pfem.remesh_steps import (
    BoundaryRemover,
    RemeshError,
    RemeshParameters,
    closing_notches,
    drop_orphans,
    insertion,
    interpolate_fields,
    reconnect,
    segment_index,
    select_crowded,
    sliver_victims,
    smooth,
    split_crossed,
)

__all__ = [
    "RemeshError",
    "RemeshParameters",
    "RemeshResult",
    "RemeshStats",
    "mesh_polygon",
    "nodal_target_size",
    "remesh",
    "target_size",
]

logger = logging.getLogger(__name__)

_SQRT3 = float(np.sqrt(3.0))


@dataclasses.dataclass(frozen=True)
class RemeshStats:
    """Quality and conservation figures of one remesh.

    Attributes:
        mode: Reconnection mode.
        n_particles: Particles after remeshing.
        n_cells: Cells after remeshing.
        n_inserted: Particles inserted.
        n_removed: Particles removed (crowding, slivers and orphans).
        n_removed_boundary: Boundary particles among the removed.
        n_orphans: Particles left in no cell (removed; α-shape mode, or escaped particles).
        n_smoothed: Particles moved by smoothing.
        n_slivers_removed: Slivers resolved by removing a particle.
        n_slivers_left: Slivers left (no admissible particle to remove).
        n_chords_split: Boundary segments split where an obstacle reached across them.
        min_angle_deg: Smallest angle of the new mesh.
        max_aspect: Largest aspect ratio ``√3 l_max² / (4 A)`` (1 for equilateral).
        min_quality: Smallest quality ``4√3 A / Σ l²`` (1 for equilateral).
        mean_quality: Mean quality.
        area_before: Area of the old mesh at the current positions.
        area_after: Area of the new mesh.
        area_change_rel: ``(area_after - area_before) / area_before``.
        wall_time_s: Time spent in :func:`remesh`.
    """

    mode: str
    n_particles: int
    n_cells: int
    n_inserted: int
    n_removed: int
    n_removed_boundary: int
    n_orphans: int
    n_smoothed: int
    n_slivers_removed: int
    n_slivers_left: int
    n_chords_split: int
    min_angle_deg: float
    max_aspect: float
    min_quality: float
    mean_quality: float
    area_before: float
    area_after: float
    area_change_rel: float
    wall_time_s: float


@dataclasses.dataclass
class RemeshResult:
    """Output of :func:`remesh`.

    Attributes:
        cloud: The new particle cloud (a new object; the input cloud is not modified).
        cells: Triangles as indices into the arrays of ``cloud``, counter-clockwise, int64.
        stats: Quality and conservation figures.
        inserted: Ids of the inserted particles.
        removed: Ids of the removed particles.
        moved: Ids of the particles moved by smoothing.
        parent: For each new cell, the index of the old cell with the same vertices at the same
            positions (the cell did not change), else -1. All -1 without an old mesh.
    """

    cloud: ParticleCloud
    cells: npt.NDArray[np.int64]
    stats: RemeshStats
    inserted: npt.NDArray[np.int64]
    removed: npt.NDArray[np.int64]
    moved: npt.NDArray[np.int64]
    parent: npt.NDArray[np.int64]


# --------------------------------------------------------------------------------------------
# geometry of triangles
# --------------------------------------------------------------------------------------------


def mesh_polygon(
    vertices: npt.ArrayLike, *, h: float, fields: dict[str, tuple[int, ...]] | None = None
) -> tuple[ParticleCloud, npt.NDArray[np.int64]]:
    """Quality mesh of a simple polygon as an initial particle cloud.

    Args:
        vertices: Polygon corners in counter-clockwise order, shape ``(k, 2)``.
        h: Target edge length.
        fields: Nodal fields to create (zero), by name -> trailing shape.

    Returns:
        ``(cloud, cells)``: the cloud (boundary segments oriented counter-clockwise) and its cells.
    """
    v = np.asarray(vertices, dtype=np.float64)
    seg = np.stack([np.arange(len(v)), np.roll(np.arange(len(v)), -1)], axis=1)
    # Triangle reads switches letter by letter: the area must not be written with an exponent
    max_area = np.format_float_positional(_SQRT3 / 4.0 * h * h, trim="-")
    out = triangle.triangulate({"vertices": v, "segments": seg}, f"pq30a{max_area}")
    x = np.asarray(out["vertices"], dtype=np.float64)
    cells = ccw_cells(x, np.asarray(out["triangles"], dtype=np.int64))
    n = x.shape[0]
    flds = {k: np.zeros((n, *shape)) for k, shape in (fields or {}).items()}
    cloud = ParticleCloud.from_arrays(x, fields=flds, boundary=boundary_edges(cells))
    return cloud, cells


# --------------------------------------------------------------------------------------------
# size metric
# --------------------------------------------------------------------------------------------


def target_size(
    area: npt.NDArray[np.float64],
    indicator: npt.NDArray[np.float64] | None,
    *,
    h0: float,
    h_min: float,
    indicator_ref: float | None = None,
    base: npt.NDArray[np.float64] | None = None,
) -> npt.NDArray[np.float64]:
    """Target size per cell by equidistribution of the indicator (``w h² = w_ref h0²``).

    Args:
        area: Cell areas.
        indicator: Indicator per cell (plastic power per volume, >= 0), or ``None`` (uniform).
        h0: Size where ``w <= w_ref``.
        h_min: Lower bound of the size.
        indicator_ref: ``w_ref``; ``None`` for the area-weighted mean of ``w``.
        base: Largest size per cell (a graded mesh, e.g. finer near a tool tip); the result is
            ``min(base, h0 / sqrt(w / w_ref))``, still ``>= h_min``. ``None``: ``h0``.

    Returns:
        Target size per cell.
    """
    h = np.full(area.shape[0], h0) if base is None else np.minimum(np.asarray(base, float), h0)
    if indicator is None:
        return np.maximum(h, h_min)
    w = np.maximum(np.asarray(indicator, dtype=np.float64), 0.0)
    w_ref = (
        float(np.sum(w * np.abs(area)) / np.sum(np.abs(area)))
        if indicator_ref is None
        else indicator_ref
    )
    if w_ref <= 0.0:
        return np.maximum(h, h_min)
    ratio = np.maximum(w / w_ref, 1.0)
    return np.maximum(np.minimum(h, h0 / np.sqrt(ratio)), h_min)


def nodal_target_size(
    n: int, cells: npt.NDArray[np.int64], h_cell: npt.NDArray[np.float64]
) -> npt.NDArray[np.float64]:
    """Nodal target size: the smallest target of the incident cells (``inf`` if none)."""
    h = np.full(n, np.inf)
    for j in range(3):
        np.minimum.at(h, cells[:, j], h_cell)
    return h


# --------------------------------------------------------------------------------------------
# the pipeline
# --------------------------------------------------------------------------------------------


def remesh(
    cloud: ParticleCloud,
    cells: npt.ArrayLike | None,
    *,
    params: RemeshParameters | None = None,
    indicator: npt.ArrayLike | None = None,
    base_size: npt.ArrayLike | None = None,
    insert_ok: Callable[[np.ndarray], np.ndarray] | None = None,
    split_at: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
) -> RemeshResult:
    """Remesh a particle cloud: remove, insert, reconnect, smooth, reject slivers.

    Args:
        cloud: Particles at their current (deformed) positions; not modified.
        cells: The old mesh as indices into the arrays of ``cloud`` (``None``: no old mesh; then
            neither insertion nor removal runs, and smoothed nodes take their fields from the new
            triangulation before smoothing).
        params: Remeshing parameters.
        indicator: Refinement indicator per old cell (plastic power per volume).
        base_size: Largest target size per old cell (graded meshes, see :func:`target_size`).
        insert_ok: ``midpoints (n, 2) -> bool (n,)``: which long edges may receive a particle
            (``None``: all).
        split_at: ``(a, b) boundary chords (n, 2) each -> points (n, 2)``: a boundary segment
            that an obstacle reaches across (a tool's edge between two boundary particles) is
            split at the obstacle's point given for it, NaN rows: not split, long or not
            (``None``: none). The new particle's fields are the segment's linear interpolant
            at the point's foot on it.

    Returns:
        The new cloud, its cells and the statistics.
    """
    t0 = time.perf_counter()
    prm = RemeshParameters() if params is None else params
    old = cloud
    old_cells = None if cells is None else np.asarray(cells, dtype=np.int64)
    seg_old = cloud.boundary_index()
    if old_cells is not None:
        area = signed_areas(cloud.x, old_cells)
        area_before = float(np.sum(area))
    else:
        area_before = polygon_area(cloud.x, seg_old)

    new = cloud.copy()
    removed_ids = np.zeros(0, np.int64)
    inserted_ids = np.zeros(0, np.int64)
    n_removed_boundary = 0
    n_chords_split = 0
    bremover = BoundaryRemover(cloud, prm, area_before)
    if old_cells is not None:
        if prm.h0 is not None:
            h0 = prm.h0
        else:
            edges = unique_edges(old_cells)
            h0 = float(np.mean(np.linalg.norm(cloud.x[edges[:, 1]] - cloud.x[edges[:, 0]], axis=1)))
        h_cell = target_size(
            area,
            None if indicator is None else np.asarray(indicator, dtype=np.float64),
            h0=h0,
            h_min=prm.h_min_factor * h0,
            indicator_ref=prm.indicator_ref,
            base=None if base_size is None else np.asarray(base_size, dtype=np.float64),
        )
        h_node = nodal_target_size(cloud.n, old_cells, h_cell)
        victims = select_crowded(
            cloud, h_node, prm, bremover, chosen=closing_notches(cloud, prm, bremover)
        )
        n_removed_boundary = int(np.count_nonzero(bremover.on_boundary[victims]))
        split_edges, mid = insertion(cloud, old_cells, h_node, victims, prm)
        if insert_ok is not None and len(mid):
            keep = np.asarray(insert_ok(mid), dtype=bool)
            split_edges, mid = split_edges[keep], mid[keep]
        weight = np.full(len(mid), 0.5)
        if split_at is not None:
            split_edges, mid, weight, n_chords_split = split_crossed(
                cloud, seg_old, victims, split_edges, mid, split_at
            )
        removed_ids = cloud.ids[victims]
        new.protected = np.setdiff1d(new.protected, removed_ids)  # squeezed ones may go
        new.remove(removed_ids)
        # fields of inserted particles: P1 interpolant of the old edge at the particle's foot
        fields = {}
        for name, v in cloud.fields.items():
            w = weight.reshape(-1, *([1] * (v.ndim - 1)))
            fields[name] = (1.0 - w) * v[split_edges[:, 0]] + w * v[split_edges[:, 1]]
        split = segment_index(new.boundary, cloud.ids[split_edges], new.next_id)
        inserted_ids = new.add(mid, fields=fields, split_segments=split)

    tri = reconnect(new, prm)
    tri, new, orphan_ids = drop_orphans(new, tri)

    # smoothing of interior, unprotected nodes of poor cells
    movable = ~new.boundary_mask() & ~new.protected_mask()
    xs, moved_mask = smooth(new.x, tri, movable, prm)
    moved_ids = new.ids[moved_mask]
    if np.any(moved_mask):
        src_cloud, src_cells = (old, old_cells) if old_cells is not None else (new, tri)
        vals = interpolate_fields(src_cloud, src_cells, xs[moved_mask])
        new.x = xs
        for name, v in vals.items():
            new.fields[name][moved_mask] = v

    # slivers and inverted cells: remove the particle that makes them, then reconnect
    n_slivers_removed = 0
    for _ in range(prm.sliver_passes):
        q, ang, _ = cell_quality(new.x, tri)
        bad = np.flatnonzero(ang < prm.sliver_angle_deg)
        if bad.size == 0:
            break
        bremover = BoundaryRemover(new, prm, area_before, used=bremover.used)
        victims = sliver_victims(new, tri[bad], bremover)
        if victims.size == 0:
            break
        n_removed_boundary += int(np.count_nonzero(new.boundary_mask()[victims]))
        n_slivers_removed += victims.size
        removed_ids = np.concatenate([removed_ids, new.ids[victims]])
        new.protected = np.setdiff1d(new.protected, new.ids[victims])  # interior ones may go
        new.remove(new.ids[victims])
        tri = reconnect(new, prm)
        tri, new, more = drop_orphans(new, tri)
        orphan_ids = np.concatenate([orphan_ids, more])

    # the new mesh must be valid whatever happened above: a simple boundary, no inverted cell
    crossings = segment_crossings(new.x, new.boundary_index())
    areas = signed_areas(new.x, tri)
    if crossings or np.any(areas <= 0.0):
        raise RemeshError(
            f"the new mesh is invalid: {crossings} crossing boundary segment pairs, "
            f"{int(np.count_nonzero(areas <= 0.0))} inverted cells"
        )
    q, ang, aspect = cell_quality(new.x, tri)
    area_after = float(np.sum(areas))
    removed_all = np.concatenate([removed_ids, orphan_ids])
    inserted_alive = inserted_ids[np.isin(inserted_ids, new.ids)]
    stats = RemeshStats(
        mode=prm.mode,
        n_particles=new.n,
        n_cells=int(tri.shape[0]),
        n_inserted=int(inserted_alive.size),
        n_removed=int(removed_all.size),
        n_removed_boundary=n_removed_boundary,
        n_orphans=int(orphan_ids.size),
        n_smoothed=int(moved_ids.size),
        n_slivers_removed=n_slivers_removed,
        n_slivers_left=int(np.count_nonzero(ang < prm.sliver_angle_deg)),
        n_chords_split=n_chords_split,
        min_angle_deg=float(np.min(ang)),
        max_aspect=float(np.max(aspect)),
        min_quality=float(np.min(q)),
        mean_quality=float(np.mean(q)),
        area_before=area_before,
        area_after=area_after,
        area_change_rel=(area_after - area_before) / area_before,
        wall_time_s=time.perf_counter() - t0,
    )
    logger.info(
        "remesh[%s]: %d particles (+%d -%d, %d smoothed, %d chords split), %d cells, "
        "min angle %.2f deg, "
        "max aspect %.3g, quality min %.3f mean %.3f, area %.9g -> %.9g (rel %.2e), %.3f s",
        stats.mode,
        stats.n_particles,
        stats.n_inserted,
        stats.n_removed,
        stats.n_smoothed,
        stats.n_chords_split,
        stats.n_cells,
        stats.min_angle_deg,
        stats.max_aspect,
        stats.min_quality,
        stats.mean_quality,
        stats.area_before,
        stats.area_after,
        stats.area_change_rel,
        stats.wall_time_s,
    )
    moved_alive = moved_ids[np.isin(moved_ids, new.ids)]
    if old_cells is None:
        parent = np.full(tri.shape[0], -1, dtype=np.int64)
    else:
        parent = match_cells(old.ids[old_cells], new.ids[tri])
        moved_mask = np.isin(new.ids, moved_alive)
        parent[np.any(moved_mask[tri], axis=1)] = -1
    return RemeshResult(
        cloud=new,
        cells=tri,
        stats=stats,
        inserted=inserted_alive,
        removed=removed_all,
        moved=moved_alive,
        parent=parent,
    )
