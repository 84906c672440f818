"""``pfem study effects``: the scene with one effect switched off, simplified or added at a time.

Tool conduction off, heat off, friction heat off, the dislocation-density model replaced by
Johnson–Cook, remeshing every 2 and every 4 steps or on demand (``remesh.rebuild``) instead of
every step; and the two effects a scene may add: the thermoelastic tool (docs/tool.md) and the
thermal expansion of the workpiece (docs/surface.md). The table gives the wall time and the force
change against the full scene: the cost of each effect, and its weight in the answer.
"""

from __future__ import annotations

from typing import Any

from pfem_dolfinx import config

EFFECTS: list[tuple[str, list[str], Any]] = [
    # (label, overrides, applicable(scene) -> bool)
    ("full scene", [], lambda s: True),
    ("no tool conduction", ["physics.tool_conduction=false"], lambda s: s.physics.tool_conduction),
    ("no heat", ["physics.thermal=false", "physics.tool_conduction=false"],
     lambda s: s.physics.thermal),
    ("no friction heat", ["contact.friction_heat=false"], lambda s: s.physics.thermal),
    ("Johnson–Cook instead of dislocation density", ["material.model=johnson-cook"],
     lambda s: s.material.model == "dislocation-density"),
    ("remesh every 2 steps", ["remesh.every_steps=2"], lambda s: True),
    ("remesh every 4 steps", ["remesh.every_steps=4"], lambda s: True),
    ("mesh rebuilt on demand", ['remesh.rebuild="on-demand"'],
     lambda s: s.remesh.rebuild == "every-step"),
    ("elastic tool", ['tool.model="thermoelastic"'],
     lambda s: s.case.kind == "cutting" and s.physics.tool_conduction and s.tool.model == "rigid"),
    ("thermal expansion", ["physics.thermal_expansion=true"],
     lambda s: s.physics.thermal and not s.physics.thermal_expansion),
]  # fmt: skip


def effects_variants(scene: config.Scene) -> list[tuple[str, list[str]]]:
    """The effects study: (label, overrides), the full scene first."""
    return [(label, o) for label, o, applies in EFFECTS if applies(scene)]
