"""An infinite plane wall: the half-space behind the plane is solid, particles live on the side
the normal points to."""
import numpy as np

from tetwear.model.schema import Field, Vector
from tetwear.model.walls.base import wall_type


@wall_type("plane", doc="An infinite plane; the side the normal points to is free, the other solid.",
           fields=[
               Field("point_m", Vector(), (0.0, 0.0, 0.0), "a point of the plane"),
               Field("normal", Vector(nonzero=True), doc="unit normal towards the particles (normalised)"),
           ])
def build(table, ctx):
    c = ctx.core
    point = ctx.place_points(table["point_m"])[0]
    n = ctx.place_directions(table["normal"])[0]
    n = n / np.linalg.norm(n)
    # HalfSpaceWall keeps { x : n . x <= c } solid with n its outward normal (core/half_space_wall.h).
    wall = c.HalfSpaceWall([(tuple(n), float(n @ point))])
    _set_display_box(wall, ctx)
    return wall


def _set_display_box(wall, ctx):
    """Infinite walls are drawn clipped to the scene's box."""
    if hasattr(wall, "set_display_box"):
        lo, hi = ctx.domain_box
        wall.set_display_box(lo, hi)
