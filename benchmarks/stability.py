"""The stability suite and the randomized campaign as tables (docs/stability.md).

    .venv/bin/python benchmarks/stability.py [--jobs 2]                 # the eleven hard cases
    .venv/bin/python benchmarks/stability.py --random 50 --seed 1 --jobs 2   # the campaign
    .venv/bin/python benchmarks/stability.py --random 10 --seed 3 --travel-roots 6 --jobs 2
                                                     # longer cuts (docs/stability.md)
    .venv/bin/python benchmarks/stability.py --set 'remesh.rebuild="on-demand"' --jobs 2
                                                     # the same cuts with an option

The hard cases: each of ``pfem_dolfinx.studies.stability.STABILITY_CASES`` on the coarse test-2
cut, 0.25 mm of tool travel. The campaign: ``N`` cuts drawn uniformly from
``RANDOM_RANGES``/``RANDOM_CHOICES`` (seeded: the same draws everywhere) at the demo's
resolution over two chip-root lengths of travel (``--travel-roots``: another number of them, at
most the 4.5 mm the demo's workpiece allows). Prints, per cut: how it ended (finished;
stopped, exit 3, with its reason; crashed, with its exit code; timed out), the travel reached,
steps, cut-backs, Newton iterations per step, the steady forces, the energy residuals, the
smallest cell area and the wall time; then the count of each outcome. Exit 1 when any cut did
not finish. The same checks are the tests of tests/integration/test_stability.py.

``--set KEY=VALUE`` (repeatable) adds a scene override to every cut (an option under test; its
runs go to a folder of their own, the usual one with ``_set<hash of the overrides>`` appended,
and no table is written for them).

``--write-docs`` reruns every cut (it implies ``--force``: a table must come from runs of the
present code) and writes the table into docs/stability.md with the command, the date and the
code version (benchmarks/doc_tables.py): the hard cases, the campaign (``--random 50 --seed 1``)
and the longer cuts (``--random 10 --seed 3 --travel-roots 6``) have a place there (``make
results-stability`` runs the three).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

from doc_tables import invocation, write_table

from pfem_dolfinx.studies.jobs import run_jobs
from pfem_dolfinx.studies.stability import STABILITY_CASES, STABILITY_TRAVEL, random_draws

ROOT = Path(__file__).resolve().parents[1]
DEMO = ROOT / "cases" / "cutting_demo.toml"
DOC = ROOT / "docs" / "stability.md"
#: (--random, --seed, --travel-roots) → the table's name in docs/stability.md
DOC_TABLES = {(0, None, 2.0): "hard-cases", (50, 1, 2.0): "campaign", (10, 3, 6.0): "longer-cuts"}


def outcome(s: dict) -> str:
    code = s.get("exit_code")
    if code == "timeout":
        return "timed out"
    if s.get("status") == "ok":
        return "finished"
    if s.get("status") == "failed" and code in (3, None):
        return "stopped: " + str(s.get("reason", ""))[:100]
    return f"crashed (exit {code})"


def fmt(s: dict, key: str, spec: str) -> str:
    v = s.get(key)
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def table(labels: list[str], summaries: list[dict]) -> tuple[str, bool]:
    """The markdown table with the count of each outcome under it, and whether all finished."""
    lines = [
        "| cut | end | travel (mm) | steps | cut-backs | Newton its/step | F_c, F_f (N) | "
        "heat / mech. residual | min cell area (m²) | self-contacts | wall (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    counts: dict[str, int] = {}
    for label, s in zip(labels, summaries, strict=True):
        end = outcome(s)
        counts[end.split(":")[0]] = counts.get(end.split(":")[0], 0) + 1
        travel = s.get("tool_travel_m")
        cells = [
            label, end, "–" if travel is None else f"{1e3 * travel:.3f}", fmt(s, "steps", "d"),
            fmt(s, "cutbacks", "d"), fmt(s, "newton_iterations_mean", ".1f"),
            f"{fmt(s, 'Fc_mean_N', '.0f')}, {fmt(s, 'Ff_mean_N', '.0f')}",
            f"{fmt(s, 'energy_residual_rel', '.1e')} / {fmt(s, 'mechanical_residual_rel', '.3f')}",
            fmt(s, "min_cell_area_m2", ".1e"), fmt(s, "self_contacts", "d"),
            fmt(s, "wall_time_s", ".0f"),
        ]  # fmt: skip
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", ", ".join(f"{k}: {v}" for k, v in sorted(counts.items())) + "."]
    return "\n".join(lines) + "\n", counts.get("finished", 0) == len(summaries)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument(
        "--executor",
        choices=("threads", "mpi"),
        default="threads",
        help="this machine's cores, or the workers of an mpi4py.futures launch",
    )
    p.add_argument("--random", type=int, default=0, metavar="N", help="campaign of N draws")
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--travel-roots", type=float, default=2.0,
                   help="travel of each draw in chip-root lengths (default 2)")  # fmt: skip
    p.add_argument("--timeout", type=float, default=3600.0, help="per cut (s)")
    p.add_argument("--force", action="store_true", help="rerun cuts already finished")
    p.add_argument("--write-docs", action="store_true",
                   help="rerun every cut and write the table into docs/stability.md")  # fmt: skip
    p.add_argument("--set", dest="sets", action="append", default=[], metavar="KEY=VALUE",
                   help="a scene override of every cut (repeatable)")  # fmt: skip
    args = p.parse_args()
    if args.write_docs and args.sets:
        p.error("--write-docs: the tables of docs/stability.md are of the shipped defaults "
                "(no --set)")  # fmt: skip
    key = (args.random, args.seed if args.random else None, args.travel_roots)
    if args.write_docs and key not in DOC_TABLES:
        p.error("--write-docs: docs/stability.md holds the tables of no --random, of --random 50 "
                "--seed 1 and of --random 10 --seed 3 --travel-roots 6 only")  # fmt: skip
    if args.random:
        name = f"random_seed{args.seed}"
        if args.travel_roots != 2.0:
            name += f"_roots{args.travel_roots:g}"
        out = ROOT / "results" / "stability" / name
        draws = random_draws(args.random, args.seed, travel_roots=args.travel_roots)
        jobs = [(DEMO, f"draw{d.index}", d.overrides) for d in draws]
        labels = [d.label for d in draws]
    else:
        out = ROOT / "results" / "stability"
        jobs = [(DEMO, f"case{k}", [*STABILITY_TRAVEL, *o])
                for k, o in enumerate(STABILITY_CASES.values())]  # fmt: skip
        labels = list(STABILITY_CASES)
    if args.sets:  # an option under test: its own folder, keyed by the overrides
        key_hash = hashlib.sha1("\n".join(args.sets).encode()).hexdigest()[:8]
        out = out.with_name(f"{out.name}_set{key_hash}")
        jobs = [(scene, name, [*o, *args.sets]) for scene, name, o in jobs]
        print("with " + " ".join(f"--set {s}" for s in args.sets), flush=True)
    summaries = run_jobs(out, jobs, force=args.force or args.write_docs, parallel=args.jobs,
                         timeout_s=args.timeout, executor=args.executor)  # fmt: skip
    (out / "campaign.json").write_text(json.dumps(
        [{"cut": lab, **s} for lab, s in zip(labels, summaries, strict=True)], indent=1,
        default=str))  # fmt: skip
    markdown, finished = table(labels, summaries)
    sys.stdout.write(markdown)
    if args.write_docs:
        write_table(DOC, DOC_TABLES[key], markdown, invocation())
    sys.exit(0 if finished else 1)


if __name__ == "__main__":
    main()
