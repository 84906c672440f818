"""Post-processing on rank 0: gather P1/DG0 fields of a distributed mesh and draw PNG snapshots.

Values are gathered through the dofmap and the index maps (global dof numbers), never by assuming
that dofs and geometry nodes share a layout, so the pictures are the same in serial and parallel.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import numpy as np
from dolfinx import fem

from pfem_dolfinx.units import ZERO_C_IN_K

__all__ = [
    "GatheredMesh",
    "gather_mesh",
    "gather_p1",
    "plot_contact_stress",
    "plot_cut",
    "plot_fields",
    "plot_forces",
    "plot_tool_wear",
]


def gather_p1(f: fem.Function) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """Gather a P1 field to rank 0 as (points (N,2), triangles (M,3), values (N, bs)).

    Args:
        f: A scalar or vector P1 Function.

    Returns:
        The triangulation and values on rank 0; None on the other ranks.
    """
    V = f.function_space
    domain = V.mesh
    comm = domain.comm
    imap = V.dofmap.index_map
    bs = V.dofmap.index_map_bs
    n_owned = imap.size_local
    tdim = domain.topology.dim
    n_cells = domain.topology.index_map(tdim).size_local
    local_dofs = V.dofmap.list[:n_cells]
    ghosts_global = imap.local_to_global(
        np.arange(imap.size_local + imap.num_ghosts, dtype=np.int32)
    )
    cells_global = ghosts_global[local_dofs]
    coords = V.tabulate_dof_coordinates()[:n_owned, :2]
    values = f.x.array.reshape(-1, bs)[:n_owned]
    owned_global = ghosts_global[:n_owned]
    parts = comm.gather((owned_global, coords, values, cells_global), root=0)
    if comm.rank != 0:
        return None
    n_global = imap.size_global
    xy = np.zeros((n_global, 2))
    vals = np.zeros((n_global, bs))
    tris = []
    for g, c, v, cells in parts:
        xy[g] = c
        vals[g] = v
        tris.append(cells)
    return xy, np.concatenate(tris), vals


@dataclasses.dataclass(frozen=True)
class GatheredMesh:
    """A mesh context's converged fields on rank 0, for pictures.

    Attributes:
        x: Node positions (N, 2), input (particle) order.
        cells: Triangles (M, 3) into ``x``.
        state: Cell variables (:class:`~pfem_dolfinx.materials.MaterialState`, M cells).
        p: Nodal pressure (N,).
        T_C: Nodal temperature in °C (N,), or None without heat.
    """

    x: np.ndarray
    cells: np.ndarray
    state: Any
    p: np.ndarray
    T_C: np.ndarray | None


def gather_mesh(mesh: Any) -> GatheredMesh | None:
    """The converged fields of a :class:`~pfem_dolfinx.pfem.mesh_context.MeshContext` on rank 0
    (None on the other ranks; every rank must call it)."""
    from pfem_dolfinx.fe.parallel import (
        gather_cell_data,
        gather_cells,
        gather_nodal,
        gather_positions,
    )

    x, cells = gather_positions(mesh.domain), gather_cells(mesh.domain)
    rows = gather_cell_data(mesh.fill_cell_data())
    p = gather_nodal(mesh.step.p_n, mesh.node_map_p)
    T = gather_nodal(mesh.heat.T_n, mesh.node_map_T) if mesh.heat is not None else None
    if mesh.domain.comm.rank != 0:
        return None
    return GatheredMesh(
        x, cells, mesh.layout.unpack(rows), p, None if T is None else T - ZERO_C_IN_K
    )


def plot_fields(
    path: str | Path,
    panels: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]],
    *,
    title: str = "",
) -> None:
    """Draw one colour map per panel (name, points, triangles, nodal values) into a PNG.

    Args:
        path: PNG file to write.
        panels: ``(label, points (N,2), triangles (M,3), values)`` per panel; values per node
            (N,) are drawn smoothly, values per cell (M,) flat.
        title: Figure title.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.6), squeeze=False)
    for ax, (label, xy, tris, values) in zip(axes[0], panels, strict=True):
        tri = Triangulation(xy[:, 0], xy[:, 1], tris)
        if len(values) == len(tris) and len(tris) != len(xy):  # one value per cell
            art = ax.tripcolor(tri, facecolors=values, cmap="viridis")
        else:
            art = ax.tripcolor(tri, values, shading="gouraud", cmap="viridis")
        ax.triplot(tri, lw=0.15, color="k", alpha=0.3)
        ax.set_aspect("equal")
        ax.set_title(label)
        fig.colorbar(art, ax=ax, shrink=0.8)
    _save(fig, path, suptitle=title)


def plot_cut(
    path: str | Path,
    x: np.ndarray,
    cells: np.ndarray,
    panels: list[tuple[str, np.ndarray]],
    *,
    tool: np.ndarray,
    box: tuple[float, float, float, float],
    title: str = "",
    tool_panel: tuple[str, np.ndarray, np.ndarray, np.ndarray] | None = None,
) -> None:
    """Snapshots of a cut: one colour map per panel, the chip outline and the tool, in mm.

    Args:
        path: PNG file to write.
        x: Particle positions (N, 2) (m).
        cells: Triangles (M, 3).
        panels: ``(label, values)`` with values per node (N,) or per cell (M,).
        tool: Closed outline of the tool (K, 2) (m).
        box: Region drawn, (x0, x1, y0, y1) (m).
        title: Figure title.
        tool_panel: ``(label, tool points (K, 2), tool triangles, values per tool cell)``: one
            more panel, the tool coloured by its own field (a thermo-elastic tool's stress).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.tri import Triangulation

    from pfem_dolfinx.pfem.geometry import boundary_edges

    mm = 1e3
    tri = Triangulation(mm * x[:, 0], mm * x[:, 1], cells)
    edges = boundary_edges(cells)
    ncol = 2
    nrow = (len(panels) + (tool_panel is not None) + 1) // 2
    fig, axes = plt.subplots(nrow, ncol, figsize=(6.0 * ncol, 4.6 * nrow), squeeze=False)
    for ax in axes.ravel()[len(panels) :]:
        ax.set_visible(False)
    for ax, (label, values) in zip(axes.ravel(), panels, strict=False):
        values = np.asarray(values, dtype=np.float64)
        positive = values[values > 0]
        log_scale = label.startswith(("ρ", "effective plastic strain rate")) and positive.size
        shown = np.log10(np.maximum(values, positive.min())) if log_scale else values
        if len(values) == len(cells) and len(cells) != len(x):
            art = ax.tripcolor(tri, facecolors=shown, cmap="inferno")
        else:
            art = ax.tripcolor(tri, shown, shading="gouraud", cmap="inferno")
        for a, b in edges:  # the chip outline (the whole workpiece boundary)
            ax.plot(mm * x[[a, b], 0], mm * x[[a, b], 1], color="c", lw=0.6)
        ax.fill(mm * tool[:, 0], mm * tool[:, 1], color="0.6", ec="k", lw=0.8)
        ax.set_xlim(mm * box[0], mm * box[1])
        ax.set_ylim(mm * box[2], mm * box[3])
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_title(("log10 " if log_scale else "") + label)
        fig.colorbar(art, ax=ax, shrink=0.8)
    if tool_panel is not None:
        label, xt, ct, values = tool_panel
        ax = axes.ravel()[len(panels)]
        ax.set_visible(True)
        tool_tri = Triangulation(mm * xt[:, 0], mm * xt[:, 1], ct)
        art = ax.tripcolor(tool_tri, facecolors=np.asarray(values, float), cmap="viridis")
        for a, b in edges:
            ax.plot(mm * x[[a, b], 0], mm * x[[a, b], 1], color="k", lw=0.6)
        ax.set_xlim(mm * box[0], mm * box[1])
        ax.set_ylim(mm * box[2], mm * box[3])
        ax.set_aspect("equal")
        ax.set_xlabel("x (mm)")
        ax.set_ylabel("y (mm)")
        ax.set_title(label)
        fig.colorbar(art, ax=ax, shrink=0.8)
    _save(fig, path, suptitle=title)


def plot_forces(
    path: str | Path,
    travel: np.ndarray,
    forces: dict[str, list[float]],
    *,
    window: tuple[float, float],
    steady: bool,
    title: str = "",
    ci95: dict[str, float] | None = None,
    means: dict[str, float] | None = None,
    trends: dict[str, float] | None = None,
    segments: np.ndarray | None = None,
) -> None:
    """Force histories against tool travel, with the steady-state window shaded and each steady
    mean annotated (± its 95 % half-width when ``ci95`` gives it). ``means``: the steady means
    to draw (the travel means of summary.json); without it, the plain mean of the rows in the
    window. ``trends``: each force's fitted slope over the window (N per m of travel), drawn
    through its mean at the window's middle; ``segments``: the edges of the chip segments the
    means are over (m of travel), marked at the top."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    s = 1e3 * np.asarray(travel)
    for name, f in forces.items():
        f = np.asarray(f)
        sel = (np.asarray(travel) >= window[0]) & (np.asarray(travel) <= window[1])
        line = ax.plot(s, f, lw=1.0, label=name)[0]
        if np.any(sel):
            m = float((means or {}).get(name, np.mean(f[sel])))
            ax.hlines(m, 1e3 * window[0], 1e3 * window[1], color=line.get_color(), ls="--")
            slope = (trends or {}).get(name, float("nan"))
            if np.isfinite(slope):
                mid, ends = 0.5 * (window[0] + window[1]), np.array(window)
                ax.plot(1e3 * ends, m + slope * (ends - mid), color=line.get_color(), lw=1.6,
                        ls=":", label=f"{name} trend {1e-3 * slope:+.3g} N/mm")  # fmt: skip
            hw = (ci95 or {}).get(name, float("nan"))
            text = f"{m:.0f} ± {hw:.0f} N" if np.isfinite(hw) else f"{m:.0f} N"
            ax.annotate(text, (1e3 * window[1], m), color=line.get_color(), fontsize=8)
    ax.axvspan(1e3 * window[0], 1e3 * window[1], color="0.85", zorder=0,
               label="steady window" if steady else "last window (not steady)")  # fmt: skip
    if segments is not None and len(segments) > 1:
        label = f"chip segments ({len(segments) - 1})"
        for k, edge in enumerate(segments):
            ax.axvline(1e3 * edge, color="0.45", lw=0.6, ls="-", zorder=0,
                       label=label if k == 0 else None)  # fmt: skip
    ax.set_xlabel("tool travel (mm)")
    ax.set_ylabel("force (N)")
    ax.legend(loc="lower right")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    _save(fig, path)


def plot_contact_stress(
    path: str | Path,
    xi: np.ndarray,
    normal: np.ndarray,
    shear: np.ndarray,
    *,
    friction: float,
    arc_bounds: tuple[float, float],
    title: str = "",
) -> None:
    """Normal and shear stress along the tool surface (ξ from the lowest point, up the rake
    face > 0, along the flank < 0), with μ σ_n: where τ < μ σ_n the chip sticks, where
    τ = μ σ_n it slides. The edge arc is shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.5, 4.2))
    s = 1e3 * np.asarray(xi)
    ax.axvspan(1e3 * arc_bounds[1], 1e3 * arc_bounds[0], color="0.9", zorder=0,
               label="edge arc")  # fmt: skip
    ax.plot(s, 1e-6 * np.asarray(normal), lw=1.4, label="normal stress σ_n")
    ax.plot(s, 1e-6 * np.asarray(shear), lw=1.4, label="shear stress τ")
    ax.plot(
        s, 1e-6 * friction * np.asarray(normal), "k:", lw=1.0, label=f"μ σ_n (μ = {friction:g})"
    )
    ax.set_xlabel("distance along the tool surface from its lowest point (mm; rake face > 0)")
    ax.set_ylabel("contact stress (MPa)")
    ax.legend(loc="upper right")
    ax.grid(alpha=0.3)
    if title:
        ax.set_title(title)
    _save(fig, path)


def plot_tool_wear(
    path: str | Path,
    xi: np.ndarray,
    sigma_n: np.ndarray,
    slip: np.ndarray,
    T_K: np.ndarray,
    rate: np.ndarray,
    *,
    arc_bounds: tuple[float, float],
    title: str = "",
) -> None:
    """What Usui's law reads along the tool surface (σ_n, the slip speed v_s, the tool surface
    temperature) and the wear rate it gives, against ξ (from the lowest point, up the rake face
    > 0, along the flank < 0); the edge arc shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(4, 1, figsize=(7.5, 8.0), sharex=True)
    s = 1e3 * np.asarray(xi)
    panels = (
        ("σ_n (MPa)", 1e-6 * np.asarray(sigma_n)),
        ("slip speed v_s (m/s)", np.asarray(slip)),
        ("tool surface T (°C)", np.asarray(T_K) - ZERO_C_IN_K),
        ("wear rate dw/dt (µm/min)", 6e7 * np.asarray(rate)),
    )
    for ax, (label, values) in zip(axes, panels, strict=True):
        ax.axvspan(1e3 * arc_bounds[1], 1e3 * arc_bounds[0], color="0.9", zorder=0)
        ax.plot(s, values, lw=1.4)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("distance along the tool surface from its lowest point "
                        "(mm; rake face > 0, edge arc shaded)")  # fmt: skip
    if title:
        axes[0].set_title(title)
    _save(fig, path)


def plot_residual_stress(
    path: str | Path,
    depth: np.ndarray,
    sigma: dict[str, np.ndarray],
    structure: tuple[str, np.ndarray] | None,
    eps_p: np.ndarray,
    *,
    title: str = "",
) -> None:
    """The residual-stress profile below the machined surface (MPa against depth in µm), and
    the plastic strain left in the layer with, when the model has one, an internal variable
    (``structure``: its label and profile, e.g. the dislocation density)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (top, low) = plt.subplots(2, 1, figsize=(7.0, 6.5), sharex=True)
    d = 1e6 * np.asarray(depth)
    for label, values in sigma.items():
        top.plot(d, 1e-6 * np.asarray(values), marker="o", ms=3, lw=1.4, label=label)
    top.axhline(0.0, color="k", lw=0.8)
    top.set_ylabel("residual stress (MPa)")
    top.legend()
    top.grid(alpha=0.3)
    low.grid(alpha=0.3)
    twin = low
    if structure is not None:
        label, values = structure[0], np.asarray(structure[1])
        (low.semilogy if np.all(values > 0.0) else low.plot)(d, values, color="C3", lw=1.4)
        low.set_ylabel(label, color="C3")
        twin = low.twinx()
    twin.plot(d, eps_p, color="C2", lw=1.4)
    twin.set_ylabel("effective plastic strain", color="C2")
    low.set_xlabel("depth below the machined surface (µm)")
    if title:
        top.set_title(title)
    _save(fig, path)


def _save(fig, path: str | Path, *, suptitle: str = "") -> None:
    """Title, lay out, write the PNG (120 dpi) and free the figure."""
    import matplotlib.pyplot as plt

    if suptitle:
        fig.suptitle(suptitle)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
