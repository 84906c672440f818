"""A problem and a component of your own in one cut (docs/architecture.md, "A problem of your
own", "A component of your own"): the demo (on a coarse mesh) with ``case.problem`` =
cases/problem_example.py:CutToTemperature (the cut ends once the workpiece's hottest point
reaches 500 °C) and ``output.component`` = cases/probe_example.py:Thermocouple (the tool's
temperature 0.1 mm behind and above the centre of its edge).

- The problem: the run ends at the first step whose row reaches 500 °C, before the cut's length,
  with its own end rule.
- The thermocouple: the tool starts at 20 °C and takes heat only through its contact side, so
  the thermocouple is never below 20 °C (no sink in a tool that is adiabatic elsewhere; 1e-9 K
  of round-off); some heat has reached it at the end (carbide's diffusion length √(κ t) is
  ≈ 0.04 mm after the cut's 0.11 ms, so the rise is small: 2.3 K measured, more than 1 mK
  asserted); and,
  as the heat comes through the contact side, it is no warmer than that side's hottest point at
  the end of a cut that heats it throughout (the maximum principle of the heat equation).
- A restart keeps the component of the checkpointed run (its columns are in forces.csv), while
  the other [output] keys may change.
The refusals of broken plug-ins are in test_problem_plugin.py and test_component_plugin.py."""

from pathlib import Path

import dolfinx_solver  # noqa: F401

# isort: split

import json

import numpy as np
import pytest
from mpi4py import MPI

from pfem_dolfinx import config
from pfem_dolfinx.errors import InputError
from pfem_dolfinx.runner import checkpoint_rows, run_scene

ROOT = Path(__file__).resolve().parents[2]
DEMO = ROOT / "cases" / "cutting_demo.toml"
PROBLEM = f"{ROOT / 'cases' / 'problem_example.py'}:CutToTemperature"
PROBE = f"{ROOT / 'cases' / 'probe_example.py'}:Thermocouple"
# the demo on a coarse mesh (as the image check's short cut): 28 steps, 500 °C at 0.34 mm
QUIET = ["cut.length_m=0.4e-3", "output.fields=false", "output.png=false",
         "mesh.tip_size_m=6e-5", "mesh.size_m=4e-4", "time.motion_fraction=0.5"]  # fmt: skip
PLUGINS = [f"case.problem='{PROBLEM}'", f"output.component='{PROBE}'"]


@pytest.fixture(scope="module")
def plugin_cut(tmp_path_factory):
    out = tmp_path_factory.mktemp("plugins")
    scene = config.load(DEMO, [*QUIET, *PLUGINS])
    assert run_scene(scene, out, comm=MPI.COMM_SELF) == 0
    rows = np.genfromtxt(out / "forces.csv", delimiter=",", names=True)
    return scene, out, rows, json.loads((out / "summary.json").read_text())


@pytest.mark.serial
def test_the_example_problem_ends_the_cut_at_its_own_limit(plugin_cut):
    _, _, rows, summary = plugin_cut
    T = rows["max_temperature_C"]
    assert T[-1] >= 500.0 and (T[:-1] < 500.0).all()  # the first row at the limit is the last
    assert summary["end_rule"] == "the workpiece at 500 °C"
    assert rows["tool_travel_m"][-1] < 0.4e-3  # before the cut's length (its approach aside)


@pytest.mark.serial
def test_the_example_thermocouple_reads_the_tool_temperature(plugin_cut):
    _, _, rows, summary = plugin_cut
    T = rows["thermocouple_C"]
    assert np.isfinite(T).all()
    assert 20.0 - 1e-9 <= T.min() and T[-1] > 20.0 + 1e-3  # the heat has reached it
    assert T[-1] <= summary["tool_interface_max_temperature_C"]


@pytest.mark.serial
def test_a_restart_keeps_the_component(plugin_cut):
    scene, out, rows, _ = plugin_cut
    assert checkpoint_rows(scene, out) == rows.size
    changed = config.load(DEMO, [*QUIET, *PLUGINS, "output.fields_every=5"])
    assert checkpoint_rows(changed, out) == rows.size
    # the time-step controls may change on a restart too
    stepped = config.load(DEMO, [*QUIET, *PLUGINS, 'time.motion_limit="relative"'])
    assert checkpoint_rows(stepped, out) == rows.size
    # and when the mesh is rebuilt (a checkpoint is a state right after a rebuild)
    kept = config.load(DEMO, [*QUIET, *PLUGINS, 'remesh.rebuild="on-demand"',
                              "remesh.keep_max_steps=4"])  # fmt: skip
    assert checkpoint_rows(kept, out) == rows.size
    with pytest.raises(InputError, match="but output.component, and remesh.rebuild"):
        checkpoint_rows(config.load(DEMO, [*QUIET, f"case.problem='{PROBLEM}'"]), out)
