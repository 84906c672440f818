"""Tool geometry (docs/model.md §1, §6): signed distance and normal of the rounded-edge tool and
platens.

Checks against geometry that holds by construction: the lowest point and the faces lie on the
zero level set, the distance to a face point moved along its normal is that move, |∇d| = 1 and
∇d equals the returned normal (central differences), and translation with the tool velocity.
"""

import math

import numpy as np
import pytest

from pfem_dolfinx.contact.bodies import CuttingTool, Platen, ToolGeometry

RNG = np.random.default_rng(7)


def _tool(**kw):
    geo = ToolGeometry(**kw)
    return geo, CuttingTool(geo, lowest_point=(1e-3, 2e-3), velocity=(-3.0, 0.0))


@pytest.mark.parametrize("rake", [-20.0, -6.0, 0.0, 20.0])
@pytest.mark.parametrize("radius", [0.0, 5e-6, 30e-6, 80e-6])
def test_faces_and_lowest_point_on_zero_level(rake, radius):
    geo, tool = _tool(rake_angle_deg=rake, edge_radius_m=radius)
    d, g = tool.signed_distance(np.array([[1e-3, 2e-3]]))
    assert abs(d[0]) < 1e-15
    if radius > 0:
        np.testing.assert_allclose(g[0], [0.0, -1.0], atol=1e-12)  # bottom of the edge arc
    # A point on the straight part of the rake face, well above the edge arc.
    d_r, d_f = geo.directions()
    beta = math.radians(geo.wedge_angle_deg)
    tangent = radius / math.tan(beta / 2)  # distance from the sharp corner to the arc's end
    corner = tool._sharp[0]
    n_r = np.array([-d_r[1], d_r[0]])  # outward rake normal (towards the chip side, -x)
    on_face = corner + (tangent + 0.3e-3) * d_r
    for delta in (0.0, 1e-6, -1e-6, 2e-5):
        d, g = tool.signed_distance((on_face + delta * n_r)[None, :])
        assert d[0] == pytest.approx(delta, abs=1e-15)
        np.testing.assert_allclose(g[0], n_r, atol=1e-12)


def test_gradient_is_normal_and_unit():
    _, tool = _tool(edge_radius_m=30e-6)
    centre = tool.edge_centre
    pts = centre + RNG.uniform(-2e-4, 2e-4, size=(400, 2))
    d, g = tool.signed_distance(pts)
    np.testing.assert_allclose(np.linalg.norm(g, axis=1), 1.0, atol=1e-12)
    h = 1e-9  # central differences: error O(h² d''') with |d''| <= 1/r_beta ≈ 3e4/m
    fd = np.stack(
        [
            (tool.signed_distance(pts + h * e)[0] - tool.signed_distance(pts - h * e)[0]) / (2 * h)
            for e in np.eye(2)
        ],
        axis=1,
    )
    # exclude the medial axis (inside, where two faces are equidistant: d is not differentiable)
    smooth = (d > 0) | (np.abs(fd - g).max(axis=1) < 1e-3)
    assert smooth.mean() > 0.9
    np.testing.assert_allclose(fd[smooth], g[smooth], atol=1e-5)


def test_moves_with_velocity():
    _, tool = _tool()
    pts = RNG.uniform(0, 3e-3, size=(50, 2))
    d0, g0 = tool.signed_distance(pts, t=0.0)
    d1, g1 = tool.signed_distance(pts + np.array([-3.0, 0.0]) * 1e-4, t=1e-4)
    np.testing.assert_allclose(d1, d0, atol=1e-16)
    np.testing.assert_allclose(g1, g0, atol=1e-12)


def test_outline_lies_on_surface():
    _, tool = _tool(edge_radius_m=30e-6)
    d, _ = tool.signed_distance(tool.outline())
    assert np.abs(d).max() < 1e-15


def test_platen():
    platen = Platen(point=(0.0, 1.0), normal=(0.0, -1.0), velocity=(0.0, -0.5))
    d, g = platen.signed_distance(np.array([[0.3, 0.9], [0.0, 1.2]]), t=0.2)
    np.testing.assert_allclose(d, [0.0, -0.3], atol=1e-15)
    np.testing.assert_allclose(g, [[0, -1], [0, -1]])


def test_impossible_geometry_rejected():
    with pytest.raises(ValueError, match="wedge angle"):
        ToolGeometry(rake_angle_deg=80.0, clearance_angle_deg=10.0)
    with pytest.raises(ValueError, match="edge radius"):
        ToolGeometry(edge_radius_m=1e-3)


@pytest.mark.parametrize("rake", [-15.0, -6.0, 10.0])
def test_edge_reach_across_a_chord_is_the_arc_apex_beyond_it(rake):
    """A chord perpendicular to a normal n of the edge arc, at δ inside the arc's apex
    C + r_β n, with the material on its left: the edge reaches across it by δ at the apex
    exactly; turned round (material on the other side) it does not; and a chord far from the
    edge (the bottom of the workpiece under the tool) does not, whatever the side."""
    g = ToolGeometry(rake_angle_deg=rake, clearance_angle_deg=7.0, edge_radius_m=30e-6)
    tool = CuttingTool(g, lowest_point=(1e-3, 2e-3), velocity=(-3.0, 0.0))
    t = 1e-4
    c, r = tool.edge_centre + tool.offset(t), g.edge_radius_m
    start = math.radians(180.0 - rake)  # the rake face's outward normal
    for frac in (0.05, 0.5, 0.95):  # normals inside the arc's span, rake to flank
        phi = start + frac * math.radians(90.0 + 7.0 + rake)
        n = np.array([math.cos(phi), math.sin(phi)])
        tangent = np.array([n[1], -n[0]])  # n is the left normal of the chord a → b
        for delta in (0.2 * r, 0.9 * r, 1.5 * r):
            foot = c + (r - delta) * n
            a, b = foot - 40e-6 * tangent, foot + 25e-6 * tangent
            depth, point = tool.edge_beyond_chords(a[None], b[None], t)
            np.testing.assert_allclose(depth, [delta], rtol=1e-12)
            np.testing.assert_allclose(point, [c + r * n], rtol=0, atol=1e-15)
            assert abs(tool.signed_distance(point, t)[0][0]) < 1e-15
            depth_back, _ = tool.edge_beyond_chords(b[None], a[None], t)
            assert depth_back[0] == 0.0
    bottom = np.array([[c[0] + 50e-6, c[1] - 1.5e-3], [c[0] - 50e-6, c[1] - 1.5e-3]])
    for a, b in (bottom, bottom[::-1]):
        assert tool.edge_beyond_chords(a[None], b[None], t)[0][0] == 0.0


def test_edge_reach_outside_the_arc_span_is_an_end_of_the_arc():
    """A chord whose inward normal is turned 30° past the rake end of the arc's normals meets
    the arc at that end, the tangent point of the rake face."""
    g = ToolGeometry(rake_angle_deg=-6.0, clearance_angle_deg=6.0, edge_radius_m=30e-6)
    tool = CuttingTool(g)
    c, r = tool.edge_centre, g.edge_radius_m
    d_r, _ = g.directions()
    n_rake = np.array([-d_r[1], d_r[0]])  # (−cos γ, sin γ): the rake face's outward normal
    tangent_point = c + r * n_rake
    turn = math.radians(-30.0)  # 30° clockwise of the span's rake end, 75° from its middle
    n = np.array([[math.cos(turn), -math.sin(turn)], [math.sin(turn), math.cos(turn)]]) @ n_rake
    tangent = np.array([n[1], -n[0]])
    foot = tangent_point - 5e-6 * n
    depth, point = tool.edge_beyond_chords(
        (foot - 20e-6 * tangent)[None], (foot + 20e-6 * tangent)[None]
    )
    np.testing.assert_allclose(point, [tangent_point], rtol=0, atol=1e-15)
    np.testing.assert_allclose(depth, [5e-6], rtol=1e-9)
