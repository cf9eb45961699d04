"""Run outputs: .pvd/.vtu series readable by meshio with the right fields, stats.csv columns, wall
sections, and the atomic-write helpers."""
import xml.etree.ElementTree as ET
from types import SimpleNamespace

import numpy as np
import pytest

from tetwear.run.output import StatsTable, cut_surface, read_pvd, remove_outputs, stats_row, write_pvd, write_vtu


def cube_surface():
    """Unit cube [0, 1]^3 as 12 outward triangles."""
    v = np.array([[x, y, z] for z in (0, 1) for y in (0, 1) for x in (0, 1)], float)
    quads = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    t = [tri for a, b, c, d in quads for tri in ((a, b, c), (a, c, d))]
    return v, np.array(t)


def test_cut_of_a_cube_is_its_square_section():
    v, t = cube_surface()
    seg = cut_surface(v, t, point=(0, 0, 0.25), normal=(0, 0, 2))
    assert np.allclose(seg[:, 2], 0.25) and np.allclose(seg[:, 5], 0.25)
    length = np.linalg.norm(seg[:, :3] - seg[:, 3:], axis=1).sum()
    assert length == pytest.approx(4.0, rel=1e-12)   # perimeter of the unit square
    # a plane through vertices and edges: each crossing is still counted once
    seg = cut_surface(v, t, point=(0, 0, 0), normal=(1, 0, 0))
    length = np.linalg.norm(seg[:, :3] - seg[:, 3:], axis=1).sum()
    assert length <= 4.0 + 1e-12
    assert len(cut_surface(v, t, point=(0, 0, 2), normal=(0, 0, 1))) == 0


def test_pvd_round_trip_and_no_temporary_files(tmp_path):
    entries = [(0.0, "a_00000.vtu"), (0.1 + 0.2, "a_00001.vtu")]
    write_pvd(tmp_path / "a.pvd", entries)
    assert read_pvd(tmp_path / "a.pvd") == entries          # times written with repr: exact
    assert [p.name for p in tmp_path.iterdir()] == ["a.pvd"]


def test_empty_vtu_is_valid_xml_with_declared_fields(tmp_path):
    write_vtu(tmp_path / "e.vtu", np.zeros((0, 3)), "vertex", np.zeros((0, 1)),
              point_data={"id": np.zeros(0, np.int64), "velocity": np.zeros((0, 3))})
    root = ET.parse(tmp_path / "e.vtu").getroot()
    piece = root.find("UnstructuredGrid/Piece")
    assert piece.get("NumberOfPoints") == "0"
    names = {d.get("Name"): d.get("NumberOfComponents") for d in piece.find("PointData")}
    assert names == {"id": "1", "velocity": "3"}


def test_stats_table_keeps_columns_and_truncates(tmp_path):
    t = StatsTable(tmp_path / "stats.csv")
    for i in range(4):
        t.append({"time_s": 0.1 * i, "step": i, "particles": 2 * i})
    lines = (tmp_path / "stats.csv").read_text().splitlines()
    assert lines[0] == "time_s,step,particles" and len(lines) == 5
    assert float(lines[2].split(",")[0]) == 0.1
    again = StatsTable(tmp_path / "stats.csv")
    again.load(2)
    assert (tmp_path / "stats.csv").read_text().splitlines() == lines[:3]
    with pytest.raises(RuntimeError):
        again.append({"time_s": 1.0, "step": 9, "particles": 1, "new": 3})


class FakeSim:
    time = 0.5
    step_count = 10

    def stats(self):   # the engine's StepStats fields
        return SimpleNamespace(time=0.5, step=10, particles=3, kinetic_energy=1.0, potential_energy=0.0,
                               elastic_energy=0.0, particle_contacts=0, wall_contacts=0, total_debris_m3=2e-9,
                               deleted_particles=0)


class FakeWall:
    def __init__(self, s):
        self._s = s

    def stats(self):
        return dict(self._s)


class FakeModel:
    def __init__(self, walls):
        self.sim = FakeSim()
        self.walls = walls


def test_wall_stats_columns_are_prefixed_only_when_needed():
    one = stats_row(FakeModel([object(), FakeWall({"removed_volume_m3": 1e-9, "holes": 0})]))
    assert list(one)[:10] == ["time_s", "step", "particles", "kinetic_energy_j", "potential_energy_j",
                              "particle_contacts", "wall_contacts", "total_debris_m3", "deleted_particles",
                              "elastic_energy_j"]
    assert one["removed_volume_m3"] == 1e-9 and one["holes"] == 0
    clash = stats_row(FakeModel([FakeWall({"total_debris_m3": 1e-9})]))
    assert clash["wall0_total_debris_m3"] == 1e-9 and clash["total_debris_m3"] == 2e-9
    two = stats_row(FakeModel([FakeWall({"holes": 1}), object(), FakeWall({"holes": 2})]))
    assert two["wall0_holes"] == 1 and two["wall2_holes"] == 2 and "holes" not in two


def test_remove_outputs_leaves_other_files(tmp_path):
    for name in ("particles_00000.vtu", "particles_00003.vtu", "wall1_00003.vtu", "wall1_volume_00004.vtu",
                 "section_cut_00005.csv", "particles.pvd", "stats.csv", "notes.txt", "my.pvd"):
        (tmp_path / name).write_text("x")
    remove_outputs(tmp_path, from_index=3)
    assert sorted(p.name for p in tmp_path.iterdir()) == \
        ["my.pvd", "notes.txt", "particles.pvd", "particles_00000.vtu", "stats.csv"]
    remove_outputs(tmp_path, from_index=0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["my.pvd", "notes.txt"]


# --- a real run --------------------------------------------------------------------------------

RUN_SCENE = {
    "simulation": {"end_time_s": 0.01, "seed": 3},
    "contact": {"collision_time_s": 1e-3, "restitution": 0.5, "sliding_friction": 0.3},
    "particles": [{"type": "lattice", "box_m": [[0, 0, 0.02], [0.06, 0.06, 0.05]], "radius_m": 0.005,
                   "spacing_m": 0.0102, "jitter_m": 1e-4, "density_kg_m3": 2000.0, "velocity_m_s": [0.1, 0, -0.5]}],
    "walls": [{"type": "plane", "normal": [0, 0, 1]},
              {"type": "half_spaces", "name": "block",
               "faces": [{"normal": [0, 0, 1], "offset_m": 0.01}, {"normal": [-1, 0, 0], "offset_m": 0.1},
                         {"normal": [1, 0, 0], "offset_m": 0.2}]}],
    "output": {"interval_s": 0.002,
               "sections": [{"wall": 0, "point_m": [0, 0.01, 0], "normal": [0, 1, 0], "name": "floor"}]},
}


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    pytest.importorskip("tetwear._core")
    from tetwear.run.runner import Run
    from tetwear.model.scene import Scene
    out = tmp_path_factory.mktemp("run")
    run = Run(Scene.from_dict(RUN_SCENE), out, quiet=True)
    model = run.run()
    return out, model, run


def test_series_are_readable_with_the_right_fields(finished_run):
    import meshio
    out, model, run = finished_run
    n_out = 6   # t = 0, 0.002, ..., 0.01: 5 steps of 100 plus the initial output
    assert run.outputs_written == n_out
    for series in ("particles", "wall0", "wall1"):
        entries = read_pvd(out / f"{series}.pvd")
        assert [f for _, f in entries] == [f"{series}_{k:05d}.vtu" for k in range(n_out)]
        assert all((out / f).is_file() for _, f in entries)
    last = meshio.read(out / "particles_00005.vtu")
    p = model.sim.particles
    assert last.cells[0].type == "vertex" and len(last.cells[0].data) == len(p.radius)
    assert np.array_equal(last.points, p.position)
    assert np.array_equal(last.point_data["id"], p.id)
    assert np.array_equal(last.point_data["radius"], p.radius)
    assert np.array_equal(last.point_data["velocity"], p.velocity)
    assert np.array_equal(last.point_data["angular_velocity"], p.omega)
    wall = meshio.read(out / "wall1_00005.vtu")
    assert wall.cells[0].type == "triangle" and len(wall.cells[0].data) > 0
    # the block's top face z = 0.01 is drawn inside the domain box
    assert np.isclose(wall.points[:, 2].max(), 0.01)


def test_stats_csv_has_one_row_per_output(finished_run):
    out, model, run = finished_run
    lines = (out / "stats.csv").read_text().splitlines()
    cols = lines[0].split(",")
    for c in ("time_s", "step", "particles", "kinetic_energy_j", "particle_contacts", "wall_contacts",
              "total_debris_m3"):
        assert c in cols
    rows = [dict(zip(cols, line.split(","))) for line in lines[1:]]
    assert len(rows) == run.outputs_written
    times = [t for t, _ in read_pvd(out / "particles.pvd")]
    assert [float(r["time_s"]) for r in rows] == times
    assert [int(r["step"]) for r in rows] == [0, 100, 200, 300, 400, 500]
    assert int(rows[-1]["particles"]) == len(model.sim.particles.radius)
    assert float(rows[-1]["kinetic_energy_j"]) > 0


def test_section_of_the_floor_is_written(finished_run):
    out, model, run = finished_run
    text = (out / "section_floor_00005.csv").read_text().splitlines()
    assert text[0].startswith("# time_s = ") and text[1] == "x0,y0,z0,x1,y1,z1"
    seg = np.array([[float(x) for x in line.split(",")] for line in text[2:]])
    # the floor z = 0 cut by y = 0.01 is a line at z = 0 across the drawn box
    assert len(seg) > 0 and np.allclose(seg[:, [2, 5]], 0.0) and np.allclose(seg[:, [1, 4]], 0.01)
    lo, hi = model.scene.domain_box()
    assert np.abs(seg[:, 0] - seg[:, 3]).sum() == pytest.approx(hi[0] - lo[0], rel=1e-12)


def test_atomic_writes_get_the_mode_of_a_plain_open(tmp_path):
    # mkstemp creates 0600 files; outputs are meant to be shared like any file the user writes.
    import os

    from tetwear.fsutil import atomic_write_text
    atomic_write_text(tmp_path / "a.txt", "x")
    with open(tmp_path / "b.txt", "w") as f:
        f.write("x")
    assert os.stat(tmp_path / "a.txt").st_mode & 0o777 == os.stat(tmp_path / "b.txt").st_mode & 0o777
