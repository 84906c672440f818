"""Lumped heat capacity: the vertex rule gives the row-sum lumped P1 mass matrix, also next to
terms on other quadrature rules (a guard against the FFCx rule-mixing bug described in
docs/stabilizations.md), and the discrete maximum principle: a point source cannot push any node
below T₀."""

import dolfinx_solver  # noqa: F401

# isort: split

import numpy as np
import pytest
import ufl
from dolfinx import fem, mesh
from dolfinx.fem.petsc import assemble_matrix
from mpi4py import MPI
from pfem_dolfinx.forms import heat_backward_euler

from pfem_dolfinx.physics.heat import HeatStep


def _dense(form):
    A = assemble_matrix(fem.form(form))
    A.assemble()
    return A.convert("dense").getDenseArray()


@pytest.mark.serial
def test_lumped_matrix_is_row_sum_of_consistent_one():
    m = mesh.create_unit_square(MPI.COMM_SELF, 5, 4)
    V = fem.functionspace(m, ("Lagrange", 1))
    T, T_n = fem.Function(V), fem.Function(V)
    T.x.array[:] = np.random.default_rng(1).random(T.x.array.size)
    w, u = ufl.TestFunction(V), ufl.TrialFunction(V)
    src = fem.Function(fem.functionspace(m, ("DG", 0)))
    src.x.array[:] = 1.0
    dx = ufl.dx(m)
    F = heat_backward_euler(
        T, w, T_n=T_n, rho=2.0, c=3.0, k=5.0, dt=0.5, dx=dx, source=src, lumped=True
    )
    J = _dense(ufl.derivative(F, T))
    M = _dense(12.0 * u * w * dx)  # ρc/Δt = 12
    K = _dense(5.0 * ufl.inner(ufl.grad(u), ufl.grad(w)) * dx)
    expected = np.diag(M.sum(axis=1)) + K
    np.testing.assert_allclose(J, expected, atol=1e-13 * np.abs(expected).max())


@pytest.mark.serial
def test_no_undershoot_next_to_a_sharp_source():
    m = mesh.create_unit_square(MPI.COMM_SELF, 16, 16)
    q = fem.Function(fem.functionspace(m, ("DG", 0)))
    q.x.array[0] = 1e12  # one hot cell, W/m³
    heat = HeatStep(m, rho_c=3.5e6, k=14.0, T0_K=293.15, source=q)
    heat.solve(1e-6)  # Δt ≪ ρc h²/k ≈ 1e3 s: the consistent matrix would undershoot
    assert heat.T.x.array.min() >= 293.15 - 1e-9


@pytest.mark.serial
def test_a_nodal_heat_sink_cools_its_own_node_only():
    """A boundary node that loses heat (a closed self-contact draws it from its hot side) as a
    nodal power (``HeatStep.set_nodal_power``): that node alone cools, by exactly its power × Δt /
    its lumped capacity (k = 0), and heat is conserved to round-off. The same input as a
    boundary flux (the consistent rule of the friction heat) gives each neighbour along the
    boundary a share: the neighbour of a sink then cools below every temperature around it
    (the long cut's −129 °C node, docs/contact.md)."""
    m = mesh.create_unit_square(MPI.COMM_SELF, 8, 8)
    V = fem.functionspace(m, ("Lagrange", 1))
    x = V.tabulate_dof_coordinates()[:, :2]
    node = int(np.argmin(np.linalg.norm(x - [0.5, 0.0], axis=1)))  # bottom side, ℓ = 1/8
    rho_c, dt, power, T0 = 2.0, 0.25, -3.0, 400.0  # power: W per m depth into the node
    nodal = HeatStep(m, rho_c=rho_c, k=0.0, T0_K=T0)
    sink = np.zeros(x.shape[0])
    sink[node] = power
    nodal.set_nodal_power(sink)
    nodal.solve(dt)
    capacity = nodal.nodal_capacity()
    flux = fem.Function(V)
    flux.x.array[node] = power / (1.0 / 8.0)  # per length of its tributary boundary
    spread = HeatStep(m, rho_c=rho_c, k=0.0, T0_K=T0, boundary_source=flux)
    spread.solve(dt)
    for heat in (nodal, spread):
        stored = np.dot(capacity, heat.T.x.array - T0)
        np.testing.assert_allclose(stored, power * dt, rtol=1e-12)
    others = np.arange(x.shape[0]) != node
    np.testing.assert_allclose(nodal.T.x.array[node] - T0, power * dt / capacity[node], rtol=1e-12)
    np.testing.assert_allclose(nodal.T.x.array[others], T0, rtol=0, atol=1e-12)
    neighbours = others & (np.abs(x[:, 1]) < 1e-12) & (np.abs(x[:, 0] - 0.5) < 0.13)
    assert neighbours.sum() == 2 and np.all(spread.T.x.array[neighbours] < T0 - 1e-3)


@pytest.mark.serial
@pytest.mark.xfail(
    strict=False, reason="FFCx 0.11 miscompiles a default-rule facet term beside two custom ones"
)
def test_three_boundary_heat_terms_assemble_as_their_sum():
    """The friction input (default rule), the lumped conductance and a nodal input (both on the
    facets' end points): each pair assembles as the sum of its terms, all three do not (0.29
    on random data, docs/stabilizations.md); why the nodal input of a self-contact goes through
    the start-of-step temperature (``HeatStep.set_nodal_power``), not a form term. XPASS once FFCx
    is fixed."""
    from pfem_dolfinx.forms import boundary_heat_input, lumped_robin

    m = mesh.create_unit_square(MPI.COMM_SELF, 4, 4)
    V = fem.functionspace(m, ("Lagrange", 1))
    rng = np.random.default_rng(0)
    f = {k: fem.Function(V) for k in ("q", "qn", "beta", "T_far", "T")}
    for v in f.values():
        v.x.array[:] = rng.random(v.x.array.size)
    w, ds = ufl.TestFunction(V), ufl.ds(m)
    ends = {
        "quadrature_rule": "custom",
        "quadrature_points": np.array([[0.0], [1.0]]),
        "quadrature_weights": np.array([0.5, 0.5]),
    }
    terms = [
        boundary_heat_input(f["q"], w, ds),
        lumped_robin(f["beta"], f["T"], f["T_far"], w, ds),
        -f["qn"] * w * ds(metadata=ends),
    ]
    parts = sum(fem.assemble_vector(fem.form(t)).array for t in terms)
    whole = fem.assemble_vector(fem.form(terms[0] + terms[1] + terms[2])).array
    np.testing.assert_allclose(whole, parts, rtol=0, atol=1e-12)


@pytest.mark.mpi
def test_an_unchanged_matrix_is_neither_assembled_nor_factorized_again():
    """The staggered heat passes of a step solve with the same matrix and new right-hand sides:
    the heat step assembles it once and the solution is the one of a fresh assembly, to the bit;
    a change of Δt, of the Robin coefficient or of the geometry assembles it again."""
    from pfem_dolfinx.physics.heat import HeatForms

    def build():
        m = mesh.create_unit_square(MPI.COMM_WORLD, 8, 8)
        q = fem.Function(fem.functionspace(m, ("DG", 0)))
        P1 = fem.functionspace(m, ("Lagrange", 1))
        beta, far = fem.Function(P1), fem.Function(P1)
        beta.x.array[:] = 50.0
        forms = HeatForms(m.comm, coordinate_element=m.ufl_domain().ufl_coordinate_element(),
                          source=True, flux=False, robin=True)  # fmt: skip
        heat = HeatStep(m, rho_c=3.5e6, k=14.0, T0_K=293.15, source=q, forms=forms,
                        robin=(beta, far))  # fmt: skip
        return m, q, beta, far, heat

    from petsc4py import PETSc

    PETSc.Log.begin()  # counts the numeric factorizations
    factorizations = PETSc.Log.Event("MatLUFactorNum")
    m, q, beta, far, heat = build()
    q.x.array[:] = 1e9
    before = factorizations.getPerfInfo()["count"]
    results = []
    for T_far in (400.0, 600.0, 800.0):  # three passes: only the right-hand side changes
        far.x.array[:] = T_far
        heat.solve(1e-3)
        results.append(heat.T.x.array.copy())
    assert heat.assemblies == 1
    assert factorizations.getPerfInfo()["count"] - before == 1
    for T_far, kept in zip((400.0, 600.0, 800.0), results, strict=True):
        _, q2, _, far2, heat2 = build()  # a fresh step: assembles and factorizes its own
        q2.x.array[:] = 1e9
        far2.x.array[:] = T_far
        heat2.solve(1e-3)
        np.testing.assert_array_equal(heat2.T.x.array, kept)
        heat2.destroy()
    heat.solve(2e-3)  # another Δt
    assert heat.assemblies == 2
    beta.x.array[:] = 80.0  # another conductance
    heat.solve(2e-3)
    assert heat.assemblies == 3
    m.geometry.x[:, :2] *= 1.01  # another geometry
    heat.solve(2e-3)
    assert heat.assemblies == 4
    heat.destroy()
