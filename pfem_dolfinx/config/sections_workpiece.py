"""The scene sections of the workpiece and its loading: Cook's membrane panel (``[cook]``), the
block of upsetting and cutting (``[workpiece]``), the upsetting platens (``[loading]``) and PFEM
remeshing (``[remesh]``, upsetting and cutting).
"""

from __future__ import annotations

from dataclasses import dataclass

from pfem_dolfinx.config.keys import _f


@dataclass(frozen=True)
class CookSection:
    """Cook's membrane: the tapered panel (0,0), (48,44), (48,60), (0,44), clamped at x = 0.

    The classical benchmark geometry in consistent units (lengths in m, E in Pa, load in N per m
    of depth); the right edge (x = 48, height 16) carries a uniform vertical shear traction.
    """

    shear_load_N_per_m: float = _f(
        100.0,
        "Total vertical load on the right edge per unit depth, reached at time.end_time_s "
        "(the load ramps linearly in pseudo-time).",
        unit="N/m",
        source="Cook's membrane benchmark (see docs/verification.md)",
    )
    depth_m: float = _f(1.0, "Out-of-plane thickness; multiplies forces.", unit="m", gt=0.0)
    edge_heat_flux_W_per_m2: float = _f(
        1e6,
        "Heat flux into the body through the loaded edge when physics.thermal is on "
        "(all other edges adiabatic).",
        unit="W/m²",
    )


@dataclass(frozen=True)
class WorkpieceSection:
    """The workpiece block (plane strain)."""

    width_m: float = _f(10e-3, "Initial width b₀ of the block.", unit="m", gt=0.0)
    height_m: float = _f(10e-3, "Initial height h₀ of the block.", unit="m", gt=0.0)
    depth_m: float = _f(
        3e-3,
        "Out-of-plane thickness; multiplies forces.",
        unit="m",
        gt=0.0,
        source="docs/model.md §1",
    )


@dataclass(frozen=True)
class LoadingSection:
    """Upsetting: two flat platens moving towards each other at constant speed."""

    speed_m_per_s: float = _f(
        1e-2,
        "Relative speed of the platens (the top one moves down at it, the bottom one stays).",
        unit="m/s",
        gt=0.0,
    )
    reduction: float = _f(0.7, "Final height reduction 1 − h/h₀.", gt=0.0, le=0.9)
    friction: str | float = _f(
        "frictionless",
        "Platen friction: 'frictionless' (free sliding) or 'sticking' (no sliding), imposed by "
        "boundary conditions on the nodes in contact; or a Coulomb coefficient μ ≥ 0, for rigid "
        "platens through penalty contact with regularized Coulomb friction (docs/contact.md).",
        choices=("frictionless", "sticking"),
        ge=0.0,
    )
    contact_penalty: float = _f(
        300.0,
        "Penalty contact (physics.contact or a numeric friction): ε_N = contact_penalty · E / "
        "mesh.size_m.",
        source="docs/contact.md (100–1000 measured)",
        gt=0.0,
    )
    slip_velocity_m_per_s: float = _f(
        1e-4,
        "Regularization slip velocity v_reg of the Coulomb law (penalty contact).",
        unit="m/s",
        source="docs/contact.md",
        gt=0.0,
    )
    platen_conductivity_W_per_mK: float = _f(
        50.0,
        "Platen thermal conductivity, for the share of friction heat that enters the block "
        "(effusivity ratio, docs/model.md §6).",
        unit="W/(m K)",
        source="docs/model.md §1 (cemented carbide, as the tool)",
        gt=0.0,
    )
    platen_density_kg_per_m3: float = _f(
        14500.0, "Platen density (effusivity).", unit="kg/m³", source="docs/model.md §1", gt=0.0
    )
    platen_specific_heat_J_per_kgK: float = _f(
        220.0,
        "Platen specific heat (effusivity).",
        unit="J/(kg K)",
        source="docs/model.md §1",
        gt=0.0,
    )
    platen_thickness_m: float = _f(
        2e-3,
        "Thickness of each conducting platen (physics.tool_conduction); its far face and ends "
        "are adiabatic.",
        unit="m",
        gt=0.0,
    )
    contact_conductance_W_per_m2K: float = _f(
        1e5,
        "Thermal contact conductance h_c between block and platens (physics.tool_conduction).",
        unit="W/(m² K)",
        source="order of magnitude of tool–chip interfaces; docs/thermal.md",
        gt=0.0,
    )


#: The keys of when the mesh is rebuilt, which a restart may change (a checkpoint is the state
#: right after a rebuild).
REBUILD_KEYS = (
    "every_steps", "rebuild", "keep_quality_ratio", "keep_max_stretch", "keep_max_steps",
)  # fmt: skip


@dataclass(frozen=True)
class RemeshSection:
    """PFEM remeshing (docs/model.md §7); used when physics.remeshing is on."""

    every_steps: int = _f(1, "Remesh every N converged steps (with rebuild = 'every-step').", ge=1)
    rebuild: str = _f(
        "every-step",
        "When the mesh is rebuilt: 'every-step' (every remesh.every_steps converged steps, the "
        "design's PFEM) or 'on-demand' (the mesh moves with the material and is rebuilt when a "
        "cell's quality or an edge's length has changed too much since its build, a rigid body "
        "reaches across a boundary segment, or after remesh.keep_max_steps steps). See "
        "docs/pfem.md, 'Rebuilding on demand'.",
        choices=("every-step", "on-demand"),
    )
    keep_quality_ratio: float = _f(
        0.6,
        "On demand: rebuild when a cell's quality 4√3A/Σl² falls below this fraction of its "
        "quality at the mesh's build.",
        source="our choice, docs/pfem.md (measured on test 2)",
        gt=0.0,
        lt=1.0,
    )
    keep_max_stretch: float = _f(
        1.3,
        "On demand: rebuild when an edge is longer, or shorter, than at the mesh's build by this "
        "factor (the size metric inserts at insert_factor, removes at remove_factor).",
        source="our choice, docs/pfem.md (measured on test 2)",
        gt=1.0,
    )
    keep_max_steps: int = _f(
        12,
        "On demand: the most converged steps a mesh is kept.",
        source="our choice, docs/pfem.md (measured on test 2)",
        ge=1,
    )
    mode: str = _f(
        "cdt",
        "Boundary recovery: 'cdt' (constrained Delaunay with the previous boundary edges, the "
        "paper's choice) or 'alpha' (Delaunay + α-shape). See docs/pfem.md.",
        choices=("cdt", "alpha"),
    )
    insert_factor: float = _f(
        1.5, "An edge longer than insert_factor × target size gets a particle.", gt=1.0
    )
    remove_factor: float = _f(
        0.5, "A particle closer than remove_factor × target size to another is removed.", gt=0.0
    )
    min_size_factor: float = _f(
        0.25,
        "Smallest target size, as a fraction of mesh.size_m (cutting: the smallest size is "
        "mesh.tip_size_m, the graded size field's own floor).",
        gt=0.0,
        le=1.0,
        kinds=("upsetting",),
    )
