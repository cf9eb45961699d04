"""A rigid triangle-mesh wall from a surface file (STL through the engine's reader, which merges
duplicate corners and turns windings to the stored normals; OBJ, PLY, ... through meshio) or from
inline arrays. Triangles are counter-clockwise seen from the particle side."""
import math

import numpy as np

from tetwear.errors import Raw
from tetwear.model.schema import ABSENT, Field, FilePath, Integer, ListOf, Number, Vector, exactly_one
from tetwear.model.walls.base import wall_type

SURFACE_SUFFIXES = (".stl", ".obj", ".ply", ".off", ".vtu", ".vtk", ".msh")


def _check_inline(values, where):
    if (values["vertices"] is None) != (values["triangles"] is None):
        missing = "triangles" if values["triangles"] is None else "vertices"
        where.child(missing).fail("vertices and triangles given together", Raw("nothing"))
    exactly_one("file", "vertices")(values, where)
    if values["triangles"] is not None:
        nv = len(values["vertices"])
        for i, t in enumerate(values["triangles"]):
            if max(t) >= nv:
                where.child("triangles").item(i).fail(f"vertex indices below {nv} (the number of vertices)", list(t))
            if len(set(t)) != 3:
                where.child("triangles").item(i).fail("three different vertex indices", list(t))


@wall_type("mesh", doc="A rigid triangle mesh (from a file or inline arrays), body frame = file frame.",
           fields=[
               Field("file", FilePath(SURFACE_SUFFIXES), ABSENT, "surface mesh file (relative to the scene)"),
               Field("vertices", ListOf(Vector(), min_len=3), ABSENT, "inline vertices [[x, y, z], ...] (m)"),
               Field("triangles", ListOf(Vector(integer=True, element=Integer(ge=0)), min_len=1), ABSENT,
                     "inline triangles [[a, b, c], ...], 0-based, counter-clockwise seen from the particles"),
               Field("cell_size_m", Number(gt=0), ABSENT, "contact grid cell size (default: from the triangles)"),
               Field("patch_angle_rad", Number(ge=0, lt=math.pi), ABSENT,
                     "triangles meeting at less than this angle form one contact patch (default: the engine's)"),
           ],
           checks=[_check_inline])
def build(table, ctx):
    c = ctx.core
    if table["file"] is not None:
        vertices, triangles = read_surface(table["file"], ctx)
    else:
        vertices = np.asarray(table["vertices"], float)
        triangles = np.asarray(table["triangles"], dtype=np.int64)
    vertices = ctx.place_in_body_frame(vertices)   # the rotation goes into the pose (scene.py)
    options = {k: table[k] for k in ("cell_size_m", "patch_angle_rad") if table[k] is not None}
    key = "file" if table["file"] is not None else "triangles"
    try:
        return c.MeshWall(np.ascontiguousarray(vertices, dtype=np.float64),
                          np.ascontiguousarray(triangles, dtype=np.int64), **options)
    except ValueError as e:
        ctx.fail(key, "a triangle mesh the mesh wall accepts", Raw("one it rejects"), str(e))


def read_surface(path, ctx):
    """(vertices #V x 3 float64, triangles #T x 3 int32) from a surface file, in the file's frame;
    bad files -> SceneError under the wall's `file` key."""
    if str(path).lower().endswith(".stl"):
        try:
            s = ctx.core.read_stl(str(path))
        except (RuntimeError, ValueError) as e:
            ctx.fail("file", "a readable ASCII or binary STL file", str(path), str(e))
        if len(s["triangles"]) == 0:
            ctx.fail("file", "an STL file with facets of non-zero area", str(path))
        return np.asarray(s["vertices"], float), np.asarray(s["triangles"], dtype=np.int32)
    import meshio
    try:
        m = meshio.read(str(path))
    except Exception as e:  # meshio raises many types for unreadable files
        ctx.fail("file", "a surface mesh that meshio can read", str(path), f"meshio: {e}")
    tris = [b.data for b in m.cells if b.type == "triangle"]
    if not tris:
        ctx.fail("file", "a surface mesh with triangles", str(path),
                 "found cells: " + (", ".join(sorted({b.type for b in m.cells})) or "none"))
    return np.asarray(m.points[:, :3], float), np.concatenate(tris).astype(np.int32)
