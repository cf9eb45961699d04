"""A convex solid as the intersection of half-spaces (the thesis's feed chute: top face and end
face). Each face is a plane with its outward normal, pointing out of the solid towards particles."""
import numpy as np

from tetwear.model.schema import ABSENT, Field, ListOf, Number, Table, Vector, exactly_one
from tetwear.model.walls.base import wall_type
from tetwear.model.walls.plane import _set_display_box

FACE = Table(
    doc="One bounding plane of the solid: given by a point or by its offset c in n . x <= c.",
    fields=[
        Field("normal", Vector(nonzero=True), doc="outward normal of the solid (normalised)"),
        Field("point_m", Vector(), ABSENT, "a point of the face's plane"),
        Field("offset_m", Number(), ABSENT, "c in n . x <= c, with n normalised (instead of point_m)"),
    ],
    checks=[exactly_one("point_m", "offset_m")],
)


@wall_type("half_spaces", doc="The solid { x : n_k . x <= c_k for every face k }; particles stay outside.",
           fields=[Field("faces", ListOf(FACE, min_len=1), doc="the bounding planes ({normal, point_m | offset_m})")])
def build(table, ctx):
    c = ctx.core
    faces = []
    for f in table["faces"]:
        n = np.asarray(f["normal"], float)
        n = n / np.linalg.norm(n)
        p = n * f["offset_m"] if f["point_m"] is None else np.asarray(f["point_m"], float)
        p = ctx.place_points(p)[0]
        n = ctx.place_directions(n)[0]
        n = n / np.linalg.norm(n)
        faces.append((tuple(n), float(n @ p)))
    wall = c.HalfSpaceWall(faces)
    _set_display_box(wall, ctx)
    return wall
