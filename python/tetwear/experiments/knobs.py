"""The speed knobs of a scene, by name, as edits of its raw tables (before validation), and the
switch between the two wearable wall models on the same geometry. Used by `tetwear sweep` (each
run is the base scene with some knobs set) and `tetwear compare` (the scene with each wall model).

    raw = apply_knobs(raw, {"wall_model": "surface", "acceleration": 100}, wearable_walls(raw), file)

Knobs (besides any dotted scene key such as "walls[0].motion.amplitude_m", and "KEY[+]" = {...},
which appends a table to the array KEY: "particles[+]"):
    acceleration           wear.acceleration (the wear acceleration factor a)
    coefficient            wear.coefficient (Archard K)
    dt_fraction            simulation.dt_fraction (time step / collision time; drops dt_s)
    end_time_s             simulation.end_time_s
    wall_model             "tet" or "surface": the wall rebuilt as that model on the same geometry
and the knobs each wearable wall type declares with its fields (tetwear.model.walls.<type>, the `knobs`
of its registration): tet element_size_m, update_interval_steps, mode; surface element_size_m
(structured surfaces get the segment counts of that spacing), update_interval_steps, solver. The
wall knobs act on every tet and surface wall of the scene alike (all five bars of the screen).
"""
from __future__ import annotations

import copy
import math
import re
from typing import Any, Mapping

from tetwear.errors import Raw, SceneError
from tetwear.model.scene import set_dotted
from tetwear.model.schema import Number, String
from tetwear.model.walls import WALL_BUILDERS
from tetwear.model.walls.base import COMMON_FIELDS

WEARABLE_TYPES = ("tet", "surface")
SCENE_KNOBS = {"acceleration": Number(gt=0), "coefficient": Number(gt=0), "dt_fraction": Number(gt=0, le=1),
               "end_time_s": Number(gt=0)}
# Knobs applied first: they replace the wall table the others edit.
_FIRST = ("wall_model",)


def wall_knobs() -> dict:
    """knob name -> {wall type: Knob} over the wearable wall types that declare it."""
    out = {}
    for type_name in WEARABLE_TYPES:
        for name, knob in WALL_BUILDERS[type_name].knobs.items():
            out.setdefault(name, {})[type_name] = knob
    return out


def knob_kinds() -> dict:
    """Every named knob -> the kind of value a sweep may give it."""
    kinds = {"wall_model": String(WEARABLE_TYPES), **SCENE_KNOBS}
    for name, by_type in wall_knobs().items():
        choices = sorted({c for k in by_type.values() for c in getattr(k.kind, "choices", None) or ()})
        first = next(iter(by_type.values())).kind
        kinds[name] = String(tuple(choices)) if choices else first
    return kinds


# The order in which knobs appear in a sweep run's label ("wall_model=tet,acceleration=1"), which
# names its result folder: fixed so that existing sweep folders keep their names. A knob a wall type
# adds later comes after these.
_LABEL_ORDER = ("wall_model", "element_size_m", "acceleration", "coefficient", "update_interval_steps",
                "dt_fraction", "end_time_s", "mode", "solver")
KNOB_NAMES = tuple(sorted(knob_kinds(), key=lambda k: _LABEL_ORDER.index(k) if k in _LABEL_ORDER else len(_LABEL_ORDER)))


def wall_fields(type_name: str) -> dict:
    """name -> Field of a registered wall type, including the keys every wall shares."""
    wt = WALL_BUILDERS.get(type_name)
    if wt is None:
        return {}
    return {f.name: f for f in [*wt.fields, *COMMON_FIELDS]}


def registered(type_name: str) -> bool:
    return type_name in WALL_BUILDERS


def wearable_walls(raw: Mapping) -> list[int]:
    """Indices of the scene's tet and surface walls (the walls the wall knobs act on)."""
    return [i for i, w in enumerate(raw.get("walls") or [])
            if isinstance(w, Mapping) and w.get("type") in WEARABLE_TYPES]


def wearable_wall(raw: Mapping, file: str, wall: int | None = None, key: str = "wall") -> int:
    """The wearable wall whose profile is measured: `wall` if given (checked), else the only tet or
    surface wall, else (several, as the screen's five bars) the wall of the first
    [[output.sections]] entry on one of them."""
    walls = raw.get("walls") or []
    found = wearable_walls(raw)
    if wall is not None:
        if wall not in found:
            raise SceneError(file, key, f"the index of a tet or surface wall among the {len(walls)} [[walls]]", wall)
        return wall
    if len(found) == 1:
        return found[0]
    for sec in ((raw.get("output") or {}).get("sections") or []):
        if isinstance(sec, Mapping) and sec.get("wall") in found:
            return sec["wall"]
    raise SceneError(file, key, "a scene with one tet or surface wall, a section on one of them, or the index of one",
                     Raw(f"{len(found)} such walls and no section on them"), "name the wall to measure")


def convert_wall(table: Mapping, to: str, file: str, key: str, *, tet_geo=None, surface_structured=None,
                 segments=None) -> dict:
    """The raw wall table `table` rebuilt as wall model `to` on the same geometry. Shared keys
    (name, motion, placement, output, geo, element_size_m, update_interval_steps, ...) carry over;
    model-specific ones are dropped. tet -> surface: the boundary of the same tetrahedral mesh, or
    surface_structured ("plate" / "grizzly_bar", with segments) in the same placement. surface ->
    tet: the surface's geo, else tet_geo (a structured surface has no volume mesh)."""
    if to not in WEARABLE_TYPES:
        raise SceneError(file, key, 'wall_model "tet" or "surface"', to)
    src = table.get("type")
    if not registered(to):
        raise SceneError(file, key, f'a registered wall type "{to}"', Raw("none in this build"),
                         f"the {to} wall's module (tetwear/walls/{to}.py) is missing")
    out = copy.deepcopy(dict(table))
    if src == to and surface_structured is None and tet_geo is None:
        return out
    fields = wall_fields(to)
    out = {k: v for k, v in out.items() if k in fields}
    out["type"] = to
    if to == "surface" and surface_structured is not None:
        for k in ("geo", "element_size_m", "file", "vertices", "triangles"):
            out.pop(k, None)
        out["structured"] = surface_structured
        if segments is not None:
            out["segments"] = list(segments)
        elif table.get("element_size_m") is not None:
            WALL_BUILDERS["surface"].knobs["element_size_m"].set(out, table["element_size_m"])
    if to == "tet":
        if tet_geo is not None:
            out["geo"] = str(tet_geo)
        elif table.get("geo") is None:
            source = next((k for k in ("structured", "file", "vertices") if table.get(k) is not None), "geo")
            raise SceneError(file, f"{key}.{source}",
                             "a surface wall on a geo file to derive the tetrahedral wall from",
                             Raw(f"a {source} surface, which has no volume mesh"),
                             "give the .geo of the same shape (e.g. meshes/grizzly_bar.geo)")
    return out


WALL_KNOBS = ("wall_model", *wall_knobs())


def apply_knobs(raw: Mapping, knobs: Mapping[str, Any], walls, file: str, key_of=lambda k: k) -> dict:
    """A copy of the raw scene with the knobs set; the wall knobs act on every wall in `walls` (an
    index or a list: all bars of a screen get the same model and size). key_of(knob) names the
    knob's place in the caller's file for errors (e.g. "grid[1].mode")."""
    out = copy.deepcopy(dict(raw))
    walls = [walls] if isinstance(walls, int) else list(walls)
    ordered = [k for k in _FIRST if k in knobs] + [k for k in knobs if k not in _FIRST]
    for name in ordered:
        value = knobs[name]
        if name.endswith("[+]"):
            append_dotted(out, name[:-3], value, file, where=key_of(name))
        elif name not in KNOB_NAMES:
            try:
                set_dotted(out, name, value, file)
            except SceneError as e:
                raise SceneError(file, key_of(name), e.expected, e.got, e.hint) from None
        elif name in WALL_KNOBS:
            for w in walls:
                _wall_knob(out, w, name, value, file, key_of(name))
        elif name in ("acceleration", "coefficient"):
            out.setdefault("wear", {})[name] = value
        elif name == "dt_fraction":
            sim = out.setdefault("simulation", {})
            sim.pop("dt_s", None)
            sim["dt_fraction"] = value
        elif name == "end_time_s":
            out.setdefault("simulation", {})["end_time_s"] = value
    return out


def append_dotted(raw: dict, key: str, value, file: str, where: str | None = None):
    """Appends value to the array of tables at dotted `key` ("particles" -> raw["particles"]),
    creating it: the sweep syntax "particles[+]" = {...} adds a source to every run."""
    parts = key.split(".")
    if not all(re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", p) for p in parts):
        raise SceneError(file, where or key, "KEY[+] with KEY a dotted path of table names such as output.sections",
                         key)
    node = raw
    for part in parts[:-1]:
        node = node.setdefault(part, {})
        if not isinstance(node, dict):
            raise SceneError(file, where or key, f"{part} to be a table", Raw(type(node).__name__))
    arr = node.setdefault(parts[-1], [])
    if not isinstance(arr, list):
        raise SceneError(file, where or key, f"{key} to be an array of tables", Raw(type(arr).__name__))
    arr.append(copy.deepcopy(value))


def _wall_knob(out: dict, wall: int, name: str, value, file: str, where: str):
    table = out["walls"][wall]
    if name == "wall_model":
        out["walls"][wall] = convert_wall(table, value, file, where)
        return
    type_name = table.get("type")
    knob = WALL_BUILDERS[type_name].knobs.get(name) if type_name in WALL_BUILDERS else None
    if knob is None:
        others = [t for t in wall_knobs().get(name, {}) if t != type_name]
        raise SceneError(file, where, f"{name} only for a {' or '.join(others)} wall" if others else
                         f"a knob the {type_name} wall has", Raw(f"a {type_name} wall"),
                         f'set wall_model = "{others[0]}" in the same run' if others else None)
    knob.set(table, value)


def describe(scene, wall: int) -> dict:
    """The knob values a built-or-validated scene runs with (for tables): wall model, a, K, dt and
    dt / collision time, end time, and each wall knob as its wall type reads it (None where the
    wall's type has no such knob: the mode of a surface wall)."""
    t = scene.walls[wall]
    law = scene.wear_law()
    dt = scene.dt_s()
    try:
        frac = dt / scene.collision_time_s()
    except Exception:   # a collision time the engine must compute and cannot here
        frac = math.nan
    own = WALL_BUILDERS[t["type"]].knobs
    return {"wall_model": t["type"],
            **{name: (own[name].read(t) if name in own else None) for name in wall_knobs()},
            "acceleration": law.acceleration if law else None, "coefficient": law.coefficient if law else None,
            "dt_s": dt, "dt_fraction": frac, "end_time_s": scene.simulation["end_time_s"]}
