"""`pfem run` and `pfem check`: load and validate a scene, then hand it to the driver of its kind.

Validation is complete before dolfinx is imported, so bad input answers at once (exit 2). A run
owns its output folder through :class:`~pfem_dolfinx.analysis.output.RunOutput`; whatever happens
after
the first step (a step that fails after all cut-backs, an unexpected exception, Ctrl-C), the
rows, fields and log written so far stay, ``summary.json`` records the status, and the exit code
is 3 (130 for an interrupt).

PETSc options may also be given raw after ``--``:
``pfem run cases/cook_membrane.toml -- -pfem_mech_snes_monitor``; they are inserted into the
global PETSc options database before any solver is built, so they override the scene's
``solver.petsc_*`` tables (prefixes ``pfem_mech_`` and ``pfem_heat_``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import logging
import sys
import traceback
from pathlib import Path
from typing import Any

from pfem_dolfinx import config, problems
from pfem_dolfinx.analysis import checkpoints
from pfem_dolfinx.analysis.output import _jsonable
from pfem_dolfinx.config.sections_workpiece import REBUILD_KEYS
from pfem_dolfinx.errors import InputError, RunFailed

log = logging.getLogger("pfem_dolfinx")


def register(sub: Any) -> None:
    """Add the `run` and `check` sub-commands."""
    run = sub.add_parser("run", help="run a scene and write its results (docs/model.md §9)")
    run.add_argument("scene", help="scene file (TOML), e.g. cases/cook_membrane.toml")
    run.add_argument("--out", help="output folder (default: results/<case.name>)")
    run.add_argument(
        "--restart",
        action="store_true",
        help="continue from the checkpoint in the output folder (kinds with checkpoints: cutting)",
    )
    run.add_argument(
        "--threads",
        type=int,
        default=None,
        metavar="N",
        help="threads of the stress update per rank (default: this machine's cores / ranks)",
    )
    _add_set(run)
    run.set_defaults(func=cmd_run)

    check = sub.add_parser("check", help="validate a scene without computing")
    check.add_argument("scene")
    _add_set(check)
    check.set_defaults(func=cmd_check)


def _add_set(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="override a scene key, e.g. --set mesh.size_m=2.0 (repeatable)",
    )


def execute(scene: config.Scene, output: Any) -> dict[str, Any]:
    """Run a validated scene into ``output``: a PFEM problem through the shared lifecycle, Cook's
    membrane through its fixed-mesh loop. Returns the summary values."""
    if scene.case.kind == "cook_membrane":
        from pfem_dolfinx.problems import cook

        return cook.run(scene, output)
    from pfem_dolfinx.analysis.lifecycle import PfemAnalysis

    problem = problems.problem_class(scene.case.kind, scene.case.problem)(scene, output.comm)
    own = problems.component(scene, problem)  # output.component, after the problem's parts
    if own is not None:
        problem.components = (*problem.components, own)
    return PfemAnalysis(problem, output).run()


def cmd_check(args: argparse.Namespace) -> int:
    scene = config.load(args.scene, args.overrides)
    sys.stdout.write(f"{args.scene}: ok (case {scene.case.name}, kind {scene.case.kind})\n")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    threads = getattr(args, "threads", None)
    check_threads(threads)
    scene = config.load(args.scene, args.overrides)
    out = Path(args.out) if args.out else default_out(scene)
    return launch(scene, out, restart=getattr(args, "restart", False), threads=threads,
                  petsc_args=getattr(args, "petsc_args", [])).code  # fmt: skip


def check_threads(threads: int | None) -> None:
    """``--threads``: None (the default) or an integer >= 1; bad input otherwise."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int)
                                or threads < 1):  # fmt: skip
        raise InputError(f"--threads: expected an integer >= 1, got {threads}")


def default_out(scene: config.Scene) -> Path:
    """The output folder of a run without ``--out``: ``results/<case.name>``."""
    return Path("results") / scene.case.name


def launch(
    scene: config.Scene,
    out: Path,
    *,
    restart: bool = False,
    threads: int | None = None,
    petsc_args: list[str] | None = None,
    comm: Any = None,
) -> RunRecord:
    """``pfem run`` after the scene is loaded: the one path of the CLI and of
    :func:`pfem_dolfinx.api.run`.

    Checks ``threads`` (:func:`check_threads`) and, with ``restart``, that ``out`` holds a
    checkpoint of the same scene (:func:`checkpoint_rows`), all before computing, then runs
    (:func:`record_run`).

    Raises:
        InputError: Bad ``threads``, or ``restart`` without a checkpoint of this scene.
        RunFailed: As :func:`record_run`.
    """
    check_threads(threads)
    resume = checkpoint_rows(scene, Path(out)) if restart else None
    return record_run(scene, Path(out), petsc_args=petsc_args, comm=comm, resume_rows=resume,
                      threads=threads)  # fmt: skip


def default_threads(ranks: int) -> int:
    """Threads of the stress update of one rank when ``--threads`` is not given: the cores
    this process may run on, shared among the ``ranks`` ranks (at least 1)."""
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return max(1, (cores or 1) // max(1, ranks))


def checkpoint_rows(scene: config.Scene, out: Path) -> int:
    """Steps stored in the checkpoint of ``out``; bad input (exit 2) when there is none."""
    import json

    if scene.case.kind not in problems.PFEM_PROBLEMS or not problems.restartable(scene.case.kind):
        raise InputError(f"--restart: expected case.kind = 'cutting', got {scene.case.kind!r}")
    stem = checkpoints.latest(out)
    if stem is None:
        raise InputError(f"--restart: expected a checkpoint in {out}/ (checkpoint_<step>.json)")
    path = stem.with_suffix(".json")
    saved = out / "scene.toml"
    if saved.is_file():  # the same scene; the length of cut may grow (extend a run), what is
        import dataclasses  # written may change (the [output] keys), and the time-step controls

        def physics(s: config.Scene) -> config.Scene:  # the component's columns stay
            out = dataclasses.replace(scene.output, component=s.output.component)
            rebuild = {k: getattr(scene.remesh, k) for k in REBUILD_KEYS}
            return dataclasses.replace(s, cut=dataclasses.replace(s.cut, length_m=0.0), output=out,
                                       time=scene.time,
                                       remesh=dataclasses.replace(s.remesh, **rebuild))  # fmt: skip

        if physics(config.load(saved)) != physics(scene):
            raise InputError(
                f"--restart: expected the scene of the checkpointed run ({saved}; only "
                f"cut.length_m, the [time] keys, the [output] keys but output.component, and "
                f"remesh.rebuild, remesh.every_steps and remesh.keep_* may change)"
            )
    return int(json.loads(path.read_text(encoding="utf-8"))["step"])


@dataclasses.dataclass
class RunRecord:
    """What a run left, as written to its folder (the values of rank 0; empty on other ranks).

    Attributes:
        code: 0 when the run finished, 130 when it was interrupted (Ctrl-C).
        directory: The output folder.
        summary: The summary as ``summary.json`` holds it (NaN and infinities as None).
        columns: The columns of ``forces.csv``.
        rows: Every row of ``forces.csv`` (on a restart, those of the checkpoint first), one
            float per column.
    """

    code: int
    directory: Path
    summary: dict[str, Any]
    columns: tuple[str, ...]
    rows: list[list[float]]


def run_scene(
    scene: config.Scene,
    out: Path,
    *,
    petsc_args: list[str] | None = None,
    comm: Any = None,
    resume_rows: int | None = None,
    threads: int | None = None,
) -> int:
    """Run a validated scene into ``out``; :func:`record_run`'s exit code (0 finished, 130
    interrupted)."""
    return record_run(scene, out, petsc_args=petsc_args, comm=comm, resume_rows=resume_rows,
                      threads=threads).code  # fmt: skip


def record_run(
    scene: config.Scene,
    out: Path,
    *,
    petsc_args: list[str] | None = None,
    comm: Any = None,
    resume_rows: int | None = None,
    threads: int | None = None,
) -> RunRecord:
    """Run a validated scene into ``out``.

    ``comm`` (default COMM_WORLD) is the communicator of the run; ``threads`` the threads of the
    stress update of each rank (default :func:`default_threads`); ``petsc_args`` raw PETSc
    options (``-pfem_mech_...``), in the options database for this run only; ``resume_rows``
    the steps of the checkpoint a restart continues from.

    Returns:
        The run's record; its ``code`` is 0 when the run finished, 130 when it was interrupted
        (Ctrl-C), ``summary.json`` then says ``"interrupted"``.

    Raises:
        RunFailed: The run could not go on (a step failed after all cut-backs, or an
            unexpected exception); the outputs written so far stay, ``summary.json`` says
            ``"failed"`` and why. The CLI turns it into exit code 3.
    """
    import dolfinx_solver  # noqa: F401  (before dolfinx / petsc4py)
    from mpi4py import MPI
    from petsc4py import PETSc

    from pfem_dolfinx.analysis.output import RunOutput

    out = Path(out)
    comm = MPI.COMM_WORLD if comm is None else comm
    from pfem_dolfinx import materials
    from pfem_dolfinx.forms.stabilization import uses_facets

    threads = materials.set_threads(default_threads(comm.size) if threads is None else threads)

    if comm.size > 1 and uses_facets(scene.physics.stabilization):
        raise InputError(
            f"physics.stabilization: expected a cell-based stabilization on {comm.size} ranks "
            f"({scene.physics.stabilization!r} integrates over interior facets, whose ghosts the "
            f"distributed meshes do not carry: run it on one rank)"
        )
    root = comm.rank == 0
    added = _new_options(petsc_args or [])
    if petsc_args:
        PETSc.Options().insertString(" ".join(petsc_args))
    try:
        output = RunOutput(
            out, scene, extra_columns=problems.columns(scene), comm=comm, resume_rows=resume_rows
        )
        code = _march(scene, output, out, comm, threads)
    finally:  # a later run in this process starts from the options it was given
        for name in added:
            PETSc.Options().delValue(name)
    summary = json.loads(json.dumps(_jsonable(output.summary))) if root else {}
    rows = [[r[c] for c in output.columns] for r in output.rows] if root else []
    return RunRecord(code, Path(out), summary, tuple(output.columns), rows)


def _march(scene: config.Scene, output: Any, out: Path, comm: Any, threads: int) -> int:
    """The run proper into the open ``output``: its exit code (0, or 130 for an interrupt)."""
    root = comm.rank == 0
    log.info(
        "case %s (kind %s) on %d rank(s), %d thread(s) each -> %s",
        scene.case.name, scene.case.kind, comm.size, threads, out,
    )  # fmt: skip
    try:
        summary = execute(scene, output)
    except RunFailed as err:
        log.error("run failed: %s", str(err))
        output.close(status="failed", reason=str(err))
        raise
    except InputError as err:  # found while setting the problem up (e.g. a tool field's mesh)
        log.error("bad input: %s", str(err))
        output.close(status="failed", reason=str(err))
        raise
    except KeyboardInterrupt:
        log.error("interrupted")
        output.close(status="interrupted", reason="KeyboardInterrupt")
        return 130
    except Exception as err:  # a bug or a library failure: keep outputs, log the traceback
        log.error("run failed with an exception:\n%s", traceback.format_exc())
        output.close(status="failed", reason=f"{type(err).__name__}: {err}")
        if comm.size > 1:  # the other ranks may wait in a collective call: do not hang
            sys.stderr.write(f"pfem: rank {comm.rank}: {type(err).__name__}: {err}\n")
            sys.stderr.flush()
            comm.Abort(3)
        raise RunFailed(f"{type(err).__name__}: {err} (traceback in {out / 'run.log'})") from err
    output.update_summary(summary)
    final = output.close(status="ok")
    if root:
        sys.stdout.write(_report(final, out))
    return 0


def _new_options(petsc_args: list[str]) -> list[str]:
    """The option names in ``petsc_args`` (``-name [value]`` tokens) that the PETSc options
    database does not hold yet."""
    from petsc4py import PETSc

    names = []
    for token in " ".join(petsc_args).split():
        if token.startswith("-") and len(token) > 1 and (token[1].isalpha() or token[1] == "_"):
            name = token[1:]
            if not PETSc.Options().hasName(name) and name not in names:
                names.append(name)
    return names


def _report(summary: dict[str, Any], out: Path) -> str:
    lines = [f"case {summary['case']}: {summary['steps']} steps in {summary['wall_time_s']:.1f} s"]
    for key in ("Fc_mean_N", "Ff_mean_N", "tip_displacement_m"):
        if summary.get(key) is not None:
            half = summary.get(key.replace("_mean_N", "_ci95_N"))
            pm = f" ± {half:.3g}" if key.endswith("_mean_N") and half is not None else ""
            lines.append(f"  {key} = {summary[key]:.6g}{pm}")
    if "steady_reached" in summary and summary.get("Fc_mean_N") is not None:
        window = summary.get("steady_window_m") or [0.0, 0.0]
        state = (
            "steady" + _unbounded(summary)
            if summary["steady_reached"]
            else f"not steady: {summary.get('steady_reason') or 'see summary.json'}"
        )
        lines.append(f"  over {1e3 * window[0]:.3g}–{1e3 * window[1]:.3g} mm of travel, {state}")
    lines.append(f"  results: {out}/ (summary.json, forces.csv, fields/, *.png, run.log)")
    return "\n".join(lines) + "\n"


def _unbounded(summary: dict[str, Any]) -> str:
    """What a steady window leaves open when its drifts are not bounded (docs/model.md §9.4):
    the slopes with their half-widths, % of the mean per mm; "" when they are bounded."""
    tol = summary.get("steady_drift_per_mm")
    if tol is None or summary.get("steady_drift_bounded", True):
        return ""
    parts = []
    for key, label in (("Fc", "F_c"), ("Ff", "F_f")):
        mean, b = summary.get(f"{key}_mean_N"), summary.get(f"{key}_drift_N_per_mm")
        half = summary.get(f"{key}_drift_ci95_N_per_mm")
        if mean and b is not None and half is not None:
            parts.append(f"{label} {100 * b / abs(mean):+.2g} ± {100 * half / abs(mean):.2g} %")
    return f" (its drift not bounded to {100 * tol:.3g} % per mm: {', '.join(parts)} per mm)"
