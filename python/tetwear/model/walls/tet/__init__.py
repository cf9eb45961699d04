"""The tetrahedral volume wall (the product): a gmsh tet mesh whose elements are removed -- or, in
collapse mode, whose exposed nodes move inward -- as Archard debris accumulates. Its exposed
surface is the contact geometry; holes and fragments are reported in run.log and stats.csv, and
the live elements with their debris fraction go to the wall<i>_volume series.

Physical surface groups of the mesh: ``anchor`` (faces fixed to the machine: parts that lose their
face-connection to them fall off as fragments; without the group the mesh must be one part and the
largest remaining part stays) and ``nowear`` (faces particles may touch but cannot wear: their
debris is booked as unwearable)."""
import numpy as np

from tetwear.errors import InputError, Raw
from tetwear.model.schema import ABSENT, REQUIRED, Field, FilePath, Integer, Number, String
from tetwear.model.walls.tet import extrapolation
from tetwear.model.walls.base import key_knob, wall_type
from tetwear.model.walls.tet.columns import COLUMNS
from tetwear.model.walls.tet.events import event_lines
from tetwear.model.walls.tet.guard import TetGuard

MODES = ("remove", "collapse")
PERIODIC_ENDS = ("auto", "joined", "cut")
# Nodes of a periodic mesh's two end faces coincide after the shift to rounding (gmsh's Periodic
# Surface copies them); 0.1 um is far below any element and far above the rounding of metres.
PERIODIC_FACE_TOLERANCE_M = 1e-7


def describe(wall) -> str:
    """What was built: elements, mode, and what became of a periodic mesh's end faces."""
    line = f"{wall.element_count:,} tetrahedra, {wall.mode} mode"
    if wall.periodic_ends_joined:
        line += f", ends joined across the period ({wall.periodic_cut_faces:,} end faces paired)"
    elif wall.periodic_cut_faces:
        line += f", ends cut ({wall.periodic_cut_faces:,} end faces, no side of the wall)"
    return line


@wall_type(
    "tet",
    doc="Tetrahedral volume wall: elements removed (mode = \"remove\") or collapsed (\"collapse\") as "
        "debris accumulates; exposed surface = contact geometry. Body frame: the mesh's own orientation, scaled and shifted ([walls.placement]).",
    fields=[
        Field("geo", FilePath((".geo", ".msh")), REQUIRED,
              "a .geo (meshed now with gmsh) or .msh file with tetrahedra; physical surfaces "
              "\"anchor\" and \"nowear\" are used"),
        Field("element_size_m", Number(gt=0), ABSENT, "uniform element size for gmsh (.geo only)"),
        Field("mode", String(MODES), "remove",
              "remove: an element goes when its debris reaches its volume, the excess carried to the "
              "elements behind it along the wear direction; collapse: exposed nodes move inward so the "
              "swept volume equals the debris, degenerate elements are removed"),
        Field("update_interval_steps", Integer(ge=1), 1, "apply the accumulated debris every N steps"),
        Field("collapse_min_volume_fraction", Number(gt=0, lt=1), 0.05,
              "collapse: an element below this fraction of its original volume is removed"),
        Field("collapse_move_fraction", Number(ge=0, le=1), 1e-3,
              "collapse: debris is held until some face's debris reaches this fraction of its element's "
              "original volume, then all of it moves the nodes (0: every update); the default 1e-3 makes "
              "slow wear cost about what removal mode does, the surface lagging by at most 1e-3 of an "
              "element (docs/collapse_mode.md)"),
        Field("cell_size_m", Number(ge=0), 0.0,
              "contact-surface grid cell size (0: chosen from the triangle sizes)"),
        Field("periodic_ends", String(PERIODIC_ENDS), "auto",
              "a mesh cut at the domain's periodic bounds (its end faces meshed alike): joined: the ends "
              "wear and touch as the periodic solid (an end face is a surface only where the element "
              "across the seam is gone, debris carries across, spheres at one end touch the other); "
              "cut: the ends stay the mesh's own faces; auto: joined in remove mode, cut in collapse mode"),
    ],
    knobs=lambda wt: {name: key_knob(wt.field(name)) for name in ("element_size_m", "update_interval_steps", "mode")},
    guard=TetGuard,
    columns=COLUMNS,
    extrapolation=extrapolation,
    events=event_lines,
    describe=describe,
)
def build(table, ctx):
    from tetwear.model import meshing
    c = ctx.core
    path = table["geo"]
    try:
        mesh = meshing.load_mesh(path, table["element_size_m"])
    except InputError as e:
        ctx.fail("geo", "a file gmsh can mesh into valid tetrahedra", str(path), str(e))
        raise  # not reached: ctx.fail raises
    nodes = np.ascontiguousarray(ctx.place_in_body_frame(mesh.nodes), dtype=np.float64)  # positive scale
    try:
        wall = c.TetWall(nodes, _ints(mesh.tets, 4), _ints(mesh.anchor_faces, 3), _ints(mesh.nowear_faces, 3),
                         mode=table["mode"], update_interval_steps=table["update_interval_steps"],
                         collapse_min_volume_fraction=table["collapse_min_volume_fraction"],
                         collapse_move_fraction=table["collapse_move_fraction"],
                         cell_size_m=table["cell_size_m"])
    except ValueError as e:
        ctx.fail("geo", "a tetrahedral mesh the wall accepts", Raw(str(path)), str(e))
    # A wall cut at the domain's periodic bounds (a mill liner's axial slice, its end faces meshed
    # alike) has end faces that are no side of the real wall: a hole that reaches only them is a
    # tunnel along the period, not a hole through the wall. Joined, the ends also wear and touch as
    # the periodic solid.
    ends = table["periodic_ends"]
    if ends == "auto":
        ends = "joined" if table["mode"] == "remove" else "cut"
    if ends == "joined" and table["mode"] != "remove":
        ctx.fail("periodic_ends", 'periodic_ends = "cut" or "auto" in collapse mode', Raw('"joined"'),
                 "collapse mode moves an end's nodes without their images across the seam")
    cut_axes = []   # (name, world shift, body shift) of the periodic axes the mesh is cut at
    for axis, name in enumerate("xyz"):
        bounds = ctx.scene.domain["periodic"][name]
        if bounds is None:
            continue
        shift = np.zeros(3)
        shift[axis] = float(bounds[1] - bounds[0])
        body_shift = tuple(ctx.body_vector(shift))
        if wall.mark_periodic_cut_faces(body_shift, PERIODIC_FACE_TOLERANCE_M) > 0:
            cut_axes.append((name, shift, body_shift))
    if table["periodic_ends"] == "joined" and len(cut_axes) != 1:
        ctx.fail("periodic_ends", "a mesh cut at the periodic bounds of one axis, its end faces "
                 "translates by the period (gmsh: Periodic Surface)", Raw('"joined"'),
                 f"its ends pair along {len(cut_axes)} axes; mesh the ends alike or set periodic_ends = \"cut\"")
    if ends == "joined" and len(cut_axes) == 1:
        name, shift, body_shift = cut_axes[0]
        _check_rotation_along(table, ctx, name, shift)
        wall.join_periodic_ends(body_shift, PERIODIC_FACE_TOLERANCE_M)
    return wall


def _check_rotation_along(table, ctx, name, shift):
    """Joined ends query the mesh's images one period away in the body frame: the body frame must
    keep the period, so a rotating wall turns about an axis along it."""
    motion = table["motion"]
    if motion["angular_speed_rad_s"] == 0.0 and motion["initial_angle_rad"] == 0.0:
        return
    axis = np.asarray(motion["axis"], dtype=float)
    axis /= np.linalg.norm(axis)
    if abs(abs(float(axis @ shift)) / np.linalg.norm(shift) - 1.0) > 1e-9:
        ctx.fail("motion.axis", f"a rotation axis along the periodic axis {name} for joined periodic ends",
                 Raw(str(tuple(motion["axis"]))), 'rotate about that axis or set periodic_ends = "cut"')


def _ints(a, width):
    """(K, width) C-contiguous int64, as the binding takes it."""
    return np.ascontiguousarray(np.asarray(a, dtype=np.int64).reshape(-1, width))
