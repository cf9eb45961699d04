"""The wall-type registry and what every wall table shares (name, motion, placement).

A wall type is a name, the fields of its [[walls]] table and a builder(table, ctx) that returns a
bound ``tetwear._core`` wall (a subclass of ``_core.Wall``). Builders receive the validated table
(defaults filled, paths absolute) and a BuildContext that resolves placement, reports errors under
the wall's key and gives access to the rest of the scene. The scene code then sets the wall's
motion and adds it to the simulation; builders only make the geometry.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field as dc_field
from pathlib import Path
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from tetwear.model.schema import ABSENT, Boolean, Field, Number, String, Table, Vector, Where

TRANSLATION_LAWS = ("none", "linear", "sine", "screen_jerk")

# The stats.csv column of every wearable wall's removed volume (unprefixed, or wall<i>_... when
# several walls report): what compare, tradeoff and the run's pictures read.
REMOVED_VOLUME = "removed_volume_m3"


def _check_motion(v: dict, where: Where):
    law = v["law"]
    if law in ("sine", "screen_jerk"):
        for key in ("amplitude_m", "frequency_hz"):
            if not v[key] > 0:
                where.child(key).fail(f'a number > 0 for law = "{law}"', v[key])
    if law == "linear" and v["speed_m_s"] == 0:
        where.child("speed_m_s").fail('a non-zero speed for law = "linear"', v["speed_m_s"])


MOTION = Table(
    doc="Rigid prescribed motion: x_world = centre + R(t) (x_body - centre) + direction * offset(t), "
        "R a rotation about `axis` by initial_angle_rad + angular_speed_rad_s * t. The wall's velocity "
        "enters its contacts.",
    fields=[
        Field("law", String(TRANSLATION_LAWS), "none",
              "translation law: none; linear (speed_m_s); sine (amplitude_m sin 2 pi f t); screen_jerk "
              "(thesis screen: 1 - cos rise, linear return over return_phase_rad)"),
        Field("direction", Vector(nonzero=True), (1.0, 0.0, 0.0), "translation direction (normalised)"),
        Field("amplitude_m", Number(ge=0), 0.0, "amplitude of sine and screen_jerk"),
        Field("frequency_hz", Number(ge=0), 0.0, "frequency of sine and screen_jerk"),
        Field("speed_m_s", Number(), 0.0, "speed of the linear law"),
        Field("return_phase_rad", Number(gt=0, lt=math.pi), 0.2 * math.pi,
              "screen_jerk: phase s of the linear return stroke (thesis: 0.2 pi)"),
        Field("centre_m", Vector(), (0.0, 0.0, 0.0), "rotation centre"),
        Field("axis", Vector(nonzero=True), (0.0, 0.0, 1.0), "rotation axis (normalised)"),
        Field("angular_speed_rad_s", Number(), 0.0, "constant angular speed about the axis"),
        Field("initial_angle_rad", Number(), 0.0, "rotation angle at t = 0"),
    ],
    checks=[_check_motion],
)

PLACEMENT = Table(
    doc="Static placement of the wall's geometry, applied once when it is built: "
        "x = centre + R (scale x_file - centre) + translate_m, R a rotation by rotation_angle_rad about "
        "rotation_axis through rotation_centre_m (for example the screen's 15 degree tilt about y). "
        "Meshed walls (mesh, surface, tet) keep R in their pose and their vertices in the file's "
        "orientation, so that faces authored axis-aligned stay so in the contact index.",
    fields=[
        Field("scale", Number(gt=0), 1.0, "uniform scale of the file's coordinates (0.001 for mm files)"),
        Field("rotation_axis", Vector(nonzero=True), (0.0, 0.0, 1.0), "rotation axis (normalised)"),
        Field("rotation_angle_rad", Number(), 0.0, "rotation angle (right-handed about the axis)"),
        Field("rotation_centre_m", Vector(), (0.0, 0.0, 0.0), "rotation centre"),
        Field("translate_m", Vector(), (0.0, 0.0, 0.0), "translation applied last"),
    ],
)

COMMON_FIELDS = [
    Field("name", String(), ABSENT, "label used in logs (default wall<i>)"),
    Field("motion", MOTION, {}, "prescribed motion ([walls.motion])"),
    Field("placement", PLACEMENT, {}, "static placement of the geometry ([walls.placement])"),
    Field("output", Boolean(), True, "write this wall's wall<i>_XXXXX.vtu series"),
]


def rotation_matrix(axis, angle_rad: float) -> np.ndarray:
    """Right-handed rotation about a unit axis (Rodrigues' formula)."""
    a = np.asarray(axis, dtype=float)
    a = a / np.linalg.norm(a)
    K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * K + (1.0 - math.cos(angle_rad)) * (K @ K)


@dataclass
class Placement:
    scale: float
    rotation: np.ndarray
    centre: np.ndarray
    translate: np.ndarray

    @classmethod
    def from_table(cls, t: dict) -> "Placement":
        return cls(t["scale"], rotation_matrix(t["rotation_axis"], t["rotation_angle_rad"]),
                   np.asarray(t["rotation_centre_m"], float), np.asarray(t["translate_m"], float))

    def is_identity(self) -> bool:
        return (self.scale == 1.0 and np.array_equal(self.rotation, np.eye(3))
                and not self.translate.any())

    def points(self, x) -> np.ndarray:
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        if self.is_identity():
            return x.copy()
        return self.centre + (self.scale * x - self.centre) @ self.rotation.T + self.translate

    def directions(self, n) -> np.ndarray:
        n = np.asarray(n, dtype=float).reshape(-1, 3)
        return n @ self.rotation.T

    def rotates(self) -> bool:
        return not np.array_equal(self.rotation, np.eye(3))

    def body_points(self, x) -> np.ndarray:
        """File coordinates -> a body frame that leaves the rotation out: scale x + R^T translate,
        so that points() = centre + R (body_points() - centre). Without a rotation, points()."""
        if not self.rotates():
            return self.points(x)
        x = np.asarray(x, dtype=float).reshape(-1, 3)
        return self.scale * x + self.rotation.T @ self.translate


class BuildContext:
    """What a wall builder may use: the scene file and folder, the wall's index and key (for
    errors), its placement, the scene's domain box, and the extension module."""

    def __init__(self, scene, index: int, table: dict):
        self.scene = scene
        self.file = scene.file
        self.scene_dir: Path = scene.base_dir
        self.index = index
        self.key = f"walls[{index}]"
        self.name = table.get("name") or f"wall{index}"
        self._placement = Placement.from_table(table["placement"])
        self._placement_used = False
        self._frame_kept = False

    @property
    def core(self):
        from tetwear import _core
        return _core

    @property
    def domain_box(self):
        """((x0, y0, z0), (x1, y1, z1)) that bounds the scene (for drawing infinite walls)."""
        return self.scene.domain_box()

    def path(self, p) -> Path:
        p = Path(p)
        return p if p.is_absolute() else (self.scene_dir / p)

    def place_points(self, x) -> np.ndarray:
        """File/body coordinates -> scene coordinates (#N x 3 float64)."""
        self._placement_used = True
        return self._placement.points(x)

    def place_directions(self, n) -> np.ndarray:
        """Rotates direction vectors (normals) with the placement (#N x 3 float64)."""
        self._placement_used = True
        return self._placement.directions(n)

    def place_in_body_frame(self, x) -> np.ndarray:
        """File coordinates -> the body frame of a meshed wall that keeps the placement's rotation in
        its pose instead of its vertices (#N x 3 float64, Placement.body_points). A mesh authored
        with axis-aligned faces is then indexed with them axis-aligned, however it is tilted (tight
        boxes and flat cells in the contact grid). The scene hands the rotation to the wall
        (apply_body_frame)."""
        self._placement_used = True
        self._frame_kept = self._placement.rotates()
        return self._placement.body_points(x)

    def body_vector(self, v) -> np.ndarray:
        """A rest-frame vector (a periodic shift) in the wall's body frame: R^T v if it keeps the
        rotation, else v."""
        v = np.asarray(v, dtype=float)
        return self._placement.rotation.T @ v if self._frame_kept else v.copy()

    @property
    def placement(self) -> Placement:
        self._placement_used = True
        return self._placement

    def fail(self, key: str, expected: str, got: Any = None, hint: str | None = None):
        """Raises SceneError for a key of this wall, e.g. ctx.fail("file", "a closed surface")."""
        Where(self.file, f"{self.key}.{key}" if key else self.key).fail(expected, got, hint)

    def apply_body_frame(self, wall):
        """Gives a wall built in its body frame (place_in_body_frame) the placement's rotation."""
        if self._frame_kept:
            pl = self._placement
            wall.set_body_frame(pl.rotation.tolist(), tuple(float(c) for c in pl.centre))

    def check_placement_used(self, type_name: str):
        if not self._placement.is_identity() and not self._placement_used:
            self.fail("placement", f'no placement: wall type "{type_name}" does not apply one')


Builder = Callable[[dict, BuildContext], Any]


@dataclass(frozen=True)
class Knob:
    """A speed knob of a wall type, by the name `tetwear sweep` and `tetwear compare` use for it:
    how it is set on a raw [[walls]] table (before validation), how its value is read back from a
    validated one (for the tables of a sweep), and what values a sweep file may give it."""
    doc: str
    kind: Any                                   # a schema Kind: the values a sweep may set
    set: Callable[[dict, Any], None]            # set(raw wall table, value)
    read: Callable[[Mapping], Any]              # read(validated wall table) -> value or None


def key_knob(field: Field, doc: str = "") -> Knob:
    """The knob that sets one field of the wall's table, under the field's own name and kind."""
    def set_key(table, value):
        table[field.name] = value
    return Knob(doc or field.doc, field.kind, set_key, lambda table: table.get(field.name))


@dataclass
class WallType:
    """A registered wall type: its [[walls]] fields, its builder, and its speed knobs."""
    name: str
    fields: Sequence[Field]
    build: Builder
    doc: str = ""
    checks: Sequence = ()
    knobs: Mapping[str, Knob] = dc_field(default_factory=dict)
    # guard(index, bound wall, monitor) -> an object whose check(sim) raises StabilityError when the
    # wall's wear has gone wrong; tetwear.model.stability.Monitor makes one per wall after building.
    guard: Callable | None = None
    # columns: [(stats.csv column, field of its typed stats or f(wall, stats))], in column order.
    columns: Sequence | None = None
    # events(bound wall) -> the run-log lines of what happened to the wall so far, in time order.
    events: Callable | None = None
    # extrapolation: a module with start(wall), take(wall) -> DebrisField, scale_limit(wall, rate,
    # fraction, cap), apply(wall, jump, time, step) and element_size(wall): the wall's part in
    # service-life jumps (tetwear.run.service_life); None for walls that do not wear.
    extrapolation: Any = None
    # describe(bound wall) -> one line on what was built (`tetwear check --build` prints it).
    describe: Callable | None = None

    def table(self) -> Table:
        type_field = Field("type", String((self.name,)), self.name, "wall type")
        return Table([type_field, *self.fields, *COMMON_FIELDS], doc=self.doc, checks=self.checks)

    def field(self, name: str) -> Field:
        return next(f for f in self.fields if f.name == name)


# name -> WallType. Filled by the modules that `walls/__init__.py` imports.
WALL_BUILDERS: dict[str, WallType] = {}


def wall_type_of(wall) -> WallType | None:
    """The registered type of a built engine wall (by its kind(), the name it was registered under;
    None for a wall no registration made): how the run finds a wall's guard, columns and events."""
    return WALL_BUILDERS.get(getattr(wall, "kind", None))


def wall_type(name: str, fields: Sequence[Field], doc: str = "", checks: Sequence = (),
              knobs: Callable[[WallType], Mapping[str, Knob]] | None = None, guard: Callable | None = None,
              columns: Sequence | None = None, events: Callable | None = None, extrapolation: Any = None,
              describe: Callable | None = None):
    """Decorator that registers builder(table, ctx) as wall type `name` with its fields; knobs(wall
    type) returns its speed knobs by name (it may use the type's fields, e.g. key_knob); guard is
    its run-time stability check (see WallType.guard); columns its stats.csv columns; events its run-log lines;
    extrapolation its part in service-life jumps (WallType.extrapolation); describe its line in
    `tetwear check --build`."""
    def register(build: Builder) -> Builder:
        if name in WALL_BUILDERS:
            raise RuntimeError(f"wall type {name!r} registered twice")
        wt = WallType(name, list(fields), build, doc, list(checks), guard=guard, columns=columns, events=events,
                      extrapolation=extrapolation, describe=describe)
        if knobs is not None:
            wt.knobs = dict(knobs(wt))
        WALL_BUILDERS[name] = wt
        return build
    return register
