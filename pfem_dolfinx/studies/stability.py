"""The stability suite: one hard change at a time to the coarse test-2 cut (docs/stability.md),
shared by ``tests/integration/test_stability.py`` and ``benchmarks/stability.py``; and the
randomized campaign: cuts drawn uniformly from the ranges a user would vary
(:data:`RANDOM_RANGES`, :func:`random_draws`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# over STABILITY_TRAVEL of tool travel
STABILITY_TRAVEL = ["cut.length_m=0.25e-3", "output.fields=false", "output.png=false"]


STABILITY_CASES: dict[str, list[str]] = {
    "speed 30 m/min": ["cut.speed_m_per_min=30.0"],
    "speed 1000 m/min": ["cut.speed_m_per_min=1000.0"],
    "feed 0.02 mm": ["cut.feed_mm=0.02", "mesh.tip_size_m=5e-6", "mesh.size_m=100e-6"],
    "feed 0.3 mm": ["cut.feed_mm=0.3"],
    "edge radius 5 µm": ["tool.edge_radius_m=5e-6"],
    "edge radius 80 µm": ["tool.edge_radius_m=80e-6", "tool.flank_length_m=1.0e-3"],
    "rake −20°": ["tool.rake_angle_deg=-20.0"],
    "rake +20°": ["tool.rake_angle_deg=20.0"],
    "μ = 0": ["contact.friction=0.0"],
    "μ = 1": ["contact.friction=1.0"],
    "initial temperature 600 °C": ["initial.temperature_C=600.0"],
}

#: The randomized campaign's ranges: scene key → (low, high) drawn uniformly. Bounds: the
#: industrial window of turning 316L (speed, feed), the tool geometries of inserts (rake,
#: clearance, edge radius), Coulomb coefficients from lubricated to seized, and preheating up
#: to the temperatures of hot machining.
RANDOM_RANGES: dict[str, tuple[float, float]] = {
    "cut.speed_m_per_min": (30.0, 600.0),
    "cut.feed_mm": (0.02, 0.3),
    "tool.rake_angle_deg": (-20.0, 20.0),
    "tool.clearance_angle_deg": (3.0, 12.0),
    "tool.edge_radius_m": (5e-6, 80e-6),
    "contact.friction": (0.0, 1.0),
    "initial.temperature_C": (20.0, 600.0),
}
#: The discrete choices, each drawn with equal probability.
RANDOM_CHOICES: dict[str, tuple[object, ...]] = {
    "material.model": ("dislocation-density", "johnson-cook"),
    "physics.thermal": (True, False),
    "physics.tool_conduction": (True, False),  # only drawn with physics.thermal on
}


@dataclass(frozen=True)
class Draw:
    """One cut of the campaign: its number, the drawn inputs and the scene overrides."""

    index: int
    inputs: dict[str, object]
    overrides: list[str]

    @property
    def label(self) -> str:
        v = self.inputs
        model = "DD" if v["material.model"] == "dislocation-density" else "JC"
        heat = ("heat+tool" if v["physics.tool_conduction"] else "heat") if v["physics.thermal"] \
            else "no heat"  # fmt: skip
        return (
            f"#{self.index} v={v['cut.speed_m_per_min']:.0f} f={v['cut.feed_mm']:.3f} "
            f"γ={v['tool.rake_angle_deg']:+.0f}° α={v['tool.clearance_angle_deg']:.0f}° "
            f"r={1e6 * v['tool.edge_radius_m']:.0f}µm μ={v['contact.friction']:.2f} "
            f"T0={v['initial.temperature_C']:.0f}°C {model} {heat}"
        )


def resolution(feed_mm: float, edge_radius_m: float, *, coarse: bool) -> dict[str, float]:
    """Mesh sizes of a draw: the demo's resolution (tip 30 µm, far 200 µm), refined so that the
    uncut chip has at least 4 tip cells across (thin feeds) and to 1.5 edge radii at the tip
    (small edges), but never below f/8 (a 5 µm edge under a 0.3 mm feed keeps a 30 µm tip: the
    cost of a cut grows as the inverse cube of its tip spacing); ``coarse`` (the property test)
    allows 3 cells across, a tip of up to 40 µm and f/6."""
    f = 1e-3 * feed_mm
    across, tip_max = (3.0, 40e-6) if coarse else (4.0, 30e-6)
    tip = min(tip_max, f / across, max(1.5 * edge_radius_m, f / across / 2.0))
    return {"mesh.tip_size_m": tip, "mesh.size_m": min(200e-6, max(100e-6, 25.0 * tip))}


def root_length_m(feed_mm: float, rake_deg: float, friction: float) -> float:
    """Length of the chip root: the Merchant shear plane f / sin φ, φ = 45° + α/2 − atan(μ)/2
    (docs/model.md §4)."""
    phi = math.radians(45.0 + 0.5 * rake_deg) - 0.5 * math.atan(friction)
    return 1e-3 * feed_mm / math.sin(phi)


#: Longest travel of a draw (m): the demo's workpiece (8 mm wide, 1.6 mm high) allows
#: width − 2 height = 4.8 mm.
MAX_TRAVEL_M = 4.5e-3


def random_draws(
    n: int, seed: int, *, coarse: bool = False, travel_roots: float = 2.0
) -> list[Draw]:
    """``n`` cuts drawn uniformly (numpy's PCG64 from ``seed``: the same draws on every machine)
    over :data:`RANDOM_RANGES` and :data:`RANDOM_CHOICES`, each over ``travel_roots`` chip-root
    lengths of travel (at least 0.1 mm, at most :data:`MAX_TRAVEL_M`) on the demo scene."""
    rng = np.random.default_rng(seed)
    draws = []
    for k in range(n):
        inputs: dict[str, object] = {}
        for key, (lo, hi) in RANDOM_RANGES.items():
            inputs[key] = float(rng.uniform(lo, hi))
        for key, options in RANDOM_CHOICES.items():
            inputs[key] = options[int(rng.integers(len(options)))]
        inputs["physics.tool_conduction"] = bool(
            inputs["physics.thermal"] and inputs["physics.tool_conduction"]
        )
        feed, radius = inputs["cut.feed_mm"], inputs["tool.edge_radius_m"]
        travel = min(MAX_TRAVEL_M, max(1e-4, travel_roots * root_length_m(
            feed, inputs["tool.rake_angle_deg"], inputs["contact.friction"])))  # fmt: skip
        mesh = resolution(feed, radius, coarse=coarse)
        overrides = [f"{key}={_toml(v)}" for key, v in inputs.items()]
        overrides += [f"{key}={v!r}" for key, v in mesh.items()]
        overrides += [
            f"cut.length_m={travel!r}",
            f"cut.steady_window_m={0.5 * travel!r}",
            f"tool.flank_length_m={max(0.6e-3, 12.0 * radius)!r}",
            "output.fields=false",
            "output.png=false",
        ]
        draws.append(Draw(k, inputs, overrides))
    return draws


def _toml(value: object) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)
