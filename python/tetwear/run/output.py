"""Run outputs: ParaView series (NAME_XXXXX.vtu + NAME.pvd per series), the statistics CSV and
wall sections. Every file is written to a temporary name and renamed, and the .pvd index is
rewritten after each output, so a run killed at any moment leaves valid files.

Series:  particles            points (VTK_VERTEX cells) with id, radius, velocity, angular_velocity
         wall<i>              the wall's surface (wall.surface()) with its per-triangle fields
         wall<i>_volume       walls that have volume(): their cells (tetrahedra) with per-cell fields
Files:   stats.csv            one row per output: time_s, step, particles, energies, contacts,
                              wear totals, then the walls' stats() columns
         section_<name>_XXXXX.csv   segments where a plane cuts a wall ([[output.sections]])
"""
from __future__ import annotations

import io
import math
import os
import re
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from tetwear.fsutil import atomic_write_text, temp_path_for
from tetwear.model.walls.base import wall_type_of

# --- VTU ------------------------------------------------------------------------------------------

_VTK_TYPE = {np.dtype("float64"): "Float64", np.dtype("float32"): "Float32", np.dtype("int64"): "Int64",
             np.dtype("int32"): "Int32", np.dtype("uint8"): "UInt8"}


def _empty_vtu(path: Path, point_fields: dict, cell_fields: dict):
    """A valid VTU with no points (meshio cannot write one that reads back): the arrays are
    declared so ParaView keeps the series' fields."""
    def arrays(fields):
        out = []
        for name, (dtype, ncomp) in fields.items():
            out.append(f'<DataArray type="{_VTK_TYPE[np.dtype(dtype)]}" Name={quoteattr(name)} '
                       f'NumberOfComponents="{ncomp}" format="ascii"></DataArray>')
        return "".join(out)
    text = ('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">'
            '<UnstructuredGrid><Piece NumberOfPoints="0" NumberOfCells="0">'
            f'<PointData>{arrays(point_fields)}</PointData><CellData>{arrays(cell_fields)}</CellData>'
            '<Points><DataArray type="Float64" NumberOfComponents="3" format="ascii"></DataArray></Points>'
            '<Cells><DataArray type="Int64" Name="connectivity" format="ascii"></DataArray>'
            '<DataArray type="Int64" Name="offsets" format="ascii"></DataArray>'
            '<DataArray type="UInt8" Name="types" format="ascii"></DataArray></Cells>'
            '</Piece></UnstructuredGrid></VTKFile>\n')
    atomic_write_text(path, text, durable=False)


def write_vtu(path, points, cell_type: str, cells, point_data=None, cell_data=None):
    """Writes one .vtu atomically via meshio (binary, zlib): points #N x 3, cells #M x k."""
    import meshio
    path = Path(path)
    points = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 3)
    cells = np.ascontiguousarray(cells, dtype=np.int64).reshape(len(cells), -1) if len(cells) else \
        np.zeros((0, {"vertex": 1, "triangle": 3, "tetra": 4}[cell_type]), np.int64)
    point_data = {k: np.ascontiguousarray(v) for k, v in (point_data or {}).items()}
    cell_data = {k: np.ascontiguousarray(v) for k, v in (cell_data or {}).items()}
    if len(points) == 0 or len(cells) == 0:
        _empty_vtu(path, {k: (v.dtype, 1 if v.ndim == 1 else v.shape[1]) for k, v in point_data.items()},
                   {k: (v.dtype, 1 if v.ndim == 1 else v.shape[1]) for k, v in cell_data.items()})
        return
    mesh = meshio.Mesh(points, [(cell_type, cells)], point_data=point_data,
                       cell_data={k: [v] for k, v in cell_data.items()})
    tmp = temp_path_for(path)
    try:
        meshio.write(str(tmp), mesh, file_format="vtu")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def particle_arrays(sim) -> dict:
    p = sim.particles
    return {
        "position": np.array(p.position, dtype=np.float64).reshape(-1, 3),
        "id": np.array(p.id, dtype=np.int64).reshape(-1),
        "radius": np.array(p.radius, dtype=np.float64).reshape(-1),
        "velocity": np.array(p.velocity, dtype=np.float64).reshape(-1, 3),
        "angular_velocity": np.array(p.omega, dtype=np.float64).reshape(-1, 3),
    }


def write_particles(path, sim):
    a = particle_arrays(sim)
    n = len(a["id"])
    write_vtu(path, a["position"], "vertex", np.arange(n, dtype=np.int64).reshape(-1, 1),
              point_data={k: a[k] for k in ("id", "radius", "velocity", "angular_velocity")})


def wall_surface(wall):
    """(vertices #V x 3, triangles #T x 3, {name: #T values}) of a bound wall, world frame."""
    v, t = wall.surface()
    v = np.asarray(v, dtype=np.float64).reshape(-1, 3)
    t = np.asarray(t, dtype=np.int64).reshape(-1, 3)
    fields = {}
    for name, values in dict(wall.surface_fields()).items():
        a = np.asarray(values, dtype=np.float64)
        if len(a) == len(t):
            fields[str(name)] = a
    return v, t, fields


def write_wall(path, wall):
    v, t, fields = wall_surface(wall)
    write_vtu(path, v, "triangle", t, cell_data=fields)


def write_wall_volume(path, wall):
    """A wall's optional volume(): (points, cells #M x 4) or (points, cells, {name: #M values})."""
    out = wall.volume()
    points, cells = out[0], out[1]
    fields = dict(out[2]) if len(out) > 2 else {}
    cells = np.asarray(cells, dtype=np.int64).reshape(-1, 4)
    write_vtu(path, points, "tetra", cells,
              cell_data={k: np.asarray(a, dtype=np.float64) for k, a in fields.items() if len(a) == len(cells)})


# --- PVD ------------------------------------------------------------------------------------------

def write_pvd(path, entries):
    """A ParaView collection: entries [(time_s, file name relative to the .pvd)]."""
    lines = ['<?xml version="1.0"?>',
             '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">', "  <Collection>"]
    for t, name in entries:
        lines.append(f'    <DataSet timestep="{t!r}" group="" part="0" file={quoteattr(name)}/>')
    lines += ["  </Collection>", "</VTKFile>", ""]
    atomic_write_text(path, "\n".join(lines), durable=False)


def read_pvd(path) -> list[tuple[float, str]]:
    import xml.etree.ElementTree as ET
    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


# --- sections -------------------------------------------------------------------------------------

def cut_surface(vertices, triangles, point, normal) -> np.ndarray:
    """Segments (#S x 6: x0 y0 z0 x1 y1 z1) where the plane through `point` with `normal` cuts the
    triangles. A vertex on the plane counts as on the positive side, so each crossing is found once."""
    v = np.asarray(vertices, float).reshape(-1, 3)
    t = np.asarray(triangles, np.int64).reshape(-1, 3)
    if len(t) == 0:
        return np.zeros((0, 6))
    n = np.asarray(normal, float)
    d = (v - np.asarray(point, float)) @ (n / np.linalg.norm(n))
    pos = d >= 0
    pts, hit = [], []
    for a, b in ((0, 1), (1, 2), (2, 0)):
        ia, ib = t[:, a], t[:, b]
        cross = pos[ia] != pos[ib]
        denom = np.where(cross, d[ia] - d[ib], 1.0)
        s = np.where(cross, d[ia] / denom, 0.0)[:, None]
        pts.append(v[ia] + s * (v[ib] - v[ia]))
        hit.append(cross)
    hit = np.stack(hit, axis=1)     # #T x 3: which edges cross (0 or 2 per triangle)
    pts = np.stack(pts, axis=1)     # #T x 3 x 3
    rows = np.nonzero(hit.sum(axis=1) == 2)[0]
    if len(rows) == 0:
        return np.zeros((0, 6))
    first = np.argmax(hit[rows], axis=1)
    second = 2 - np.argmax(hit[rows][:, ::-1], axis=1)
    return np.hstack([pts[rows, first], pts[rows, second]])


def write_section(path, wall, point, normal, time_s: float):
    v, t, _ = wall_surface(wall)
    seg = cut_surface(v, t, point, normal)
    buf = io.StringIO()
    buf.write(f"# time_s = {time_s!r}\nx0,y0,z0,x1,y1,z1\n")
    np.savetxt(buf, seg, delimiter=",", fmt="%.17g")
    atomic_write_text(path, buf.getvalue(), durable=False)


# --- statistics -----------------------------------------------------------------------------------

# The leading stats.csv columns from the engine's StepStats, in column order: (column, field). Units
# are in the column names; this is the one place where they differ from the field names.
_GLOBAL_COLUMNS = [("time_s", "time"), ("step", "step"), ("particles", "particles"),
                   ("kinetic_energy_j", "kinetic_energy"), ("potential_energy_j", "potential_energy"),
                   ("particle_contacts", "particle_contacts"), ("wall_contacts", "wall_contacts"),
                   ("total_debris_m3", "total_debris_m3"), ("deleted_particles", "deleted_particles"),
                   ("elastic_energy_j", "elastic_energy")]


def global_stats(sim) -> dict:
    s = sim.stats()
    out = {col: getattr(s, field) for col, field in _GLOBAL_COLUMNS}
    out["time_s"] = float(sim.time)
    out["step"] = int(sim.step_count)
    return out


def wall_columns(wall) -> dict | None:
    """A wall's stats.csv columns ({column: value}), or None when it reports no stats. Its wall
    type names the columns of its typed stats (the `columns` of its registration, in
    tetwear.model.walls.<type>); a wall whose stats() is a mapping gives its own columns."""
    s = optional(wall, "stats")
    if s is None:
        return None
    wall_type = wall_type_of(wall)
    spec = wall_type.columns if wall_type is not None else None
    if spec is None:
        return dict(s)
    return {col: (getattr(s, src) if isinstance(src, str) else src(wall, s)) for col, src in spec}


def stats_row(model) -> dict:
    """One row of stats.csv: the engine's global statistics, then each wall's columns
    (wall_columns). A wall's columns are unprefixed when only one wall reports stats and its names
    do not clash with the global ones; otherwise they are wall<i>_<name>."""
    row = global_stats(model.sim)
    per_wall = []
    for i, w in enumerate(model.walls):
        s = wall_columns(w)
        if s is not None:
            per_wall.append((i, s))
    clash = any(k in row for _, s in per_wall for k in s)
    prefix = len(per_wall) > 1 or clash
    for i, s in per_wall:
        for k, v in s.items():
            row[f"wall{i}_{k}" if prefix else k] = v
    return row


def optional(wall, name: str):
    """The value of a wall's optional method (or property) `name`, or None when it has none."""
    attr = getattr(wall, name, None)
    return attr() if callable(attr) else attr


def _csv_value(v) -> str:
    if isinstance(v, bool):
        return "1" if v else "0"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v)) if math.isfinite(v) else str(float(v))
    return str(v)


class StatsTable:
    """stats.csv, rewritten atomically after each row (small: one row per output)."""

    def __init__(self, path):
        self.path = Path(path)
        self.columns: list[str] | None = None
        self.lines: list[str] = []

    def append(self, row: dict):
        if self.columns is None:
            self.columns = list(row)
        elif list(row) != self.columns:
            missing = [c for c in self.columns if c not in row]
            extra = [c for c in row if c not in self.columns]
            if extra:
                raise RuntimeError(f"statistics columns changed during the run: new {extra}")
            row = {**{c: float("nan") for c in missing}, **row}
        line = ",".join(_csv_value(row[c]) for c in self.columns)
        # The row counts as written only once the file holds it: an interrupt inside the write
        # leaves self.lines one short of the outputs, which tells the run not to checkpoint a row
        # the file may lack.
        self._write([*self.lines, line])
        self.lines.append(line)

    def _write(self, lines: list[str]):
        header = ",".join(self.columns or [])
        atomic_write_text(self.path, "\n".join([header, *lines]) + "\n", durable=False)

    def load(self, n_rows: int):
        """Keeps the header and the first n_rows rows of an existing file (resume)."""
        text = self.path.read_text().splitlines()
        if not text:
            raise ValueError(f"{self.path} is empty")
        self.columns = text[0].split(",")
        if len(text) - 1 < n_rows:
            raise ValueError(f"{self.path} has {len(text) - 1} rows, the checkpoint expects {n_rows}")
        self.lines = text[1:1 + n_rows]
        self._write(self.lines)


# --- the writer a run uses -----------------------------------------------------------------------

class OutputWriter:
    """Writes output number k of a run (all series, the stats row, sections) and keeps the .pvd
    indexes; truncate(n) drops outputs >= n (resume after a checkpoint)."""

    def __init__(self, out_dir, model):
        self.out = Path(out_dir)
        self.model = model
        o = model.scene.output
        self.vtu = o["vtu"]
        self.series: dict[str, callable] = {}
        if self.vtu and o["particles"]:
            self.series["particles"] = lambda path: write_particles(path, model.sim)
        for i, (w, t) in enumerate(zip(model.walls, model.scene.walls)):
            if self.vtu and t["output"]:
                self.series[f"wall{i}"] = (lambda w: lambda path: write_wall(path, w))(w)
                if hasattr(w, "volume"):
                    self.series[f"wall{i}_volume"] = (lambda w: lambda path: write_wall_volume(path, w))(w)
        self.sections = []
        for s in o["sections"]:
            name = s["name"] or f"wall{s['wall']}"
            self.sections.append((re.sub(r"[^A-Za-z0-9_.-]", "_", name), s))
        self.times: list[float] = []
        self.stats = StatsTable(self.out / "stats.csv")
        # A service-life run stamps its outputs with service time and adds its columns
        # (tetwear.run.service_life); a direct run uses the simulated time.
        self.clock = lambda: float(model.sim.time)
        self.extra_columns = lambda: {}

    @staticmethod
    def file_name(series: str, k: int, ext: str = "vtu") -> str:
        return f"{series}_{k:05d}.{ext}"

    def write(self, k: int):
        assert k == len(self.times), "outputs are written in order"
        t = self.clock()
        for name, write in self.series.items():
            write(self.out / self.file_name(name, k))
        for name, s in self.sections:   # simulated time: the wall's pose when it was cut
            write_section(self.out / self.file_name(f"section_{name}", k, "csv"), self.model.walls[s["wall"]],
                          s["point_m"], s["normal"], float(self.model.sim.time))
        self.times.append(t)
        for name in self.series:
            write_pvd(self.out / f"{name}.pvd", [(tk, self.file_name(name, j)) for j, tk in enumerate(self.times)])
        row = stats_row(self.model)
        extra = self.extra_columns()
        if extra:   # right after time_s and step
            head = {k: row.pop(k) for k in ("time_s", "step")}
            row = {**head, **extra, **row}
        self.stats.append(row)

    def truncate(self, times: list[float], n_rows: int):
        """Resume: keep outputs 0..len(times)-1 and the first n_rows statistics rows."""
        self.times = list(times)
        n = len(self.times)
        for name in self.series:
            write_pvd(self.out / f"{name}.pvd", [(tk, self.file_name(name, j)) for j, tk in enumerate(self.times)])
        remove_outputs(self.out, from_index=n)
        self.stats.load(n_rows)


_OUTPUT_FILE = re.compile(r"^(particles|wall\d+(_volume)?|section_.+)_(\d{5,})\.(vtu|csv)$")
_INDEX_FILE = re.compile(r"^(particles|wall\d+(_volume)?)\.pvd$|^stats\.csv$")


def remove_outputs(out_dir, from_index: int = 0):
    """Deletes series files numbered >= from_index (and, from 0, the indexes and stats.csv)."""
    out = Path(out_dir)
    if not out.is_dir():
        return
    for p in out.iterdir():
        m = _OUTPUT_FILE.match(p.name)
        if m and int(m.group(3)) >= from_index:
            p.unlink()
        elif from_index == 0 and _INDEX_FILE.match(p.name):
            p.unlink()
