"""The on-demand rebuild test (``remesh.rebuild = "on-demand"``, pfem_dolfinx/pfem/rebuild.py)
against motions whose effect on the cells is known in closed form.

- A rigid motion (rotation and translation) changes no cell's shape: the mesh is kept until
  ``keep_max_steps``.
- The uniform stretch diag(λ, 1/λ) scales horizontal edges by λ exactly: the stretch criterion
  holds from λ = keep_max_stretch on, not before.
- The simple shear x += γ y of the equilateral triangle with a horizontal base keeps its area and
  gives q(γ) = 1/(1 + γ²/2): the quality criterion holds from γ² = 2 (1/r − 1) on (r the ratio).
- An inverted cell is always a reason.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from mpi4py import MPI

from pfem_dolfinx.pfem.rebuild import RebuildCriteria, cell_shape

EQUILATERAL = np.array([[[0.0, 0.0], [1.0, 0.0], [0.5, math.sqrt(3.0) / 2.0]]])


def _mesh(seed: int = 0) -> np.ndarray:
    """Cells (cells, 3, 2) of a jittered structured triangulation of the unit square."""
    rng = np.random.default_rng(seed)
    n = 6
    X, Y = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    x = np.column_stack([X.ravel(), Y.ravel()]) + rng.uniform(-0.03, 0.03, ((n + 1) ** 2, 2))
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    c, d = idx[1:, 1:].ravel(), idx[1:, :-1].ravel()
    cells = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return x[cells]


def _criteria(ratio: float = 0.7, stretch: float = 1.25, steps: int = 8) -> RebuildCriteria:
    return RebuildCriteria(ratio, stretch, steps, MPI.COMM_SELF)


def test_quality_of_known_triangles():
    q, lengths = cell_shape(EQUILATERAL)
    assert q[0] == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(lengths[0], 1.0, atol=1e-15)
    right = np.array([[[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]])  # 4√3 (1/2) / (1 + 1 + 2)
    assert cell_shape(right)[0][0] == pytest.approx(math.sqrt(3.0) / 2.0, abs=1e-15)
    assert cell_shape(right[:, ::-1])[0][0] == pytest.approx(-math.sqrt(3.0) / 2.0, abs=1e-15)


def test_a_rigid_motion_keeps_the_mesh_until_the_step_cap():
    X0 = _mesh()
    crit = _criteria(steps=5)
    crit.bind("mesh", X0)
    for k in range(1, 5):
        angle = 0.4 * k
        R = np.array([[math.cos(angle), -math.sin(angle)], [math.sin(angle), math.cos(angle)]])
        assert crit.reason(X0 @ R.T + np.array([3.0 * k, -1.0])) is None
    assert crit.reason(X0) == "steps"
    crit.bind("another mesh", X0)  # a new mesh starts the count again
    assert crit.reason(X0) is None


@pytest.mark.parametrize("stretch", [1.1, 1.25, 1.5])
def test_the_stretch_criterion_holds_from_the_threshold_on(stretch):
    X0 = EQUILATERAL
    for lam, expected in ((stretch * (1 - 1e-9), None), (stretch * (1 + 1e-9), "stretch")):
        crit = _criteria(ratio=1e-6, stretch=stretch)
        crit.bind("mesh", X0)
        assert crit.reason(X0 * np.array([lam, 1.0 / lam])) == expected


@pytest.mark.parametrize("ratio", [0.5, 0.7, 0.9])
def test_the_quality_criterion_holds_from_the_closed_form_shear_on(ratio):
    gamma = math.sqrt(2.0 * (1.0 / ratio - 1.0))  # q(γ) = 1/(1 + γ²/2) = ratio
    shear = np.array([[1.0, 0.0], [1.0, 1.0]])  # x' = x + γ y (as rows: X @ S)
    for g, expected in ((gamma * (1 - 1e-9), None), (gamma * (1 + 1e-9), "quality")):
        crit = _criteria(ratio=ratio, stretch=100.0)
        crit.bind("mesh", EQUILATERAL)
        S = shear.copy()
        S[1, 0] = g
        X = EQUILATERAL @ S
        assert cell_shape(X)[0][0] == pytest.approx(1.0 / (1.0 + 0.5 * g * g), rel=1e-12)
        assert crit.reason(X) == expected


def test_an_inverted_cell_is_always_a_reason():
    crit = _criteria(ratio=1e-9, stretch=100.0)
    X0 = _mesh(1)
    crit.bind("mesh", X0)
    X = X0.copy()
    X[3] = X[3][::-1]  # one cell turned inside out, its edges unchanged
    assert crit.reason(X) == "quality"


def test_the_chord_check_runs_only_when_the_cells_pass():
    calls = []

    def crossed() -> bool:
        calls.append(1)
        return True

    crit = _criteria()
    crit.bind("mesh", EQUILATERAL)
    assert crit.reason(EQUILATERAL * 2.0, crossed) == "stretch" and not calls
    assert crit.reason(EQUILATERAL, crossed) == "chord" and calls == [1]


@pytest.mark.mpi
def test_every_rank_gives_the_reason_of_any_rank():
    """The cells of a distributed mesh are each rank's own: a distortion on the last rank alone
    is a reason on every rank (the collective reduction), and no distortion is none anywhere."""
    comm = MPI.COMM_WORLD
    X0 = _mesh(comm.rank)
    for moved, expected in ((False, None), (True, "stretch")):
        crit = RebuildCriteria(0.7, 1.25, 8, comm)
        crit.bind("mesh", X0)
        X = X0 * 2.0 if moved and comm.rank == comm.size - 1 else X0
        assert crit.reason(X) == expected
    crit = RebuildCriteria(0.7, 100.0, 8, comm)
    crit.bind("mesh", X0)
    X = X0.copy()
    if comm.rank == comm.size - 1:
        X[0] = X[0][::-1]
    assert crit.reason(X) == "quality"
