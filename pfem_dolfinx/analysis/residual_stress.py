"""The residual-stress profile below a machined surface (docs/surface.md), on rank-0 arrays.

After the cool-down (:mod:`pfem_dolfinx.analysis.cool_down`) the cell stresses of the workpiece
are averaged over a stretch ``[x_a, x_b]`` of machined surface, in bins of depth below the local
surface (area-weighted means of the cells whose centroids fall in each bin): the classic profile
σ_xx(depth) of an X-ray diffraction measurement. The stress is the Kirchhoff stress
dev τ + p 1 (Cauchy to the relative volume change, below 1e-3 here); σ_xx is along the cutting
direction, σ_yy normal to the surface.
"""

from __future__ import annotations

import dataclasses

import numpy as np

__all__ = [
    "STRESS_COLUMNS",
    "Profile",
    "cell_stress",
    "depth_profile",
    "profile_columns",
    "profile_summary",
    "section_resultant",
    "surface_height",
]

#: residual_stress.csv's first columns; the material model's internal variables follow (their
#: ``column`` names: ``rho_i_per_m2``, ``c_v``), then ``eps_p`` (:func:`profile_columns`).
STRESS_COLUMNS = ("depth_m", "sigma_xx_Pa", "sigma_yy_Pa", "sigma_xy_Pa")


def profile_columns(internal_columns: tuple[str, ...] = ()) -> tuple[str, ...]:
    """The columns of residual_stress.csv for a model with these internal-variable columns."""
    return (*STRESS_COLUMNS, *internal_columns, "eps_p")


@dataclasses.dataclass(frozen=True)
class Profile:
    """A depth profile: bin-centre depths (m) and the area-weighted means of each column."""

    depth: np.ndarray
    values: np.ndarray  # (bins, columns)
    columns: tuple[str, ...] = ()  # the names of the value columns (after depth_m)

    def column(self, name: str) -> np.ndarray:
        return self.values[:, self.columns.index(name)]


def cell_stress(cells: np.ndarray, tau_dev: np.ndarray, p_nodal: np.ndarray) -> np.ndarray:
    """Cell stresses ``[σ_xx, σ_yy, σ_zz, σ_xy]`` (Pa): the deviatoric Kirchhoff stress plus the
    pressure at the centroid (the mean of the cell's P1 values)."""
    s = np.array(tau_dev, dtype=float, copy=True)
    s[:, :3] += p_nodal[cells].mean(axis=1)[:, None]
    return s


def surface_height(
    x: np.ndarray, boundary: np.ndarray, x_range: tuple[float, float], y_range: tuple[float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """The machined surface over ``x_range``: the boundary nodes there with ``y`` inside
    ``y_range`` (above the bottom, below the chip), sorted by x: ``(xs, ys)``."""
    nodes = np.unique(boundary)
    px, py = x[nodes, 0], x[nodes, 1]
    sel = (px >= x_range[0]) & (px <= x_range[1]) & (py > y_range[0]) & (py < y_range[1])
    order = np.argsort(px[sel])
    return px[sel][order], py[sel][order]


def depth_profile(
    x: np.ndarray,
    cells: np.ndarray,
    values: np.ndarray,
    surface: tuple[np.ndarray, np.ndarray],
    *,
    depth: float,
    bin_width: float,
    columns: tuple[str, ...] = (),
) -> Profile:
    """Area-weighted means of the cell ``values`` (cells, k) in depth bins below ``surface``
    (``columns``: the names of the k columns, for :meth:`Profile.column`).

    A cell belongs to the bin of its centroid's depth ``y_s(x_c) − y_c`` (``y_s`` linear between
    the surface nodes) when its centroid lies over the surface's x range; empty bins are dropped.
    """
    xs, ys = surface
    X = x[cells][:, :, :2]
    c = X.mean(axis=1)
    a, b = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    area = 0.5 * np.abs(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    over = (c[:, 0] >= xs[0]) & (c[:, 0] <= xs[-1]) if xs.size >= 2 else np.zeros(len(c), bool)
    d = np.interp(c[:, 0], xs, ys) - c[:, 1] if xs.size >= 2 else np.zeros(len(c))
    nbins = max(1, int(round(depth / bin_width)))
    k = np.floor(d / bin_width).astype(int)
    sel = over & (d >= 0.0) & (k < nbins)
    weight = np.bincount(k[sel], weights=area[sel], minlength=nbins)
    sums = np.stack(
        [np.bincount(k[sel], weights=area[sel] * v[sel], minlength=nbins) for v in values.T],
        axis=1,
    )
    keep = weight > 0.0
    return Profile((np.arange(nbins)[keep] + 0.5) * bin_width, sums[keep] / weight[keep, None],
                   tuple(columns))  # fmt: skip


def section_resultant(
    x: np.ndarray, cells: np.ndarray, sigma: np.ndarray, x_cut: float
) -> tuple[float, float]:
    """The x-force across the section x = ``x_cut`` in the discrete (weak) sense, and its scale.

    With w the P1 field equal to 1 at the nodes right of the section and 0 elsewhere,
    ``F = ∫ (σ_xx ∂w/∂x + σ_xy ∂w/∂y) dA`` is the x-force the cells straddling the section pass
    to the nodes right of it (the momentum residual's virtual work for w, on the configuration
    the stresses are in equilibrium on): the resultant of σ_xx over the cross-section as the
    P1/DG0 discretization sees it. A part loaded along x only across that section (no tool, no
    x-reaction on its side) has F = 0 up to the Newton tolerance; a line integral of the
    cellwise-constant σ_xx would scatter by the stress change across one cell instead. The
    scale is ``∫ |σ_xx| |∂w/∂x| dA``.

    Args:
        x: Node positions (n, 2) of the equilibrium configuration.
        cells: Triangles (m, 3).
        sigma: Cell stresses ``[σ_xx, σ_yy, σ_zz, σ_xy]`` (m, 4).
        x_cut: The section.
    """
    X = x[cells][:, :, :2]
    w = (X[:, :, 0] > x_cut).astype(float)
    a, b = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    det = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
    dw1, dw2 = w[:, 1] - w[:, 0], w[:, 2] - w[:, 0]
    gx = (dw1 * b[:, 1] - dw2 * a[:, 1]) / det  # ∇w of the linear interpolant
    gy = (dw2 * a[:, 0] - dw1 * b[:, 0]) / det
    area = 0.5 * np.abs(det)
    force = np.sum(area * (sigma[:, 0] * gx + sigma[:, 3] * gy))
    return float(force), float(np.sum(area * np.abs(sigma[:, 0] * gx)))


def profile_summary(profile: Profile) -> dict[str, float | None]:
    """The figures of a residual-stress profile: σ_xx at the surface (the first bin), its
    minimum and where, and the affected depth: the depth below which |σ_xx| stays under 10 % of
    its peak (the bin centre of the deepest bin above it; None if that is the last bin)."""
    keys = ("residual_sigma_xx_surface_Pa", "residual_sigma_xx_min_Pa",
            "residual_sigma_xx_min_depth_m", "affected_depth_m")  # fmt: skip
    if profile.depth.size == 0:
        return dict.fromkeys(keys)
    sxx, d = profile.column("sigma_xx_Pa"), profile.depth
    k = int(np.argmin(sxx))
    above = np.flatnonzero(np.abs(sxx) >= 0.1 * np.max(np.abs(sxx)))
    # None when the profile ends before |σ_xx| has fallen (a deeper cut.residual_depth_m)
    affected = float(d[above[-1]]) if above[-1] < d.size - 1 else None
    return dict(zip(keys, (float(sxx[0]), float(sxx[k]), float(d[k]), affected), strict=True))
