"""`pfem material curve | plot`: the docs/model.md §3 driver contract, CLI = library, bad input →
exit 2.

Also the Johnson–Cook flow stress against its closed form.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from pfem_dolfinx import materials
from pfem_dolfinx.cli import main


def _read(path):
    header = path.read_text().splitlines()[0]
    return header, np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)


@pytest.mark.parametrize(
    ("model", "rate", "t_c", "strain", "steps"),
    [
        ("dislocation-density", 1e3, 20.0, 0.5, 50),
        ("dislocation-density", 1e-3, 1000.0, 0.3, 7),
        ("dislocation-density", 1e5, 700.0, 1.0, 1),
        ("johnson-cook", 1e3, 400.0, 0.5, 10),
    ],
)
def test_curve_equals_library_update(tmp_path, model, rate, t_c, strain, steps):
    """Rows = steps + 1, strain grid, and every value equal to stepping the library update."""
    out = tmp_path / "c.csv"
    argv = [
        "material",
        "curve",
        "--model",
        model,
        "--rate",
        str(rate),
        "--temperature-C",
        str(t_c),
        "--strain",
        str(strain),
        "--steps",
        str(steps),
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    header, rows = _read(out)
    assert header == "strain,sigma_y_Pa,rho_i_per_m2,c_v"
    assert rows.shape == (steps + 1, 4)
    np.testing.assert_allclose(rows[:, 0], np.linspace(0.0, strain, steps + 1), rtol=1e-15)
    # library: evolve_structure step by step with Δt = Δε̄_p/ε̇_p, σ_y with that row's ρ_i
    m = materials.create(model)
    t_k = t_c + 273.15
    d_eps = strain / steps
    st = m.initial_state((1,), t_k)
    # a model without structure variables: the driver's columns are ρ_i = c_v = 0
    rho, c = ([st.rho_i[0]], [st.c_v[0]]) if m.has_structure else ([0.0], [0.0])
    for _ in range(steps):
        r, cv = m.evolve_structure(rho[-1], c[-1], d_eps, d_eps / rate, t_k, t_k)
        rho.append(float(r))
        c.append(float(cv))
    rho_arg = np.array(rho) if m.has_structure else None
    sig = m.flow_stress(rows[:, 0], rate, t_k, rho_arg)
    # identical arithmetic up to fast-math reassociation in the compiled loop (a few ulps)
    np.testing.assert_allclose(rows[:, 1], sig, rtol=1e-13)
    np.testing.assert_allclose(rows[:, 2], rho, rtol=1e-13)
    np.testing.assert_allclose(rows[:, 3], c, rtol=1e-13)


def test_console_script_runs(tmp_path):
    """The installed entry point works end to end (one subprocess)."""
    out = tmp_path / "c.csv"
    exe = [sys.executable, "-m", "pfem_dolfinx.cli"]
    res = subprocess.run(
        [
            *exe,
            "material",
            "curve",
            "--model",
            "johnson-cook",
            "--rate",
            "100",
            "--temperature-C",
            "20",
            "--strain",
            "0.2",
            "--steps",
            "4",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr
    _, rows = _read(out)
    assert rows.shape == (5, 4)


@pytest.mark.parametrize(
    "bad",
    [
        ["--model", "nope"],
        ["--rate", "-1"],
        ["--rate", "0"],
        ["--steps", "0"],
        ["--strain", "-0.1"],
        ["--temperature-C", "-300"],
        ["--rate", "nan"],
    ],
)
def test_curve_bad_input_exit_2(tmp_path, capsys, bad):
    """Bad input: exit 2, one line naming the option, no traceback, no file."""
    opts = {
        "--model": "dislocation-density",
        "--rate": "1e3",
        "--temperature-C": "20",
        "--strain": "0.5",
        "--steps": "5",
        "--out": str(tmp_path / "c.csv"),
    }
    opts[bad[0]] = bad[1]
    argv = ["material", "curve", *[x for kv in opts.items() for x in kv]]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert bad[0] in err and "\n" not in err and "Traceback" not in err
    assert not (tmp_path / "c.csv").exists()


def test_plot_writes_png(tmp_path):
    out = tmp_path / "f.png"
    argv = [
        "material",
        "plot",
        "--temperatures-C",
        "20",
        "800",
        "--rates",
        "1e3",
        "--steps",
        "20",
        "--compare",
        "johnson-cook",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.parametrize("t_k", [0.0, 293.15, 800.0, 1673.15, 2000.0])
@pytest.mark.parametrize("rate", [0.0, 0.5, 1e3, 1e8])
def test_johnson_cook_closed_form(t_k, rate):
    """σ_y = (A + B ε^n)(1 + C ln max(ε̇/ε̇_0, 1))(1 − T*^m), T* clamped (Chandrasekaran 2005)."""
    a, b, n, c, m = 305e6, 1161e6, 0.61, 0.01, 0.517
    tstar = min(max((t_k - 293.15) / (1673.15 - 293.15), 0.0), 1.0)
    model = materials.create("johnson-cook")
    for eps in (0.0, 0.01, 1.0):
        ref = (a + b * eps**n) * (1 + c * math.log(max(rate, 1.0))) * (1 - tstar**m)
        np.testing.assert_allclose(model.flow_stress(eps, rate, t_k), ref, rtol=1e-13, atol=1e-6)
