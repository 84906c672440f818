"""The assembled mechanical Jacobian is the derivative of the assembled residual (model.md §5.6).

The residual of a PFEM step holds the return map of every cell (dislocation-density model, rate
sensitivity, temperature-dependent modulus) and the updated-Lagrangian geometry; the Jacobian is
the UFL derivative of the surrogate of ``forms/surrogate.py``. On a prestressed, plastically
flowing state the two must agree to the accuracy of a central difference: the step h = 1e-6 of a
perturbation of the iterate's size gives a truncation error O(h²) ≈ 1e-12 and a round-off
O(ε ‖F‖ / (h ‖J v‖)) ≈ 1e-9 relative, so 1e-6 is a bound that only a missing term breaks. The
push-forward f τ_n fᵀ of the converged stress is such a term: held fixed (the Jacobian before),
J v is off by ‖τ_n‖ / (2μ) relative, about 3e-3 here, and Newton converges only linearly where
the material flows.
"""

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import dolfinx.fem.petsc  # noqa: F401  (fem.petsc)
import numpy as np
import pytest
from dolfinx import fem
from mpi4py import MPI
from petsc4py import PETSc

from pfem_dolfinx import materials
from pfem_dolfinx.fe.meshes import unit_square
from pfem_dolfinx.physics.mechanics import MechanicsStep

T_K = 873.15
DT = 1e-6  # s: ε̇_p ~ 1e4 1/s, the rate of a cut's shear zone


def _flowing_step():
    """A step on a distorted 1 mm square whose cells carry a converged stress near 600 MPa and
    whose iterate Δu (strain ~ 1e-2) makes them flow."""
    domain, _ = unit_square(MPI.COMM_WORLD, 6, distortion=0.2)
    domain.geometry.x[:, :2] *= 1e-3
    model = materials.create("dislocation-density")
    n = domain.topology.index_map(2).size_local + domain.topology.index_map(2).num_ghosts
    state = model.initial_state((n,), T0_K=T_K)
    mid = domain.geometry.x[domain.geometry.dofmaps[0][:n]][:, :, :2].mean(axis=1) / 1e-3
    state.tau_dev[:] = 1e6 * np.stack(
        [300 + 100 * mid[:, 0], -150 - 50 * mid[:, 1], -150 + 50 * (mid[:, 1] - mid[:, 0]),
         250 * np.cos(mid[:, 0] + mid[:, 1])], axis=1,
    )  # fmt: skip
    state.eps_p[:] = 0.5
    step = MechanicsStep(domain, model, state)
    step.set_temperature(T_K)
    step.prepare(DT)
    step.p_n.interpolate(lambda x: -2e8 + 1e11 * x[0])
    step.build([])
    du, p = fem.Function(step.V), fem.Function(step.Q)
    L = 1e-3
    du.interpolate(
        lambda x: L * np.vstack([1e-2 * x[0] * x[1] / L**2 + 4e-3 * (x[1] / L) ** 2,
                                 -6e-3 * (x[0] / L) ** 2 + 2e-3 * x[1] / L])
    )  # fmt: skip
    p.interpolate(lambda x: -1.5e8 + 2e11 * x[1])
    step.w.x.array[step.v_map] = du.x.array
    step.w.x.array[step.q_map] = p.x.array
    x = step.w.x.petsc_vec.copy()
    return step, x


def _directional_error(step, x, *, push_forward=True) -> tuple[float, float]:
    snes = step.solver.snes
    A, P, _ = snes.getJacobian()
    F = x.duplicate()
    snes.computeFunction(x, F)
    assert np.all(step.state.eps_p > 0.5), "every cell must flow at the iterate"
    if not push_forward:  # the Jacobian of before: dev(f τ_n fᵀ) held fixed
        step.tau_n.x.array[:] = 0.0
        step.push_k.x.array[:] = 0.0
    snes.computeJacobian(x, A, P)
    # a random direction of Δu at the size of the iterate's Δu (p enters linearly: a direction
    # in p is differenced exactly and would only dilute the check)
    rng = np.random.default_rng(7)
    v = x.duplicate()
    v.set(0.0)
    n_owned = step.W.dofmap.index_map.size_local * step.W.dofmap.index_map_bs
    u_dofs = step.v_map[step.v_map < n_owned]
    scale = np.sqrt(
        step.domain.comm.allreduce(np.sum(x.array[u_dofs] ** 2), op=MPI.SUM)
        / step.domain.comm.allreduce(u_dofs.size, op=MPI.SUM)
    )
    v.array[u_dofs] = scale * rng.uniform(-1.0, 1.0, u_dofs.size)
    Jv = x.duplicate()
    A.mult(v, Jv)
    h = 1e-6
    Fp, Fm = x.duplicate(), x.duplicate()
    snes.computeFunction(x + h * v, Fp)
    snes.computeFunction(x - h * v, Fm)
    fd = (Fp - Fm) / (2.0 * h)
    return (fd - Jv).norm() / Jv.norm(), Jv.norm()


@pytest.mark.mpi
def test_jacobian_is_the_derivative_of_the_residual_where_the_material_flows():
    step, x = _flowing_step()
    err, _ = _directional_error(step, x)
    assert err < 1e-6, err
    step.destroy()


def test_without_the_push_forward_the_jacobian_is_off_by_the_stress_over_the_modulus():
    """The check above can fail: the Jacobian without the push-forward term misses by about
    ‖τ_n‖ / (2μ) (600 MPa / 2μ(600 °C) ≈ 5e-3), a thousand times its bound."""
    step, x = _flowing_step()
    err, _ = _directional_error(step, x, push_forward=False)
    assert err > 1e-3, err
    step.destroy()


def _residuals(step, x):
    """F(x) by MechanicsStep._assemble_residual and by dolfinx's fem.petsc.assemble_residual,
    with the coefficients of the return map at x (the same for both)."""
    from dolfinx.fem.petsc import assemble_residual, assign

    assign(x, step.w)
    step._constitutive()
    F, J = step.solver.problem.F, step.solver.problem.J
    ours, theirs = x.duplicate(), x.duplicate()
    step._assemble_residual(x, ours, F, J)
    assemble_residual(None, x, theirs, step.w, F, J, step._bcs)
    return ours, theirs


@pytest.mark.mpi
def test_the_residual_is_dolfinx_s_with_the_lifting_left_out_only_where_it_vanishes():
    """The residual leaves out the Dirichlet lifting −J (g − x) when the iterate meets every
    condition exactly (it adds ±0 then); it must equal dolfinx's assemble_residual bit for bit,
    on an iterate on the conditions and on one off them, where the lifting is not zero."""
    step, x = _flowing_step()
    W0 = step.W.sub(0)
    h = 1e-3
    bottom = fem.locate_dofs_geometrical((W0, step.V), lambda y: np.isclose(y[1], 0.0))
    top = fem.locate_dofs_geometrical((W0, step.V), lambda y: np.isclose(y[1], h))
    fixed, pressed = fem.Function(step.V), fem.Function(step.V)
    pressed.x.array.reshape(-1, 2)[:] = (0.0, -1e-5)
    bcs = [fem.dirichletbc(fixed, bottom, W0), fem.dirichletbc(pressed, top, W0)]
    step.build(bcs)
    on = x.copy()
    fem.petsc.set_bc(on, bcs)  # Δu = g on the conditions' dofs, the flowing iterate elsewhere
    on.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    assert step._meets_conditions(on, step._bcs)
    ours, theirs = _residuals(step, on)
    assert np.array_equal(ours.array, theirs.array)
    off = x.copy()  # the flowing iterate: Δu ≠ g at the top and bottom
    off.ghostUpdate(addv=PETSc.InsertMode.INSERT, mode=PETSc.ScatterMode.FORWARD)
    off_here = not step._meets_conditions(off, step._bcs)
    assert step.domain.comm.allreduce(off_here, op=MPI.LOR)
    ours, theirs = _residuals(step, off)
    assert np.array_equal(ours.array, theirs.array)
    # and there the lifting matters: the residual without it is another vector
    step._meets_conditions = lambda *_: True
    skipped, _ = _residuals(step, off)
    differs = not np.array_equal(skipped.array, theirs.array)
    assert step.domain.comm.allreduce(differs, op=MPI.LOR)
    step.destroy()
