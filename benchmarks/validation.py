"""Validation of the orthogonal cuts against SPEC §9 (the figures of docs/validation.md).

    .venv/bin/python benchmarks/validation.py tests        # cutting_test1..4, their resolution
    .venv/bin/python benchmarks/validation.py sensitivity  # test 2, one change at a time
    .venv/bin/python benchmarks/validation.py sensitivity --jobs 2   # two runs at a time
    .venv/bin/python benchmarks/validation.py tests --only 2 --force

Each run goes to results/validation/<name>/ (an existing successful run is reused unless
--force). Prints markdown tables: forces, error against the measured forces (tests 1–2) beside
the paper's own PFEM errors, wall time, particles; and for the sensitivity study the change of
F_c and F_f against the baseline.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "validation"
PFEM = [sys.executable, "-m", "pfem_dolfinx.cli"]
# SPEC §9: measured (F_c, F_f) and the paper's PFEM values (N)
MEASURED = {1: (446.0, 427.0), 2: (960.0, 592.0)}
PAPER = {1: (513.6, 427.6), 2: (1100.0, 557.0)}
SENSITIVITY = [
    ("baseline", []),
    ("rake −10°", ["tool.rake_angle_deg=-10.0"]),
    ("rake −2°", ["tool.rake_angle_deg=-2.0"]),
    ("edge radius 15 µm", ["tool.edge_radius_m=15e-6"]),
    ("edge radius 45 µm", ["tool.edge_radius_m=45e-6"]),
    ("μ = 0.3", ["contact.friction=0.3"]),
    ("μ = 0.7", ["contact.friction=0.7"]),
    ("τ̂(800 °C) corrected", ["material.corrected_tau_hat_800C=true"]),
]


def _done(out: Path) -> bool:
    summary = out / "summary.json"
    return summary.is_file() and json.loads(summary.read_text())["status"] == "ok"


def run_all(jobs: list[tuple[Path, str, list[str]]], force: bool, parallel: int) -> list[dict]:
    """Run (scene, name, overrides) jobs, ``parallel`` at a time; their summaries in order."""
    pending = [j for j in jobs if force or not _done(OUT / j[1])]
    running: list[subprocess.Popen] = []
    while pending or running:
        while pending and len(running) < parallel:
            scene, name, overrides = pending.pop(0)
            cmd = [*PFEM, "run", str(scene), "--out", str(OUT / name)]
            for o in [*overrides, "output.fields_every=25"]:
                cmd += ["--set", o]
            print("+", " ".join(cmd[2:]), flush=True)
            running.append(subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.DEVNULL))
        running[0].wait()
        running = [p for p in running if p.poll() is None]
    return [json.loads((OUT / name / "summary.json").read_text()) for _, name, _ in jobs]


def err(value: float, ref: float) -> str:
    return f"{100.0 * (value - ref) / ref:+.1f} %"


def tests(args: argparse.Namespace) -> None:
    numbers = args.only or (1, 2, 3, 4)
    jobs = [(ROOT / "cases" / f"cutting_test{i}.toml", f"test{i}", []) for i in numbers]
    rows = list(zip(numbers, run_all(jobs, args.force, args.jobs), strict=True))
    print("\n| test | F_c (N) | F_f (N) | F_c error | F_f error | paper F_c / F_f error | "
          "steady window (mm) | particles (mean) | wall time (s) | status |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, s in rows:
        fc, ff = s.get("Fc_mean_N"), s.get("Ff_mean_N")
        if fc is None or s["status"] != "ok":
            print(f"| {i} | – | – | – | – | – | – | – | {s['wall_time_s']:.0f} | {s['status']} |")
            continue
        e = (err(fc, MEASURED[i][0]), err(ff, MEASURED[i][1])) if i in MEASURED else ("–", "–")
        paper = (
            f"{err(PAPER[i][0], MEASURED[i][0])} / {err(PAPER[i][1], MEASURED[i][1])}"
            if i in PAPER
            else "–"
        )
        w = s["steady_window_m"]
        window = f"{1e3 * w[0]:.2f}–{1e3 * w[1]:.2f}"
        if not s.get("steady_reached"):
            window += " (not steady)"
        cost = f"{s['particles_mean']:.0f} | {s['wall_time_s']:.0f} | {s['status']}"
        print(f"| {i} | {fc:.0f} | {ff:.0f} | {e[0]} | {e[1]} | {paper} | {window} | {cost} |")
    print("\n| test | chip thickness (mm) | shear angle (°) | contact length (mm) | max T (°C) | "
          "max ε̇_p (1/s) | max ρ_i (1/m²) | max c_v | energy residual | area change |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|---|")
    for i, s in rows:
        if s.get("Fc_mean_N") is None or s["status"] != "ok":
            continue
        t_max = s.get("max_temperature_C", float("nan"))
        print(f"| {i} | {1e3 * s['chip_thickness_m']:.3f} | {s['shear_angle_deg']:.1f} | "
              f"{1e3 * s['contact_length_m']:.3f} | {t_max:.0f} | "
              f"{s['max_plastic_strain_rate_per_s']:.2e} | {s['max_rho_i_per_m2']:.2e} | "
              f"{s['max_c_v']:.2e} | {s['energy_residual_rel']:+.3f} | "
              f"{s['area_change_rel']:+.1e} |")  # fmt: skip


def sensitivity(args: argparse.Namespace) -> None:
    scene = ROOT / "cases" / "cutting_test2.toml"
    jobs = [(scene, f"sens_{k}", o) for k, (_, o) in enumerate(SENSITIVITY)]
    summaries = run_all(jobs, args.force, args.jobs)
    results = list(zip([label for label, _ in SENSITIVITY], summaries, strict=True))
    base = results[0][1]
    print("\n| variant (test 2) | F_c (N) | F_f (N) | ΔF_c | ΔF_f | F_f/F_c | "
          "chip thickness (mm) | wall time (s) |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|")
    for label, s in results:
        if s.get("Fc_mean_N") is None or s["status"] != "ok":
            print(f"| {label} | – | – | – | – | – | – | {s['status']} |")
            continue
        fc, ff = s["Fc_mean_N"], s["Ff_mean_N"]
        print(f"| {label} | {fc:.0f} | {ff:.0f} | {err(fc, base['Fc_mean_N'])} | "
              f"{err(ff, base['Ff_mean_N'])} | {ff / fc:.2f} | {1e3 * s['chip_thickness_m']:.3f} | "
              f"{s['wall_time_s']:.0f} |")  # fmt: skip


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("what", nargs="?", choices=("tests", "sensitivity", "all"), default="all")
    p.add_argument("--only", type=int, nargs="*", help="test numbers (tests)")
    p.add_argument("--force", action="store_true", help="rerun existing results")
    p.add_argument("--jobs", type=int, default=1, help="runs at a time (one core each)")
    args = p.parse_args()
    OUT.mkdir(parents=True, exist_ok=True)
    if args.what in ("tests", "all"):
        tests(args)
    if args.what in ("sensitivity", "all"):
        sensitivity(args)


if __name__ == "__main__":
    main()
