"""The SNES wrapper: defaults, prefixes, option precedence, reporting and failure.

Problem: −div((1 + T²) ∇T) = 1 on the unit square, T = 0 on the boundary (a genuinely nonlinear
conduction problem). Newton from T = 0 converges quadratically in a few iterations.
"""

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import pytest
import ufl
from dolfinx import fem
from dolfinx import mesh as dmesh
from mpi4py import MPI
from petsc4py import PETSc

from pfem_dolfinx.fe.meshes import unit_square
from pfem_dolfinx.fe.snes import (
    DEFAULT_OPTIONS,
    HEAT_PREFIX,
    MECHANICS_PREFIX,
    ConvergenceError,
    SnesSolver,
)


def _problem(n: int = 8, *, rhs: float = 1.0):
    domain, _ = unit_square(MPI.COMM_WORLD, n)
    V = fem.functionspace(domain, ("Lagrange", 1))
    T = fem.Function(V)
    w = ufl.TestFunction(V)
    F = ((1 + T**2) * ufl.inner(ufl.grad(T), ufl.grad(w)) - rhs * w) * ufl.dx
    domain.topology.create_connectivity(1, 2)
    facets = dmesh.exterior_facet_indices(domain.topology)
    bc = fem.dirichletbc(0.0, fem.locate_dofs_topological(V, 1, facets), V)
    return T, F, bc


@pytest.mark.mpi
def test_defaults_prefix_and_report():
    T, F, bc = _problem()
    solver = SnesSolver(F, T, prefix=HEAT_PREFIX, bcs=[bc])
    snes = solver.snes
    assert snes.getOptionsPrefix() == HEAT_PREFIX
    assert snes.getType() == DEFAULT_OPTIONS["snes_type"]
    assert snes.getKSP().getType() == "preonly"
    pc = snes.getKSP().getPC()
    assert pc.getType() == "lu"
    assert pc.getFactorSolverType() == "mumps"
    info = solver.solve()
    assert info.converged and info.reason > 0
    assert info.reason_name.startswith("CONVERGED")
    # Quadratic convergence from T = 0 for this mild nonlinearity: a handful of iterations.
    assert 2 <= info.iterations <= 6
    assert info.residual_norm < 1e-10
    assert T.x.petsc_vec.max()[1] > 0


@pytest.mark.mpi
def test_scene_options_override_defaults_and_global_options_override_both():
    T, F, bc = _problem()
    db = PETSc.Options()
    db.setValue(f"{MECHANICS_PREFIX}snes_max_it", "7")  # as if -pfem_mech_snes_max_it 7
    try:
        solver = SnesSolver(
            F,
            T,
            prefix=MECHANICS_PREFIX,
            bcs=[bc],
            options={"snes_max_it": 3, "snes_rtol": 1e-6, "ksp_type": "gmres"},
        )
    finally:
        db.delValue(f"{MECHANICS_PREFIX}snes_max_it")
    rtol, _, _, max_it = solver.snes.getTolerances()
    assert max_it == 7  # global (command line) wins over the scene
    assert rtol == pytest.approx(1e-6)  # scene wins over the defaults
    assert solver.snes.getKSP().getType() == "gmres"
    # The scene's options were removed from the global database after use.
    assert not db.hasName(f"{MECHANICS_PREFIX}snes_rtol")
    assert not db.hasName(f"{MECHANICS_PREFIX}ksp_type")


@pytest.mark.mpi
def test_scene_options_read_by_mumps_at_its_analysis_reach_it():
    """MUMPS reads its controls when it first factorizes, not at setFromOptions: the scene's
    ``mat_mumps_*`` options must be in the database during the solve (they were dropped before
    it, so an ordering asked for by a scene was silently the automatic one), and out of it
    after, for the next solver with the same prefix."""
    T, F, bc = _problem()
    solver = SnesSolver(
        F, T, prefix=MECHANICS_PREFIX, bcs=[bc],
        options={"mat_mumps_icntl_7": 0, "mat_mumps_icntl_14": 35},
    )  # fmt: skip
    solver.solve()
    factor = solver.snes.getKSP().getPC().getFactorMatrix()
    assert factor.getMumpsIcntl(7) == 0  # AMD; the automatic choice reports 7
    assert factor.getMumpsIcntl(14) == 35  # the default is 20 (serial) / 35 (parallel)
    assert not PETSc.Options().hasName(f"{MECHANICS_PREFIX}mat_mumps_icntl_7")


@pytest.mark.mpi
def test_divergence_raises_with_reason():
    T, F, bc = _problem(rhs=50.0)
    solver = SnesSolver(F, T, prefix="pfem_test_", bcs=[bc], options={"snes_max_it": 1})
    with pytest.raises(ConvergenceError, match="DIVERGED_MAX_IT") as excinfo:
        solver.solve()
    assert excinfo.value.info.reason == PETSc.SNES.ConvergedReason.DIVERGED_MAX_IT
    assert excinfo.value.info.iterations == 1
    assert not excinfo.value.info.converged


@pytest.mark.mpi
def test_nan_residual_is_reported_not_hidden():
    T, _, bc = _problem()
    w = ufl.TestFunction(T.function_space)
    F = (ufl.inner(ufl.grad(T), ufl.grad(w)) + ufl.ln(T - 1.0) * w) * ufl.dx  # ln of negative
    solver = SnesSolver(F, T, prefix="pfem_test_", bcs=[bc])
    with pytest.raises(ConvergenceError) as excinfo:
        solver.solve()
    assert excinfo.value.info.reason_name == "DIVERGED_FUNCTION_NANORINF"


def test_prefix_must_end_with_underscore():
    T, F, bc = _problem(n=2)
    with pytest.raises(ValueError, match="end with '_'"):
        SnesSolver(F, T, prefix="pfem_mech")
