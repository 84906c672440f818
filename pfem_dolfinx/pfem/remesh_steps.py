"""The steps of the remeshing pipeline of :func:`pfem_dolfinx.pfem.remesh.remesh`: removal of
crowding particles, insertion on long edges, reconnection (constrained Delaunay or α-shape),
smoothing, nodal interpolation for new particles and the rejection of slivers.

Each step works on the rank-0 particle cloud (:class:`~pfem_dolfinx.pfem.particles.ParticleCloud`)
and plain arrays; the order and the reasons for each are in :mod:`pfem_dolfinx.pfem.remesh`.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import Literal

import numpy as np
import numpy.typing as npt
import scipy.sparse as sp
import triangle
from scipy.sparse.csgraph import connected_components
from scipy.spatial import Delaunay, cKDTree

from pfem_dolfinx.pfem.geometry import (
    boundary_edges,
    ccw_cells,
    cell_quality_only,
    locate,
    orientation,
    signed_areas,
    triangle_area_abs,
    unique_edges,
)
from pfem_dolfinx.pfem.geometry_kernels import close_pairs
from pfem_dolfinx.pfem.particles import ParticleCloud


class RemeshError(RuntimeError):
    """The cloud cannot be reconnected (e.g. its boundary segments intersect)."""


@dataclasses.dataclass(frozen=True)
class RemeshParameters:
    """Parameters of :func:`remesh`, every one with a default.

    Attributes:
        mode: ``"cdt"`` (constrained Delaunay with the previous boundary segments) or ``"alpha"``
            (Delaunay + α-shape).
        h0: Target size where the indicator is at most its reference value (m). ``None``: the mean
            edge length of the old mesh.
        h_min_factor: Smallest target size as a fraction of ``h0``.
        indicator_ref: Reference value ``w_ref`` of the indicator. ``None``: its area-weighted mean.
        insert_factor: An edge longer than ``insert_factor · h`` receives a particle at its middle.
        remove_factor: A particle closer than ``remove_factor · h`` to another one is removed.
        boundary_collinear_tol: A boundary particle may be removed only if the triangle it forms
            with its two boundary neighbours ``a, c`` has an area ``<= tol · |ac|²``.
        boundary_area_budget: Largest relative area change that the removal of boundary particles
            may cause in one remesh.
        alpha: α-shape: a Delaunay triangle is kept if its circumradius is ``<= alpha · s``, with
            ``s`` the mean nearest-neighbour spacing of its vertices.
        smooth_quality: Nodes of cells of quality below this value are smoothed.
        smooth_iterations: Number of Laplacian smoothing sweeps.
        sliver_angle_deg: A cell with a smaller minimum angle is a sliver.
        notch_angle_deg: A notch of the free boundary narrower than this at its tip (the
            boundary turning back on itself, its two sides one segment each from the tip) is
            closed: the tip particle is removed and the chord between its neighbours joins the
            two sides, which then belong to one body (the α-shape's merging of surfaces closer
            than a fraction of the spacing; docs/pfem.md §3). Its sides are too close along the
            boundary for self-contact, which skips pairs within a few segments of each other.
        sliver_passes: Largest number of remove-and-reconnect passes against slivers.
        protected_remove_factor: A protected particle closer than this times ``h`` to another
            one is removed all the same (two contact nodes that close resolve nothing the one
            left does not, and the cell between them is crushed within a few steps: on a long
            cut, 1.2 µm apart at a 30 µm tip, a cell reached ε̇_p = 5e7 /s and T = 7e5 °C).
    """

    mode: Literal["cdt", "alpha"] = "cdt"
    h0: float | None = None
    h_min_factor: float = 0.25
    indicator_ref: float | None = None
    insert_factor: float = 1.5
    remove_factor: float = 0.5
    boundary_collinear_tol: float = 2e-2
    boundary_area_budget: float = 1e-4
    alpha: float = 1.4
    smooth_quality: float = 0.6
    smooth_iterations: int = 3
    sliver_angle_deg: float = 5.0
    sliver_passes: int = 3
    protected_remove_factor: float = 0.2
    notch_angle_deg: float = 5.0

    def __post_init__(self) -> None:
        if self.mode not in ("cdt", "alpha"):
            raise ValueError(f"mode must be 'cdt' or 'alpha', got {self.mode!r}")
        if not 0.0 < self.remove_factor < 0.5 * self.insert_factor:
            raise ValueError("need 0 < remove_factor < insert_factor / 2 (no insert/remove cycle)")


def _boundary_neighbours(n: int, seg: npt.NDArray[np.int64]) -> tuple[np.ndarray, np.ndarray]:
    prev = np.full(n, -1, np.int64)
    nxt = np.full(n, -1, np.int64)
    nxt[seg[:, 0]] = seg[:, 1]
    prev[seg[:, 1]] = seg[:, 0]
    return prev, nxt


class BoundaryRemover:
    """Decides which boundary particles may go: collinear enough, within the area budget."""

    def __init__(
        self, cloud: ParticleCloud, params: RemeshParameters, area: float, *, used: float = 0.0
    ):
        self.x = cloud.x
        seg = cloud.boundary_index()
        self.prev, self.next = _boundary_neighbours(cloud.n, seg)
        self.on_boundary = self.next >= 0
        self.protected = cloud.protected_mask()
        self.locked = np.zeros(cloud.n, dtype=bool)
        self.tol = params.boundary_collinear_tol
        self.budget = params.boundary_area_budget * abs(area)
        self.used = used

    def try_close(self, i: int) -> bool:
        """Accept the removal of ``i``, the tip of a closing notch, within the area budget
        (the notch's triangle joins the body), whether or not it is protected."""
        a, c = int(self.prev[i]), int(self.next[i])
        if a < 0 or c < 0 or a == c or self.locked[[a, i, c]].any():
            return False
        return self._book(a, i, c, collinear=False)

    def try_remove(self, i: int, *, even_protected: bool = False) -> bool:
        """Accept the removal of boundary particle ``i`` if admissible, and book it."""
        a, c = int(self.prev[i]), int(self.next[i])
        held = self.protected[i] and not even_protected
        if self.locked[i] or held or a < 0 or c < 0 or a == c:
            return False
        return self._book(a, i, c, collinear=True)

    def _book(self, a: int, i: int, c: int, *, collinear: bool) -> bool:
        """Book the area of the triangle (a, i, c) that the removal of ``i`` changes, if the
        budget holds it (and, with ``collinear``, the boundary is nearly straight there)."""
        xa, xc = self.x[a], self.x[c]
        da = float(triangle_area_abs(xa, self.x[i], xc))
        if collinear and da > self.tol * float(np.sum((xc - xa) ** 2)):
            return False
        if self.used + da > self.budget:
            return False
        self.used += da
        # neighbours keep their place in this pass, so each check sees the true boundary
        self.locked[[a, i, c]] = True
        return True


def closing_notches(
    cloud: ParticleCloud, params: RemeshParameters, bremover: BoundaryRemover
) -> npt.NDArray[np.int64]:
    """Tips of the boundary's notches narrower than ``params.notch_angle_deg``, narrowest first,
    as accepted by ``bremover`` (see :attr:`RemeshParameters.notch_angle_deg`).

    At a boundary particle i with neighbours a (before) and c (after) on the counter-clockwise
    boundary, a right turn is a reflex corner of the body; its exterior wedge is the angle
    between the rays i→a and i→c, small when the boundary doubles back into a crack whose
    faces are about to touch (seen on a ploughing cut, feed 22 µm on a 68 µm edge: a notch of
    0.07° at the tip, whose faces crossed at any Δt).
    """
    i = np.flatnonzero(bremover.on_boundary)
    a, c = bremover.prev[i], bremover.next[i]
    ok = (a >= 0) & (c >= 0) & (a != c)
    i, a, c = i[ok], a[ok], c[ok]
    u, w = cloud.x[a] - cloud.x[i], cloud.x[c] - cloud.x[i]
    cross = u[:, 0] * w[:, 1] - u[:, 1] * w[:, 0]
    angle = np.degrees(np.arctan2(np.abs(cross), np.einsum("nk,nk->n", u, w)))
    tips = (cross > 0.0) & (angle < params.notch_angle_deg)  # right turn: a reflex corner
    order = np.argsort(angle[tips], kind="stable")
    return np.array([k for k in i[tips][order] if bremover.try_close(int(k))], dtype=np.int64)


def select_crowded(
    cloud: ParticleCloud,
    h_node: npt.NDArray[np.float64],
    params: RemeshParameters,
    bremover: BoundaryRemover,
    *,
    chosen: npt.NDArray[np.int64] | None = None,
) -> npt.NDArray[np.int64]:
    """Indices of particles to remove because a neighbour is too close (greedy, closest first),
    with ``chosen`` (already chosen for removal) among them."""
    already = np.zeros(0, np.int64) if chosen is None else np.asarray(chosen, dtype=np.int64)
    finite = np.isfinite(h_node)
    if not np.any(finite):
        return already
    r = params.remove_factor * float(np.max(h_node[finite]))
    found = _close_pairs_grid(cloud.x, h_node, params.remove_factor, r, already)
    if found is None:
        pairs = cKDTree(cloud.x).query_pairs(r, output_type="ndarray")
        if pairs.shape[0] == 0:
            return already
        d = np.linalg.norm(cloud.x[pairs[:, 0]] - cloud.x[pairs[:, 1]], axis=1)
        hp = np.minimum(h_node[pairs[:, 0]], h_node[pairs[:, 1]])
        close = d < params.remove_factor * hp
        pairs, d, hp = pairs[close], d[close], hp[close]
    else:
        pairs, d, hp = found
    order = np.argsort(d, kind="stable")
    removed = np.zeros(cloud.n, dtype=bool)
    removed[already] = True
    keeper = np.zeros(cloud.n, dtype=bool)
    bnd = bremover.on_boundary
    prot = bremover.protected
    squeezed = d[order] < params.protected_remove_factor * hp[order]
    for (i, j), tight in zip(pairs[order], squeezed, strict=True):
        if removed[i] or removed[j] or (keeper[i] and keeper[j]):
            continue
        # victim: interior before boundary, unprotected, not already kept for another pair
        cand = sorted((i, j), key=lambda k: (bool(prot[k]), bool(bnd[k]), bool(keeper[k])))
        for v in cand:
            o = j if v == i else i
            if (prot[v] and not tight) or keeper[v]:
                continue
            if bnd[v] and not bremover.try_remove(int(v), even_protected=tight):
                continue
            removed[v] = True
            keeper[o] = True
            break
    return np.flatnonzero(removed).astype(np.int64)


def _close_pairs_grid(
    x: npt.NDArray[np.float64],
    h_node: npt.NDArray[np.float64],
    factor: float,
    r: float,
    already: npt.NDArray[np.int64],
) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The close pairs of :func:`select_crowded` (``i < j``, distance below ``factor`` times the
    smaller ``h``), their distances and smaller ``h``, found on a grid instead of from all the
    pairs within ``r`` (the largest such radius; ~25 times more pairs on a graded mesh), or
    ``None`` where the result could differ from the k-d tree's: after the stable sort by
    distance, the order of the pairs is the tree's only among equal distances, and a pair at
    ``r`` to roundoff is the tree's call. ``None`` also for non-finite sizes or positions (they
    take the tree's path as they always did)."""
    if x.shape[0] < 2 or not (np.all(np.isfinite(h_node)) and np.all(np.isfinite(x))):
        return None
    r_min = factor * float(np.min(h_node))
    if not (r_min > 0.0 and r >= r_min):
        return None
    # squares of about the smallest radius, but at most ~64 per particle (any size is exact)
    cell = 1.001 * max(r_min, 0.25 * r)
    ext = np.ptp(x, axis=0)
    squares = (ext[0] / cell + 1.0) * (ext[1] / cell + 1.0)
    cell *= max(1.0, float(np.sqrt(squares / (64.0 * x.shape[0] + 1024.0))))
    p0, p1, d = close_pairs(x, h_node, factor, cell)
    if d.size == 0:
        # the tree's path returns ``already`` as given if no pair at all is within r
        return None if np.any(np.diff(already) <= 0) else (np.zeros((0, 2), np.int64), d, d)
    if float(np.max(d)) >= r * (1.0 - 1e-9) or np.unique(d).size != d.size:
        return None
    return np.stack([p0, p1], axis=1), d, np.minimum(h_node[p0], h_node[p1])


def insertion(
    cloud: ParticleCloud,
    cells: npt.NDArray[np.int64],
    h_node: npt.NDArray[np.float64],
    removed: npt.NDArray[np.int64],
    params: RemeshParameters,
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64]]:
    """Old-mesh edges (index pairs) to split at their midpoints, and the midpoints."""
    edges = unique_edges(cells)
    gone = np.zeros(cloud.n, dtype=bool)
    gone[removed] = True
    edges = edges[~(gone[edges[:, 0]] | gone[edges[:, 1]])]
    length = np.linalg.norm(cloud.x[edges[:, 1]] - cloud.x[edges[:, 0]], axis=1)
    h_e = np.minimum(h_node[edges[:, 0]], h_node[edges[:, 1]])
    long = length > params.insert_factor * h_e
    edges = edges[long]
    return edges, 0.5 * (cloud.x[edges[:, 0]] + cloud.x[edges[:, 1]])


def split_crossed(
    cloud: ParticleCloud,
    seg: npt.NDArray[np.int64],
    removed: npt.NDArray[np.int64],
    split_edges: npt.NDArray[np.int64],
    mid: npt.NDArray[np.float64],
    split_at: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.float64], npt.NDArray[np.float64], int]:
    """The edges to split with the boundary segments an obstacle reaches across added.

    Args:
        cloud: The old cloud.
        seg: Its boundary segments (index pairs, counter-clockwise).
        removed: Indices of the particles removed in this remesh (their segments are gone).
        split_edges: Long edges to split (index pairs), from :func:`insertion`.
        mid: Their midpoints.
        split_at: ``(a, b) -> points``, the obstacle's point for each crossed segment, NaN rows
            for the others.

    Returns:
        ``(edges, points, weight, n)``: a crossed segment is split at its obstacle point (also
        when it is long, instead of its midpoint); ``weight`` is the foot of each point along
        its edge (0.5 at a midpoint), ``n`` the number of crossed segments.
    """
    gone = np.zeros(cloud.n, dtype=bool)
    gone[removed] = True
    seg = seg[~(gone[seg[:, 0]] | gone[seg[:, 1]])]
    weight = np.full(len(mid), 0.5)
    if seg.shape[0] == 0:
        return split_edges, mid, weight, 0
    xa, xb = cloud.x[seg[:, 0]], cloud.x[seg[:, 1]]
    pts = np.asarray(split_at(xa, xb), dtype=np.float64).reshape(-1, 2)
    hit = np.all(np.isfinite(pts), axis=1)
    if not np.any(hit):
        return split_edges, mid, weight, 0
    seg, pts, xa, xb = seg[hit], pts[hit], xa[hit], xb[hit]
    # the two new segments a→p, p→b must not cross the rest of the boundary: a point beyond
    # another part of it (a thin chip under a large edge) would fold the boundary
    clear = ~(_crosses_boundary(cloud, seg, xa, pts) | _crosses_boundary(cloud, seg, pts, xb))
    if not np.any(clear):
        return split_edges, mid, weight, 0
    seg, pts, xa, xb = seg[clear], pts[clear], xa[clear], xb[clear]
    ab = xb - xa
    foot = np.clip(np.einsum("ij,ij->i", pts - xa, ab) / np.einsum("ij,ij->i", ab, ab), 0.0, 1.0)
    n = np.int64(cloud.n)
    key = np.sort(split_edges, axis=1) @ np.array([n, 1])
    own = np.isin(key, np.sort(seg, axis=1) @ np.array([n, 1]))  # long and crossed: once
    return (
        np.concatenate([split_edges[~own], seg]),
        np.concatenate([mid[~own], pts]),
        np.concatenate([weight[~own], foot]),
        int(seg.shape[0]),
    )


def _crosses_boundary(
    cloud: ParticleCloud,
    split: npt.NDArray[np.int64],
    p: npt.NDArray[np.float64],
    q: npt.NDArray[np.float64],
) -> npt.NDArray[np.bool_]:
    """Whether each segment p→q crosses a boundary segment of the cloud that does not share an
    end with the boundary segment it replaces (``split``, index pairs)."""
    seg = cloud.boundary_index()
    a, b = cloud.x[seg[:, 0]], cloud.x[seg[:, 1]]
    orient = orientation
    P, Q = p[:, None, :], q[:, None, :]
    A, B = a[None, :, :], b[None, :, :]
    cross = (orient(P, Q, A) * orient(P, Q, B) < 0.0) & (orient(A, B, P) * orient(A, B, Q) < 0.0)
    s0, s1 = seg[None, :, 0], seg[None, :, 1]
    e0, e1 = split[:, 0, None], split[:, 1, None]
    touches = (s0 == e0) | (s0 == e1) | (s1 == e0) | (s1 == e1)
    return np.any(cross & ~touches, axis=1)


def _interior_components_outside(
    x: npt.NDArray[np.float64], tri: npt.NDArray[np.int64], seg: npt.NDArray[np.int64]
) -> npt.NDArray[np.bool_]:
    """Cells of a triangulation lying outside the domain bounded by oriented segments.

    The dual graph is cut at the segments; for each connected component one centroid is tested by
    its winding number against the oriented boundary.
    """
    m = tri.shape[0]
    e = np.concatenate([tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [2, 0]]])
    owner = np.tile(np.arange(m), 3)
    key = np.sort(e, axis=1)
    n = x.shape[0]
    k = key[:, 0] * n + key[:, 1]
    skey = np.sort(seg, axis=1)
    is_seg = np.isin(k, skey[:, 0] * n + skey[:, 1])
    order = np.argsort(k, kind="stable")
    ks, os_, ss = k[order], owner[order], is_seg[order]
    pair = (ks[1:] == ks[:-1]) & ~ss[1:]
    g = sp.coo_matrix((np.ones(np.count_nonzero(pair)), (os_[:-1][pair], os_[1:][pair])), (m, m))
    ncomp, label = connected_components(g, directed=False)
    if ncomp == 1:
        outside_comp = np.zeros(1, dtype=bool)
    else:
        first = np.zeros(ncomp, np.int64)
        first[label[::-1]] = np.arange(m)[::-1]
        c = x[tri[first]].mean(axis=1)
        a, b = x[seg[:, 0]], x[seg[:, 1]]
        ang = np.arctan2(
            (a[None, :, 0] - c[:, None, 0]) * (b[None, :, 1] - c[:, None, 1])
            - (a[None, :, 1] - c[:, None, 1]) * (b[None, :, 0] - c[:, None, 0]),
            (a[None, :, 0] - c[:, None, 0]) * (b[None, :, 0] - c[:, None, 0])
            + (a[None, :, 1] - c[:, None, 1]) * (b[None, :, 1] - c[:, None, 1]),
        )
        winding = np.rint(np.sum(ang, axis=1) / (2.0 * np.pi))
        outside_comp = winding <= 0
    return outside_comp[label]


def _reconnect_cdt(cloud: ParticleCloud) -> npt.NDArray[np.int64]:
    seg = cloud.boundary_index()
    if seg.shape[0] < 3:
        raise RemeshError("constrained Delaunay needs the boundary segments of the cloud")
    out = triangle.triangulate({"vertices": cloud.x, "segments": seg}, "p")
    if out["vertices"].shape[0] != cloud.n:
        raise RemeshError(
            f"boundary segments intersect: Triangle added {out['vertices'].shape[0] - cloud.n} "
            "vertices (the motion folded the boundary)"
        )
    tri = ccw_cells(cloud.x, np.asarray(out["triangles"], dtype=np.int64))
    # 'p' eats the concavities reachable from the convex hull; inner loops (holes) remain filled
    _, nxt = _boundary_neighbours(cloud.n, seg)
    if _count_loops(nxt) > 1:
        tri = tri[~_interior_components_outside(cloud.x, tri, seg)]
    return tri


def _count_loops(nxt: npt.NDArray[np.int64]) -> int:
    seen = np.zeros(nxt.shape[0], dtype=bool)
    loops = 0
    for s in np.flatnonzero(nxt >= 0):
        if seen[s]:
            continue
        loops += 1
        i = s
        while not seen[i]:
            seen[i] = True
            i = nxt[i]
    return loops


def _reconnect_alpha(cloud: ParticleCloud, alpha: float) -> npt.NDArray[np.int64]:
    tri = ccw_cells(cloud.x, Delaunay(cloud.x).simplices.astype(np.int64))
    d, _ = cKDTree(cloud.x).query(cloud.x, k=2)
    spacing = d[:, 1]
    p = cloud.x[tri]
    la = np.linalg.norm(p[:, 1] - p[:, 2], axis=1)
    lb = np.linalg.norm(p[:, 2] - p[:, 0], axis=1)
    lc = np.linalg.norm(p[:, 0] - p[:, 1], axis=1)
    area = signed_areas(cloud.x, tri)
    with np.errstate(divide="ignore"):
        radius = la * lb * lc / (4.0 * np.maximum(area, 0.0))
    return tri[radius <= alpha * spacing[tri].mean(axis=1)]


def smooth(
    x: npt.NDArray[np.float64],
    cells: npt.NDArray[np.int64],
    movable: npt.NDArray[np.bool_],
    params: RemeshParameters,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.bool_]]:
    """Local Laplacian smoothing; a node moves only if its worst incident cell improves."""
    n = x.shape[0]
    xs = x.copy()
    moved = np.zeros(n, dtype=bool)
    q = cell_quality_only(xs, cells)
    poor = np.flatnonzero(q < params.smooth_quality)
    if poor.size == 0 or params.smooth_iterations <= 0:
        return xs, moved
    e = unique_edges(cells)
    adj = sp.coo_matrix((np.ones(2 * e.shape[0]), (e.ravel(), e[:, ::-1].ravel())), (n, n)).tocsr()
    deg = np.diff(adj.indptr).astype(np.float64)
    for _ in range(params.smooth_iterations):
        touched = np.zeros(n, dtype=bool)
        touched[cells[poor].ravel()] = True
        cand = movable & touched & (deg > 0)
        if not np.any(cand):
            break
        # the cells around the candidates: the only ones whose quality a move changes
        local = np.flatnonzero(np.any(cand[cells], axis=1))
        lc = cells[local]
        node_of, cell_of = lc.ravel(), np.repeat(np.arange(local.size), 3)
        worst_before = _node_min(node_of, cell_of, q[local], n)
        idx = np.flatnonzero(cand)
        trial = xs.copy()
        trial[idx] = (adj[idx] @ xs) / deg[idx, None]
        accept = cand.copy()
        while np.any(accept):
            qt = cell_quality_only(np.where(accept[:, None], trial, xs), lc)
            worst_after = _node_min(node_of, cell_of, qt, n)
            # a move is kept only if the worst cell around the node improves, and stays valid
            bad = accept & ((worst_after <= worst_before) | (worst_after <= 0.0))
            if not np.any(bad):
                break
            accept &= ~bad
        if not np.any(accept):
            break
        xs = np.where(accept[:, None], trial, xs)
        moved |= accept
        q[local] = cell_quality_only(xs, lc)
        poor = np.flatnonzero(q < params.smooth_quality)
        if poor.size == 0:
            break
    return xs, moved


def _node_min(
    node_of: npt.NDArray[np.int64], cell_of: npt.NDArray[np.int64], q: np.ndarray, n: int
) -> np.ndarray:
    out = np.full(n, np.inf)
    np.minimum.at(out, node_of, q[cell_of])
    return out


def interpolate_fields(
    old: ParticleCloud,
    old_cells: npt.NDArray[np.int64],
    points: npt.NDArray[np.float64],
) -> dict[str, np.ndarray]:
    """P1 interpolation of the nodal fields of the old mesh at ``points``."""
    cell, bary, _ = locate(points, old.x, old_cells)
    nodes = old_cells[cell]
    out = {}
    for name, v in old.fields.items():
        vv = v.reshape(v.shape[0], -1)
        val = np.einsum("kj,kjc->kc", bary, vv[nodes])
        out[name] = val.reshape((points.shape[0], *v.shape[1:]))
    return out


def segment_index(
    boundary: npt.NDArray[np.int64], edges: npt.NDArray[np.int64], id_bound: int
) -> npt.NDArray[np.int64]:
    """Index of each edge (id pair, any order) in the boundary segments, or -1."""
    if boundary.shape[0] == 0 or edges.shape[0] == 0:
        return np.full(edges.shape[0], -1, dtype=np.int64)
    nmax = np.int64(id_bound + 1)
    bkey = np.sort(boundary, axis=1)
    ekey = np.sort(edges, axis=1)
    bk = bkey[:, 0] * nmax + bkey[:, 1]
    ek = ekey[:, 0] * nmax + ekey[:, 1]
    order = np.argsort(bk)
    pos = np.minimum(np.searchsorted(bk[order], ek), bk.size - 1)
    return np.where(bk[order][pos] == ek, order[pos], -1).astype(np.int64)


def reconnect(cloud: ParticleCloud, prm: RemeshParameters) -> npt.NDArray[np.int64]:
    if prm.mode == "cdt":
        return _reconnect_cdt(cloud)
    tri = _reconnect_alpha(cloud, prm.alpha)
    cloud.boundary = cloud.ids[boundary_edges(tri)]
    return tri


def drop_orphans(
    cloud: ParticleCloud, tri: npt.NDArray[np.int64]
) -> tuple[npt.NDArray[np.int64], ParticleCloud, npt.NDArray[np.int64]]:
    used = np.zeros(cloud.n, dtype=bool)
    used[tri.ravel()] = True
    if np.all(used):
        return tri, cloud, np.zeros(0, np.int64)
    orphan_ids = cloud.ids[~used]
    # orphans are not on any segment of a valid boundary; drop segments through them (α mode)
    bnd = cloud.boundary
    cloud.boundary = bnd[~(np.isin(bnd[:, 0], orphan_ids) | np.isin(bnd[:, 1], orphan_ids))]
    keep_prot = cloud.protected[~np.isin(cloud.protected, orphan_ids)]
    cloud.protected = keep_prot
    cloud.remove(orphan_ids)
    renum = np.cumsum(used) - 1
    return renum[tri], cloud, orphan_ids


def sliver_victims(
    cloud: ParticleCloud, slivers: npt.NDArray[np.int64], bremover: BoundaryRemover
) -> npt.NDArray[np.int64]:
    """For each sliver, the vertex opposite its longest edge if it may be removed: an interior
    particle always (protection keeps boundary particles: the contact, the fixed sides; an
    interior particle near the tool that nearly lies on a boundary chord made a flat cell the
    remesh kept, 0.7 nm high, and stalled Newton at any Δt: docs/stability.md, draw 8 of the
    longer cuts), a boundary particle if unprotected and the boundary budget holds it."""
    p = cloud.x[slivers]
    l2 = np.stack(
        [
            np.sum((p[:, 1] - p[:, 2]) ** 2, axis=1),
            np.sum((p[:, 2] - p[:, 0]) ** 2, axis=1),
            np.sum((p[:, 0] - p[:, 1]) ** 2, axis=1),
        ],
        axis=1,
    )
    apex = slivers[np.arange(slivers.shape[0]), np.argmax(l2, axis=1)]
    taken = np.zeros(cloud.n, dtype=bool)
    out = []
    for v in apex:
        if taken[v] or (bremover.on_boundary[v] and not bremover.try_remove(int(v))):
            continue
        taken[v] = True
        out.append(int(v))
    return np.asarray(out, dtype=np.int64)
