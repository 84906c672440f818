"""Remesh quality: no inverted cells, slivers rejected, size metric honoured, protection kept."""

import logging

import numpy as np
import pytest

from pfem_dolfinx.pfem.geometry import (
    cell_quality,
    match_cells,
    segment_crossings,
    signed_areas,
    unique_edges,
)
from pfem_dolfinx.pfem.particles import ParticleCloud
from pfem_dolfinx.pfem.remesh import (
    RemeshError,
    RemeshParameters,
    mesh_polygon,
    remesh,
    target_size,
)

pytestmark = pytest.mark.serial

SQUARE = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)


def _pure_strain(x: np.ndarray, eps: float) -> np.ndarray:
    return np.column_stack([0.5 + (x[:, 0] - 0.5) * np.exp(-eps), x[:, 1] * np.exp(eps)])


def test_no_inverted_cells_and_stats_match_the_mesh(caplog):
    cloud, cells = mesh_polygon(SQUARE, h=0.05)
    prm = RemeshParameters(h0=0.05)
    with caplog.at_level(logging.INFO, logger="pfem_dolfinx.pfem.remesh"):
        for _ in range(6):
            cloud.x = _pure_strain(cloud.x, 0.1)
            r = remesh(cloud, cells, params=prm)
            cloud, cells = r.cloud, r.cells
            q, ang, aspect = cell_quality(cloud.x, cells)
            assert np.all(signed_areas(cloud.x, cells) > 0.0)
            assert r.stats.n_cells == cells.shape[0] and r.stats.n_particles == cloud.n
            assert r.stats.min_quality == q.min() and r.stats.min_angle_deg == ang.min()
            assert r.stats.max_aspect == aspect.max()
            assert r.stats.n_slivers_left == 0 and ang.min() >= prm.sliver_angle_deg
            # every particle is a vertex, every boundary particle has two segments
            assert np.unique(cells).size == cloud.n
            assert np.all(
                np.bincount(cloud.boundary_index().ravel(), minlength=cloud.n)[
                    np.unique(cloud.boundary_index())
                ]
                == 2
            )
    assert "remesh[cdt]" in caplog.text and "area" in caplog.text


def test_quality_of_reference_triangles():
    x = np.array([[0, 0], [1, 0], [0.5, np.sqrt(3) / 2], [0, 1]])
    q, ang, aspect = cell_quality(x, np.array([[0, 1, 2], [0, 1, 3], [0, 2, 1]]))
    eps = 1e-12
    assert q[0] == pytest.approx(1.0, abs=eps) and aspect[0] == pytest.approx(1.0, abs=eps)
    assert ang[0] == pytest.approx(60.0, abs=1e-10)
    # right isosceles: q = 4√3·½ / (1 + 1 + 2), smallest angle 45°, aspect √3·2/(4·½)
    assert q[1] == pytest.approx(np.sqrt(3) / 2, abs=eps)
    assert ang[1] == pytest.approx(45.0, abs=1e-10)
    assert aspect[1] == pytest.approx(np.sqrt(3), abs=eps)
    assert q[2] < 0 and aspect[2] == np.inf  # inverted


def test_sliver_is_removed_without_opening_a_hole():
    cloud, cells = mesh_polygon(SQUARE, h=0.1)
    # an interior particle almost on a boundary edge makes a sliver with that edge
    seg = cloud.boundary_index()[0]
    mid = 0.5 * (cloud.x[seg[0]] + cloud.x[seg[1]])
    inward = np.array(
        [-(cloud.x[seg[1]] - cloud.x[seg[0]])[1], (cloud.x[seg[1]] - cloud.x[seg[0]])[0]]
    )
    p = mid + 1e-3 * inward
    cloud.add([p], fields={})
    # without smoothing the sliver reaches the rejection step
    r = remesh(cloud, None, params=RemeshParameters(h0=0.1, smooth_quality=0.0))
    assert r.stats.n_slivers_removed >= 1 and r.stats.n_slivers_left == 0
    assert cloud.ids[-1] in r.removed
    assert r.stats.area_after == pytest.approx(1.0, abs=1e-14)
    assert r.stats.min_angle_deg >= RemeshParameters().sliver_angle_deg
    # with smoothing the particle moves off the edge instead
    r = remesh(cloud, None, params=RemeshParameters(h0=0.1))
    assert cloud.ids[-1] in r.moved and r.stats.n_slivers_left == 0


def test_size_metric_equidistributes_the_indicator():
    h0, ratio = 0.1, 64.0
    cloud, cells = mesh_polygon(SQUARE, h=h0)
    n0 = cloud.n
    prm = RemeshParameters(h0=h0, smooth_quality=0.0)

    def band(c):
        return np.abs(c[:, 0] - 0.5) < 0.05

    for _ in range(4):
        centroid = cloud.x[cells].mean(axis=1)
        w = np.where(band(centroid), ratio, 1.0)
        r = remesh(cloud, cells, params=prm, indicator=w)
        cloud, cells = r.cloud, r.cells
    # w h² = w_ref h0² with w_ref the area mean of w  =>  h = h0 sqrt(w_ref / w) in the band
    area = signed_areas(cloud.x, cells)
    centroid = cloud.x[cells].mean(axis=1)
    w = np.where(band(centroid), ratio, 1.0)
    h = target_size(area, w, h0=h0, h_min=prm.h_min_factor * h0)
    w_ref = np.sum(w * area) / np.sum(area)
    np.testing.assert_allclose(h[band(centroid)], h0 * np.sqrt(w_ref / ratio))
    # no edge in the band is longer than the insertion threshold of its end points
    e = unique_edges(cells)
    length = np.linalg.norm(cloud.x[e[:, 0]] - cloud.x[e[:, 1]], axis=1)
    inner = np.all(np.abs(cloud.x[e][:, :, 0] - 0.5) < 0.03, axis=1)
    assert length[inner].max() <= prm.insert_factor * h0 * np.sqrt(w_ref / ratio) * (1 + 1e-12)
    assert cloud.n > n0
    # the initial edges (about 0.07) were longer than that bound: the band was refined
    assert prm.insert_factor * h0 * np.sqrt(w_ref / ratio) < 0.8 * length[~inner].mean()


def test_protected_particles_are_neither_removed_nor_moved():
    cloud, cells = mesh_polygon(SQUARE, h=0.05)
    bottom = cloud.ids[(cloud.x[:, 1] < 1e-12)]
    interior = cloud.ids[(np.abs(cloud.x[:, 0] - 0.5) < 0.2) & (np.abs(cloud.x[:, 1] - 0.5) < 0.2)]
    cloud.protected = np.concatenate([bottom, interior])
    x_prot = cloud.x[cloud.index_of(cloud.protected)].copy()
    # strong compression: crowding everywhere along x
    cloud.x = _pure_strain(cloud.x, 0.4)
    x_prot = _pure_strain(x_prot, 0.4)
    r = remesh(cloud, cells, params=RemeshParameters(h0=0.05))
    assert r.stats.n_removed > 0 and r.stats.n_removed_boundary > 0
    assert not np.any(np.isin(cloud.protected, r.removed))
    np.testing.assert_array_equal(r.cloud.x[r.cloud.index_of(cloud.protected)], x_prot)


def test_insert_ok_keeps_rejected_edges_unsplit():
    """Stretching along x makes every x-edge long; with insertion refused on the right half no
    particle appears there, while the left half is refined as without the filter."""
    cloud, cells = mesh_polygon(SQUARE, h=0.1)
    cloud.x = _pure_strain(cloud.x, -0.5)  # x stretched by e^0.5
    prm = RemeshParameters(h0=0.1, smooth_quality=0.0)
    right = 0.5  # the stretch keeps the centre line x = 0.5

    def left_only(mid):
        return mid[:, 0] < right

    free = remesh(cloud, cells, params=prm)
    kept = remesh(cloud, cells, params=prm, insert_ok=left_only)
    new_free = free.cloud.x[~np.isin(free.cloud.ids, cloud.ids)]
    new_kept = kept.cloud.x[~np.isin(kept.cloud.ids, cloud.ids)]
    assert np.any(new_free[:, 0] > right) and np.any(new_free[:, 0] < right)
    assert not np.any(new_kept[:, 0] > right)
    np.testing.assert_array_equal(
        np.sort(new_kept[:, 0]), np.sort(new_free[new_free[:, 0] < right, 0])
    )


def test_unchanged_cloud_gives_the_same_mesh():
    """CDT of the vertices of a constrained Delaunay mesh is that mesh: every cell has a parent."""
    rng = np.random.default_rng(3)
    cloud, cells = mesh_polygon(SQUARE, h=0.05)
    interior = ~cloud.boundary_mask()
    cloud.x[interior] += rng.uniform(-0.003, 0.003, (np.count_nonzero(interior), 2))
    r0 = remesh(cloud, None, params=RemeshParameters(h0=0.05, smooth_quality=0.0))
    prm = RemeshParameters(h0=0.05, smooth_quality=0.0, insert_factor=10.0, remove_factor=1e-3)
    r1 = remesh(r0.cloud, r0.cells, params=prm)
    assert np.all(r1.parent >= 0)
    np.testing.assert_array_equal(np.sort(r1.parent), np.arange(r0.cells.shape[0]))


def test_match_cells_ignores_vertex_order():
    old = np.array([[1, 2, 3], [3, 4, 5], [7, 8, 9]])
    new = np.array([[5, 3, 4], [2, 3, 1], [1, 2, 4]])
    assert match_cells(old, new).tolist() == [1, 0, -1]


def test_particle_cloud_boundary_without_segments_is_rejected_by_cdt():
    cloud = ParticleCloud.from_arrays(np.random.default_rng(0).random((20, 2)))
    with pytest.raises(RemeshError, match="boundary segments"):
        remesh(cloud, None)


def test_a_protected_interior_particle_that_makes_a_sliver_goes():
    """Protection keeps boundary particles (the contact with the tool, the fixed sides); an
    interior particle protected because it is near the tool, 1e-3 h inside a boundary edge, is
    neither smoothed (protected) nor may it stay: its flat cell stalled Newton at any Δt
    (docs/stability.md, draw 8 of the longer cuts). It goes, the protected boundary particles
    stay, the area is kept."""
    cloud, cells = mesh_polygon(SQUARE, h=0.1)
    seg = cloud.boundary_index()[0]
    mid = 0.5 * (cloud.x[seg[0]] + cloud.x[seg[1]])
    inward = np.array(
        [-(cloud.x[seg[1]] - cloud.x[seg[0]])[1], (cloud.x[seg[1]] - cloud.x[seg[0]])[0]]
    )
    (new_id,) = cloud.add([mid + 1e-3 * inward], fields={})
    edge_ids = cloud.ids[seg]
    cloud.protected = np.concatenate([cloud.protected, edge_ids, [new_id]])
    r = remesh(cloud, None, params=RemeshParameters(h0=0.1))
    assert new_id in r.removed and r.stats.n_slivers_left == 0
    assert np.all(np.isin(edge_ids, r.cloud.ids)) and np.all(np.isin(edge_ids, r.cloud.protected))
    assert r.stats.area_after == pytest.approx(1.0, abs=1e-14)


def _disc_across(centre: np.ndarray, radius: float):
    """``split_at`` of a rigid disc: its point farthest beyond each chord on the material side
    (the chord's left), for chords it reaches across."""

    def split_at(a: np.ndarray, b: np.ndarray) -> np.ndarray:
        t = (b - a) / np.linalg.norm(b - a, axis=1)[:, None]
        inward = np.column_stack([-t[:, 1], t[:, 0]])
        point = centre + radius * inward
        depth = np.einsum("ij,ij->i", point - a, inward)
        foot = np.einsum("ij,ij->i", point - a, t)
        near = np.linalg.norm(0.5 * (a + b) - centre, axis=1) < 2.0 * radius
        across = near & (depth > 0.0) & (foot > 0.0) & (foot < np.linalg.norm(b - a, axis=1))
        return np.where(across[:, None], point, np.nan)

    return split_at


def test_a_boundary_chord_an_obstacle_reaches_across_is_split_on_the_obstacle():
    """A disc between two boundary particles of the top side dips 0.008 (an eighth of their
    distance) below the chord joining them, both particles outside it: the remesh splits that
    chord at the disc's lowest point, so the boundary goes round the disc. The new particle's
    field is the chord's linear interpolant at its foot (exact for a linear field), the area
    lost is the triangle the chord and the new particle make, nothing crosses; without
    ``split_at`` the chord stays (it is not long) and the disc stays inside the body."""
    cloud, cells = mesh_polygon(SQUARE, h=0.1, fields={"f": ()})
    cloud.fields["f"] = cloud.x[:, 0] + 2.0 * cloud.x[:, 1]
    seg = cloud.boundary_index()
    top = seg[(cloud.x[seg[:, 0], 1] > 1 - 1e-12) & (cloud.x[seg[:, 1], 1] > 1 - 1e-12)]
    a, b = cloud.x[top[len(top) // 2, 0]], cloud.x[top[len(top) // 2, 1]]
    radius, dip = 0.02, 0.008
    centre = np.array([0.5 * (a[0] + b[0]) + 0.1 * (b[0] - a[0]), 1.0 + radius - dip])
    assert min(np.linalg.norm(cloud.x - centre, axis=1)) > radius  # every particle outside
    prm = RemeshParameters(h0=0.1)
    plain = remesh(cloud, cells, params=prm)
    split = remesh(cloud, cells, params=prm, split_at=_disc_across(centre, radius))
    assert plain.stats.n_chords_split == 0 and split.stats.n_chords_split == 1
    lowest = centre - [0.0, radius]
    new = ~np.isin(split.cloud.ids, cloud.ids)
    at = np.flatnonzero(np.all(np.abs(split.cloud.x - lowest) < 1e-15, axis=1))
    assert at.size == 1 and new[at[0]] and at[0] in split.cloud.boundary_index()
    assert not np.any(np.all(np.abs(plain.cloud.x - lowest) < 1e-15, axis=1))
    foot = np.array([lowest[0], 1.0])  # on the chord, under the new particle
    np.testing.assert_allclose(split.cloud.fields["f"][at], foot[0] + 2.0 * foot[1], rtol=1e-14)
    lost = 0.5 * abs(b[0] - a[0]) * dip
    assert split.stats.area_after == pytest.approx(1.0 - lost, abs=1e-14)
    assert plain.stats.area_after == pytest.approx(1.0, abs=1e-14)
    x, boundary = split.cloud.x, split.cloud.boundary_index()
    assert segment_crossings(x, boundary) == 0 and np.all(signed_areas(x, split.cells) > 0)
