"""The mechanical solve's own MUMPS controls (physics.mechanics.MECHANICS_OPTIONS) reach MUMPS,
and a scene's ``solver.petsc_mechanics`` overrides them."""

import dolfinx_solver  # noqa: F401  (must precede dolfinx / petsc4py)

# isort: split

import numpy as np
import pytest
from dolfinx import fem, mesh
from mpi4py import MPI

from pfem_dolfinx import materials
from pfem_dolfinx.physics.mechanics import MECHANICS_OPTIONS, MechanicsStep


def _ordering(petsc_options):
    """ICNTL(7) of the factorization of an elastic block squeezed by 1 % between its edges."""
    h = 1e-3
    domain = mesh.create_rectangle(MPI.COMM_WORLD, [[0, 0], [h, h]], [6, 6])
    model = materials.create("linear-hardening", {"flow_stress": {"initial_yield_stress_Pa": 1e12}})
    n = domain.topology.index_map(2).size_local + domain.topology.index_map(2).num_ghosts
    step = MechanicsStep(domain, model, model.initial_state((n,), 293.15),
                         petsc_options=petsc_options)  # fmt: skip
    W0 = step.W.sub(0)
    bottom = fem.locate_dofs_geometrical((W0, step.V), lambda x: np.isclose(x[1], 0.0))
    top = fem.locate_dofs_geometrical((W0, step.V), lambda x: np.isclose(x[1], h))
    fixed, pressed = fem.Function(step.V), fem.Function(step.V)
    pressed.x.array.reshape(-1, 2)[:] = (0.0, -1e-5)
    step.build([fem.dirichletbc(fixed, bottom, W0), fem.dirichletbc(pressed, top, W0)])
    step.solve(1e-3)
    ordering = step.solver.snes.getKSP().getPC().getFactorMatrix().getMumpsIcntl(7)
    step.destroy()
    return ordering


@pytest.mark.mpi
def test_amf_ordering_by_default_and_the_scene_wins():
    assert MECHANICS_OPTIONS["mat_mumps_icntl_7"] == 2
    assert _ordering(None) == 2  # approximate minimum fill; MUMPS's own choice reports 7
    assert _ordering({"mat_mumps_icntl_7": 5}) == 5  # METIS, asked for by a scene
