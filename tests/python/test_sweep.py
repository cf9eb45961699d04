"""`tetwear sweep`: expansion of grids and lists into runs, validation of the sweep file, skipping
finished runs, and a failing run reported while the others finish (synchronous scheduler and one
real Dask LocalCluster). Runs are tiny: 9 spheres on a 4 x 4 surface plate for 100 steps."""
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from tetwear.cli import main
from tetwear.errors import SceneError
from tetwear.experiments.sweep import load_sweep, run_label, run_sweep

BASE = """\
name = "tiny"
[simulation]
end_time_s = 0.002
[contact]
collision_time_s = 1e-3
restitution = 0.3
[[particles]]
type = "lattice"
box_m = [[-0.03, -0.03, 0.0199], [0.03, 0.03, 0.04]]
radius_m = 0.01
density_kg_m3 = 2500.0
[[walls]]
type = "surface"
structured = "plate"
segments = [4, 4]
motion = { law = "linear", speed_m_s = 0.1, direction = [1.0, 0.0, 0.0] }
[wear]
coefficient = 1e-5
[output]
interval_s = 0.001
[[output.sections]]
wall = 0
point_m = [0.0, 0.0, 0.0]
normal = [1.0, 0.0, 0.0]
name = "cut"
"""

BROKEN_GEO = 'SetFactory("OpenCASCADE");\nBox(1) = {0, 0, 0, 1, 1;\n'   # a gmsh syntax error


def write(tmp_path, sweep_text, base=BASE):
    (tmp_path / "base.toml").write_text(base)
    (tmp_path / "broken.geo").write_text(BROKEN_GEO)
    p = tmp_path / "sweep.toml"
    p.write_text(textwrap.dedent(sweep_text))
    return p


def test_grid_and_list_expand_into_runs_with_their_scenes(tmp_path):
    p = write(tmp_path, """\
        base_scene = "base.toml"
        equivalent_time_s = 0.004
        [[grid]]
        acceleration = [1, 2]
        solver = ["thesis", "exact"]
        [[runs]]
        update_interval_steps = 5
        dt_fraction = 0.01
        [[runs]]                      # the same settings as a grid point: one run, not two
        solver = "exact"
        acceleration = 2
        [[runs]]
        name = "segments8"
        element_size_m = 0.025
        """)
    sw = load_sweep(p)
    labels = [r.label for r in sw.runs]
    assert labels == ["acceleration=1,solver=thesis", "acceleration=1,solver=exact", "acceleration=2,solver=thesis",
                      "acceleration=2,solver=exact", "update_interval_steps=5,dt_fraction=0.01", "segments8"]
    by = {r.label: r.scene for r in sw.runs}
    s = by["acceleration=2,solver=exact"]
    assert s.wear["acceleration"] == 2.0 and s.walls[0]["solver"] == "exact"
    # equivalent_time_s / a: the same wear per run however it is accelerated
    assert s.simulation["end_time_s"] == pytest.approx(0.002)
    assert by["acceleration=1,solver=thesis"].simulation["end_time_s"] == pytest.approx(0.004)
    u = by["update_interval_steps=5,dt_fraction=0.01"]
    assert u.walls[0]["update_interval_steps"] == 5
    assert u.dt_s() == pytest.approx(0.01 * 1e-3)
    # element size on a structured 0.2 m plate: 0.2 / 0.025 = 8 segments per side
    assert by["segments8"].walls[0]["segments"] == [8, 8]
    # runs write no .vtu unless the sweep asks
    assert all(r.scene.output["vtu"] is False for r in sw.runs)


def test_set_applies_to_every_run_and_appends_sources(tmp_path):
    (tmp_path / "extra.csv").write_text("x y z r\n0.05 0.05 0.03 0.005\n")
    p = write(tmp_path, """\
        base_scene = "base.toml"
        [set]
        "output.interval_s" = 0.0005
        "particles[+]" = { type = "list", file = "extra.csv", density_kg_m3 = 1000.0 }
        [[runs]]
        acceleration = 2
        [[runs]]
        acceleration = 3
        """)
    for r in load_sweep(p).runs:
        assert r.scene.output["interval_s"] == 0.0005
        assert [s["type"] for s in r.scene.particles] == ["lattice", "list"]   # appended once per run


def test_labels_are_canonical():
    assert run_label({"solver": "exact", "acceleration": 10.0}) == run_label({"acceleration": 10, "solver": "exact"})
    assert run_label({}) == "base"
    assert run_label({"walls[0].motion.speed_m_s": 0.2}) == "walls_0_.motion.speed_m_s=0.2"


@pytest.mark.parametrize("text, key", [
    ("[[grid]]\nacceleratoin = [1, 2]\n", "grid[0].acceleratoin"),
    ("[[grid]]\nacceleration = 10\n", "grid[0].acceleration"),
    ("[[grid]]\nsolver = [\"exact\", \"newton\"]\n", "grid[0].solver[1]"),
    ("[[runs]]\nmode = \"collapse\"\n", "runs[0].mode"),
    ("[[runs]]\nacceleration = -1\n", "runs[0].acceleration"),
    ("reference = \"nope\"\n[[runs]]\nacceleration = 2\n", "reference"),
    ("[[runs]]\n\"walls[0].solver\" = \"newton\"\n", "runs[0] (run walls_0_.solver=newton): scene key walls[0].solver"),
    ("[[runs]]\n\"walls[5].solver\" = \"exact\"\n", "runs[0].walls[5].solver"),
    ("[set]\n\"walls[0].segments\" = [0, 4]\n[[runs]]\nacceleration = 2\n",
     "runs[0] (run acceleration=2): scene key walls[0].segments[0]"),
])
def test_bad_sweep_files_name_the_key(tmp_path, text, key):
    p = write(tmp_path, 'base_scene = "base.toml"\n' + text)
    with pytest.raises(SceneError) as e:
        load_sweep(p)
    assert e.value.file == str(p)
    assert e.value.key == key


def test_cli_rejects_a_bad_sweep_with_status_2_and_writes_nothing(tmp_path, capsys):
    p = write(tmp_path, 'base_scene = "base.toml"\n[[grid]]\nacceleratoin = [1]\n')
    out = tmp_path / "res"
    assert main(["sweep", str(p), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "grid[0].acceleratoin" in err and "did you mean acceleration" in err
    assert not out.exists()


# Runs of the sweeps below: one whose wall file is missing (it fails), one whose time step is beyond
# the contact's stability limit (its guard stops it: a result, not a failure).
BROKEN = """\
    [[runs]]
    name = "broken"
    "walls[0]" = { type = "surface", geo = "broken.geo" }
"""
UNSTABLE = """\
    [[runs]]
    name = "unstable"
    dt_fraction = 0.9
"""


def sweep_of(tmp_path, *accelerations, extra=""):
    runs = "".join(f"    [[runs]]\n    acceleration = {a}\n" for a in accelerations)
    return write(tmp_path, '    base_scene = "base.toml"\n' + runs + extra)


def test_finished_runs_are_skipped_and_a_failed_run_is_reported(tmp_path):
    p = sweep_of(tmp_path, 1, extra=BROKEN + "    [[runs]]\n    acceleration = 3\n")
    sw = load_sweep(p)
    out = tmp_path / "res"
    lines = []
    st = {s["label"]: s for s in run_sweep(sw, out, scheduler="synchronous", echo=lines.append)}
    assert st["acceleration=1"]["status"] == "done" and st["acceleration=3"]["status"] == "done"
    assert st["broken"]["status"] == "failed"
    assert "broken.geo" in st["broken"]["error"]          # the child's error names the file
    assert any(line.startswith("FAILED broken") for line in lines)
    run_dir = out / "runs" / "acceleration=3"
    result = json.loads((run_dir / "result.json").read_text())
    assert result["params"]["acceleration"] == 3.0 and result["cost"]["steps"] == 100
    assert (run_dir / "stats.csv").is_file() and (run_dir / "section_cut_00002.csv").is_file()
    assert not (run_dir / "particles_00000.vtu").exists()
    assert (out / "runs" / "broken" / "failed.json").is_file()
    assert not (out / "runs" / "broken" / "result.json").exists()
    stamp = (run_dir / "result.json").stat().st_mtime_ns

    # Rerun: the two finished runs are skipped, the failed one is tried again (and fails again).
    st2 = {s["label"]: s for s in run_sweep(load_sweep(p), out, scheduler="synchronous", echo=lines.append)}
    assert st2["acceleration=1"]["status"].startswith("skipped")
    assert st2["acceleration=3"]["status"].startswith("skipped")
    assert st2["broken"]["status"] == "failed"
    assert (run_dir / "result.json").stat().st_mtime_ns == stamp

    # A changed base scene makes the old results stale: they run again.
    (tmp_path / "base.toml").write_text(BASE.replace("coefficient = 1e-5", "coefficient = 2e-5"))
    st3 = {s["label"]: s for s in run_sweep(load_sweep(p), out, scheduler="synchronous", echo=lines.append)}
    assert st3["acceleration=3"]["status"] == "done"


def test_local_dask_cluster_runs_and_reports_a_failure(tmp_path):
    # Through the installed command, as a user runs it: the LocalCluster's worker processes are
    # spawned from the `tetwear` console script, which must not run the command again in them.
    pytest.importorskip("distributed")
    p = sweep_of(tmp_path, 2, extra=BROKEN + UNSTABLE)
    out = tmp_path / "res"
    env = dict(os.environ)
    env.pop("PYTHONPATH", None)
    r = subprocess.run([str(Path(sys.executable).parent / "tetwear"), "sweep", str(p), "--out", str(out),
                        "--workers", "2"], capture_output=True, text=True, env=env, timeout=600)
    assert r.returncode == 1, r.stdout + r.stderr          # 1: a run failed (the broken one)
    assert "1 run(s) done, 0 skipped, 1 stopped by a stability guard, 1 failed" in r.stdout
    assert "unstable: tetwear: error:" in r.stdout and "safe range" in r.stdout
    assert (out / "runs" / "acceleration=2" / "result.json").is_file()
    status = json.loads((out / "sweep_status.json").read_text())
    assert {s["label"]: s["status"] for s in status} == {"acceleration=2": "done", "broken": "failed",
                                                          "unstable": "stopped"}


def test_a_sweep_whose_runs_only_stop_at_their_guards_succeeds(tmp_path):
    # A knob beyond its safe range is what a sweep is there to find: such runs are results.
    p = sweep_of(tmp_path, 2, extra=UNSTABLE)
    out = tmp_path / "res"
    assert main(["sweep", str(p), "--out", str(out), "--scheduler", "synchronous"]) == 0
    status = json.loads((out / "sweep_status.json").read_text())
    assert {s["label"]: s["status"] for s in status} == {"acceleration=2": "done", "unstable": "stopped"}


SHIPPED_SWEEPS = sorted((Path(__file__).resolve().parents[2] / "meshes").rglob("*.sweep.toml"))


@pytest.mark.parametrize("sweep_file", SHIPPED_SWEEPS, ids=lambda p: p.name)
def test_every_shipped_sweep_file_validates_through_the_installed_command(sweep_file, tmp_path):
    # The sweep files the docs' tables come from: each validates with every run's scene (as
    # `tetwear sweep --dry-run` does before running anything) and lists its runs.
    tetwear = Path(__file__).resolve().parents[2] / ".venv" / "bin" / "tetwear"
    p = subprocess.run([str(tetwear), "sweep", str(sweep_file), "--out", str(tmp_path / "out"), "--dry-run"],
                       capture_output=True, text=True, timeout=120)
    assert p.returncode == 0, p.stdout + p.stderr
    assert ", to run)" in p.stdout and " runs of " in p.stdout.splitlines()[-1]
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").rglob("stats.csv"))
