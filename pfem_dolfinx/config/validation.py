"""Validation of a scene, complete before any computing.

Unknown sections or keys (with a hint when only the unit in the name is wrong), wrong types,
out-of-range values, switches or keys that the scene kind does not use, and impossible
combinations (geometry, resolution, speed) raise :class:`~pfem_dolfinx.errors.InputError` with
one line naming the key and what was expected.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import types
import typing
from typing import Any

from pfem_dolfinx.config.schema import (
    KIND_MATERIALS,
    KIND_SECTIONS,
    KIND_SWITCHES,
    RESIDUAL_STRESS_MARGIN_FEEDS,
    SWITCHES,
    CaseSection,
    MaterialSection,
    Scene,
    fields_with_types,
    model_class,
)
from pfem_dolfinx.errors import InputError


def _sections() -> dict[str, type]:
    return {f.name: tp for f, tp in fields_with_types(Scene)}


def _coerce(key: str, value: Any, tp: Any, meta: dict[str, Any]) -> Any:
    """Check the type of one value (ints are accepted as floats) and its range or choices."""
    if isinstance(tp, types.UnionType):
        errors = {}
        for alt in typing.get_args(tp):
            try:
                return _coerce(key, value, alt, meta)
            except InputError as err:
                errors[alt] = err
        # The value has the type of one alternative: its message says what is wrong with it.
        same = str if isinstance(value, str) else float if isinstance(value, int | float) else None
        if same in errors and not isinstance(value, bool):
            raise errors[same]
        choices = meta.get("choices")
        what = f"one of {', '.join(choices)} or a number" if choices else type_name(tp)
        raise InputError(f"{key}: expected {what}, got {value!r}")
    if typing.get_origin(tp) is dict:
        if not isinstance(value, dict):
            raise InputError(f"{key}: expected {type_name(tp)}, got {value!r}")
        for k, v in value.items():
            if not isinstance(v, str | int | float | bool) or isinstance(v, dict):
                raise InputError(f"{key}.{k}: a PETSc option value must be a scalar, got {v!r}")
        return dict(value)
    if tp is bool:
        if not isinstance(value, bool):
            raise InputError(f"{key}: expected a boolean (true/false), got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise InputError(f"{key}: expected an integer, got {value!r}")
    elif tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise InputError(f"{key}: expected a number{_unit_hint(meta)}, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise InputError(f"{key}: expected a finite number{_unit_hint(meta)}, got {value!r}")
    elif tp is str:
        choices = meta.get("choices")
        if not isinstance(value, str):
            what = f"one of {', '.join(choices)}" if choices else "a string"
            raise InputError(f"{key}: expected {what}, got {value!r}")
        if choices and value not in choices and not (meta.get("plugins") and ":" in value):
            plugin = " or 'file.py:function'" if meta.get("plugins") else ""
            raise InputError(f"{key}: expected one of {', '.join(choices)}{plugin}; got {value!r}")
        return value
    for rule, ok, word in (
        ("gt", lambda a, b: a > b, ">"),
        ("ge", lambda a, b: a >= b, ">="),
        ("lt", lambda a, b: a < b, "<"),
        ("le", lambda a, b: a <= b, "<="),
    ):
        if rule in meta and not ok(value, meta[rule]):
            raise InputError(
                f"{key}: expected a value {word} {meta[rule]}{_unit_hint(meta)}, got {value!r}"
            )
    return value


def _unit_hint(meta: dict[str, Any]) -> str:
    unit = meta.get("unit", "-")
    return "" if unit == "-" else f" (in {unit})"


_UNIT_SUFFIX = re.compile(
    r"_(m|mm|um|s|ms|Pa|MPa|GPa|C|K|deg|rad|N|N_per_m|m_per_s|m_per_min|mm_per_s|"
    r"kg_per_m3|J_per_kgK|W_per_mK|W_per_m2|W_per_m2K|per_s|per_m2|m_per_s)$"
)


def _unknown_key(section: str, key: str, known: list[str]) -> InputError:
    full = f"{section}.{key}"
    stem = _UNIT_SUFFIX.sub("", key)
    same_stem = [k for k in known if _UNIT_SUFFIX.sub("", k) == stem and k != key]
    if same_stem and stem != key:
        return InputError(
            f"{full}: wrong unit in the key name; this quantity is given as "
            f"'{section}.{same_stem[0]}'"
        )
    close = difflib.get_close_matches(key, known, n=1)
    hint = f" (did you mean '{section}.{close[0]}'?)" if close else ""
    return InputError(f"{full}: unknown key{hint}; known keys of [{section}]: {', '.join(known)}")


def _parse_section(name: str, cls: type, raw: Any, kind: str | None = None) -> Any:
    if not isinstance(raw, dict):
        raise InputError(f"{name}: expected a table [{name}], got {raw!r}")
    fields = {f.name: (f, tp) for f, tp in fields_with_types(cls)}
    values = {}
    for key, value in raw.items():
        if key not in fields:
            raise _unknown_key(name, key, list(fields))
        f, tp = fields[key]
        kinds = f.metadata.get("kinds")
        if kind is not None and kinds and kind not in kinds:
            raise InputError(
                f"{name}.{key}: not used by case.kind = '{kind}' (used by: {', '.join(kinds)})"
            )
        values[key] = _coerce(f"{name}.{key}", value, tp, dict(f.metadata))
    return cls(**values)


def _with_library_entry(raw: dict[str, Any]) -> dict[str, Any]:
    """``raw`` with the ``[material]`` keys of the library entry ``material.name`` (model and
    thermal constants) where the scene does not set them (docs/material.md, "Materials
    library"); unchanged without a name."""
    material = raw.get("material")
    if not isinstance(material, dict) or not material.get("name"):
        return raw
    name = material["name"]
    if not isinstance(name, str):
        raise InputError(f"material.name: expected a library entry name (a string), got {name!r}")
    from pfem_dolfinx.materials import library

    keys = library.scene_keys(library.entry(name).name)
    if "model" in material and material["model"] != keys["model"]:
        raise InputError(
            f"material.model: expected {keys['model']!r} (the model of material.name = "
            f"{name!r}) or no model key, got {material['model']!r}"
        )
    return {**raw, "material": {**keys, **material}}


def from_dict(raw: dict[str, Any]) -> Scene:
    """Build and validate a scene from a nested dict (the parsed TOML plus overrides)."""
    sections = _sections()
    for name in raw:
        if name not in sections:
            close = difflib.get_close_matches(name, list(sections), n=1)
            hint = f" (did you mean '{close[0]}'?)" if close else ""
            value = raw[name]
            key = f"{name}.{next(iter(value))}" if isinstance(value, dict) and value else name
            raise InputError(
                f"{key}: unknown section '{name}'{hint}; known sections: {', '.join(sections)}"
            )
    case = _parse_section("case", CaseSection, raw.get("case", {}))
    allowed = KIND_SECTIONS[case.kind]
    for name in raw:
        if name not in allowed:
            raise InputError(
                f"{name}: section not used by case.kind = '{case.kind}'; "
                f"expected only: {', '.join(allowed)}"
            )
    raw = _with_library_entry(raw)
    built = {"case": case}
    for name, cls in sections.items():
        if name != "case":
            built[name] = _parse_section(name, cls, raw.get(name, {}), case.kind)
    scene = Scene(**built)
    for f in dataclasses.fields(MaterialSection):
        models = f.metadata.get("models")
        model = model_class(scene.material.model)
        if models and f.name in raw.get("material", {}) and model not in models:
            raise InputError(
                f"material.{f.name}: only used by material.model = {' or '.join(models)}"
            )
    _check_consistency(scene)
    return scene


def _check_consistency(scene: Scene) -> None:
    """Cross-field checks: switches the kind supports, impossible geometry, registry names."""
    kind = scene.case.kind
    for switch in SWITCHES:
        if getattr(scene.physics, switch) and switch not in KIND_SWITCHES[kind]:
            raise InputError(
                f"physics.{switch}: expected false for case.kind = '{kind}' "
                f"(this kind supports: {', '.join(KIND_SWITCHES[kind]) or 'none'})"
            )
    plugin = ":" in scene.material.model
    if not (scene.material.model in KIND_MATERIALS[kind] or (plugin and kind != "cook_membrane")):
        raise InputError(
            f"material.model: expected one of {', '.join(KIND_MATERIALS[kind])} for "
            f"case.kind = '{kind}', got {scene.material.model!r}"
        )
    if plugin:
        from pfem_dolfinx.materials import flow_law

        try:
            flow_law.load(scene.material.model).check()
        except ValueError as err:
            raise InputError(
                f"material.model: expected a flow-stress law 'file.py:function' / "
                f"'module:function' of the contract of docs/material.md; {err}"
            ) from None
    from pfem_dolfinx.forms.stabilization import available_stabilizations, get_stabilization

    try:
        get_stabilization(scene.physics.stabilization)
    except ValueError as err:
        raise InputError(
            f"physics.stabilization: expected one of {', '.join(available_stabilizations())} "
            f"or 'file.py:function' / 'module:function' (docs/stabilizations.md); {err}"
        ) from None
    if kind == "cook_membrane" and scene.time.dt_s > scene.time.end_time_s:
        raise InputError(
            f"time.dt_s: expected a value <= time.end_time_s = {scene.time.end_time_s} s, "
            f"got {scene.time.dt_s}"
        )
    if scene.physics.thermal_expansion and not scene.physics.thermal:
        raise InputError("physics.thermal_expansion: expected physics.thermal = true with it")
    if scene.remesh.rebuild == "on-demand" and scene.remesh.every_steps != 1:
        raise InputError(
            f"remesh.every_steps: expected 1 with remesh.rebuild = 'on-demand' (the rebuilds are "
            f"on demand; remesh.keep_max_steps caps them), got {scene.remesh.every_steps}"
        )
    if scene.output.component:
        component_columns(scene.output.component)
    if scene.case.problem:
        _check_problem(scene)
    if kind == "cutting":
        _check_cutting(scene)
    elif scene.physics.tool_conduction:
        penalty = scene.physics.contact or not isinstance(scene.loading.friction, str)
        if not (scene.physics.thermal and penalty):
            raise InputError(
                "physics.tool_conduction: expected physics.thermal = true and penalty contact "
                "(physics.contact = true or a numeric loading.friction)"
            )
    if kind == "upsetting" and scene.physics.contact and scene.loading.friction == "sticking":
        raise InputError(
            "loading.friction: expected 'frictionless' or a Coulomb coefficient with "
            "physics.contact = true ('sticking' is a boundary condition)"
        )
    if kind == "upsetting":
        w = scene.workpiece
        if scene.mesh.size_m > min(w.width_m / 2, w.height_m) / 4:
            raise InputError(
                f"mesh.size_m: expected a value <= {min(w.width_m / 2, w.height_m) / 4:g} m "
                f"(at least 4 elements across the half block), got {scene.mesh.size_m:g}"
            )
        if scene.mesh.size_m < min(w.width_m, w.height_m) / 2000:
            raise InputError(
                f"mesh.size_m: expected a value >= {min(w.width_m, w.height_m) / 2000:g} m "
                f"(at most 2000 elements across the block), got {scene.mesh.size_m:g}"
            )
    if kind == "cook_membrane" and scene.mesh.size_m > 8.0:
        raise InputError(
            f"mesh.size_m: expected a value <= 8 m (half the 16 m loaded edge of the "
            f"membrane), got {scene.mesh.size_m:g}"
        )


def _check_friction_law(scene: Scene) -> None:
    """contact.friction_law: a packaged name, or a plug-in that loads, has the contract's
    signature and returns what it should at a few contact states (before any computing)."""
    from pfem_dolfinx.contact.friction import PluginLaw, available_friction_laws, get_friction_law

    c = scene.contact
    try:
        law = get_friction_law(c.friction_law)
        if isinstance(law, PluginLaw):
            law.check(c.friction, c.shear_factor)
    except ValueError as err:
        raise InputError(
            f"contact.friction_law: expected one of {', '.join(available_friction_laws())} or "
            f"'file.py:function' / 'module:function' (docs/contact.md); {err}"
        ) from None


def _check_problem(scene: Scene) -> None:
    """case.problem: a PFEM kind, and a class that loads (that it subclasses the kind's problem
    is checked where the problems are, :func:`pfem_dolfinx.problems.problem_class`)."""
    from pfem_dolfinx.plugins import load_function

    spec, kind = scene.case.problem, scene.case.kind
    if kind == "cook_membrane":
        raise InputError("case.problem: expected '' for case.kind = 'cook_membrane' (a fixed "
                         "mesh, not a PFEM problem; used by: upsetting, cutting)")  # fmt: skip
    try:
        cls = load_function(spec)
    except ValueError as err:
        raise InputError(f"case.problem: expected 'file.py:Class' / 'module:Class' of a "
                         f"problem (docs/architecture.md); {err}") from None  # fmt: skip
    if not isinstance(cls, type):
        raise InputError(f"case.problem: expected a class from {spec}, got "
                         f"{type(cls).__name__}")  # fmt: skip


def component_columns(spec: str) -> tuple[str, ...]:
    """The forces.csv columns of the component that ``output.component`` names: the spec loads
    (``plugins.load_function``) and its ``columns`` is a tuple of names (empty when it has none).

    Raises:
        InputError: One line naming the key, the spec and what is wrong.
    """
    from pfem_dolfinx.plugins import load_function

    expected = "output.component: expected 'file.py:name' / 'module:name' of a Component"
    try:
        factory = load_function(spec)
    except ValueError as err:
        raise InputError(f"{expected} (docs/architecture.md); {err}") from None
    columns = getattr(factory, "columns", ())
    if not (isinstance(columns, tuple) and all(isinstance(c, str) and c for c in columns)):
        raise InputError(f"{expected}; {spec}: its columns must be a tuple of names, got "
                         f"{columns!r}")  # fmt: skip
    return columns


def steady_field_file(spec: str):
    """The ``tool_field.npz`` that ``tool.steady_field`` names (a run folder or the file), or
    None when there is none."""
    from pathlib import Path

    path = Path(spec).expanduser()
    if path.is_dir():
        path = path / "tool_field.npz"
    return path if path.is_file() else None


def _check_cutting(scene: Scene) -> None:
    """Impossible cutting geometry, resolution or speed: fail before computing."""
    _check_friction_law(scene)
    w, cut, tool, m = scene.workpiece, scene.cut, scene.tool, scene.mesh
    feed = cut.feed_mm * 1e-3
    if scene.physics.tool_conduction and not scene.physics.thermal:
        raise InputError("physics.tool_conduction: expected physics.thermal = true with it")
    if cut.cool_down:
        # the residual-stress stretch: cut.steady_window_m of surface, 2 f + r_β behind the
        # tool's final position (docs/surface.md §3)
        need = RESIDUAL_STRESS_MARGIN_FEEDS * feed + tool.edge_radius_m + cut.steady_window_m
        if cut.length_m < need:
            raise InputError(
                f"cut.length_m: expected at least 2 f + r_β + cut.steady_window_m = "
                f"{need:g} m with cut.cool_down (the stretch of the residual-stress profile), "
                f"got {cut.length_m:g}"
            )
    if tool.model == "thermoelastic" and not scene.physics.tool_conduction:
        raise InputError(
            "tool.model: expected physics.tool_conduction = true with 'thermoelastic' (the "
            "tool's temperature comes from its heat conduction)"
        )
    if tool.steady_field and tool.thermal_state != "steady":
        raise InputError("tool.steady_field: expected tool.thermal_state = 'steady' with it")
    if tool.thermal_state == "steady":
        if not scene.physics.tool_conduction:
            raise InputError(
                "tool.thermal_state: expected physics.tool_conduction = true with 'steady' (a "
                "conducting tool with a holder)"
            )
        if tool.steady_field and steady_field_file(tool.steady_field) is None:
            raise InputError(
                f"tool.steady_field: expected a steady run's folder or its tool_field.npz, "
                f"got {tool.steady_field!r} (no such file)"
            )
        longest_face = max(tool.rake_length_m, tool.flank_length_m)
        if tool.body_size_m < longest_face:
            raise InputError(
                f"tool.body_size_m: expected at least the longer modelled face "
                f"({longest_face:g} m), got {tool.body_size_m:g}"
            )
    if feed > 0.5 * w.height_m:
        raise InputError(
            f"cut.feed_mm: expected at most half the workpiece height "
            f"({0.5e3 * w.height_m:g} mm), got {cut.feed_mm:g}"
        )
    if cut.length_m > w.width_m - 2.0 * w.height_m:
        raise InputError(
            f"cut.length_m: expected at most workpiece.width_m − 2 workpiece.height_m = "
            f"{w.width_m - 2.0 * w.height_m:g} m (the cut stays clear of the fixed left side), "
            f"got {cut.length_m:g}"
        )
    longest = w.width_m - 2.0 * w.height_m
    if cut.max_length_m > longest:
        raise InputError(
            f"cut.max_length_m: expected at most workpiece.width_m − 2 workpiece.height_m = "
            f"{longest:g} m, got {cut.max_length_m:g}"
        )
    if cut.until_ci95_rel > 0.0 and 0.0 < cut.max_length_m < cut.length_m:
        raise InputError(
            f"cut.max_length_m: expected at least cut.length_m = {cut.length_m:g} m with "
            f"cut.until_ci95_rel, got {cut.max_length_m:g}"
        )
    if m.tip_size_m > feed / 2.0:
        raise InputError(
            f"mesh.tip_size_m: expected at most feed / 2 = {feed / 2.0:g} m (two particles "
            f"across the uncut chip), got {m.tip_size_m:g}"
        )
    if m.tip_size_m < feed / 200.0:
        raise InputError(
            f"mesh.tip_size_m: expected at least feed / 200 = {feed / 200.0:g} m, "
            f"got {m.tip_size_m:g}"
        )
    if not m.tip_size_m <= m.size_m <= w.height_m / 4.0:
        raise InputError(
            f"mesh.size_m: expected a value in [mesh.tip_size_m, workpiece.height_m / 4] = "
            f"[{m.tip_size_m:g}, {w.height_m / 4.0:g}] m, got {m.size_m:g}"
        )
    wedge = 90.0 - tool.rake_angle_deg - tool.clearance_angle_deg
    if wedge < 30.0:
        raise InputError(
            f"tool.rake_angle_deg: expected 90 − rake − clearance ≥ 30° (wedge angle), "
            f"got {wedge:g}°"
        )
    # (a tenth exactly is admissible: the factor absorbs the roundoff of 0.1 × L)
    if tool.edge_radius_m > 0.1 * (1.0 + 1e-12) * min(tool.rake_length_m, tool.flank_length_m):
        raise InputError(
            f"tool.edge_radius_m: expected at most a tenth of the modelled face lengths "
            f"({0.1 * min(tool.rake_length_m, tool.flank_length_m):g} m), "
            f"got {tool.edge_radius_m:g}"
        )
    if tool.rake_length_m < 2.0 * feed:
        raise InputError(
            f"tool.rake_length_m: expected at least 2 × feed = {2.0 * feed:g} m, "
            f"got {tool.rake_length_m:g}"
        )


def type_name(tp: Any) -> str:
    if tp is bool:
        return "a boolean (true/false)"
    if tp is int:
        return "an integer"
    if tp is float:
        return "a number"
    if tp is str:
        return "a string"
    if typing.get_origin(tp) is dict:
        return "a table of PETSc options"
    if isinstance(tp, types.UnionType):
        return " or ".join(type_name(a) for a in typing.get_args(tp))
    return str(tp)
