"""Measurements of a cut: the 95 % half-width of a steady mean, the parts of the tool surface,
point sampling of cell fields (docs/validation.md).

The half-width is checked on synthetic AR(1) histories, whose mean is known (0) and whose
variance of the mean is known in closed form: for y_i = φ y_{i−1} + e_i with unit innovations,
Var(ȳ) → 1/(n (1 − φ)²) for n ≫ 1/(1 − φ). The coverage of a 95 % interval over N independent
replicas is a binomial proportion: sd = √(0.95 · 0.05 / N) = 1.1 % for N = 400, so a correct
method lands in [0.90, 0.99] (−4.5 / +3.6 sd); batch means with too few correlation lengths per
batch fall below it, and the naive i.i.d. interval (the negative control) far below.
"""

import math

import numpy as np
import pytest
from scipy import stats

from pfem_dolfinx.analysis import measurements
from pfem_dolfinx.contact.bodies import SURFACE_PARTS, CuttingTool, ToolGeometry

REPLICAS = 400


def _ar1(rng, phi, n):
    e = rng.normal(size=n + 200)
    y = np.empty_like(e)
    y[0] = e[0]
    for i in range(1, e.size):
        y[i] = phi * y[i - 1] + e[i]
    return y[200:]  # stationary part


@pytest.mark.parametrize(("phi", "samples"), [(0.0, 400), (0.8, 400), (0.95, 1000)])
def test_batch_means_cover_the_mean_of_a_correlated_history(phi, samples):
    """Coverage and width of the 95 % interval; the histories hold 25–400 correlation lengths
    (at φ = 0.95 and 400 samples, 10 of them, the coverage drops to ≈ 0.89: a window of a cut
    should hold at least ~20 correlation lengths for the half-width to be trusted)."""
    rng = np.random.default_rng(11)
    s = np.arange(samples, dtype=float)
    covered, naive_covered, widths = 0, 0, []
    for _ in range(REPLICAS):
        y = _ar1(rng, phi, samples)
        corr = measurements.correlation_length(s, y)
        half, n_b = measurements.batch_means_ci95(s, y, measurements.BATCH_CORRELATIONS * corr)
        assert n_b >= 2 and math.isfinite(half)
        covered += abs(y.mean()) <= half
        widths.append(half)
        naive = stats.t.ppf(0.975, samples - 1) * y.std(ddof=1) / math.sqrt(samples)
        naive_covered += abs(y.mean()) <= naive
    assert 0.90 <= covered / REPLICAS <= 0.99
    # the mean half-width is the closed form 1.96 √Var(ȳ), to the scatter of a few batches
    exact = 1.96 / (math.sqrt(samples) * (1.0 - phi))
    assert 0.7 * exact < np.mean(widths) < 1.3 * exact
    if phi >= 0.8:  # negative control: ignoring the correlation undercovers grossly
        assert naive_covered / REPLICAS < 0.65


def test_correlation_length_of_ar1():
    """The integrated correlation length of AR(1) is (1 + φ)/(1 − φ) samples."""
    rng = np.random.default_rng(5)
    s = np.arange(20000, dtype=float) * 1e-6
    for phi in (0.0, 0.5, 0.9):
        got = measurements.correlation_length(s, _ar1(rng, phi, s.size))
        assert got == pytest.approx(1e-6 * (1 + phi) / (1 - phi), rel=0.15)


def test_half_width_is_undefined_below_two_batches():
    s = np.linspace(0.0, 1.0, 50)
    half, n_b = measurements.batch_means_ci95(s, np.sin(s), 0.6)
    assert math.isnan(half) and n_b == 1


def test_steady_statistics_means_are_those_of_the_window():
    s = np.linspace(0.0, 1e-3, 500)
    rng = np.random.default_rng(2)
    Fc = 1000.0 * (1.0 - np.exp(-s / 2e-5)) + rng.normal(0.0, 5.0, s.size)
    Ff = 0.5 * Fc
    st = measurements.steady_statistics(s, Fc, Ff, window=1e-4, tolerance=0.02)
    assert st.steady and st.rows.sum() > 100
    assert st.Fc_mean == pytest.approx(Fc[st.rows].mean(), rel=1e-15)
    # white noise of sd 5 N over the window: the half-width is ≈ 1.96 · 5/√n
    n = st.rows.sum()
    assert 0.5 * 1.96 * 5 / math.sqrt(n) < st.Fc_ci95 < 2.0 * 1.96 * 5 / math.sqrt(n)


def test_steady_means_are_means_over_travel_not_over_rows():
    """A steady history F = 1000 N sampled every 1 µm, with a cut-back sequence that puts 500
    extra rows at 600 N within 0.1 µm of travel at 0.5 mm: the mean over travel is the integral
    mean, 1000 − 400 · 0.1 µm / (the window's travel), while the plain mean of the rows is below
    900 N (857 N here)."""
    s = np.arange(1, 1001) * 1e-6
    F = np.full(s.size, 1000.0)
    dense = 0.5e-3 + np.linspace(1e-10, 1e-7, 500)
    s = np.sort(np.concatenate([s, dense]))
    F = np.where(np.isin(s, dense), 600.0, 1000.0)
    st = measurements.steady_statistics(s, F, 0.5 * F, window=1e-4, tolerance=0.05)
    # the dip's rows stand for the 0.1 µm they span; the window's travel is that of its rows
    # (its first row's own step included)
    travel = st.end - s[np.flatnonzero(st.rows)[0] - 1]
    expected = 1000.0 - 400.0 * (dense[-1] - 0.5e-3) / travel
    assert st.start <= 0.5e-3
    assert st.Fc_mean == pytest.approx(expected, rel=1e-9)
    assert F[st.rows].mean() < 0.9 * st.Fc_mean  # a plain row mean: 857 N
    assert st.mean(F) == pytest.approx(st.Fc_mean, rel=1e-15)


def test_surface_parts_of_the_rounded_tool():
    """Points just outside the rake face, the edge arc and the flank face are classified by the
    face their nearest surface point lies on; the parts are in the order of SURFACE_PARTS."""
    g = ToolGeometry(rake_angle_deg=-6.0, clearance_angle_deg=6.0, edge_radius_m=30e-6)
    tool = CuttingTool(g, lowest_point=(1e-3, 0.5e-3), velocity=(-3.0, 0.0))
    t = 1e-4
    polyline = tool.contact_polyline(t, points_per_arc=64)
    gap, normal = tool.signed_distance(polyline, t)
    assert np.max(np.abs(gap)) < 1e-12
    outside = polyline + 1e-6 * normal  # 1 µm off the surface
    part = tool.surface_part(outside, t)
    assert part[0] == SURFACE_PARTS.index("rake") and part[-1] == SURFACE_PARTS.index("flank")
    arc = part[2:-2]  # the arc points of the polyline (ends excluded: they touch the faces)
    assert np.all(arc == SURFACE_PARTS.index("edge"))
    # along the rake and flank faces
    d_r, d_f = g.directions()
    c = tool.edge_centre + tool.offset(t)
    n_r = np.array([-d_r[1], d_r[0]])  # outward normal of the rake face (towards the chip)
    for k in (0.2, 0.5):
        p = c + g.edge_radius_m * n_r + k * g.rake_length_m * d_r + 1e-6 * n_r
        assert tool.surface_part(p[None], t)[0] == SURFACE_PARTS.index("rake")
    n_f = np.array([d_f[1], -d_f[0]])
    p = c + g.edge_radius_m * n_f + 0.3 * g.flank_length_m * d_f + 1e-6 * n_f
    assert tool.surface_part(p[None], t)[0] == SURFACE_PARTS.index("flank")


def _chip_polygon(tool, t, *, gap, thickness, length):
    """A straight chip along the rake face as a closed boundary: the strip gap < η < gap +
    thickness, 0 < ξ < length, in the tool frame of ``chip_thickness``; boundary segments."""
    g = tool.geometry
    gamma = math.radians(g.rake_angle_deg)
    e_r = np.array([math.sin(gamma), math.cos(gamma)])
    n_r = np.array([-math.cos(gamma), math.sin(gamma)])
    centre = tool.edge_centre + tool.offset(t)
    rake_point = centre + g.edge_radius_m * n_r
    low = centre - np.array([0.0, g.edge_radius_m])
    xi0 = (rake_point - low) @ e_r
    xs, etas = np.linspace(0.0, length, 40), (gap, gap + thickness)
    inner = [rake_point + (x - xi0) * e_r + etas[0] * n_r for x in xs]
    outer = [rake_point + (x - xi0) * e_r + etas[1] * n_r for x in xs[::-1]]
    x = np.array(inner + outer)
    seg = np.column_stack([np.arange(len(x)), np.roll(np.arange(len(x)), -1)])
    return x, seg


@pytest.mark.parametrize("gap_tips", [0.0, 0.5, 3.0, 20.0])
def test_chip_thickness_on_and_off_the_rake_face(gap_tips):
    """A chip 0.3 mm thick lying on the rake face, or lifted off it by up to 20 tip spacings
    (a chip that has left the face above the contact length): the thickness is the chip's,
    not the gap (the nearest crossing of a lifted chip is its inner side)."""
    g = ToolGeometry(rake_angle_deg=-6.0, clearance_angle_deg=6.0, edge_radius_m=30e-6)
    tool = CuttingTool(g, lowest_point=(6e-3, 1.45e-3), velocity=(-3.0, 0.0))
    f, tip, h = 0.15e-3, 10e-6, 0.3e-3
    x, seg = _chip_polygon(tool, 2e-4, gap=gap_tips * tip, thickness=h, length=1.0e-3)
    got = measurements.chip_thickness(x, seg, tool, 2e-4, feed=f, tip=tip)
    assert got == pytest.approx(h, rel=1e-9)


def test_sample_cells_finds_the_containing_triangle():
    vertices = np.array([[[0, 0], [1, 0], [0, 1]], [[1, 0], [1, 1], [0, 1]]], dtype=float)
    values = np.array([[1.0], [2.0]])
    got = measurements.sample_cells(vertices, values, np.array([[0.2, 0.2], [0.8, 0.8], [2, 2]]))
    assert got[0, 0] == 1.0 and got[1, 0] == 2.0 and math.isnan(got[2, 0])


def test_wear_profiles_average_over_travel_and_survive_a_checkpoint():
    """The steady-window mean of the recorded wear profiles (docs/wear.md) weighs each step by
    the travel it stands for; a point where a step had no node near the tool (T = NaN) is left
    out of that point's mean only; the profiles go through the checkpoint arrays unchanged."""
    from mpi4py import MPI

    g = ToolGeometry(rake_angle_deg=-6.0, clearance_angle_deg=6.0, edge_radius_m=30e-6)
    tool = CuttingTool(g, lowest_point=(1e-3, 0.5e-3), velocity=(-3.0, 0.0))
    surface = measurements.ToolSurface(tool, feed=1e-4, tip=2e-5, comm=MPI.COMM_SELF)
    n = surface.grid.size
    first = np.array([np.full(n, 1e9), np.full(n, 1.0), np.full(n, 900.0), np.full(n, 2e-9)])
    second = first * 3.0
    second[2, :10] = np.nan  # no node near the tool there in this step
    surface.wear_profiles = [(1e-4, first), (3e-4, second)]  # the second stands for 2e-4 m
    mean = surface.mean_wear_profile((0.0, 1.0))
    np.testing.assert_allclose(mean[[0, 1, 3]], (first + 2 * second)[[0, 1, 3]] / 3, rtol=1e-14)
    np.testing.assert_allclose(mean[2, :10], 900.0, rtol=1e-14)  # the first step's alone
    np.testing.assert_allclose(mean[2, 10:], (900.0 + 2 * 2700.0) / 3, rtol=1e-14)
    assert surface.mean_wear_profile((2e-4, 2.5e-4)) is None  # nothing recorded there
    restored = measurements.ToolSurface(tool, feed=1e-4, tip=2e-5, comm=MPI.COMM_SELF)
    restored.restore_profiles({"contact_travel": np.zeros(0),
                               "contact_profiles": np.zeros((0, 2, n)),
                               **{k: v for k, v in surface.profile_arrays().items()
                                  if k.startswith("wear")}})  # fmt: skip
    np.testing.assert_array_equal(restored.mean_wear_profile((0.0, 1.0)), mean)
