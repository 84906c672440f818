"""PFEM upsetting (issue 4): the full loop against the homogeneous solution, folding, parallel.

- Frictionless platens make the exact flow homogeneous, so the platen force must follow one
  material point driven through the same height history (pfem_dolfinx.materials.homogeneous): F =
  |σ_yy| b
  depth with b = b₀h₀/h. The FE block is slightly compressible (p/κ ≈ −0.6 % at these pressures)
  while the reference width is the incompressible one, so 2 % (the issue's bound) leaves room only
  for the discretization in time (one lagged ρ_i per step) and remeshing, not for a modelling
  error (a wrong tangent, transfer or force extraction shows as > 5 %).
- Sticking platens fold the free sides onto the platens; the contact must grow beyond the
  initial width (no sliding is allowed, so only folding can do that), no cell may invert, and the
  mass — the unloaded area ∫ exp(−p/κ) dA, which the mixed equation conserves — may change by at
  most 0.5 %. The geometric area also contains the physical elastic compaction under the
  GPa-level friction-hill pressures (≈ −3 % at 70 %), which is not an error.
- Under ``mpiexec -n 2`` the forces equal those of a serial run to 1e-6.
"""

import csv
import json
import tempfile
from pathlib import Path

import numpy as np
import pytest
from mpi4py import MPI

from pfem_dolfinx import config, materials
from pfem_dolfinx.materials.homogeneous import homogeneous_compression
from pfem_dolfinx.runner import run_scene

ROOT = Path(__file__).resolve().parents[2]
CASE = ROOT / "cases" / "upsetting.toml"


def _rows(out: Path) -> list[dict[str, float]]:
    with open(out / "forces.csv") as fh:
        return [{k: float(v) for k, v in r.items()} for r in csv.DictReader(fh)]


def _run(out: Path, overrides: list[str], comm=None) -> tuple[dict, list[dict[str, float]]]:
    s = config.load(CASE, ["output.png=false", *overrides])
    assert run_scene(s, out, comm=comm) == 0
    (comm or MPI.COMM_WORLD).Barrier()
    return json.loads((out / "summary.json").read_text()), _rows(out)


def _homogeneous(overrides: list[str], rows: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """The platen force of one material point driven through the run's height history, and the
    height reduction, at each row."""
    s = config.load(CASE, overrides)
    h0, b0, depth = s.workpiece.height_m, s.workpiece.width_m, s.workpiece.depth_m
    heights = [h0] + [r["height_m"] for r in rows]
    times = [0.0] + [r["time_s"] for r in rows]
    ref = homogeneous_compression(
        materials.for_scene(s.material), heights=heights, times=times, width0=b0, T_K=293.15
    )
    return ref["force_per_depth"][1:] * depth, 1.0 - np.asarray(heights[1:]) / h0


@pytest.mark.serial
def test_frictionless_force_follows_homogeneous_solution(tmp_path):
    overrides = ["mesh.size_m=1.25e-3", "time.motion_fraction=0.1", "physics.remeshing=true"]
    summary, rows = _run(tmp_path / "out", overrides)
    force_ref, reduction = _homogeneous(overrides, rows)
    assert reduction[-1] == pytest.approx(0.7, abs=1e-12)
    for target in np.arange(0.1, 0.71, 0.1):
        i = int(np.argmin(np.abs(reduction - target)))
        assert abs(reduction[i] - target) < 0.011
        rel = (rows[i]["Fc_N"] - force_ref[i]) / force_ref[i]
        assert abs(rel) <= 0.02, f"reduction {reduction[i]:.3f}: force error {rel:+.4f}"
    assert summary["remeshes"] == len(rows)  # every step remeshes (remesh.every_steps = 1)
    area_steps = np.diff([0.0] + [r["area_change_rel"] for r in rows])
    assert np.max(np.abs(area_steps)) <= 1e-3  # per remesh, default (CDT) mode
    assert max(abs(r["Ff_N"]) for r in rows) < 1e-6 * rows[-1]["Fc_N"]  # frictionless


@pytest.mark.serial
def test_a_mesh_rebuilt_on_demand_follows_the_homogeneous_solution(tmp_path):
    """``remesh.rebuild = "on-demand"`` on the frictionless block: the flow is homogeneous, so
    every cell is stretched by diag(h_b/h, h/h_b) since its mesh's build at height h_b, and the
    platen's and the free sides' edges (horizontal and vertical) are the first to leave the
    stretch band: a rebuild each time the height falls by the factor 1/s (s =
    keep_max_stretch), ⌊ln 0.3 / ln(1/s)⌋ = 4 of them to 70 % (s = 1.3), none for quality (the
    right-isosceles cell keeps 0.88 of its quality at that stretch). The force stays within the
    2 % of the every-step test."""
    overrides = ["mesh.size_m=1.25e-3", "time.motion_fraction=0.1", "physics.remeshing=true",
                 'remesh.rebuild="on-demand"', "remesh.keep_max_stretch=1.3",
                 "remesh.keep_max_steps=100000"]  # fmt: skip
    summary, rows = _run(tmp_path / "out", overrides)
    force_ref, reduction = _homogeneous(overrides, rows)
    rel = (np.array([r["Fc_N"] for r in rows]) - force_ref) / force_ref
    assert np.max(np.abs(rel[reduction >= 0.05])) <= 0.02
    assert summary["rebuild_reasons"] == {"stretch": int(np.log(0.3) / np.log(1 / 1.3))}
    assert summary["remeshes"] == 4 + 1  # and the last step's, for its checkpoint and state


@pytest.mark.slow
@pytest.mark.serial
def test_sticking_folds_onto_platens_without_inversion_or_mass_loss(tmp_path):
    overrides = [
        "loading.friction=sticking",
        "mesh.size_m=1e-3",
        "time.motion_fraction=0.2",
        "physics.remeshing=true",
    ]
    summary, rows = _run(tmp_path / "out", overrides)
    b0 = 10e-3
    assert rows[-1]["height_m"] == pytest.approx(3e-3, rel=1e-9)  # 70 % reached
    assert summary["min_cell_area_m2"] > 0.0  # no inverted element, ever
    assert abs(summary["mass_change_rel"]) <= 5e-3
    assert abs(summary["area_change_rel"]) <= 5e-3  # the part due to remeshing
    assert rows[-1]["contact_width_m"] > 2.0 * b0  # the free sides folded onto the platens
    assert rows[-1]["Ff_N"] > 0.05 * rows[-1]["Fc_N"]  # the platen holds the sliding back


@pytest.mark.mpi
@pytest.mark.parallel
def test_parallel_forces_equal_serial():
    comm = MPI.COMM_WORLD
    overrides = ["mesh.size_m=1e-3", "loading.reduction=0.2", "output.fields=false"]
    shared = Path(comm.bcast(tempfile.mkdtemp() if comm.rank == 0 else None, root=0))
    _, rows_par = _run(shared / "parallel", overrides)
    mine = Path(tempfile.mkdtemp())
    _, rows_ser = _run(mine / "serial", overrides, comm=MPI.COMM_SELF)
    assert len(rows_par) == len(rows_ser)
    for a, b in zip(rows_par, rows_ser, strict=True):
        assert a["Fc_N"] == pytest.approx(b["Fc_N"], rel=1e-6)
        assert a["newton_iterations"] == b["newton_iterations"]


@pytest.mark.serial
def test_no_jit_per_remesh(tmp_path, monkeypatch):
    """Forms are compiled once per run: the JIT is called as often for 4 steps as for 12."""
    import dolfinx.jit

    calls = []
    real = dolfinx.jit.ffcx_jit

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(dolfinx.jit, "ffcx_jit", counting)
    counts = []
    for reduction in (0.05, 0.15):
        calls.clear()
        overrides = ["mesh.size_m=1.25e-3", "physics.thermal=true", "output.fields=false"]
        _, rows = _run(tmp_path / f"r{reduction}", [*overrides, f"loading.reduction={reduction}"])
        counts.append((len(rows), len(calls)))
    (steps_a, jit_a), (steps_b, jit_b) = counts
    assert steps_b >= 2 * steps_a  # more remeshes ...
    assert jit_a >= 8  # the counter sees the compilation of the run (5 mechanics + 3 heat)
    assert jit_b == jit_a  # ... and not one JIT call more


#: Half a reduction with platens as boundary conditions: the frictionless reference of the two
#: platen tests below (the same scene in both, computed once).
PLATENS = ["mesh.size_m=1.25e-3", "time.motion_fraction=0.1", "loading.reduction=0.5"]


@pytest.fixture(scope="module")
def frictionless_platens(tmp_path_factory):
    return _run(tmp_path_factory.mktemp("platens") / "bc", PLATENS)


@pytest.mark.serial
def test_contact_platens_reproduce_boundary_conditions(tmp_path, frictionless_platens):
    """Frictionless platens through penalty contact = the same platens as boundary conditions.

    1 % is the issue's bound; the difference is the penalty's penetration, ~1e-5 of the element
    size here, so the forces agree to ~1e-4 or better.
    """
    common = PLATENS
    _, rows_bc = frictionless_platens
    summary, rows_c = _run(tmp_path / "contact", [*common, "physics.contact=true"])
    assert len(rows_bc) == len(rows_c)
    for a, b in zip(rows_bc, rows_c, strict=True):
        assert b["time_s"] == a["time_s"]
        assert b["Fc_N"] == pytest.approx(a["Fc_N"], rel=1e-2)
    assert summary["max_penetration_m"] <= 0.01 * 1.25e-3


@pytest.mark.slow
@pytest.mark.serial
def test_coulomb_platens_between_the_limits(tmp_path, frictionless_platens):
    """μ = 0.1 through contact: the force lies between frictionless and sticking, and the
    tangential force on the platen never exceeds μ times the normal one (Coulomb)."""
    common = PLATENS
    _, free = frictionless_platens
    _, stick = _run(tmp_path / "stick", [*common, "loading.friction=sticking"])
    summary, mu = _run(tmp_path / "mu", [*common, "loading.friction=0.1"])
    last = mu[-1]
    assert free[-1]["Fc_N"] < last["Fc_N"] < stick[-1]["Fc_N"]
    for r in mu[1:]:
        assert 0.0 < r["Ff_N"] <= 0.1 * r["Fc_N"] * (1 + 1e-6)
    assert abs(summary["mass_change_rel"]) <= 5e-3


@pytest.mark.slow
@pytest.mark.serial
def test_error_controlled_time_step_follows_the_continuous_solution(tmp_path):
    """The case of issue 16: a 3.2 × 2.1 mm block at 300 °C to 20 %. The reference is the
    homogeneous solution of one material point driven through the same platen motion on 20000
    steps (a converged continuous solution, elastic strains and rate dependence included). At
    the default fixed Δt (time.motion_fraction = 0.2: 1.9 % reduction per step) the force lags by
    15 % at 10 % reduction (the lagged structure over large steps: docs/model.md §5.7, measured);
    with time.error_tolerance = 1e-2 the lag per step is held at about 1 %, so the force follows
    within 2.5 % from 2 % to 20 % reduction (measured ≤ 1.8 %; with a tolerance of 1e-3 what is
    left is 0.7–0.9 %, the spatial and elastic part, so 1 % of time error on top of it and a
    margin), and the step is small at first yield and grows as the hardening flattens (the last
    Δt more than ten times the smallest)."""
    overrides = ["workpiece.width_m=3.2e-3", "workpiece.height_m=2.1e-3",
                 "initial.temperature_C=300.0", "loading.reduction=0.2", "mesh.size_m=0.35e-3",
                 "output.fields=false"]  # fmt: skip
    s = config.load(CASE, overrides)
    h0, b0, v = s.workpiece.height_m, s.workpiece.width_m, s.loading.speed_m_per_s
    tt = np.linspace(0.0, 0.2 * h0 / v, 20001)
    ref = homogeneous_compression(materials.for_scene(s.material), heights=h0 - v * tt, times=tt,
                                  width0=b0, T_K=573.15)  # fmt: skip

    def errors(extra):
        _, rows = _run(tmp_path / extra[0].replace("=", "_"), overrides + extra)
        t = np.array([r["time_s"] for r in rows])
        F = np.array([r["Fc_N"] for r in rows])
        F_ref = np.interp(t, tt, ref["force_per_depth"] * s.workpiece.depth_m)
        reduction = 1.0 - np.array([r["height_m"] for r in rows]) / h0
        out = {}
        for target in (0.02, 0.05, 0.1, 0.2):
            i = int(np.argmin(np.abs(reduction - target)))
            if abs(reduction[i] - target) < 0.25 * target:
                out[target] = (F[i] - F_ref[i]) / F_ref[i]
        return out, np.array([r["dt_s"] for r in rows])

    fixed, _ = errors(["time.motion_fraction=0.2"])
    assert fixed[0.1] < -0.1  # the problem: the default Δt lags by more than 10 %
    controlled, dt = errors(["time.error_tolerance=0.01"])
    assert set(controlled) == {0.02, 0.05, 0.1, 0.2}
    assert max(abs(e) for e in controlled.values()) <= 0.025, controlled
    assert dt[-1] > 10.0 * dt.min()
