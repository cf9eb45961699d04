"""`tetwear compare` on a tiny plate: both wall models run from the same geometry and write their
files with finite numbers; the derived walls and the errors for scenes compare cannot use."""
import csv
import json
import math

import numpy as np
import pytest

pytest.importorskip("tetwear._core")

from tetwear.experiments import knobs  # noqa: E402
from tetwear.cli import main  # noqa: E402
from tetwear.experiments.compare import prepare  # noqa: E402
from tetwear.errors import SceneError  # noqa: E402

# A 0.1 x 0.1 x 0.01 m plate meshed at 0.02 m (a few hundred tetrahedra), anchored underneath.
GEO = """SetFactory("OpenCASCADE");
Box(1) = {-0.05, -0.05, 0, 0.1, 0.1, 0.01};
MeshSize{ PointsOf{ Volume{1}; } } = 0.02;
bottom[] = Surface In BoundingBox{-1, -1, -1e-6, 1, 1, 1e-6};
Physical Volume("plate") = {1};
Physical Surface("anchor") = {bottom[]};
"""

# Four spheres pressed 0.1 mm into the plate's top while it slides under them at 0.2 m/s; heavy
# wear (K = 1e-2) so that some elements go within 0.02 s.
SCENE = """\
name = "tiny_compare"
[simulation]
end_time_s = 0.02
[contact]
collision_time_s = 1e-3
restitution = 0.3
[[particles]]
type = "lattice"
box_m = [[-0.02, -0.02, 0.0099], [0.02, 0.02, 0.03]]
radius_m = 0.01
density_kg_m3 = 2500.0
[[walls]]
type = "tet"
geo = "plate.geo"
motion = { law = "linear", speed_m_s = 0.2, direction = [1.0, 0.0, 0.0] }
[wear]
coefficient = 1e-2
[output]
interval_s = 0.005
[[output.sections]]
wall = 0
name = "mid"
point_m = [0.0, 0.01, 0.0]
normal = [0.0, 1.0, 0.0]
"""


@pytest.fixture
def scene(tmp_path):
    (tmp_path / "plate.geo").write_text(GEO)
    p = tmp_path / "tiny.toml"
    p.write_text(SCENE)
    return p


def test_compare_writes_both_runs_and_finite_results(scene, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", str(scene), "--out", str(out), "--solver", "exact"]) == 0
    text = capsys.readouterr().out
    assert "RMS depth difference" in text
    for f in ("removed_volume.csv", "removed_volume.png", "profile.csv", "profile.png", "compare.json",
              "tet/stats.csv", "surface/stats.csv", "tet/scene.toml", "surface/scene.toml"):
        assert (out / f).is_file(), f
    doc = json.loads((out / "compare.json").read_text())
    for m in ("tet", "surface"):
        d = doc["models"][m]
        assert d["knobs"]["wall_model"] == m
        for k in ("wall_s", "build_s", "step_s", "ms_per_step", "peak_rss_mb"):
            assert math.isfinite(d["cost"][k]) and d["cost"][k] > 0, (m, k)
        assert d["cost"]["steps"] == 1000
        assert d["removed_volume_m3"] > 0 and math.isfinite(d["max_depth_m"])
    # The surface wall is the boundary of the same tet mesh: identical initial profiles.
    p = doc["profile"]
    assert p["initial_rms_difference_m"] == 0.0
    assert math.isfinite(p["rms_depth_difference_m"]) and p["max_depth_difference_m"] >= p["rms_depth_difference_m"]
    assert doc["models"]["surface"]["knobs"]["solver"] == "exact"
    # The surface wall moves its vertices for all the debris (exact solver: to 1e-9), so its removed
    # volume is the debris of its run; the tet wall removes whole elements, at most its debris.
    s = doc["models"]["surface"]
    assert s["removed_volume_m3"] == pytest.approx(s["total_debris_m3"], rel=1e-6)
    t = doc["models"]["tet"]
    assert t["removed_volume_m3"] <= t["total_debris_m3"] * (1 + 1e-12)
    with open(out / "removed_volume.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 5 and float(rows[0]["time_s"]) == 0.0
    assert all(math.isfinite(float(v)) for r in rows for v in r.values())
    prof = np.loadtxt(out / "profile.csv", delimiter=",", skiprows=1)
    assert prof.shape == (400, 7) and np.isfinite(prof).all()


def test_the_derived_surface_wall_keeps_geometry_motion_and_interval(scene):
    import tomllib
    raw = tomllib.loads(scene.read_text())
    t = dict(raw["walls"][0], update_interval_steps=3, mode="collapse")
    s = knobs.convert_wall(t, "surface", "f.toml", "walls[0]")
    assert s["type"] == "surface" and s["geo"] == "plate.geo" and s["update_interval_steps"] == 3
    assert s["motion"] == t["motion"] and "mode" not in s
    back = knobs.convert_wall(s, "tet", "f.toml", "walls[0]")
    assert back["type"] == "tet" and back["geo"] == "plate.geo"
    st = knobs.convert_wall(t, "surface", "f.toml", "walls[0]", surface_structured="plate", segments=[4, 4])
    assert st["structured"] == "plate" and st["segments"] == [4, 4] and "geo" not in st


def test_structured_surface_needs_a_geo_for_the_tet_model(tmp_path):
    p = tmp_path / "s.toml"
    p.write_text(SCENE.replace('type = "tet"\ngeo = "plate.geo"', 'type = "surface"\nstructured = "plate"'))
    with pytest.raises(SceneError) as e:
        prepare(p, tmp_path / "out")
    assert e.value.key == "walls[0].structured" and "geo" in str(e.value)
    assert not (tmp_path / "out").exists()


def test_scene_without_a_section_on_the_wall_is_rejected_with_status_2(scene, tmp_path, capsys):
    bad = tmp_path / "nosec.toml"
    bad.write_text(SCENE.split("[[output.sections]]")[0])
    assert main(["compare", str(bad), "--out", str(tmp_path / "o")]) == 2
    assert "output.sections" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()
