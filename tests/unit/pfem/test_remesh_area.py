"""Remeshing conserves area (docs/model.md §7): ≤ 1e-3 relative per remesh in the default (CDT)
mode.

The motions are isochoric (det F = 1), so the exact area is constant; on a straight-sided block
under a linear map the polygon area is constant too, which makes the cumulative drift a check on
top of the per-remesh one.
"""

import numpy as np
import pytest
import triangle

from pfem_dolfinx.pfem.geometry import boundary_edges, polygon_area, signed_areas
from pfem_dolfinx.pfem.particles import ParticleCloud
from pfem_dolfinx.pfem.remesh import RemeshParameters, mesh_polygon, remesh

pytestmark = pytest.mark.serial

SLOT = np.array([[0, 0], [1, 0], [1, 1], [0.55, 1], [0.55, 0.4], [0.45, 0.4], [0.45, 1], [0, 1]])
SQUARE = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)


def _pure_strain(x: np.ndarray, eps: float) -> np.ndarray:
    return np.column_stack([0.5 + (x[:, 0] - 0.5) * np.exp(-eps), x[:, 1] * np.exp(eps)])


def _sine_shear(x: np.ndarray, g: float) -> np.ndarray:
    return np.column_stack([x[:, 0] + g * np.sin(np.pi * x[:, 1]), x[:, 1]])


def _run(poly, h, step, mode, steps):
    cloud, cells = mesh_polygon(poly, h=h, fields={"X0": (2,)})
    cloud.fields["X0"][:] = cloud.x
    out = []
    for _ in range(steps):
        cloud.x = step(cloud.x)
        r = remesh(cloud, cells, params=RemeshParameters(mode=mode, h0=h))
        out.append(r)
        cloud, cells = r.cloud, r.cells
    return out


def test_polygon_area_of_initial_mesh():
    cloud, cells = mesh_polygon(SLOT, h=0.05)
    exact = 1.0 - 0.1 * 0.6
    eps = np.finfo(float).eps
    assert np.sum(signed_areas(cloud.x, cells)) == pytest.approx(exact, abs=100 * eps)
    assert polygon_area(cloud.x, cloud.boundary_index()) == pytest.approx(exact, abs=100 * eps)


@pytest.mark.parametrize(
    ("poly", "h", "step"),
    [
        (SQUARE, 0.05, lambda x: _sine_shear(_pure_strain(x, 0.08), 0.03)),
        (SLOT, 0.03, lambda x: _pure_strain(x, 0.1)),
    ],
    ids=["sheared-block", "closing-slot"],
)
def test_default_mode_area_change_per_remesh(poly, h, step):
    results = _run(poly, h, step, "cdt", 8)
    for r in results:
        assert abs(r.stats.area_change_rel) <= 1e-3
        # the old and new meshes cover the same boundary polygon: area equal to roundoff,
        # except what boundary removal takes (bounded by the budget)
        budget = RemeshParameters().boundary_area_budget
        assert abs(r.stats.area_change_rel) <= budget + 1e3 * np.finfo(float).eps


def test_linear_map_keeps_area_and_material_coordinates():
    """Under x = A X + b (det A = 1) remeshing must keep the area and X(x) linear, exactly."""
    results = _run(SQUARE, 0.05, lambda x: _pure_strain(x, 0.1), "cdt", 6)
    eps_total = 6 * 0.1
    r = results[-1]
    area = np.sum(signed_areas(r.cloud.x, r.cells))
    assert area == pytest.approx(1.0, abs=1e-13)
    # material coordinates of inserted/smoothed particles are P1 interpolants of a field linear
    # in x: exact to roundoff
    x = r.cloud.x
    x0_exact = np.column_stack(
        [0.5 + (x[:, 0] - 0.5) * np.exp(eps_total), x[:, 1] * np.exp(-eps_total)]
    )
    np.testing.assert_allclose(r.cloud.fields["X0"], x0_exact, rtol=0, atol=1e-13)
    assert sum(rr.stats.n_inserted for rr in results) > 0
    assert sum(rr.stats.n_removed for rr in results) > 0


def test_alpha_shape_welds_the_closing_slot_cdt_does_not():
    cdt = _run(SLOT, 0.03, lambda x: _pure_strain(x, 0.1), "cdt", 10)
    alpha = _run(SLOT, 0.03, lambda x: _pure_strain(x, 0.1), "alpha", 10)
    cum_cdt = np.prod([1 + r.stats.area_change_rel for r in cdt]) - 1
    cum_alpha = np.prod([1 + r.stats.area_change_rel for r in alpha]) - 1
    assert abs(cum_cdt) < 1e-12
    # the slot (area 0.06 of 0.94) is partly bridged by α-shape triangles: mass gain
    assert cum_alpha > 1e-2


def test_hole_stays_a_hole():
    """Inner boundary loops (clockwise) are holes: CDT must not fill them (area 1 - 0.16)."""
    v = np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.3, 0.3], [0.7, 0.3], [0.7, 0.7], [0.3, 0.7]])
    seg = np.array([[0, 1], [1, 2], [2, 3], [3, 0], [4, 5], [5, 6], [6, 7], [7, 4]])
    out = triangle.triangulate(
        {"vertices": v.astype(float), "segments": seg, "holes": [[0.5, 0.5]]}, "pq30a0.002"
    )
    x, cells = out["vertices"], out["triangles"].astype(np.int64)
    cells = np.where((signed_areas(x, cells) < 0)[:, None], cells[:, [0, 2, 1]], cells)
    cloud = ParticleCloud.from_arrays(x, boundary=boundary_edges(cells))
    cloud.x = _pure_strain(cloud.x, 0.2)
    r = remesh(cloud, cells, params=RemeshParameters(h0=0.05))
    assert r.stats.area_after == pytest.approx(0.84, abs=1e-13)
    assert r.stats.area_change_rel == pytest.approx(0.0, abs=1e-13)


def _notched_square(tip_angle_deg: float, h: float = 0.05):
    """The unit square with a V-notch from the middle of its top side, 0.3 deep."""
    d = 0.3 * np.tan(np.radians(0.5 * tip_angle_deg))
    poly = np.array([[0, 0], [1, 0], [1, 1], [0.5 + d, 1], [0.5, 0.7], [0.5 - d, 1], [0, 1]])
    cloud, cells = mesh_polygon(poly, h=h)
    tip = int(np.argmin(np.linalg.norm(cloud.x - [0.5, 0.7], axis=1)))
    return cloud, cells, tip


def test_a_notch_narrower_than_the_limit_is_closed_at_its_tip():
    """The tip of a 2° notch is chosen, whatever its protection, with the area of its triangle
    booked on the boundary budget (the chord between its neighbours joins the two faces); a
    10° notch, twice the limit, is not. The remesh then leaves a simple boundary."""
    from pfem_dolfinx.pfem.geometry import segment_crossings, triangle_area_abs
    from pfem_dolfinx.pfem.remesh_steps import BoundaryRemover, closing_notches

    prm = RemeshParameters(h0=0.05)
    cloud, cells, tip = _notched_square(2.0)
    cloud.protected = cloud.ids[[tip]]
    seg = cloud.boundary_index()
    a = int(seg[seg[:, 1] == tip, 0][0])
    c = int(seg[seg[:, 0] == tip, 1][0])
    wedge = float(triangle_area_abs(cloud.x[a], cloud.x[tip], cloud.x[c]))
    area = polygon_area(cloud.x, seg)
    bremover = BoundaryRemover(cloud, prm, area)
    np.testing.assert_array_equal(closing_notches(cloud, prm, bremover), [tip])
    assert bremover.used == pytest.approx(wedge, rel=1e-12)
    r = remesh(cloud, cells, params=prm)
    assert cloud.ids[tip] in r.removed
    assert segment_crossings(r.cloud.x, r.cloud.boundary_index()) == 0
    assert abs(r.stats.area_change_rel) <= prm.boundary_area_budget

    cloud, cells, tip = _notched_square(10.0)
    bremover = BoundaryRemover(cloud, prm, area)
    assert closing_notches(cloud, prm, bremover).size == 0
