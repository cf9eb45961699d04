"""Wall types of the scene format, keyed by the [[walls]] table's `type`.

``WALL_BUILDERS`` maps a type name to a ``WallType`` (its fields, for validation and the README
table, and ``build(table, ctx) -> bound _core wall``). Each wall module registers itself with the
``@wall_type(name, fields, doc)`` decorator from ``walls.base`` and is imported below.

Adding a wall type (the "tet" and "surface" owners): write ``walls/<name>.py`` with

    from ..schema import Field, FilePath, Number            # field types
    from .base import wall_type

    @wall_type("tet", fields=[Field("geo", FilePath((".geo", ".msh")), doc="...")], doc="...")
    def build(table, ctx):
        c = ctx.core                                  # tetwear._core, imported lazily
        nodes = ctx.place_points(nodes)               # apply [walls.placement] to the geometry
        ...                                           # ctx.fail("geo", "a mesh with tetrahedra", got)
        return c.TetWall(...)                         # the scene sets the motion and adds it

and add its name to the import line at the bottom. Import ``_core`` only inside the builder, so
validation works without the extension. Optional methods on the bound wall that the run uses:
``stats()`` (typed stats, whose stats.csv columns tetwear.output.wall_columns names; a mapping
is taken as the columns themselves), ``volume() -> (points #N x 3, cells #M x 4[, {name:
per-cell values}])`` (a wall<i>_volume series), ``events() -> list[str]`` (new lines for run.log).

Not yet registered (their modules do not exist yet): "tet" (walls/tet.py, tetwall engineer) and
"surface" (walls/surface.py, surface engineer).
"""
from .base import WALL_BUILDERS, BuildContext, WallType, wall_type  # noqa: F401

from . import plane, half_spaces, mesh  # noqa: F401,E402  (registration by import)
from . import surface  # noqa: F401,E402  (the "surface" wall type)
from . import tet  # noqa: F401,E402  (the "tet" wall type)
