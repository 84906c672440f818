"""The scene sections every kind has (``COMMON_SECTIONS`` of :mod:`.schema`): ``[case]``,
``[physics]``, ``[material]``, ``[mesh]``, ``[time]``, ``[solver]``, ``[output]`` and
``[initial]``.
"""

from __future__ import annotations

from dataclasses import dataclass

from pfem_dolfinx.config.keys import PLUGIN_MODEL, PetscOptions, _f


@dataclass(frozen=True)
class CaseSection:
    """What is simulated."""

    name: str = _f("case", "Case name, used for the output folder and in summary.json.")
    kind: str = _f(
        "cook_membrane",
        "Scene kind: which driver runs it and which sections and switches apply.",
        choices=("cook_membrane", "upsetting", "cutting"),
    )
    description: str = _f("", "Free text, copied to summary.json.")
    problem: str = _f(
        "",
        "A problem of your own for this kind, 'file.py:Class' or 'module:Class' ('' for the "
        "packaged one): a subclass of the kind's problem (Upsetting, Cutting) that overrides "
        'what it does differently (docs/architecture.md, "A problem of your own"; example: '
        "cases/problem_example.py).",
    )


@dataclass(frozen=True)
class PhysicsSection:
    """Physics switches. An effect that is off is not built: no forms, no spaces, no solver."""

    thermal: bool = _f(False, "Solve the transient heat equation (docs/model.md §5).")
    contact: bool = _f(False, "Tool/platen contact with friction (docs/model.md §6).")
    remeshing: bool = _f(False, "PFEM remeshing of the particle cloud (docs/model.md §7).")
    tool_conduction: bool = _f(
        False,
        "Conducting tool (cutting: the gmsh-meshed tool; upsetting: both platens) exchanging "
        "heat with the workpiece through a contact conductance; needs physics.thermal (and, for "
        "upsetting, penalty contact) (docs/model.md §6).",
    )
    thermal_expansion: bool = _f(
        False,
        "Thermal strain α_th (T − T₀) in the volumetric law (the pressure of a heated cell drops "
        "by 3 κ α_th ΔT at each heat step, docs/surface.md); needs physics.thermal. Off: the "
        "workpiece does not expand when heated (the validation runs).",
    )
    stabilization: str = _f(
        "ppp",
        "Pressure stabilization of the mass equation: ppp, bp, cip or none (the registry "
        "pfem_dolfinx.forms.stabilization.STABILIZATIONS), or a user's own as "
        "'file.py:function' or 'module:function' (docs/stabilizations.md; cip and other "
        "facet-based ones run on one rank).",
    )
    stabilization_alpha: float = _f(
        1.0,
        "Dimensionless stabilization parameter α_s (passed to the stabilization as alpha_s).",
        source="docs/model.md §5",
        ge=0.0,
    )


@dataclass(frozen=True)
class MaterialSection:
    """Material model and elastic constants (the plastic models read their data files)."""

    name: str = _f(
        "",
        'A materials-library entry (`pfem material list`; docs/material.md, "Materials '
        'library"): its model, elastic and flow-stress constants and the thermal keys of this '
        "section (density, specific heat, conductivity, thermal expansion, solidus), each with "
        "its source; keys set in the scene still override the thermal ones. Empty: the model's "
        "own data file and the keys below.",
        source="pfem_dolfinx/materials/data/",
    )
    model: str = _f(
        "linear-elastic",
        "Material model, or a flow-stress law of your own as 'file.py:function' / "
        "'module:function' (J2 plasticity with its σ_y(ε̄_p, ε̇_p, T) and derivatives, compiled by "
        "Numba; the elastic constants of youngs_modulus_Pa and poisson_ratio; docs/material.md, "
        '"A flow-stress law of your own").',
        choices=("linear-elastic", "linear-hardening", "dislocation-density", "johnson-cook"),
        plugins=True,
    )
    youngs_modulus_Pa: float = _f(
        201e9,
        "Young's modulus E of the linear-elastic model and of a flow-stress law of your own "
        "(the packaged plastic models read E and ν from their data files in "
        "pfem_dolfinx/materials/data/).",
        unit="Pa",
        source="docs/model.md §2 (AISI 316L)",
        gt=0.0,
        models=("linear-elastic", PLUGIN_MODEL),
    )
    poisson_ratio: float = _f(
        0.3,
        "Poisson's ratio ν of the linear-elastic model and of a flow-stress law of your own.",
        source="docs/model.md §2 (AISI 316L)",
        gt=-1.0,
        lt=0.5,
        models=("linear-elastic", PLUGIN_MODEL),
    )
    modulus: str = _f(
        "temperature-dependent",
        "Elastic moduli of the 316L models: 'temperature-dependent' (E(T) = E_20 r(T) of the data "
        "file, ν constant; μ(T) in the flow stress, the structure evolution and the elastic law) "
        "or 'constant' (E_20 = 201 GPa at every T, for comparison).",
        source="docs/model.md §2",
        choices=("temperature-dependent", "constant"),
        models=("dislocation-density", "johnson-cook"),
    )
    corrected_tau_hat_800C: bool = _f(
        False,
        "Dislocation-density model: use τ̂(800 °C) = 0.007939 instead of the printed 0.0007939 "
        "(the probable misprint of docs/model.md §2).",
        source="docs/model.md §2",
        models=("dislocation-density",),
    )
    solidus_temperature_C: float = _f(
        1375.0,
        "Solidus of the workpiece material: a run whose temperature exceeds it is flagged "
        "(summary above_solidus, a warning); the model has no melting (docs/model.md §2).",
        unit="°C",
        source="AISI 316L melting range 1375–1400 °C (ASM Handbook, Vol. 1, stainless steels)",
        gt=0.0,
    )
    density_kg_per_m3: float = _f(
        7900.0,
        "Mass density ρ.",
        unit="kg/m³",
        source="docs/model.md §2",
        gt=0.0,
    )
    specific_heat_J_per_kgK: float = _f(
        445.0, "Specific heat c_p.", unit="J/(kg K)", source="docs/model.md §2", gt=0.0
    )
    conductivity_W_per_mK: float = _f(
        14.0, "Thermal conductivity k.", unit="W/(m K)", source="docs/model.md §2", gt=0.0
    )
    thermal_expansion_per_K: float = _f(
        15.5e-6,
        "Linear thermal expansion coefficient α_th (used with physics.thermal_expansion).",
        unit="1/K",
        source="docs/model.md §2 (AISI 316L)",
        ge=0.0,
        lt=1e-3,
    )


@dataclass(frozen=True)
class MeshSection:
    """Discretization."""

    size_m: float = _f(3.0, "Base element size (particle spacing).", unit="m", gt=0.0)
    tip_size_m: float = _f(
        10e-6,
        "Target particle spacing at the tool tip: the graded size field grows from it over the "
        "cutting zone to mesh.size_m (docs/validation.md), and the plastic-power insertion may "
        "not go below it.",
        unit="m",
        gt=0.0,
        kinds=("cutting",),
    )


@dataclass(frozen=True)
class TimeSection:
    """Time stepping (pseudo-time for quasi-static loading)."""

    end_time_s: float = _f(1.0, "Simulated end time.", unit="s", gt=0.0, kinds=("cook_membrane",))
    dt_s: float = _f(
        0.25, "Initial (and maximum) time step.", unit="s", gt=0.0, kinds=("cook_membrane",)
    )
    motion_fraction: float = _f(
        0.1,
        "Largest motion per step as a fraction of the local spacing: upsetting, of the platen "
        "against mesh.size_m; cutting, of the tool and of every particle against its local "
        "spacing (mesh.tip_size_m at the tool tip). Sets the time step of PFEM kinds.",
        gt=0.0,
        le=1.0,
        kinds=("upsetting", "cutting"),
    )
    motion_limit: str = _f(
        "absolute",
        "What time.motion_fraction limits in each cell: 'absolute', the largest displacement of "
        "its nodes over a step (every particle moves at most that fraction of its local "
        "spacing); 'relative', the displacement of its nodes relative to their mean, the "
        "motion that distorts or turns it (a cell carried along with the chip is not limited), "
        "except in the cells at a rigid body (a node closer to it than the cell's mean edge), "
        "whose nodes slide along it and keep the absolute limit (docs/model.md §5.7).",
        source="docs/parallel.md (what each costs and changes)",
        choices=("absolute", "relative"),
        kinds=("upsetting", "cutting"),
    )
    error_tolerance: float = _f(
        0.0,
        "Δt by the local time error: the relative change of the flow stress over a step "
        "(weighted by the plastic power; the stress update lags the structure by one step, so "
        "that change is the error of the force) is held at this tolerance, never above the "
        "motion limit; the first step is a tenth of it. 0: off, Δt follows "
        "time.motion_fraction alone (docs/model.md §5.7).",
        ge=0.0,
        lt=1.0,
        kinds=("upsetting", "cutting"),
    )
    max_cutbacks: int = _f(
        6, "Times a failed step is retried with half the time step before the run stops.", ge=0
    )
    growth: float = _f(
        1.5, "Factor by which Δt grows back after an easy step (capped at dt_s).", ge=1.0
    )


@dataclass(frozen=True)
class SolverSection:
    """Nonlinear/linear solvers (PETSc SNES + KSP). Option prefixes: pfem_mech_, pfem_heat_."""

    petsc_mechanics: PetscOptions = _f(
        {},
        "PETSc options for the mechanical SNES (prefix pfem_mech_), e.g. "
        "{snes_rtol = 1e-10, ksp_type = 'preonly'}. They override the defaults; options given "
        "to PETSc on the command line (-pfem_mech_...) override both.",
    )
    petsc_heat: PetscOptions = _f(
        {}, "PETSc options for the heat SNES (prefix pfem_heat_); same rules."
    )
    e_u: float = _f(
        1e-3,
        "Newton stops when the last correction of Δu is at most e_u ‖Δu‖ (and likewise for p, "
        "and the residual has dropped by solver.residual_guard).",
        source="docs/model.md §5 (the paper's value)",
        gt=0.0,
        kinds=("upsetting", "cutting"),
    )
    e_p: float = _f(
        1e-3,
        "Newton tolerance on the last pressure correction, relative to ‖p‖.",
        source="docs/model.md §5 (the paper's value)",
        gt=0.0,
        kinds=("upsetting", "cutting"),
    )
    residual_guard: float = _f(
        1e-3,
        "Factor by which the residual norm must have dropped from the first Newton iterate "
        "before the increment test may stop Newton.",
        source="docs/model.md §5.6 (1e-4 and 1e-3 measured)",
        gt=0.0,
        lt=1.0,
        kinds=("upsetting", "cutting"),
    )
    max_iterations: int = _f(
        25, "Maximum Newton iterations per step (snes_max_it unless the PETSc table sets it).", ge=1
    )
    heat_exchange_tol_K: float = _f(
        1e-2,
        "The staggered workpiece–tool heat exchange stops when the tool's contact-surface "
        "temperatures change by at most this (the exchange is conservative at every pass).",
        unit="K",
        gt=0.0,
        kinds=("cutting",),
    )


@dataclass(frozen=True)
class OutputSection:
    """What is written besides forces.csv, summary.json and the log (docs/model.md §9)."""

    fields: bool = _f(True, "Write the field series (VTX .bp, readable by ParaView).")
    fields_every: int = _f(1, "Write fields every N converged steps.", ge=1)
    png: bool = _f(True, "Write PNG snapshots of the final fields.")
    checkpoint_every: int = _f(
        50,
        "Write a checkpoint (checkpoint.npz, checkpoint.json) every N converged steps and at "
        "the end; `pfem run SCENE --out DIR --restart` continues from it (docs/model.md §9).",
        ge=1,
        kinds=("cutting",),
    )
    component: str = _f(
        "",
        "A component of your own, 'file.py:name' or 'module:name' ('' for none): called with "
        "the problem, it returns a Component whose forces.csv columns, per-step values and "
        'summary keys join the run\'s (docs/architecture.md, "A component of your own"; '
        "example: cases/probe_example.py).",
        kinds=("upsetting", "cutting"),
    )


@dataclass(frozen=True)
class InitialSection:
    """Initial state."""

    temperature_C: float = _f(
        20.0,
        "Initial temperature of workpiece (and tool).",
        unit="°C",
        source="docs/model.md §1",
        ge=-273.15,
    )
