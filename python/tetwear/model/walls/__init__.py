"""Wall types of the scene format, keyed by the [[walls]] table's `type`.

``WALL_BUILDERS`` maps a type name to a ``WallType``: its fields (validation and the scene
reference), ``build(table, ctx) -> bound _core wall``, its sweep knobs and its run-time guard. Each
wall type lives in one module or package here and registers itself with the ``@wall_type``
decorator of ``walls.base``; it is imported below. Rigid walls are one module each (plane,
half_spaces, mesh); the wearable ones are packages with their guard beside their schema and builder
(tet/, surface/).

Adding a wall type: write ``walls/<name>.py`` (or a package) with

    from ..schema import Field, FilePath, Number            # field types
    from .base import key_knob, wall_type

    @wall_type("name", fields=[Field("geo", FilePath((".geo",)), doc="...")], doc="...",
               knobs=lambda wt: {"element_size_m": key_knob(wt.field("element_size_m"))},  # optional
               guard=YourGuard)                                                             # optional
    def build(table, ctx):
        c = ctx.core                                  # tetwear._core, imported lazily
        nodes = ctx.place_in_body_frame(nodes)        # [walls.placement], rotation kept in the pose
        ...                                           # ctx.fail("geo", "a mesh with tetrahedra", got)
        return c.YourWall(...)                        # the scene sets the motion and adds it

and add its name to the import line at the bottom. Import ``_core`` only inside the builder, so
validation works without the extension. Optional methods on the bound wall that the run uses:
``stats()`` (typed stats, whose stats.csv columns the registration's ``columns`` name; a
mapping is taken as the columns themselves), ``volume() -> (points #N x 3, cells #M x 4[, {name:
per-cell values}])`` (a wall<i>_volume series). The registration's ``events(wall)`` gives the
wall's run-log lines (text is made in Python; the engine reports data).

docs/architecture.md walks through the engine side.
"""
from tetwear.model.walls.base import WALL_BUILDERS, BuildContext, WallType, wall_type  # noqa: F401

from tetwear.model.walls import plane, half_spaces, mesh  # noqa: F401,E402  (registration by import)
from tetwear.model.walls import surface  # noqa: F401,E402  (the "surface" wall type)
from tetwear.model.walls import tet  # noqa: F401,E402  (the "tet" wall type)
