"""Geometry of triangulated particle clouds: areas, quality, edges, boundary, point location.

Plain NumPy on ``(points, cells)`` arrays, used by the remesher, the transfer and the problems
(area bookkeeping, the fold check of a moved boundary, pictures). Triangles are
counter-clockwise unless a function says otherwise.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
from scipy.spatial import cKDTree

from pfem_dolfinx.pfem.geometry_kernels import (
    best_barycentric,
    centroids_reach,
    inside_box,
    match_cells_kernel,
    nearest_rows,
    quality_only,
    quality_parts,
    signed_areas_kernel,
    unique_edges_kernel,
)

__all__ = [
    "boundary_edges",
    "ccw_cells",
    "cell_quality",
    "cell_quality_only",
    "edge_lengths",
    "locate",
    "match_cells",
    "polygon_area",
    "segment_crossings",
    "signed_areas",
    "triangle_area_abs",
    "unique_edges",
]

_SQRT3 = float(np.sqrt(3.0))


def orientation(p: np.ndarray, q: np.ndarray, r: np.ndarray) -> np.ndarray:
    """Twice the signed area of the triangles (p, q, r), broadcasting over leading axes (> 0:
    counter-clockwise)."""
    return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
        r[..., 0] - p[..., 0]
    )


def segment_crossings(x: npt.NDArray[np.float64], segments: npt.ArrayLike) -> int:
    """Number of pairs of non-adjacent boundary segments that intersect (a folded boundary).

    Candidate pairs come from a k-d tree of segment midpoints (radius: the longest segment), then
    an exact orientation test; segments sharing an end point are not compared.

    Args:
        x: Point coordinates, shape (n, 2).
        segments: Segments as index pairs into ``x``, shape (m, 2).

    Returns:
        The number of crossing pairs (0 for a simple polygon).
    """
    seg = np.asarray(segments, dtype=np.int64).reshape(-1, 2)
    if seg.shape[0] < 4:
        return 0
    a, b = x[seg[:, 0]], x[seg[:, 1]]
    length = np.linalg.norm(b - a, axis=1)
    pairs = cKDTree(0.5 * (a + b)).query_pairs(float(length.max()), output_type="ndarray")
    if pairs.size == 0:
        return 0
    i, j = pairs[:, 0], pairs[:, 1]
    shared = (
        (seg[i, 0] == seg[j, 0])
        | (seg[i, 0] == seg[j, 1])
        | (seg[i, 1] == seg[j, 0])
        | (seg[i, 1] == seg[j, 1])
    )
    i, j = i[~shared], j[~shared]
    orient = orientation
    d1 = orient(a[i], b[i], a[j])
    d2 = orient(a[i], b[i], b[j])
    d3 = orient(a[j], b[j], a[i])
    d4 = orient(a[j], b[j], b[i])
    return int(np.count_nonzero((d1 * d2 < 0) & (d3 * d4 < 0)))


def signed_areas(x: npt.NDArray[np.float64], cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """Signed areas of triangles (positive when counter-clockwise).

    Args:
        x: Node coordinates, shape ``(n, 2)``.
        cells: Triangles, shape ``(m, 3)``, indices into ``x``.

    Returns:
        Areas, shape ``(m,)``.
    """
    c = np.asarray(cells)
    if _kernel_ok(x, c):
        return signed_areas_kernel(x, c)
    p0, p1, p2 = x[c[:, 0]], x[c[:, 1]], x[c[:, 2]]
    d1, d2 = p1 - p0, p2 - p0
    return 0.5 * (d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0])


def _kernel_ok(x: np.ndarray, c: np.ndarray) -> bool:
    """Whether the compiled kernels take ``(x, cells)``: float64 points ``(n, 2)``, integer
    triangles ``(m, 3)`` indexing them (the kernels do not check bounds; anything else takes
    the NumPy path, which raises or broadcasts as it always did)."""
    return (
        isinstance(x, np.ndarray)
        and x.dtype == np.float64
        and x.ndim == 2
        and x.shape[1] == 2
        and c.ndim == 2
        and c.shape[1] == 3
        and c.dtype.kind in "iu"
        and (c.size == 0 or (int(c.min()) >= 0 and int(c.max()) < x.shape[0]))
    )


def polygon_area(x: npt.NDArray[np.float64], segments: npt.ArrayLike) -> float:
    """Area enclosed by oriented segments (shoelace; counter-clockwise loops count positive).

    Args:
        x: Node coordinates, shape ``(n, 2)``.
        segments: Oriented segments, shape ``(m, 2)``, indices into ``x``.

    Returns:
        The signed enclosed area.
    """
    s = np.asarray(segments)
    a, b = x[s[:, 0]], x[s[:, 1]]
    return float(0.5 * np.sum(a[:, 0] * b[:, 1] - b[:, 0] * a[:, 1]))


def cell_quality(
    x: npt.NDArray[np.float64], cells: npt.ArrayLike
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]:
    """Quality measures of triangles.

    Args:
        x: Node coordinates, shape ``(n, 2)``.
        cells: Triangles, shape ``(m, 3)``.

    Returns:
        ``(quality, min_angle_deg, aspect)``: quality ``4√3 A / Σ l²`` (1 for equilateral, <= 0
        for inverted cells), smallest angle in degrees (negative for inverted cells), aspect ratio
        ``√3 l_max² / (4 A)`` (``inf`` for degenerate or inverted cells).
    """
    c = np.asarray(cells)
    if _kernel_ok(x, c):
        quality, s, aspect = quality_parts(x, c)
        with np.errstate(invalid="ignore"):
            return quality, np.degrees(np.arcsin(s)), aspect
    area = signed_areas(x, c)
    p = x[c]
    l2 = np.stack(
        [
            np.sum((p[:, 1] - p[:, 2]) ** 2, axis=1),
            np.sum((p[:, 2] - p[:, 0]) ** 2, axis=1),
            np.sum((p[:, 0] - p[:, 1]) ** 2, axis=1),
        ],
        axis=1,
    )
    with np.errstate(divide="ignore", invalid="ignore"):
        quality = 4.0 * _SQRT3 * area / np.sum(l2, axis=1)
        ls = np.sort(l2, axis=1)
        # the smallest angle faces the shortest edge: sin θ = 2A / (l_mid l_max)
        s = np.clip(2.0 * area / np.sqrt(ls[:, 1] * ls[:, 2]), -1.0, 1.0)
        min_angle = np.degrees(np.arcsin(s))
        aspect = np.where(area > 0.0, _SQRT3 * ls[:, 2] / (4.0 * area), np.inf)
    return quality, min_angle, aspect


def cell_quality_only(x: npt.NDArray[np.float64], cells: npt.ArrayLike) -> npt.NDArray[np.float64]:
    """The quality ``4√3 A / Σ l²`` of :func:`cell_quality` alone."""
    c = np.asarray(cells)
    if _kernel_ok(x, c):
        return quality_only(x, c)
    return cell_quality(x, c)[0]


def edge_lengths(X: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """The lengths of the edges 0→1, 1→2, 2→0 of triangles with node positions ``X``, shape
    (cells, 3, 2) -> (cells, 3)."""
    return np.stack([np.linalg.norm(X[:, 1] - X[:, 0], axis=1),
                     np.linalg.norm(X[:, 2] - X[:, 1], axis=1),
                     np.linalg.norm(X[:, 0] - X[:, 2], axis=1)], axis=1)  # fmt: skip


def _edge_keys(e: npt.NDArray[np.int64]) -> tuple[npt.NDArray[np.int64], int]:
    n = int(e.max()) + 1 if e.size else 1
    lo = np.minimum(e[:, 0], e[:, 1])
    hi = np.maximum(e[:, 0], e[:, 1])
    return lo * n + hi, n


def unique_edges(cells: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Unique undirected edges ``(a, b)`` with ``a < b`` of a triangle mesh."""
    c = np.asarray(cells, dtype=np.int64)
    if c.ndim == 2 and c.shape[1] == 3 and c.size and int(c.min()) >= 0:
        return unique_edges_kernel(c)
    e = np.concatenate([c[:, [0, 1]], c[:, [1, 2]], c[:, [2, 0]]])
    key, n = _edge_keys(e)
    u = _sorted_unique(key)
    return np.stack([u // n, u % n], axis=1)


def _sorted_unique(a: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    # sort-based: faster than the hash-based np.unique for the sizes met here
    s = np.sort(a)
    keep = np.ones(s.size, dtype=bool)
    keep[1:] = s[1:] != s[:-1]
    return s[keep]


def boundary_edges(cells: npt.ArrayLike) -> npt.NDArray[np.int64]:
    """Oriented boundary edges of a triangle mesh (domain on the left).

    Args:
        cells: Counter-clockwise triangles, shape ``(m, 3)``.

    Returns:
        Edges that belong to exactly one cell, in the direction they have in that cell.
    """
    c = np.asarray(cells, dtype=np.int64)
    e = np.concatenate([c[:, [0, 1]], c[:, [1, 2]], c[:, [2, 0]]])
    key, _ = _edge_keys(e)
    order = np.argsort(key, kind="stable")
    ks = key[order]
    single = np.ones(ks.size, dtype=bool)
    dup = ks[1:] == ks[:-1]
    single[1:] &= ~dup
    single[:-1] &= ~dup
    return e[order[single]]


def match_cells(
    old_cells: npt.NDArray[np.int64], new_cells: npt.NDArray[np.int64]
) -> npt.NDArray[np.int64]:
    """For each new cell, the index of the old cell with the same three vertices, or -1.

    Args:
        old_cells: Old triangles as vertex labels (e.g. particle ids), shape ``(m0, 3)``.
        new_cells: New triangles as vertex labels of the same kind, shape ``(m1, 3)``.

    Returns:
        Parent index per new cell (``-1`` where no old cell has the same vertex set).
    """
    oc = np.asarray(old_cells, dtype=np.int64)
    nc = np.asarray(new_cells, dtype=np.int64)
    if oc.ndim == 2 and oc.shape[1] == 3 and nc.ndim == 2 and nc.shape[1] == 3:
        return match_cells_kernel(oc, nc)
    a = np.sort(oc, axis=1)
    b = np.sort(nc, axis=1)
    allc = np.concatenate([a, b])
    src = np.concatenate([np.arange(a.shape[0]), -1 - np.arange(b.shape[0])])
    if allc.size and allc.min() >= 0 and allc.max() < 2**21:
        # three 21-bit labels fit one int64 key: a 1-D sort instead of a lexsort
        key = (allc[:, 0] << 42) | (allc[:, 1] << 21) | allc[:, 2]
        order = np.argsort(key, kind="stable")
        ks = key[order]
        same = ks[1:] == ks[:-1]
    else:
        order = np.lexsort((allc[:, 2], allc[:, 1], allc[:, 0]))
        sc = allc[order]
        same = np.all(sc[1:] == sc[:-1], axis=1)
    ss = src[order]
    # a pair (old, new) sorts old first: old indices are >= 0, new ones < 0 and lexsort is stable
    hit = same & (ss[:-1] >= 0) & (ss[1:] < 0)
    parent = np.full(b.shape[0], -1, dtype=np.int64)
    parent[-1 - ss[1:][hit]] = ss[:-1][hit]
    return parent


def locate(
    points: npt.NDArray[np.float64],
    x: npt.NDArray[np.float64],
    cells: npt.NDArray[np.int64],
    *,
    candidates: int = 12,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Find the triangle containing each point and its barycentric coordinates.

    Candidates are the cells with the nearest centroids; among them the one with the largest
    smallest barycentric coordinate is taken (the containing cell if there is one, otherwise the
    nearest by that measure, with the barycentric coordinates clipped to the cell).

    Args:
        points: Query points, shape ``(k, 2)``.
        x: Node coordinates of the mesh.
        cells: Triangles of the mesh.
        candidates: Number of candidate cells per point.

    Returns:
        ``(cell, bary, inside)``: cell index, barycentric coordinates ``(k, 3)`` (summing to 1),
        and whether the point lies in that cell (to roundoff).
    """
    k = points.shape[0]
    if k == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0, bool)
    if (
        _kernel_ok(x, cells)
        and cells.shape[0] > 0
        and isinstance(points, np.ndarray)
        and points.dtype == np.float64
        and points.shape == (k, 2)
    ):
        found = _locate_compiled(points, x, cells, candidates)
        if found is not None:
            return found
    centroids = x[cells].mean(axis=1)
    # only cells near the points can contain them: a tree over those alone
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = x[cells[:, 1:]] - x[cells[:, :1]]
    reach = 2.0 * float(np.sqrt(np.max(np.sum(span**2, axis=2))))
    near = np.flatnonzero(np.all((centroids >= lo - reach) & (centroids <= hi + reach), axis=1))
    if near.size == 0:
        near = np.arange(cells.shape[0])
    nc = min(candidates, near.size)
    _, cand = cKDTree(centroids[near]).query(points, k=nc)
    cand = near[cand.reshape(k, nc)]
    p = x[cells[cand]]  # (k, nc, 3, 2)
    v0 = p[:, :, 1] - p[:, :, 0]
    v1 = p[:, :, 2] - p[:, :, 0]
    w = points[:, None, :] - p[:, :, 0]
    det = v0[..., 0] * v1[..., 1] - v0[..., 1] * v1[..., 0]
    l1 = (w[..., 0] * v1[..., 1] - w[..., 1] * v1[..., 0]) / det
    l2 = (v0[..., 0] * w[..., 1] - v0[..., 1] * w[..., 0]) / det
    bary = np.stack([1.0 - l1 - l2, l1, l2], axis=-1)
    best = np.argmax(bary.min(axis=-1), axis=1)
    rows = np.arange(k)
    b = bary[rows, best]
    inside = b.min(axis=1) >= -1e-12
    b = np.clip(b, 0.0, None)
    b /= b.sum(axis=1, keepdims=True)
    return cand[rows, best].astype(np.int64), b, inside


def _locate_compiled(
    points: npt.NDArray[np.float64],
    x: npt.NDArray[np.float64],
    cells: npt.NDArray[np.int64],
    candidates: int,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.bool_]] | None:
    """:func:`locate` with compiled loops and the nearest centroids by brute force (a few
    points are located per remesh; building the tree over the cells cost more than the rest),
    or ``None`` where the result could differ: where two of a point's nearest centroids are
    as near (the tree's order among equals), and for many points (the tree is faster)."""
    k = points.shape[0]
    centroids, reach2 = centroids_reach(x, cells)
    lo, hi = points.min(axis=0), points.max(axis=0)
    reach = 2.0 * float(np.sqrt(reach2))
    near = inside_box(centroids, lo - reach, hi + reach)
    if near.size == 0:
        near = np.arange(cells.shape[0])
    nc = min(candidates, near.size)
    if nc < 1 or k * near.size > 4_000_000:
        return None
    pos, ambiguous = nearest_rows(points, centroids, near, nc)
    if ambiguous:
        return None
    cand = near[pos]
    best, b = best_barycentric(points, x, cells, cand)
    inside = b.min(axis=1) >= -1e-12
    b = np.clip(b, 0.0, None)
    b /= b.sum(axis=1, keepdims=True)
    return cand[np.arange(k), best].astype(np.int64), b, inside


def ccw_cells(x: npt.NDArray[np.float64], cells: npt.NDArray[np.int64]) -> npt.NDArray[np.int64]:
    flip = signed_areas(x, cells) < 0.0
    c = cells.copy()
    c[flip, 1], c[flip, 2] = cells[flip, 2], cells[flip, 1]
    return c


def triangle_area_abs(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> np.ndarray:
    d1, d2 = b - a, c - a
    return 0.5 * np.abs(d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0])
