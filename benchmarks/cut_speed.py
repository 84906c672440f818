"""The speed of the working tree against an older version of the code, on the same cuts.

    .venv/bin/python benchmarks/cut_speed.py --against REV [--cuts window demo] [--repeats N]
        [--travel 0.093e-3] [--serial] [--keep] [--no-warm-up] [--set KEY=VALUE] [--write-docs]

Runs the same cut with the working tree's code ("new") and with the code of the git revision
REV ("old", checked out as a git worktree with a venv of its own, made by its
``scripts/bootstrap.sh``), each process on one core (``--threads 1``, ``OPENBLAS_NUM_THREADS=1``,
pinned with ``taskset`` where it exists: old on the first core, new on the second, swapped on
alternate repeats). By default the two versions run side by side, one pair at a time;
``--serial`` runs them one after the other (the order swapped on alternate repeats). Before the
first timed pair each version runs the first cut over a few steps, untimed, so that Numba's and
the forms' caches are warm (``--no-warm-up``: not).

The cuts (both read REV's scene files, so that both versions get the same input):

- ``window``: test 2 (``cases/cutting_test2.toml``, ``cut.until_ci95_rel = 0``) restarted from
  its checkpoint at step 150 over ``--travel`` of tool travel (default 0.093 mm, about 57
  steps). The checkpoint is made once with REV's code (an older checkpoint is read by newer code,
  not the other way) and kept in ``results/cut_speed/<commit>/test2_step150/``; every run
  restarts from a fresh copy of it (``pfem run scene.toml --restart --set cut.length_m=...``).
- ``demo``: the whole demo (``cases/cutting_demo.toml``, 1 mm) from scratch, without fields.

``--set KEY=VALUE`` (repeatable) is a scene override of the new version's runs only: an option
under test against the old code's default (on the window only the keys a restart may change, the
``[time]`` and ``[output]`` ones).

Prints for each version, per cut: the wall time per mm of travel (summary.json's
``wall_time_s``: the run itself, the start-up of the process left out; the process's own wall
time beside it), steps per mm, Newton iterations per step and cut-backs (of the steps this run
made), the phases of ``time_breakdown_s`` in s per mm, and the forces with their 95 % half-widths
(``Fc_mean_N ± Fc_ci95_N``, ...; on the window they are the steady means of the whole history,
the checkpoint's steps included, and the plain means of the window's own steps are beside them),
each the median over ``--repeats`` pairs, and the ratio new/old of the medians. Writes
``results/cut_speed/<commit>/report.json`` (every run's figures, the medians and the ratios).

``--write-docs`` writes the tables into docs/parallel.md (table ``cut_speed``) with the command,
the date and the code version (benchmarks/doc_tables.py); the old version is named there by its
``0.1.0.dev<N>`` label, REV stands in the command (the docs carry no commit names). ``--keep``
keeps REV's worktree and its venv (``results/cut_speed/<commit>/worktree``) for the next call;
without it both are removed at the end. Exit 2 on bad arguments (an unknown REV included), 1 when
REV cannot be set up, 3 when a run did not finish (the report is written all the same).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import json
import math
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time
import tomllib
from pathlib import Path

from doc_tables import code_version, invocation, write_table

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results" / "cut_speed"
DOC = ROOT / "docs" / "parallel.md"
DOC_TABLE = "cut_speed"
CUTS = ("window", "demo")
#: The window: test 2 restarted from this step's checkpoint.
WINDOW_SCENE = "cases/cutting_test2.toml"
WINDOW_STEP = 150
#: About 57 steps of test 2 after its step 150 (1.63 µm a step there, measured: 615 steps per mm;
#: the whole cut averages 1.34 µm).
WINDOW_TRAVEL_M = 0.093e-3
DEMO_SCENE = "cases/cutting_demo.toml"
#: The warm-up: the window over this travel (2-3 steps), or the demo over 0.1 mm (about 14 steps).
WARM_WINDOW_M = 3e-6
WARM_DEMO_M = 0.1e-3
#: Never a checkpoint inside a timed run (one is written at its end, in both versions alike).
NO_CHECKPOINTS = "output.checkpoint_every=1000000"
#: The figures of a run, in the order of the table: key → (label, format).
FIGURES = {
    "wall_per_mm_s": ("wall time per mm (s)", ".1f"),
    "wall_s": ("wall time of the run (s)", ".1f"),
    "process_wall_s": ("wall time of the process, start-up included (s)", ".1f"),
    "travel_mm": ("tool travel (mm)", ".4f"),
    "steps": ("steps", ".0f"),
    "steps_per_mm": ("steps per mm", ".0f"),
    "newton_per_step": ("Newton iterations per step", ".2f"),
    "cutbacks": ("cut-backs", ".0f"),
}
PHASE = "phase:"  # the key of a phase's s per mm: "phase:mechanics"


class UsageError(Exception):
    """Bad arguments: one line, exit 2."""


class SetupError(Exception):
    """REV's worktree, venv or checkpoint could not be made: exit 1."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, not the usage block
        self.exit(2, f"cut_speed.py: error: {message}\n")


# ------------------------------------------------------------------------------------------
# the figures of a run, their medians and ratios (no computing: tests/project/test_cut_speed.py)
# ------------------------------------------------------------------------------------------
def _number(value) -> float | None:
    if value is None or isinstance(value, bool):
        return None
    value = float(value)
    return value if math.isfinite(value) else None


def figures(summary: dict, rows: list[dict], start: int, process_wall_s: float | None = None):
    """The figures of one run: its summary.json and the rows of its forces.csv, of which the
    first ``start`` are the checkpoint's (0 from scratch). Travel, steps and Newton iterations
    are those of the rows after ``start``; wall time, cut-backs and phases those of the run
    (summary.json of a restart counts them from the restart)."""
    if len(rows) <= start:
        raise ValueError(f"forces.csv: expected more than {start} rows, got {len(rows)}")
    own = rows[start:]
    before = float(rows[start - 1]["tool_travel_m"]) if start > 0 else 0.0
    travel_mm = 1e3 * (float(own[-1]["tool_travel_m"]) - before)
    wall = _number(summary.get("wall_time_s"))
    out: dict[str, float | None] = {
        "travel_mm": travel_mm,
        "steps": float(len(own)),
        "wall_s": wall,
        "process_wall_s": _number(process_wall_s),
        "wall_per_mm_s": None if wall is None else wall / travel_mm,
        "steps_per_mm": len(own) / travel_mm,
        "newton_per_step": statistics.fmean(float(r["newton_iterations"]) for r in own),
        "cutbacks": _number(summary.get("cutbacks")),
        "Fc_rows_mean_N": statistics.fmean(float(r["Fc_N"]) for r in own),
        "Ff_rows_mean_N": statistics.fmean(float(r["Ff_N"]) for r in own),
    }
    for key in ("Fc_mean_N", "Fc_ci95_N", "Ff_mean_N", "Ff_ci95_N"):
        out[key] = _number(summary.get(key))
    for name, phase in (summary.get("time_breakdown_s") or {}).items():
        seconds = _number(phase.get("s") if isinstance(phase, dict) else phase)
        out[PHASE + name] = None if seconds is None else seconds / travel_mm
    return out


def medians(runs: list[dict]) -> dict[str, float | None]:
    """The median of each figure over the runs that have it (failed runs left out)."""
    numeric = (int, float, type(None))
    keys = [k for run in runs for k, v in run.items() if isinstance(v, numeric)]
    out: dict[str, float | None] = {}
    for key in dict.fromkeys(keys):
        values = [run.get(key) for run in runs if run.get("status", "ok") == "ok"]
        values = [v for v in values if isinstance(v, int | float) and not isinstance(v, bool)]
        out[key] = statistics.median(values) if values else None
    return out


def ratios(old: dict, new: dict) -> dict[str, float | None]:
    """new / old of each figure both have (None where old is 0 or either is missing)."""
    out: dict[str, float | None] = {}
    for key in dict.fromkeys([*old, *new]):
        a, b = old.get(key), new.get(key)
        out[key] = None if a is None or b is None or a == 0 else b / a
    return out


def force_shifts(old: dict, new: dict) -> dict[str, float | None]:
    """(new − old) / old's half-width of the steady F_c and F_f: within ±1 the new means lie
    inside the old half-widths."""
    out = {}
    for f in ("Fc", "Ff"):
        a, b, hw = old.get(f"{f}_mean_N"), new.get(f"{f}_mean_N"), old.get(f"{f}_ci95_N")
        out[f] = None if a is None or b is None or not hw else (b - a) / hw
    return out


def _fmt(value: float | None, spec: str) -> str:
    return "—" if value is None else format(value, spec)


def _force(median: dict, f: str) -> str:
    mean, half = median.get(f"{f}_mean_N"), median.get(f"{f}_ci95_N")
    if mean is None:
        return "—"
    return f"{mean:.1f}" + ("" if half is None else f" ± {half:.1f}")


def markdown(cut: dict, old_label: str, new_label: str) -> str:
    """The table of one cut of the report: a row per figure, old, new, new/old."""
    old, new, ratio = cut["median"]["old"], cut["median"]["new"], cut["ratio"]
    lines = [
        f"| {cut['name']} | old: {old_label} | new: {new_label} | new / old |",
        "|---|---|---|---|",
    ]
    for key, (label, spec) in FIGURES.items():
        row = [
            label,
            _fmt(old.get(key), spec),
            _fmt(new.get(key), spec),
            _fmt(ratio.get(key), ".3f"),
        ]
        lines.append("| " + " | ".join(row) + " |")
    phases = [k for k in dict.fromkeys([*old, *new]) if k.startswith(PHASE)]
    phases.sort(key=lambda k: -(old.get(k) or new.get(k) or 0.0))
    for key in phases:
        row = [
            f"phase `{key[len(PHASE) :]}` (s per mm)",
            _fmt(old.get(key), ".1f"),
            _fmt(new.get(key), ".1f"),
            _fmt(ratio.get(key), ".3f"),
        ]
        lines.append("| " + " | ".join(row) + " |")
    for f, name in (("Fc", "F_c"), ("Ff", "F_f")):
        row = [
            f"{name} (N), steady mean ± 95 % half-width",
            _force(old, f),
            _force(new, f),
            _fmt(ratio.get(f"{f}_mean_N"), ".4f"),
        ]
        lines.append("| " + " | ".join(row) + " |")
    shift = force_shifts(old, new)
    lines.append(
        f"| (new − old) / old's half-width, F_c and F_f | | | {_fmt(shift['Fc'], '.2f')}"
        f", {_fmt(shift['Ff'], '.2f')} |"
    )
    for f, name in (("Fc", "F_c"), ("Ff", "F_f")):
        key = f"{f}_rows_mean_N"
        row = [
            f"{name} (N), mean of the run's own steps",
            _fmt(old.get(key), ".1f"),
            _fmt(new.get(key), ".1f"),
            _fmt(ratio.get(key), ".4f"),
        ]
        lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def describe(cut: dict, mode: str, repeats: int) -> str:
    """The line under a cut's table: what ran, how, how often."""
    failed = {v: sum(r.get("status") != "ok" for r in cut["runs"][v]) for v in ("old", "new")}
    lost = "; ".join(f"{v}: {n} of {repeats} runs did not finish" for v, n in failed.items() if n)
    what = cut["description"]
    runs = "median of each figure over " + (f"{repeats} pairs" if repeats > 1 else "one pair")
    return f"{what}; {mode}; {runs}" + (f"; {lost}" if lost else "") + "."


def docs_markdown(report: dict) -> str:
    """The table of docs/parallel.md: each cut's table with the line that says what ran."""
    parts = []
    settings = report["new"].get("settings") or []
    new_label = report["new"]["version"] + (f" with {', '.join(settings)}" if settings else "")
    for cut in report["cuts"].values():
        parts.append(markdown(cut, report["against"]["version"], new_label))
        parts.append(describe(cut, report["mode"], report["repeats"]) + "\n")
    return "\n".join(parts)


def docs_command(argv: list[str]) -> str:
    """The command of the docs' stamp: this invocation with REV written as ``REV`` (the docs
    name no commit: the table names the old version by its 0.1.0.dev<N> label)."""
    words = list(argv)
    for i, word in enumerate(words):
        if word == "--against" and i + 1 < len(words):
            words[i + 1] = "REV"
        elif word.startswith("--against="):
            words[i] = "--against=REV"
    return invocation(words)


# ------------------------------------------------------------------------------------------
# git: REV, its label, its worktree and venv
# ------------------------------------------------------------------------------------------
def _git(*args: str, cwd: Path = ROOT, check: bool = True) -> subprocess.CompletedProcess:
    return subprocess.run(
        ["git", "-C", str(cwd), *args], capture_output=True, text=True, check=check, timeout=120
    )


def resolve(rev: str) -> str:
    """The commit REV names in this checkout; UsageError when it names none."""
    if rev.startswith("-"):
        raise UsageError(f"--against: expected a git revision, got {rev!r}")
    try:
        done = _git("rev-parse", "--verify", "--quiet", f"{rev}^{{commit}}", check=False)
    except (OSError, subprocess.SubprocessError) as err:
        raise UsageError(f"--against: expected a git checkout at {ROOT} ({err})") from err
    if done.returncode != 0 or not done.stdout.strip():
        raise UsageError(f"--against: expected a git revision of {ROOT}, got {rev!r}")
    return done.stdout.strip()


def version_label(commit: str) -> str:
    """``0.1.0.dev<N>`` of a commit (N its commit count), as benchmarks/doc_tables.py labels a
    checkout."""
    count = int(_git("rev-list", "--count", commit).stdout)
    try:
        pyproject = tomllib.loads(_git("show", f"{commit}:pyproject.toml").stdout)
        base = pyproject["project"]["version"]
    except (subprocess.CalledProcessError, tomllib.TOMLDecodeError, KeyError):
        base = "0.0.0"
    return f"{base}.dev{count}"


def worktree(commit: str) -> Path:
    """REV's worktree (made, or the one a ``--keep`` left) with its venv."""
    path = RESULTS / commit[:12] / "worktree"
    here = None  # [top, HEAD] of a worktree there (a plain folder answers for this checkout)
    if path.is_dir():
        done = _git("rev-parse", "--show-toplevel", "HEAD", cwd=path, check=False)
        here = done.stdout.split() if done.returncode == 0 else None
    if here is None or here != [str(path.resolve()), commit]:
        if path.exists():
            _git("worktree", "remove", "--force", str(path), check=False)
            shutil.rmtree(path, ignore_errors=True)
        path.parent.mkdir(parents=True, exist_ok=True)  # --force: over a stale registration
        done = _git("worktree", "add", "--force", "--detach", str(path), commit, check=False)
        if done.returncode != 0:
            raise SetupError(f"git worktree add {path} {commit[:12]}: {done.stderr.strip()}")
    bootstrap = path / "scripts" / "bootstrap.sh"
    if not bootstrap.is_file():
        raise SetupError(f"{commit[:12]} has no scripts/bootstrap.sh to make its venv")
    venv = path / ".venv"
    print(f"venv of the old code: {venv} (bootstrap.sh reuses one that is there)", flush=True)
    log = path.parent / "bootstrap.log"
    with open(log, "w") as fh:
        done = subprocess.run(
            ["bash", str(bootstrap)],
            cwd=path,
            stdout=fh,
            stderr=fh,
            env={**os.environ, "PFEM_VENV": str(venv)},
            check=False,
        )
    if done.returncode != 0 or not (venv / "bin" / "pfem").is_file():
        raise SetupError(f"the venv of {commit[:12]} could not be made (log: {log})")
    return path


def remove_worktree(path: Path) -> None:
    _git("worktree", "remove", "--force", str(path), check=False)
    shutil.rmtree(path, ignore_errors=True)


# ------------------------------------------------------------------------------------------
# running the versions
# ------------------------------------------------------------------------------------------
class Version:
    """One version of the code: its tree (scene files of REV: ``cases``), its ``pfem``."""

    def __init__(self, name: str, root: Path, pfem: Path, label: str) -> None:
        self.name, self.root, self.pfem, self.label = name, root, pfem, label


def cores() -> list[int] | None:
    """The first two cores this process may run on, when ``taskset`` can pin to them."""
    if shutil.which("taskset") is None or not hasattr(os, "sched_getaffinity"):
        return None
    allowed = sorted(os.sched_getaffinity(0))
    return allowed[:2] if len(allowed) >= 2 else None


def _env(version: Version) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH")}
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", PYTHONHASHSEED="0")
    env["PATH"] = f"{version.pfem.parent}{os.pathsep}{env.get('PATH', '')}"
    return env


class Job:
    """One ``pfem run`` of a version into ``out`` on ``core`` (None: not pinned)."""

    def __init__(self, version: Version, args: list[str], out: Path, core: int | None) -> None:
        self.version, self.out, self.core = version, out, core
        pin = ["taskset", "-c", str(core)] if core is not None else []
        self.cmd = [*pin, str(version.pfem), "run", *args, "--out", str(out), "--threads", "1"]
        self.proc: subprocess.Popen | None = None
        self.wall_s: float | None = None
        self._t0 = 0.0

    def start(self) -> None:
        self.out.mkdir(parents=True, exist_ok=True)
        with open(self.out / "process.log", "w") as log:
            log.write(" ".join(self.cmd) + "\n")
            log.flush()
            self.proc = subprocess.Popen(
                self.cmd,
                cwd=self.version.root,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=_env(self.version),
            )
        self._t0 = time.perf_counter()

    def wait(self) -> int:
        code = self.proc.wait()
        if self.wall_s is None:
            self.wall_s = time.perf_counter() - self._t0
        return code

    def stop(self) -> None:
        """Ctrl-C to a run under way (its step finishes), a kill after 60 s."""
        if self.proc is not None and self.proc.poll() is None:
            self.proc.send_signal(signal.SIGINT)
            try:
                self.proc.wait(timeout=60)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()
        if self.proc is not None and self.wall_s is None:
            self.wall_s = time.perf_counter() - self._t0


def run_jobs(jobs: list[Job], serial: bool) -> None:
    """Side by side (all started, then all awaited), or one after the other."""
    try:
        if serial:
            for job in jobs:
                job.start()
                job.wait()
        else:
            for job in jobs:
                job.start()
            for job in jobs:
                job.wait()
    except BaseException:
        for job in jobs:
            job.stop()
        raise


def read_run(out: Path, start: int, process_wall_s: float | None) -> dict:
    """The figures of a finished run's folder, or its status and reason when it did not
    finish."""
    summary_path, forces = out / "summary.json", out / "forces.csv"
    summary = json.loads(summary_path.read_text()) if summary_path.is_file() else {}
    status = summary.get("status", "no summary.json")
    if status != "ok":
        reason = summary.get("reason") or _last_line(out / "process.log")
        return {"status": status, "reason": reason}
    with open(forces, newline="") as fh:
        rows = list(csv.DictReader(fh))
    return {"status": "ok", **figures(summary, rows, start, process_wall_s)}


def _last_line(path: Path) -> str:
    lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    return lines[-1][-200:] if lines else ""


def checkpoint(old: Version, commit: str, core: int | None) -> dict:
    """The window's checkpoint, made once with the old code and kept by commit: test 2 with
    ``cut.until_ci95_rel = 0``, stopped (SIGINT) once its checkpoint at WINDOW_STEP is written."""
    cache = RESULTS / commit[:12] / f"test2_step{WINDOW_STEP}"
    info_path = cache / "info.json"
    if info_path.is_file():
        return json.loads(info_path.read_text())
    stem = f"checkpoint_{WINDOW_STEP:06d}"
    making = cache.with_name(cache.name + ".run")
    shutil.rmtree(making, ignore_errors=True)
    overrides = [
        "cut.until_ci95_rel=0",
        "output.fields=false",
        "output.png=false",
        f"output.checkpoint_every={WINDOW_STEP}",
    ]
    args = [str(old.root / WINDOW_SCENE)] + [w for o in overrides for w in ("--set", o)]
    job = Job(old, args, making, core)
    print(
        f"checkpoint of the window: {old.label}, {WINDOW_SCENE} to step {WINDOW_STEP} ({making})",
        flush=True,
    )
    job.start()
    try:
        while job.proc.poll() is None and not (making / f"{stem}.json").is_file():
            time.sleep(1.0)
    finally:
        job.stop()  # the step under way finishes; the checkpoint is complete (its json last)
    if not (making / f"{stem}.json").is_file():
        raise SetupError(
            f"the old code wrote no {stem}.json ({making}/process.log: "
            f"{_last_line(making / 'process.log')})"
        )
    meta = json.loads((making / f"{stem}.json").read_text())
    tmp = cache.with_name(cache.name + ".tmp")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    for name in (f"{stem}.npz", f"{stem}.json", "scene.toml"):
        shutil.copy2(making / name, tmp / name)
    with open(making / "forces.csv", newline="") as fh:
        rows = list(csv.reader(fh))[: WINDOW_STEP + 1]  # header + the checkpoint's steps
    with open(tmp / "forces.csv", "w", newline="") as fh:
        csv.writer(fh).writerows(rows)
    info = {
        "commit": commit,
        "version": old.label,
        "scene": WINDOW_SCENE,
        "step": WINDOW_STEP,
        "overrides": overrides,
        "t_s": meta["t"],
        "travel_m": float(meta["history"][-1]["tool_travel_m"]),
        "wall_s": job.wall_s,
    }
    (tmp / "info.json").write_text(json.dumps(info, indent=2) + "\n")
    shutil.rmtree(cache, ignore_errors=True)
    tmp.replace(cache)
    shutil.rmtree(making, ignore_errors=True)
    return info


def approach_m(scene_toml: Path) -> float:
    """The tool travel before the cut starts (the tool starts clear of the workpiece):
    forces.csv's ``tool_travel_m`` counts it, ``cut.length_m`` does not."""
    from pfem_dolfinx import config
    from pfem_dolfinx.problems.cutting import CutSetup

    scene = config.load(scene_toml)
    setup = CutSetup.from_scene(scene)
    return setup.length_time * setup.v - scene.cut.length_m


def window_args(cache: Path, out: Path, length_m: float) -> list[str]:
    """A restart of the window in ``out`` from a fresh copy of the checkpoint in ``cache``."""
    shutil.rmtree(out, ignore_errors=True)
    out.mkdir(parents=True)
    for name in os.listdir(cache):
        if name != "info.json":
            shutil.copy2(cache / name, out / name)
    return [
        str(out / "scene.toml"),
        "--restart",
        "--set",
        f"cut.length_m={length_m!r}",
        "--set",
        NO_CHECKPOINTS,
    ]


def demo_args(version_root: Path, out: Path, length_m: float | None = None) -> list[str]:
    shutil.rmtree(out, ignore_errors=True)
    args = [str(version_root / DEMO_SCENE), "--set", "output.fields=false"]
    return args + (["--set", f"cut.length_m={length_m!r}"] if length_m is not None else [])


def new_settings(name: str, plan: dict) -> list[str]:
    """The ``--set`` overrides of the new version's runs (an option under test); none for the
    old version's."""
    return [w for o in plan.get("settings", []) for w in ("--set", o)] if name == "new" else []


def measure(cut: str, versions: dict[str, Version], plan: dict) -> dict:
    """Every repeat of one cut, the medians and ratios."""
    runs: dict[str, list[dict]] = {"old": [], "new": []}
    base = plan["dir"] / "runs"
    for r in range(plan["repeats"]):
        order = ("old", "new") if r % 2 == 0 else ("new", "old")
        pins = plan["cores"] or [None, None]
        core = dict(zip(order, pins, strict=True))  # the first of the order on the first core
        jobs = []
        for name in order:
            v, out = versions[name], base / f"{cut}_{name}_{r + 1}"
            if cut == "window":
                args = window_args(plan["cache"], out, plan["window_length_m"])
            else:
                args = demo_args(versions["old"].root, out)
            jobs.append(Job(v, args + new_settings(name, plan), out, core[name]))
        print(
            f"{cut}, repeat {r + 1} of {plan['repeats']}: "
            + ", ".join(f"{j.version.name} on core {j.core}" for j in jobs),
            flush=True,
        )
        run_jobs(jobs, plan["serial"])
        for job in jobs:
            start = WINDOW_STEP if cut == "window" else 0
            got = read_run(job.out, start, job.wall_s) | {"dir": str(job.out)}
            runs[job.version.name].append(got)
            shown = (
                f"{got['wall_per_mm_s']:.1f} s per mm, {got['steps']:.0f} steps"
                if got["status"] == "ok"
                else f"{got['status']}: {got['reason']}"
            )
            print(f"  {job.version.name}: {shown} ({job.out})", flush=True)
    median = {name: medians(runs[name]) for name in runs}
    return {
        "name": cut,
        "description": plan["description"],
        "runs": runs,
        "median": median,
        "ratio": ratios(median["old"], median["new"]),
    }


def warm_up(cut: str, versions: dict[str, Version], plan: dict) -> None:
    """Each version over a few steps of ``cut``, untimed (Numba's and the forms' caches)."""
    jobs = []
    pins = plan["cores"] or [None, None]
    for name, core in zip(("old", "new"), pins, strict=True):
        out = plan["dir"] / "runs" / f"warm_up_{name}"
        if cut == "window":
            args = window_args(plan["cache"], out, plan["warm_length_m"])
        else:
            args = demo_args(versions["old"].root, out, WARM_DEMO_M)
        jobs.append(Job(versions[name], args + new_settings(name, plan), out, core))
    print(f"warm-up: {cut} over a few steps, each version (untimed)", flush=True)
    run_jobs(jobs, plan["serial"])
    for job in jobs:
        if job.proc.returncode not in (0, None):
            print(
                f"  {job.version.name}: exit {job.proc.returncode} in the warm-up "
                f"({_last_line(job.out / 'process.log')})",
                flush=True,
            )


# ------------------------------------------------------------------------------------------
# main
# ------------------------------------------------------------------------------------------
def parse(argv: list[str] | None) -> argparse.Namespace:
    p = _Parser(prog="cut_speed.py", description=__doc__.splitlines()[0])
    p.add_argument(
        "--against",
        required=True,
        metavar="REV",
        help="the older version: a git revision of this checkout",
    )
    p.add_argument("--cuts", nargs="+", choices=CUTS, default=list(CUTS), help="default: both")
    p.add_argument("--repeats", type=int, default=1, help="pairs per cut (median of each figure)")
    p.add_argument(
        "--travel",
        type=float,
        default=WINDOW_TRAVEL_M,
        metavar="M",
        help=f"tool travel of the window in m (default {WINDOW_TRAVEL_M:g})",
    )
    p.add_argument("--serial", action="store_true", help="one version after the other")
    p.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="a scene override of the new version's runs only (an option under test; on the "
        "window only [time] and [output] keys, which a restart may change)",
    )
    p.add_argument("--keep", action="store_true", help="keep REV's worktree and its venv")
    p.add_argument(
        "--no-warm-up",
        dest="warm_up",
        action="store_false",
        help="no untimed warm-up runs before the first pair",
    )
    p.add_argument(
        "--write-docs",
        action="store_true",
        help=f"write the tables into docs/parallel.md (table {DOC_TABLE!r})",
    )
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error(f"--repeats: expected an integer >= 1, got {args.repeats}")
    if not (math.isfinite(args.travel) and 0.0 < args.travel <= 1e-3):
        p.error(f"--travel: expected a tool travel in m in (0, 1e-3], got {args.travel:g}")
    args.cuts = list(dict.fromkeys(args.cuts))
    return args


def _new_version() -> Version:
    try:
        import pfem_dolfinx
    except ImportError as err:
        raise UsageError(f"expected the venv of the working tree {ROOT} ({err})") from err
    here = Path(pfem_dolfinx.__file__).resolve()
    pfem = Path(sys.executable).parent / "pfem"
    if not here.is_relative_to(ROOT) or not pfem.is_file():
        raise UsageError(
            f"expected the venv of the working tree {ROOT} (its pfem_dolfinx is "
            f"{here.parent}): run {ROOT / '.venv/bin/python'} {__file__}"
        )
    return Version("new", ROOT, pfem, code_version(ROOT))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parse(argv)
    try:
        commit = resolve(args.against)
        new = _new_version()
    except UsageError as err:
        sys.stderr.write(f"cut_speed.py: error: {err}\n")
        return 2
    t_start = time.perf_counter()
    pins = cores()
    serial = args.serial or pins is None and os.cpu_count() == 1
    mode = ("one after the other" if serial else "side by side") + (
        f", one core each (old on core {pins[0]}, new on core {pins[1]}, swapped on alternate "
        "repeats)"
        if pins
        else ", not pinned (no taskset or fewer than 2 cores)"
    )
    out_dir = RESULTS / commit[:12]
    out_dir.mkdir(parents=True, exist_ok=True)
    report = {
        "against": {"rev": args.against, "commit": commit, "version": version_label(commit)},
        "new": {
            "root": str(ROOT),
            "version": new.label,
            "commit": _git("rev-parse", "HEAD").stdout.strip(),
            "settings": list(args.set),
        },
        "mode": mode,
        "repeats": args.repeats,
        "warm_up": args.warm_up,
        "cuts": {},
    }
    print(
        f"old: {args.against} = {commit[:12]} ({report['against']['version']}); new: the "
        f"working tree {ROOT} ({new.label})"
        + (f" with {' '.join(args.set)}" if args.set else "")
        + f"; {mode}",
        flush=True,
    )
    path = None
    failed = False
    try:
        path = worktree(commit)
        old = Version("old", path, path / ".venv" / "bin" / "pfem", report["against"]["version"])
        versions = {"old": old, "new": new}
        plan = {"dir": out_dir, "repeats": args.repeats, "serial": serial, "cores": pins,
                "settings": args.set}  # fmt: skip
        if "window" in args.cuts:
            info = checkpoint(old, commit, pins[0] if pins else None)
            cache = RESULTS / commit[:12] / f"test2_step{WINDOW_STEP}"
            cut_at = info["travel_m"] - approach_m(cache / "scene.toml")  # cut.length_m done
            plan |= {
                "cache": cache,
                "warm_length_m": cut_at + WARM_WINDOW_M,
                "window_length_m": cut_at + args.travel,
            }
            report["checkpoint"] = info | {"cut_length_m": cut_at}
        warmed = not args.warm_up
        for cut in args.cuts:
            if cut == "window":
                at_mm = 1e3 * info["travel_m"]
                plan["description"] = (
                    f"window: test 2 (REV's {WINDOW_SCENE}, cut.until_ci95_rel = 0) restarted "
                    f"from its checkpoint at step {WINDOW_STEP} (tool travel {at_mm:.4f} mm, "
                    f"made by the old code) over {1e3 * args.travel:.4f} mm"
                )
            else:
                plan["description"] = (
                    f"demo: REV's {DEMO_SCENE} from scratch, output.fields = false"
                )
            if not warmed:
                warm_up(cut, versions, plan)
                warmed = True
            result = measure(cut, versions, plan)
            report["cuts"][cut] = result
            (out_dir / "report.json").write_text(json.dumps(report, indent=2) + "\n")
            failed |= any(r["status"] != "ok" for v in result["runs"].values() for r in v)
            print()
            print(markdown(result, old.label, new.label))
            print(describe(result, mode, args.repeats))
            print(flush=True)
    except SetupError as err:
        sys.stderr.write(f"cut_speed.py: {err}\n")
        return 1
    finally:
        if path is not None and not args.keep:
            remove_worktree(path)
    report["wall_s"] = time.perf_counter() - t_start
    (out_dir / "report.json").write_text(json.dumps(report, indent=2) + "\n")
    print(f"report: {out_dir / 'report.json'} ({report['wall_s']:.0f} s in all)")
    if args.write_docs:
        command = docs_command([sys.argv[0], *argv])
        write_table(DOC, DOC_TABLE, docs_markdown(report), command)
        print(f"wrote the table {DOC_TABLE!r} of {DOC.relative_to(ROOT)}")
    return 3 if failed else 0


if __name__ == "__main__":
    with contextlib.suppress(BrokenPipeError):
        sys.exit(main())
