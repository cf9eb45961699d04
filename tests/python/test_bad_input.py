"""Bad input that once ran away or went unnoticed now gets a clear answer, through the installed
`tetwear` command as a user would meet it:

- an element size that would make a mesh of billions of tetrahedra stops before gmsh starts, with
  the estimate, the memory it would need and the size that would fit (exit 2, nothing written);
- the limit is the user's to raise (TETWEAR_MAX_ELEMENTS);
- meshing that takes a while shows that it is still going;
- an output interval below the time step warns once, with the interval used.
"""
from __future__ import annotations

import io
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PLATE = ROOT / "python" / "tetwear" / "scenes" / "demo_plate.geo"
TETWEAR = str(Path(sys.executable).parent / "tetwear")


def tetwear(*args, env=None, cwd=None):
    e = dict(os.environ)
    e.pop("PYTHONPATH", None)
    e.update(env or {})
    return subprocess.run([TETWEAR, *map(str, args)], capture_output=True, text=True, env=e, cwd=cwd,
                          timeout=300)


def test_a_mesh_far_too_fine_stops_before_meshing_with_the_estimate(tmp_path):
    out = tmp_path / "plate.msh"
    r = tetwear("mesh", PLATE, "--size", "1e-5", "-o", out)
    assert r.returncode == 2, r.stderr
    msg = r.stderr.strip()
    assert msg.count("\n") == 0, msg                        # one line
    assert str(PLATE) in msg and "element size 1e-05 m" in msg
    # The sheet is 60 x 60 x 3 mm: 5 V / h^3 = 5 * 1.08e-5 / 1e-15 = 5.4e10 tetrahedra, 54 TB.
    assert "about 5.4e+10 tetrahedra" in msg and "5.4e+04 GB" in msg
    assert "TETWEAR_MAX_ELEMENTS" in msg
    assert not out.exists()


def test_a_scene_whose_wall_mesh_is_far_too_fine_writes_nothing(tmp_path):
    scene = (ROOT / "python" / "tetwear" / "scenes" / "demo.toml").read_text()
    scene = scene.replace('geo = "demo_plate.geo"', f'geo = "{PLATE}"\nelement_size_m = 1e-6')
    (tmp_path / "s.toml").write_text(scene)
    r = tetwear("run", tmp_path / "s.toml", "--out", tmp_path / "out", "--quiet")
    assert r.returncode == 2, r.stderr
    assert "walls[0].geo" in r.stderr and "tetrahedra" in r.stderr
    assert not (tmp_path / "out").exists()


def test_the_element_limit_is_the_users_to_set(tmp_path):
    # The demo sheet at its own 3 mm size: 5 * 1.08e-5 / 2.7e-8 = 2,000 estimated (it has ~1,100).
    low = tetwear("mesh", PLATE, env={"TETWEAR_MAX_ELEMENTS": "500"})
    assert low.returncode == 2 and "at most 500 tetrahedra" in low.stderr, low.stderr
    bad = tetwear("mesh", PLATE, env={"TETWEAR_MAX_ELEMENTS": "many"})
    assert bad.returncode == 2 and "TETWEAR_MAX_ELEMENTS" in bad.stderr, bad.stderr
    ok = tetwear("mesh", PLATE, env={"TETWEAR_MAX_ELEMENTS": "5000"})
    assert ok.returncode == 0, ok.stderr


def test_long_meshing_shows_that_it_is_going():
    from tetwear.model import meshing
    stream = io.StringIO()
    mesh = meshing.mesh_geo(PLATE, 0.0015, progress_stream=stream, progress_after_s=0.0)
    assert mesh.tets.shape[0] > 5000
    text = stream.getvalue()
    assert f"meshing {PLATE.name}, ~" in text and "tetrahedra expected" in text, text
    quiet = io.StringIO()
    meshing.mesh_geo(PLATE, None, progress_stream=quiet, progress_after_s=60.0)
    assert quiet.getvalue() == ""          # a mesh made in seconds says nothing


# The command-line tests' small valid scene (40 mm lattice on a plane, tc = 1e-3 s: dt = 2e-5 s).
from test_cli import GOOD  # noqa: E402


def test_an_output_interval_below_the_time_step_warns_once_with_the_interval_used(tmp_path):
    (tmp_path / "s.toml").write_text(GOOD.replace("interval_s = 0.001", "interval_s = 1e-12"))
    r = tetwear("run", tmp_path / "s.toml", "--out", tmp_path / "out", "--quiet")
    assert r.returncode == 0, r.stderr
    want = "output.interval_s = 1e-12 s is shorter than the time step 2e-05 s: outputs every step (every 2e-05 s)"
    assert r.stderr.count(want) == 1, r.stderr
    assert (tmp_path / "out" / "run.log").read_text().count(want) == 1
    c = tetwear("check", tmp_path / "s.toml")
    assert c.returncode == 0 and c.stdout.count(want) == 1, c.stdout


def test_a_misspelt_attribute_of_a_built_scene_names_what_there_is(tmp_path):
    from tetwear.model.scene import Scene
    (tmp_path / "s.toml").write_text(GOOD)
    model = Scene.from_toml(tmp_path / "s.toml").build()
    assert model.sim.time == 0.0 and model.step_count == 0      # forwarded to the engine
    with pytest.raises(AttributeError, match="has no attribute 'simulation': it has scene, sim"):
        model.simulation
