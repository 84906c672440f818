"""Scene schema and the bad-input contract of the CLI (exit 2, one line naming the key).

The CLI tests run `python -m pfem_dolfinx.cli` in a subprocess, because what is checked is what a
user sees: the exit code, a single line on stderr, and no traceback.
"""

import dataclasses
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from pfem_dolfinx import config as scene
from pfem_dolfinx.config import docs as config_docs
from pfem_dolfinx.config import validation
from pfem_dolfinx.errors import InputError

ROOT = Path(__file__).resolve().parents[3]
COOK = ROOT / "cases" / "cook_membrane.toml"
# every scene file of cases/ (the data files beside them, such as the measured forces, have no
# [case] table)
CASES = sorted(p for p in (ROOT / "cases").glob("*.toml") if "[case]" in p.read_text())
DATA_FILES = {"measured_forces.toml"}


def pfem(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "pfem_dolfinx.cli", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=120,
    )


def assert_one_line_error(proc: subprocess.CompletedProcess, *needles: str) -> None:
    assert proc.returncode == 2, (proc.returncode, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    for needle in needles:
        assert needle in lines[0], lines[0]


def test_cases_holds_scenes_and_known_data_files_only():
    others = {p.name for p in (ROOT / "cases").glob("*.toml")} - {p.name for p in CASES}
    assert others == DATA_FILES


@pytest.mark.parametrize("path", CASES, ids=[p.stem for p in CASES])
def test_shipped_cases_validate(path):
    s = scene.load(path)
    assert s.case.name == path.stem


def test_defaults_are_consistent():
    # A scene that names nothing is valid: every key has a default inside its own range.
    s = scene.from_dict({})
    assert s.case.kind == "cook_membrane"
    assert s.material.youngs_modulus_Pa == 201e9  # docs/model.md §2


def test_resolved_scene_round_trips():
    s = scene.load(COOK, ["solver.petsc_mechanics.snes_rtol=1e-9", "physics.thermal=true"])
    again = scene.from_dict(tomllib.loads(scene.to_toml(s)))
    assert again == s


def test_docs_scenes_md_is_generated_from_schema():
    doc = (ROOT / "docs" / "scenes.md").read_text(encoding="utf-8")
    assert doc == config_docs.markdown_reference(), "docs/scenes.md is stale: run `make docs`"


def test_every_key_documented_with_unit():
    for sec, cls in validation._sections().items():
        for f in dataclasses.fields(cls):
            assert f.metadata.get("doc"), f"{sec}.{f.name} has no meaning"
            assert "unit" in f.metadata, f"{sec}.{f.name} has no unit"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("loading.friction=sticking", "sticking"),  # not TOML: a plain string
        ("loading.friction=0.3", 0.3),
        ("physics.thermal=true", True),
        ("mesh.size_m=40e-6", 40e-6),
        ("solver.petsc_mechanics.ksp_type=gmres", "gmres"),
        ('case.name="a b"', "a b"),
    ],
)
def test_override_values_parse_as_toml_or_string(text, expected):
    path, value = scene.parse_override(text)
    assert path == text.split("=")[0].split(".")
    assert value == expected and type(value) is type(expected)


@pytest.mark.parametrize(
    ("override", "needle"),
    [
        ("nonsense.key=1", "nonsense.key"),
        ("mesh.nonsense=1", "mesh.nonsense"),
        ("mesh.size_m=abc", "mesh.size_m"),
        ("mesh.size_m=-1", "mesh.size_m"),
        ("mesh.size_m=inf", "mesh.size_m"),
        ("physics.thermal=1", "physics.thermal"),
        ("time.max_cutbacks=2.5", "time.max_cutbacks"),
        ("material.poisson_ratio=0.5", "material.poisson_ratio"),
        ("material.model=rubber", "material.model"),
        ("physics.stabilization=magic", "physics.stabilization"),
        ("physics.contact=true", "physics.contact"),
        ("physics.remeshing=true", "physics.remeshing"),
        ("initial.temperature_K=300", "initial.temperature_K"),
        ("time.dt_s=2", "time.dt_s"),
        ("mesh.size_m=30", "mesh.size_m"),  # coarser than the membrane itself
        ("solver.petsc_mechanics=3", "solver.petsc_mechanics"),
    ],
)
def test_bad_values_rejected_in_library(override, needle):
    with pytest.raises(InputError) as err:
        scene.load(COOK, [override])
    msg = str(err.value)
    assert needle in msg and "\n" not in msg


def test_wrong_unit_is_named():
    with pytest.raises(InputError, match="wrong unit.*initial.temperature_C"):
        scene.load(COOK, ["initial.temperature_K=300"])


@pytest.mark.parametrize(
    ("args", "needles"),
    [
        (["--set", "nonsense.key=1"], ["nonsense.key"]),
        (["--set", "mesh.size_m=abc"], ["mesh.size_m", "number"]),
        (["--set", "mesh.size_m=-1"], ["mesh.size_m", "> 0"]),
        (["--set", "physics.thermal=yes"], ["physics.thermal", "boolean"]),
    ],
)
def test_cli_check_bad_override_exit_2(args, needles):
    assert_one_line_error(pfem("check", str(COOK), *args), *needles)


def test_cli_check_ok():
    proc = pfem("check", str(COOK))
    assert proc.returncode == 0, proc.stderr
    assert "ok" in proc.stdout


def test_cli_broken_toml_names_file_and_line(tmp_path):
    bad = tmp_path / "broken.toml"
    bad.write_text('[case]\nname = "x"\nkind = \n', encoding="utf-8")
    assert_one_line_error(pfem("check", str(bad)), "broken.toml:3", "malformed TOML")


def test_cli_missing_file(tmp_path):
    assert_one_line_error(pfem("check", str(tmp_path / "nope.toml")), "nope.toml", "not found")


def test_cli_run_rejects_before_computing(tmp_path):
    out = tmp_path / "out"
    proc = pfem("run", str(COOK), "--out", str(out), "--set", "mesh.size_m=-1")
    assert_one_line_error(proc, "mesh.size_m")
    assert not out.exists(), "nothing may be written for a scene that fails validation"


def test_cli_run_rejects_zero_threads(tmp_path):
    out = tmp_path / "out"
    proc = pfem("run", str(COOK), "--out", str(out), "--threads", "0")
    assert_one_line_error(proc, "--threads", ">= 1")
    assert not out.exists()


def test_cli_unknown_option_exit_2():
    proc = pfem("check", str(COOK), "--frobnicate")
    assert proc.returncode == 2 and "Traceback" not in proc.stderr


def test_a_fixed_cadence_with_rebuilds_on_demand_is_refused():
    demo = ROOT / "cases" / "cutting_demo.toml"
    with pytest.raises(InputError) as err:
        scene.load(demo, ['remesh.rebuild="on-demand"', "remesh.every_steps=2"])
    msg = str(err.value)
    assert msg.startswith("remesh.every_steps: expected 1 with remesh.rebuild") and "\n" not in msg
    for rebuild in ("every-step", "on-demand"):  # each alone is accepted
        scene.load(demo, [f'remesh.rebuild="{rebuild}"'])
