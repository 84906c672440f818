"""Numba kernels of the contact searches: the signed distance to a convex polygon (the rigid
tool, :func:`pfem_dolfinx.contact.bodies.convex_polygon_signed_distance`) and the facing pairs
of the self-contact (:meth:`pfem_dolfinx.contact.self_contact.SelfContact._pairs`).

Both run once or twice per residual evaluation on a few hundred boundary nodes; as numpy array
expressions they were dominated by the cost of the temporaries and the calls. The loops here
evaluate the same IEEE operations in the same order as those expressions (no fastmath: the
results are bit for bit those of the array code), serially (``njit(cache=True)``).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["polygon_signed_distance", "facing_pairs"]


@numba.njit(cache=True)
def polygon_signed_distance(x: np.ndarray, vertices: np.ndarray):
    """``(d, g)`` of :func:`~pfem_dolfinx.contact.bodies.convex_polygon_signed_distance` for
    the points ``x`` (n, 2) and the CCW ``vertices`` (m, 2).

    Per point: the distance to every edge (the projection parameter clipped to the edge as
    ``np.clip`` does), the first nearest edge (``argmin``), the signed distances to the edges'
    lines and the first largest (``argmax``); a sum of two products is taken as ``einsum``
    does, from a zero accumulator (0 + p₀ + p₁)."""
    m = vertices.shape[0]
    length = np.empty(m)
    t_hat = np.empty((m, 2))
    n_out = np.empty((m, 2))
    for k in range(m):
        k1 = k + 1 if k + 1 < m else 0
        e0 = vertices[k1, 0] - vertices[k, 0]
        e1 = vertices[k1, 1] - vertices[k, 1]
        length[k] = np.sqrt(e0 * e0 + e1 * e1)
        t_hat[k, 0] = e0 / length[k]
        t_hat[k, 1] = e1 / length[k]
        n_out[k, 0] = t_hat[k, 1]  # CCW: outward = tangent turned -90°
        n_out[k, 1] = -t_hat[k, 0]
    n = x.shape[0]
    d = np.empty(n)
    g = np.empty((n, 2))
    for p in range(n):
        x0, x1 = x[p, 0], x[p, 1]
        inside = True
        k_min, d_min, g0, g1 = 0, 0.0, 0.0, 0.0
        j_max, plane_max = 0, 0.0
        for k in range(m):
            r0 = x0 - vertices[k, 0]
            r1 = x1 - vertices[k, 1]
            s = 0.0 + r0 * t_hat[k, 0] + r1 * t_hat[k, 1]
            s = s if (s != s or s > 0.0) else 0.0  # np.clip(s, 0, length)
            s = s if (s != s or s < length[k]) else length[k]
            c0 = vertices[k, 0] + s * t_hat[k, 0]
            c1 = vertices[k, 1] + s * t_hat[k, 1]
            diff0 = x0 - c0
            diff1 = x1 - c1
            dist = np.sqrt(diff0 * diff0 + diff1 * diff1)
            plane = 0.0 + r0 * n_out[k, 0] + r1 * n_out[k, 1]  # signed distance to the line
            if not plane <= 0.0:
                inside = False
            # argmin / argmax: the first extremum wins, the first NaN stops
            if k == 0 or (d_min == d_min and not dist >= d_min):
                k_min, d_min, g0, g1 = k, dist, diff0, diff1
            if k == 0 or (plane_max == plane_max and not plane <= plane_max):
                j_max, plane_max = k, plane
        if inside:
            d[p] = plane_max
            g[p, 0] = n_out[j_max, 0]
            g[p, 1] = n_out[j_max, 1]
        else:
            d[p] = d_min
            safe = d_min if (d_min != d_min or d_min > 1e-300) else 1e-300
            g[p, 0] = g0 / safe
            g[p, 1] = g1 / safe
            if d_min == 0.0:  # a point exactly on an edge takes that edge's outward normal
                g[p, 0] = n_out[k_min, 0]
                g[p, 1] = n_out[k_min, 1]
    return d, g


@numba.njit(cache=True)
def facing_pairs(
    X: np.ndarray,
    edges: np.ndarray,
    near: np.ndarray,
    L: np.ndarray,
    t_hat: np.ndarray,
    n_out: np.ndarray,
    reach: float,
    watch: float,
    layer: float,
    xi_lo: float,
    xi_hi: float,
):
    """The node-segment pairs ``(i, j)`` of the self-contact that face each other (module
    :mod:`~pfem_dolfinx.contact.self_contact`): i a node of a boundary segment, j a segment
    (row of ``edges``) none of whose ends is in ``near[i]``, the projection parameter
    ξ ∈ [xi_lo, xi_hi], the nodal normal of i (the normalized sum of its segments' normals)
    opposing the segment's, −layer < g < watch. Sorted by node, then segment.

    Candidates are the segments with their midpoint in the 3 × 3 cells of a uniform grid (cells
    at least ``reach`` wide) around the node. With reach = L_max/2 + watch and L ≤ L_max ≤ watch
    every facing pair is well within reach of the midpoint (|ξ − ½| ≤ 0.55 and |g| < watch:
    distance² < 0.3025 L² + watch² ≤ reach² − 0.9 L_max²), so the pairs are those of any
    complete search within ``reach`` (as a k-d tree's query of the midpoints).

    Returns ``(i, j, finite)``; ``finite`` False (and no pairs) if a midpoint is not finite."""
    n = X.shape[0]
    ne = edges.shape[0]
    node_n = np.zeros((n, 2))
    is_node = np.zeros(n, dtype=np.bool_)
    for e in range(ne):  # np.add.at(node_n, a, n_out); np.add.at(node_n, b, n_out)
        a = edges[e, 0]
        node_n[a, 0] += n_out[e, 0]
        node_n[a, 1] += n_out[e, 1]
        is_node[a] = True
    for e in range(ne):
        b = edges[e, 1]
        node_n[b, 0] += n_out[e, 0]
        node_n[b, 1] += n_out[e, 1]
        is_node[b] = True
    # the segments' midpoints binned on a grid of cells at least `reach` wide
    mid = np.empty((ne, 2))
    lo0, lo1, hi0, hi1 = np.inf, np.inf, -np.inf, -np.inf
    for e in range(ne):
        a, b = edges[e, 0], edges[e, 1]
        mid[e, 0] = 0.5 * (X[a, 0] + X[b, 0])
        mid[e, 1] = 0.5 * (X[a, 1] + X[b, 1])
        if not (np.isfinite(mid[e, 0]) and np.isfinite(mid[e, 1])):
            return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), False
        lo0, hi0 = min(lo0, mid[e, 0]), max(hi0, mid[e, 0])
        lo1, hi1 = min(lo1, mid[e, 1]), max(hi1, mid[e, 1])
    h = max(reach, (hi0 - lo0) / 256.0, (hi1 - lo1) / 256.0)
    if not h > 0.0:
        h = 1.0
    nx = int((hi0 - lo0) / h) + 1
    ny = int((hi1 - lo1) / h) + 1
    cell = np.empty(ne, dtype=np.int64)
    start = np.zeros(nx * ny + 1, dtype=np.int64)
    for e in range(ne):
        cx = min(max(int((mid[e, 0] - lo0) / h), 0), nx - 1)
        cy = min(max(int((mid[e, 1] - lo1) / h), 0), ny - 1)
        cell[e] = cx * ny + cy
        start[cell[e] + 1] += 1
    for c in range(nx * ny):
        start[c + 1] += start[c]
    fill = np.empty(nx * ny, dtype=np.int64)
    for c in range(nx * ny):
        fill[c] = start[c]
    order = np.empty(ne, dtype=np.int64)
    for e in range(ne):
        order[fill[cell[e]]] = e
        fill[cell[e]] += 1
    cap = 64
    out_i = np.empty(cap, dtype=np.int64)
    out_j = np.empty(cap, dtype=np.int64)
    count = 0
    buf = np.empty(ne, dtype=np.int64)
    hops = near.shape[1]
    for i in range(n):
        if not is_node[i]:
            continue
        x0, x1 = X[i, 0], X[i, 1]
        nn0, nn1 = node_n[i, 0], node_n[i, 1]
        s = np.sqrt(nn0 * nn0 + nn1 * nn1)  # normalized as node_n /= max(|node_n|, 1e-300)
        s = s if (s != s or s > 1e-300) else 1e-300
        nn0 /= s
        nn1 /= s
        cx = min(max(int((x0 - lo0) / h), 0), nx - 1)
        cy = min(max(int((x1 - lo1) / h), 0), ny - 1)
        found = 0
        for ix in range(max(cx - 1, 0), min(cx + 2, nx)):
            for iy in range(max(cy - 1, 0), min(cy + 2, ny)):
                c = ix * ny + iy
                for q in range(start[c], start[c + 1]):
                    j = order[q]
                    if not (0.0 + nn0 * n_out[j, 0] + nn1 * n_out[j, 1]) < 0.0:
                        continue
                    a, b = edges[j, 0], edges[j, 1]
                    r0 = x0 - X[a, 0]
                    r1 = x1 - X[a, 1]
                    g = 0.0 + r0 * n_out[j, 0] + r1 * n_out[j, 1]
                    if not (g < watch and g > -layer):
                        continue
                    lj = L[j] if (L[j] != L[j] or L[j] > 1e-300) else 1e-300
                    xi = (0.0 + r0 * t_hat[j, 0] + r1 * t_hat[j, 1]) / lj
                    if not (xi >= xi_lo and xi <= xi_hi):
                        continue
                    skip = False
                    for k in range(hops):
                        if near[i, k] == a or near[i, k] == b:
                            skip = True
                            break
                    if skip:
                        continue
                    # insertion: the segments of node i in increasing order
                    w = found
                    while w > 0 and buf[w - 1] > j:
                        buf[w] = buf[w - 1]
                        w -= 1
                    buf[w] = j
                    found += 1
        if count + found > cap:
            cap = max(2 * cap, count + found)
            grown_i = np.empty(cap, dtype=np.int64)
            grown_j = np.empty(cap, dtype=np.int64)
            for w in range(count):  # (element loops: slice copies cost seconds of compile)
                grown_i[w] = out_i[w]
                grown_j[w] = out_j[w]
            out_i, out_j = grown_i, grown_j
        for w in range(found):
            out_i[count] = i
            out_j[count] = buf[w]
            count += 1
    pair_i = np.empty(count, dtype=np.int64)
    pair_j = np.empty(count, dtype=np.int64)
    for w in range(count):
        pair_i[w] = out_i[w]
        pair_j[w] = out_j[w]
    return pair_i, pair_j, True
