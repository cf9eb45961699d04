"""Tetrahedral meshes from gmsh: mesh a .geo, read and write .msh, carry the physical groups.

gmsh keeps one global state, so every call here runs inside _gmsh_session(): under a lock, in a
model of its own that is removed afterwards; gmsh is finalized again if this module started it,
and options changed here are put back if the caller had started it.
"""

import contextlib
import os
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tetwear.model import tet_kernels as tk
from tetwear.errors import InputError, Raw
from tetwear.model.mesh_quality import quality_report, validate_tets

# Element family names as gmsh.model.mesh.getElementProperties reports them ("Tetrahedron 4", ...).
_TRIANGLE_FAMILY = "Triangle"
_TET_FAMILY = "Tetrahedron"

_OPTIONS_WE_SET = (
    "General.Terminal", "General.NumThreads", "Mesh.ElementOrder", "Mesh.MeshSizeFromPoints",
    "Mesh.MeshSizeFromCurvature", "Mesh.MeshSizeMax", "Mesh.MeshSizeMin", "Mesh.MeshSizeFactor",
    "Mesh.MshFileVersion", "Mesh.Binary", "Mesh.SaveAll",
)
_LOCK = threading.Lock()


@dataclass(eq=False)
class TetMesh:
    """A validated tetrahedral mesh in its body frame.

    nodes         (N, 3) float64, m; every node is used by some tetrahedron
    tets          (M, 4) int64 node indices from 0, every element positively oriented
    anchor_faces  (A, 3) int64 triangles of the physical surface "anchor" (fixed to the machine),
                  wound outward where they lie on the boundary
    nowear_faces  (B, 3) int64 triangles of the physical surface "nowear" (faces that cannot wear)
    source_path   the .geo or .msh it came from
    size          the uniform element size asked for, m (None: the file's own sizes)
    surface_groups  every named physical surface -> (K, 3) int64 triangles (anchor, nowear included)
    volume_groups   every named physical volume -> (K,) int64 tetrahedron indices
    flipped       how many elements were renumbered to positive orientation
    """

    nodes: np.ndarray
    tets: np.ndarray
    anchor_faces: np.ndarray
    nowear_faces: np.ndarray
    source_path: str
    size: float | None = None
    surface_groups: dict = field(default_factory=dict)
    volume_groups: dict = field(default_factory=dict)
    flipped: int = 0

    def volumes(self):
        """(M,) element volumes, m^3 (all positive)."""
        return tk.signed_volumes(self.nodes, self.tets)

    def boundary(self):
        """(faces (F, 3) outward, owner (F,) element, local face (F,)) of the exposed surface."""
        return tk.boundary_faces(self.tets, self.nodes.shape[0])

    def report(self, **extra):
        """QualityReport of this mesh (see mesh_quality.quality_report)."""
        return quality_report(
            self.nodes, self.tets, self.source_path, size_m=self.size, flipped_elements=self.flipped,
            surface_groups={k: int(v.shape[0]) for k, v in self.surface_groups.items()},
            volume_groups={k: int(v.shape[0]) for k, v in self.volume_groups.items()}, **extra)


def from_arrays(nodes, tets, source="<arrays>", surface_groups=None, volume_groups=None, size=None):
    """Validate raw arrays into a TetMesh (nodes numbered from 0; unused nodes are dropped)."""
    nodes = np.asarray(nodes, dtype=np.float64)
    tets = np.asarray(tets)
    oriented, n_flipped = validate_tets(nodes, tets, source)
    used, compact = np.unique(oriented, return_inverse=True)
    tets = compact.reshape(-1, 4).astype(np.int64)
    nodes = np.ascontiguousarray(nodes[used])
    remap = np.full(int(used.max()) + 1, -1, dtype=np.int64)
    remap[used] = np.arange(used.size)
    groups = {}
    for name, faces in (surface_groups or {}).items():
        faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
        if faces.size and (faces.min() < 0 or faces.max() >= remap.size or np.any(remap[faces] < 0)):
            raise InputError(source, f"physical surface '{name}' uses nodes of no tetrahedron",
                             "surface groups on faces of the meshed volume")
        groups[name] = _orient_like_boundary(remap[faces], tets, nodes.shape[0], source, name)
    vgroups = {k: np.asarray(v, dtype=np.int64).reshape(-1) for k, v in (volume_groups or {}).items()}
    empty = np.empty((0, 3), dtype=np.int64)
    return TetMesh(nodes=nodes, tets=tets, anchor_faces=groups.get("anchor", empty),
                   nowear_faces=groups.get("nowear", empty), source_path=str(source), size=size,
                   surface_groups=groups, volume_groups=vgroups, flipped=n_flipped)


def _orient_like_boundary(faces, tets, n_nodes, source, name):
    """Wind group triangles as the outward boundary faces they coincide with.

    Triangles on interior faces keep their winding; triangles that are no face of any element
    mean the group belongs to another volume or mesh, and are rejected.
    """
    if faces.shape[0] == 0:
        return faces.reshape(0, 3)
    table = tk.FaceTable(tets, n_nodes)
    keys = tk.face_keys(faces, n_nodes)
    pos = np.minimum(np.searchsorted(table.unique, keys), table.unique.size - 1)
    found = table.unique[pos] == keys
    if not np.all(found):
        raise InputError(source, f"physical surface '{name}' has {np.count_nonzero(~found)} triangles "
                         "that are no face of any tetrahedron",
                         "surface groups on faces of the meshed volume (one conforming mesh)")
    brows = table.boundary_rows()
    order = np.argsort(table.keys[brows])
    bkeys = table.keys[brows][order]
    bpos = np.minimum(np.searchsorted(bkeys, keys), bkeys.size - 1)
    hit = bkeys[bpos] == keys
    out = faces.copy()
    out[hit] = table.faces[brows[order][bpos[hit]]]
    return out


@contextlib.contextmanager
def _gmsh_session():
    """A fresh gmsh model under the module lock; yields the gmsh module."""
    import gmsh  # imported here so that `import tetwear.model.meshing` stays cheap

    with _LOCK:
        owner = not gmsh.isInitialized()
        if owner:
            # interruptible=False: gmsh would otherwise install a SIGINT handler, which fails
            # outside the main thread (Dask workers) and steals Ctrl-C from the CLI.
            gmsh.initialize(readConfigFiles=False, interruptible=False)
            saved, previous = {}, None
        else:
            saved = {k: gmsh.option.getNumber(k) for k in _OPTIONS_WE_SET}
            previous = gmsh.model.getCurrent()
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", 1)  # deterministic meshes; the machine is shared
        gmsh.logger.start()  # gmsh reports some failures (a volume it cannot fill) only as warnings
        name = f"tetwear-{uuid.uuid4().hex}"
        gmsh.model.add(name)
        try:
            yield gmsh
        finally:
            if owner:
                gmsh.finalize()
            else:
                with contextlib.suppress(Exception):
                    gmsh.model.setCurrent(name)
                    gmsh.model.remove()
                for k, v in saved.items():
                    gmsh.option.setNumber(k, v)
                with contextlib.suppress(Exception):
                    gmsh.model.setCurrent(previous)


def _gmsh_message(exc):
    return " ".join(str(exc).split()) or type(exc).__name__


def _log_since(gmsh, mark, limit=3):
    """The first few warning and error lines gmsh logged after position mark, joined."""
    lines = [" ".join(m.split()) for m in gmsh.logger.get()[mark:]]
    lines = [m for m in lines if m.startswith(("Error", "Warning"))]
    return "; ".join(lines[:limit]) + ("; ..." if len(lines) > limit else "")


def _check_volumes_meshed(gmsh, source, log):
    """Reject a model where gmsh left a volume without elements (it only warns about that)."""
    volumes = [tag for _, tag in gmsh.model.getEntities(3)]
    if not volumes:
        raise InputError(source, "the geometry has no volume, so the mesh has no tetrahedra",
                         "a 3D geometry: the .geo must define a Volume (Box, Extrude of a surface, ...)")
    empty = [tag for tag in volumes if not any(
        len(gmsh.model.mesh.getElementsByType(t, tag)[0]) for t in gmsh.model.mesh.getElementTypes(3, tag))]
    if empty:
        detail = f" (gmsh: {log})" if log else ""
        raise InputError(source, f"gmsh cannot mesh volume(s) {', '.join(map(str, empty))} of "
                         f"{len(volumes)}: no tetrahedra{detail}",
                         "closed surface loops bounding each Volume (every face present, no overlaps)")


def _check_file(path, suffixes):
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "file not found", f"an existing {' or '.join(suffixes)} file")
    if path.suffix.lower() not in suffixes:
        raise InputError(path, f"unknown file type '{path.suffix}'", f"a {' or '.join(suffixes)} file")
    return path


def _element_blocks(gmsh, dim, tag=-1):
    """Yield (family name, element tags, (K, primary nodes) node tags) per element type."""
    for etype in gmsh.model.mesh.getElementTypes(dim, tag):
        name, _, _, n_nodes, _, n_primary = gmsh.model.mesh.getElementProperties(etype)
        etags, ntags = gmsh.model.mesh.getElementsByType(etype, tag)
        conn = np.asarray(ntags, dtype=np.int64).reshape(-1, n_nodes)[:, :n_primary]
        yield name.split()[0], np.asarray(etags, dtype=np.int64), conn


def _extract(gmsh, source, size):
    """The current gmsh model's mesh as a validated TetMesh."""
    node_tags, coords, _ = gmsh.model.mesh.getNodes()
    node_tags = np.asarray(node_tags, dtype=np.int64)
    coords = np.asarray(coords, dtype=np.float64).reshape(-1, 3)

    tet_tags, tet_conn, other = [], [], {}
    for family, etags, conn in _element_blocks(gmsh, 3):
        if family == _TET_FAMILY:
            tet_tags.append(etags)
            tet_conn.append(conn)
        else:
            other[family] = other.get(family, 0) + etags.size
    if other:
        what = ", ".join(f"{n} {k.lower()}" for k, n in sorted(other.items()))
        raise InputError(source, f"the mesh has non-tetrahedral volume elements ({what})",
                         "tetrahedra only: remove Recombine and Layers{...; Recombine;} from the .geo")
    if not tet_conn:
        raise InputError(source, "the mesh has no tetrahedra (only points, lines or surfaces)",
                         "a 3D geometry: the .geo must define a Volume (Box, Extrude of a surface, ...)")
    tet_tags = np.concatenate(tet_tags)
    tet_conn = np.concatenate(tet_conn)

    # Node tags -> rows of coords (gmsh tags are positive but need not be contiguous).
    order = np.argsort(node_tags)
    sorted_tags = node_tags[order]

    def rows_of(tags):
        pos = np.minimum(np.searchsorted(sorted_tags, tags), sorted_tags.size - 1)
        if not np.all(sorted_tags[pos] == tags):
            raise InputError(source, "elements refer to node tags that are not in the mesh",
                             "a complete .msh file (nodes for every element)")
        return order[pos]

    tets = rows_of(tet_conn)

    surfaces = {}
    for dim, ptag in gmsh.model.getPhysicalGroups(2):
        name = gmsh.model.getPhysicalName(dim, ptag) or f"surface_{ptag}"
        tris = [conn for ent in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag)
                for family, _, conn in _element_blocks(gmsh, 2, int(ent)) if family == _TRIANGLE_FAMILY]
        tris = np.concatenate(tris) if tris else np.empty((0, 3), dtype=np.int64)
        surfaces[name] = np.concatenate([surfaces[name], rows_of(tris)]) if name in surfaces else rows_of(tris)

    tag_order = np.argsort(tet_tags)
    volumes = {}
    for dim, ptag in gmsh.model.getPhysicalGroups(3):
        name = gmsh.model.getPhysicalName(dim, ptag) or f"volume_{ptag}"
        ids = [etags for ent in gmsh.model.getEntitiesForPhysicalGroup(dim, ptag)
               for family, etags, _ in _element_blocks(gmsh, 3, int(ent)) if family == _TET_FAMILY]
        ids = np.concatenate(ids) if ids else np.empty(0, dtype=np.int64)
        idx = tag_order[np.searchsorted(tet_tags[tag_order], ids)]
        volumes[name] = np.unique(np.concatenate([volumes.get(name, np.empty(0, np.int64)), idx]))

    return from_arrays(coords, tets, source=str(source), surface_groups=surfaces,
                       volume_groups=volumes, size=size)


# gmsh's Delaunay/HXT meshes of boxes and plates hold 4.2-4.6 tetrahedra per h^3 of volume at a
# uniform size h (demo sheet at 1 and 0.5 mm, strip at 2 mm); 5 per h^3 of bounding-box volume is
# an estimate from above for box-like volumes. Memory: gmsh peaked at ~0.45 kB per tetrahedron
# (3.6e5 tetrahedra, 166 MB); with tetwear's own arrays and the wall's records about 1 kB.
TETS_PER_H3 = 5.0
BYTES_PER_TET = 1000.0
DEFAULT_MAX_TETS = 2_000_000     # ~2 GB and minutes of meshing on one core
MAX_TETS_ENV = "TETWEAR_MAX_ELEMENTS"
PROGRESS_AFTER_S = 3.0           # meshing that takes longer than this shows that it is still going


def max_tets() -> int:
    """The element-count limit: DEFAULT_MAX_TETS, or the TETWEAR_MAX_ELEMENTS environment variable."""
    raw = os.environ.get(MAX_TETS_ENV)
    if raw is None:
        return DEFAULT_MAX_TETS
    try:
        value = int(float(raw))
    except ValueError:
        value = 0
    if value <= 0:
        raise InputError(MAX_TETS_ENV, "environment variable", "a positive element count", raw)
    return value


def estimate_tets(gmsh, size, size_factor) -> tuple[float, float] | None:
    """(estimated tetrahedra, element size used) of the loaded geometry, before meshing: TETS_PER_H3
    per h^3 of the volumes' bounding boxes. Without a uniform size, h is the largest
    characteristic length of the file's points (times size_factor), so the estimate is a lower
    bound for a graded mesh: it never stops a mesh that would fit."""
    volume = 0.0
    for _, tag in gmsh.model.getEntities(3):
        x0, y0, z0, x1, y1, z1 = gmsh.model.getBoundingBox(3, tag)
        volume += max(x1 - x0, 0.0) * max(y1 - y0, 0.0) * max(z1 - z0, 0.0)
    h = size
    if h is None:
        sizes = [v for v in gmsh.model.mesh.getSizes(gmsh.model.getEntities(0)) if 0 < v < 1e21]
        if not sizes:
            return None
        h = max(sizes) * (size_factor if size_factor is not None else 1.0)
    if volume <= 0 or h <= 0:
        return None
    return TETS_PER_H3 * volume / h ** 3, h


class _MeshingProgress:
    """A line on stderr while gmsh meshes (gmsh's generate() gives no progress and holds the GIL
    only between calls, so a thread reports the elapsed time against the estimate)."""

    def __init__(self, source, estimate, stream=None, after_s=PROGRESS_AFTER_S):
        self.source, self.estimate, self.after_s = Path(source).name, estimate, after_s
        self.stream = stream if stream is not None else sys.stderr
        self._done = threading.Event()
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self.shown = False

    def __enter__(self):
        self._t0 = time.monotonic()
        self._thread.start()
        return self

    def _loop(self):
        if self._done.wait(self.after_s):
            return
        expect = f", ~{self.estimate:.2g} tetrahedra expected" if self.estimate else ""
        while not self._done.is_set():
            self.shown = True
            self.stream.write(f"\rmeshing {self.source}{expect}: {time.monotonic() - self._t0:.0f} s "
                              "(Ctrl-C stops after gmsh returns)")
            self.stream.flush()
            self._done.wait(1.0)

    def __exit__(self, *exc):
        self._done.set()
        self._thread.join()
        if self.shown:
            self.stream.write("\n")
            self.stream.flush()


def mesh_geo(path, size=None, *, size_factor=None, progress_stream=None, progress_after_s=PROGRESS_AFTER_S):
    """Mesh a .geo file into a TetMesh.

    size         uniform element size, m: replaces the file's characteristic lengths
                 (Mesh.MeshSizeMin = Mesh.MeshSizeMax = size, sizes from points off)
    size_factor  multiplies the file's own sizes instead (Mesh.MeshSizeFactor)
    Before meshing, the element count is estimated from the volume and the size; above max_tets()
    it stops with the estimate and the memory it would need. Meshing that takes longer than
    progress_after_s seconds shows its elapsed time on progress_stream (stderr).
    Raises InputError naming the file when gmsh cannot read or mesh it, or the mesh is unusable.
    """
    path = _check_file(path, [".geo"])
    for label, value in (("--size", size), ("--size-factor", size_factor)):
        if value is not None and not (np.isfinite(value) and value > 0):
            raise InputError(path, f"{label} {value}", "a positive, finite number")
    with _gmsh_session() as gmsh:
        mark = len(gmsh.logger.get())
        try:
            gmsh.merge(str(path))
        except Exception as exc:
            raise InputError(path, f"gmsh cannot read it ({_gmsh_message(exc)})",
                             "a valid .geo file: fix the line gmsh names") from None
        gmsh.option.setNumber("Mesh.ElementOrder", 1)
        if size is not None:
            gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
            gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", 0)
            gmsh.option.setNumber("Mesh.MeshSizeMax", float(size))
            gmsh.option.setNumber("Mesh.MeshSizeMin", float(size))
        if size_factor is not None:
            gmsh.option.setNumber("Mesh.MeshSizeFactor", float(size_factor))
        estimate = estimate_tets(gmsh, size, size_factor)
        limit = max_tets()
        if estimate is not None and estimate[0] > limit:
            n, h = estimate
            raise InputError(path, f"element size {h:.3g} m", f"a mesh of at most {limit:,} tetrahedra",
                             Raw(f"about {n:.2g} tetrahedra, about {n * BYTES_PER_TET / 1e9:.3g} GB of memory"),
                             f"a larger element size (>= {h * (n / limit) ** (1 / 3):.2g} m for this geometry), "
                             f"or raise the limit with {MAX_TETS_ENV}=N")
        try:
            with _MeshingProgress(path, estimate[0] if estimate else None, progress_stream, progress_after_s):
                gmsh.model.mesh.generate(3)
        except Exception as exc:
            raise InputError(path, f"gmsh cannot mesh it ({_gmsh_message(exc)})",
                             "a closed, valid volume: check the geometry, or try another --size") from None
        _check_volumes_meshed(gmsh, path, _log_since(gmsh, mark))
        return _extract(gmsh, path, size)


def load_msh(path):
    """Read an existing gmsh .msh file (any version gmsh reads) into a validated TetMesh."""
    path = _check_file(path, [".msh"])
    with _gmsh_session() as gmsh:
        try:
            gmsh.merge(str(path))
        except Exception as exc:
            raise InputError(path, f"gmsh cannot read it ({_gmsh_message(exc)})",
                             "a .msh file written by gmsh or tetwear") from None
        return _extract(gmsh, path, None)


def load_mesh(path, size=None, *, size_factor=None):
    """A TetMesh from a .geo (meshed now) or a .msh (read; size arguments must be None)."""
    if Path(path).suffix.lower() == ".msh":
        if size is not None or size_factor is not None:
            raise InputError(path, "--size given for a .msh file", "a .geo file to mesh at a new size")
        return load_msh(path)
    return mesh_geo(path, size, size_factor=size_factor)


def _volume_entities(mesh):
    """Split the elements by the set of volume groups they belong to: [(tet ids, [group names])]."""
    m = mesh.tets.shape[0]
    names = sorted(mesh.volume_groups)
    signature = np.zeros(m, dtype=np.int64)
    for bit, name in enumerate(names):
        signature[mesh.volume_groups[name]] |= 1 << bit
    out = []
    for sig in np.unique(signature):
        ids = np.flatnonzero(signature == sig)
        out.append((ids, [n for bit, n in enumerate(names) if sig >> bit & 1]))
    return out


def write_msh(mesh, path):
    """Write a TetMesh as a gmsh 4.1 binary .msh with its physical groups, atomically.

    The file appears complete or not at all: gmsh writes a temporary file in the same folder,
    which is then renamed over the target.
    """
    path = Path(path)
    if path.suffix.lower() != ".msh":
        raise InputError(path, f"output type '{path.suffix}'", "an output path ending in .msh")
    if not path.parent.is_dir():
        raise InputError(path, "output folder does not exist", "an existing folder for the .msh")
    tmp = path.with_name(f".{path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.tmp.msh")
    try:
        with _gmsh_session() as gmsh:
            node_tags = np.arange(1, mesh.nodes.shape[0] + 1, dtype=np.uint64)
            vol_groups = {}
            first = None
            for ids, names in _volume_entities(mesh):
                ent = gmsh.model.addDiscreteEntity(3)
                if first is None:
                    first = ent
                    gmsh.model.mesh.addNodes(3, ent, node_tags, mesh.nodes.reshape(-1))
                gmsh.model.mesh.addElementsByType(ent, 4, [], (mesh.tets[ids] + 1).reshape(-1))
                for n in names:
                    vol_groups.setdefault(n, []).append(ent)
            for name, ents in vol_groups.items():
                gmsh.model.addPhysicalGroup(3, ents, name=name)
            for name, faces in mesh.surface_groups.items():
                ent = gmsh.model.addDiscreteEntity(2)
                if faces.shape[0]:
                    gmsh.model.mesh.addElementsByType(ent, 2, [], (faces + 1).reshape(-1))
                gmsh.model.addPhysicalGroup(2, [ent], name=name)
            gmsh.option.setNumber("Mesh.MshFileVersion", 4.1)
            gmsh.option.setNumber("Mesh.Binary", 1)  # binary: coordinates round-trip bit-exactly (ASCII has 16 digits)
            gmsh.option.setNumber("Mesh.SaveAll", 1)  # elements outside any physical group too
            gmsh.write(str(tmp))
        os.replace(tmp, path)
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
