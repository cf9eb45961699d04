"""Scene format: validation errors name the file, the dotted key and what was expected; defaults,
paths, overrides and the resolved TOML; building a Simulation from a scene."""
import math
import textwrap

import numpy as np
import pytest

from tetwear.errors import InputError, SceneError
from tetwear.model.scene import Scene, lattice_positions
from tetwear.model.scene_schema import CONTACT, SCENE, reference_markdown


def minimal(**extra):
    d = {"simulation": {"end_time_s": 0.1},
         "particles": [{"type": "lattice", "box_m": [[0, 0, 0], [0.1, 0.1, 0.1]], "radius_m": 0.01,
                        "density_kg_m3": 1000.0}],
         "walls": [{"type": "plane", "normal": [0, 0, 1]}]}
    d.update(extra)
    return d


def error_of(d, source="s.toml"):
    with pytest.raises(SceneError) as e:
        Scene.from_dict(d, source=source)
    return e.value


def test_minimal_scene_fills_defaults():
    s = Scene.from_dict(minimal())
    assert s.simulation["gravity_m_s2"] == (0.0, 0.0, -9.81)
    assert s.contact["model"] == "linear"
    assert s.walls[0]["motion"]["law"] == "none"
    assert s.walls[0]["point_m"] == (0.0, 0.0, 0.0)
    assert s.wear is None
    # default dt = collision time / 50 (the engine's default)
    assert s.dt_s() == pytest.approx(1e-4 / 50, rel=1e-15)
    assert s.end_step() == round(0.1 / (1e-4 / 50))


def test_the_documented_default_time_step_is_the_engines():
    # One default (core/contact_params.h kDefaultDtFraction); the scene reference quotes it.
    from tetwear import _core
    assert _core.DEFAULT_DT_FRACTION == 1.0 / 50.0
    assert f"default 1/{1.0 / _core.DEFAULT_DT_FRACTION:g}" in reference_markdown()


def test_unknown_key_names_file_key_and_suggests():
    d = minimal()
    d["walls"].append({"type": "plane", "nomral": [0, 0, 1]})
    e = error_of(d)
    assert e.file == "s.toml" and e.key == "walls[1].nomral"
    assert str(e).startswith("s.toml: walls[1].nomral: expected one of the keys type, point_m, normal")
    assert "(got an unknown key)" in str(e) and "did you mean normal?" in str(e)
    assert error_of(minimal(simulations={})).key == "simulations"


def test_missing_required_field():
    e = error_of(minimal(simulation={}))
    assert str(e) == "s.toml: simulation.end_time_s: expected a number > 0 (got nothing: the key is required)"
    d = minimal()
    d["walls"][0] = {"type": "plane"}
    assert error_of(d).key == "walls[0].normal"
    d = minimal()
    d["walls"][0] = {"normal": [0, 0, 1]}
    e = error_of(d)
    assert e.key == "walls[0].type" and '"plane"' in e.expected and '"half_spaces"' in e.expected


def test_wrong_type():
    e = error_of(minimal(simulation={"end_time_s": "1"}))
    assert str(e) == "s.toml: simulation.end_time_s: expected a number > 0 (got '1')"
    assert error_of(minimal(simulation={"end_time_s": 1, "threads": 1.5})).key == "simulation.threads"
    assert error_of(minimal(simulation={"end_time_s": 1, "threads": True})).key == "simulation.threads"
    d = minimal()
    d["walls"][0]["normal"] = [0, 1]
    e = error_of(d)
    assert e.key == "walls[0].normal" and "a list of 3 numbers" in e.expected
    assert error_of(minimal(contact=[1])).key == "contact"
    assert error_of(minimal(walls={"type": "plane"})).key == "walls"


def test_out_of_range():
    e = error_of(minimal(contact={"restitution": 1.5}))
    assert str(e) == "s.toml: contact.restitution: expected a number > 0 and <= 1 (got 1.5)"
    assert error_of(minimal(simulation={"end_time_s": 1, "threads": 0})).key == "simulation.threads"
    assert error_of(minimal(simulation={"end_time_s": -1})).key == "simulation.end_time_s"
    assert error_of(minimal(simulation={"end_time_s": math.inf})).key == "simulation.end_time_s"
    d = minimal()
    d["walls"][0]["normal"] = [0, 0, 0]
    assert "not all zero" in error_of(d).expected
    e = error_of(minimal(contact={"model": "hertz"}))
    assert e.key == "contact.model" and 'did you mean "hertz_mindlin"?' in str(e)


def test_cross_field_rules():
    e = error_of(minimal(simulation={"end_time_s": 1, "dt_s": 1e-5, "dt_fraction": 0.02}))
    assert e.key == "simulation.dt_fraction" and "only one of dt_s, dt_fraction" in e.expected
    d = minimal()
    d["particles"] = [{"type": "box_insert", "box_m": [[0, 0, 0], [1, 1, 1]], "radius_min_m": 0.02,
                       "radius_max_m": 0.01, "density_kg_m3": 1.0}]
    assert error_of(d).key == "particles[0].radius_max_m"
    d["particles"][0]["box_m"] = [[0, 0, 0], [1, 0, 1]]
    e = error_of(d)
    assert e.key == "particles[0].box_m" and "x0 < x1" in e.expected
    d = minimal(output={"sections": [{"wall": 3, "point_m": [0, 0, 0], "normal": [1, 0, 0]}]})
    e = error_of(d)
    assert e.key == "output.sections[0].wall" and "below 1" in e.expected
    d = minimal()
    d["walls"][0]["motion"] = {"law": "sine", "amplitude_m": 0.01}
    assert error_of(d).key == "walls[0].motion.frequency_hz"
    d = minimal(deletion=[{"normal": [0, 0, -1]}])
    assert error_of(d).key == "deletion[0].offset_m"
    d = minimal()
    d["walls"] = [{"type": "half_spaces", "faces": [{"normal": [0, 0, 1], "point_m": [0, 0, 0], "offset_m": 1.0}]}]
    assert error_of(d).key == "walls[0].faces[0].offset_m"
    d = minimal()
    d["particles"][0]["spacing_m"] = 0.015   # < 2 r: spheres would overlap
    assert error_of(d).key == "particles[0].spacing_m"
    d = minimal()
    d["walls"] = [{"type": "mesh", "vertices": [[0, 0, 0], [1, 0, 0], [0, 1, 0]], "triangles": [[0, 1, 3]]}]
    assert error_of(d).key == "walls[0].triangles[0]"


def test_toml_file_errors(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text("[simulation\nend_time_s = 1\n")
    with pytest.raises(SceneError) as e:
        Scene.from_toml(bad)
    assert str(e.value).startswith(f"{bad}: (syntax): expected valid TOML (got ")
    with pytest.raises(InputError) as e:
        Scene.from_toml(tmp_path / "missing.toml")
    assert e.value.field == "file" and "no such file" in str(e.value)


SCENE_WITH_FILES = """
[simulation]
end_time_s = 0.01

[[particles]]
type = "list"
file = "data/spheres.csv"
density_kg_m3 = 1000.0

[[walls]]
type = "mesh"
file = "data/tri.stl"
"""

STL = """solid t
facet normal 0 0 1
 outer loop
  vertex 0 0 0
  vertex 1 0 0
  vertex 0 1 0
 endloop
endfacet
endsolid t
"""


def test_paths_are_relative_to_the_scene_file(tmp_path, monkeypatch):
    (tmp_path / "data").mkdir()
    (tmp_path / "data" / "spheres.csv").write_text("x,y,z,r\n0.1, 0.2, 0.3, 0.01\n# comment\n0.5 0.5 0.5 0.02\n")
    (tmp_path / "data" / "tri.stl").write_text(STL)
    (tmp_path / "scene.toml").write_text(SCENE_WITH_FILES)
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    s = Scene.from_toml("../scene.toml")
    assert s.walls[0]["file"] == (tmp_path / "data" / "tri.stl").resolve()
    from tetwear.model.scene import _list_spheres
    spheres, vel = _list_spheres(s.particles[0], s, 0)
    assert spheres.tolist() == [[0.1, 0.2, 0.3, 0.01], [0.5, 0.5, 0.5, 0.02]] and vel is None
    (tmp_path / "scene.toml").write_text(SCENE_WITH_FILES.replace("tri.stl", "nope.stl"))
    with pytest.raises(SceneError) as e:
        Scene.from_toml("../scene.toml")
    assert e.value.key == "walls[0].file" and "no such file" in str(e.value)


def test_bad_sphere_file_names_the_line(tmp_path):
    (tmp_path / "s.csv").write_text("0 0 0 0.1\n1 1 1\n")
    s = Scene.from_dict({"simulation": {"end_time_s": 1},
                         "particles": [{"type": "list", "file": "s.csv", "density_kg_m3": 1.0}]},
                        base_dir=tmp_path)
    from tetwear.model.scene import _list_spheres
    with pytest.raises(SceneError) as e:
        _list_spheres(s.particles[0], s, 0)
    assert e.value.key == "particles[0].file" and "line 2" in str(e.value)


def test_lattice_fills_box_without_overlap():
    s = {"box_m": ((0.0, 0.0, 0.0), (0.1, 0.05, 0.03)), "radius_m": 0.005, "spacing_m": 0.0105,
         "jitter_m": 0.00024, "max_particles": -1}
    pts = lattice_positions(s, seed=3)
    # floor((L - 2 (r + jitter)) / spacing) + 1 per axis: 9 x 4 x 2
    assert len(pts) == 9 * 4 * 2
    assert (pts - 0.005 >= 0).all() and (pts + 0.005 <= np.array([0.1, 0.05, 0.03])).all()
    d = np.linalg.norm(pts[:, None] - pts[None], axis=2) + np.eye(len(pts))
    # neighbours are `spacing` apart along some axis and each moves at most `jitter` along it
    assert d.min() >= 0.0105 - 2 * 0.00024 >= 0.01
    assert np.array_equal(pts, lattice_positions(s, seed=3))   # seeded: repeatable
    s["max_particles"] = 7
    assert len(lattice_positions(s, seed=3)) == 7


def test_overrides_and_fingerprint():
    base = Scene.from_dict(minimal(wear={"coefficient": 1e-6}))
    s = base.with_overrides({"wear.acceleration": 100.0, "walls[0].motion.law": "linear",
                             "walls[0].motion.speed_m_s": 0.1})
    assert s.wear["acceleration"] == 100.0 and s.walls[0]["motion"]["law"] == "linear"
    assert base.wear["acceleration"] == 1.0
    with pytest.raises(SceneError) as e:
        base.with_overrides({"walls[4].normal": [1, 0, 0]})
    assert e.value.key == "walls[4].normal"
    with pytest.raises(SceneError) as e:
        base.with_overrides({"wear.acceleration": -1.0})
    assert e.value.key == "wear.acceleration"
    # end time, threads and checkpoint cadence may change on resume; physics may not
    same = base.with_overrides({"simulation.end_time_s": 5.0, "simulation.threads": 2,
                                "output.checkpoint_every_steps": 10})
    assert same.fingerprint() == base.fingerprint()
    assert s.fingerprint() != base.fingerprint()


def test_resolved_toml_round_trips(tmp_path):
    d = minimal(wear={"coefficient": 1e-5}, domain={"periodic": {"y": [0.0, 0.4]}},
                deletion=[{"normal": [0, 0, -1], "offset_m": 0.0}],
                output={"sections": [{"wall": 0, "point_m": [0, 0, 0], "normal": [0, 1, 0], "name": "cut"}]})
    d["walls"].append({"type": "half_spaces", "name": "chute \"A\"",
                       "faces": [{"normal": [0, 0, 1], "offset_m": 0.1}, {"normal": [1, 0, 0], "point_m": [1, 0, 0]}],
                       "motion": {"law": "screen_jerk", "amplitude_m": 0.01, "frequency_hz": 3.0}})
    s = Scene.from_dict(d)
    p = tmp_path / "resolved.toml"
    p.write_text(s.resolved_toml())
    again = Scene.from_toml(p)
    assert again.data == s.data
    assert again.walls[1]["motion"]["return_phase_rad"] == 0.2 * math.pi


def test_reference_lists_every_field():
    text = reference_markdown()
    for f in SCENE.fields:
        assert f"`{f.name}`" in text or f"`[[{f.name}]]" in text, f.name
    for f in CONTACT.fields:
        assert f"| `{f.name}` |" in text
    for wall in ("plane", "half_spaces", "mesh"):
        assert f'[[walls]] type = "{wall}"' in text
    assert "`walls.motion`" in text and "| `angular_speed_rad_s` |" in text
    assert "`walls.placement`" in text and "| `rotation_angle_rad` |" in text
    assert "`[[walls]] type = \"half_spaces\".faces[]`" in text and "| `offset_m` |" in text


# --- with the extension ------------------------------------------------------------------------

@pytest.fixture
def core():
    return pytest.importorskip("tetwear._core")


def test_contact_defaults_match_the_engine(core):
    cp = core.ContactParams()
    for f in CONTACT.fields:
        if f.name == "model":
            assert cp.normal_model == getattr(core.NormalModel, f.default)
        elif f.name == "linear_scaling":
            assert cp.linear_scaling == getattr(core.LinearScaling, f.default)
        else:
            assert getattr(cp, f.name) == f.default, f.name


def test_build_places_particles_walls_and_motion(core):
    d = minimal(wear={"coefficient": 1e-6})
    d["particles"].append({"type": "list", "spheres": [[0.5, 0.5, 0.5, 0.02]], "density_kg_m3": 500.0,
                           "fixed": True})
    d["walls"].append({"type": "plane", "point_m": [0, 0, 1], "normal": [0, 0, -1],
                       "motion": {"law": "linear", "direction": [0, 0, 2], "speed_m_s": -0.5}})
    model = Scene.from_dict(d).build()
    p = model.sim.particles
    assert len(p.radius) == 125 + 1          # 5 x 5 x 5 lattice + the listed sphere
    assert p.fixed[-1] == 1 and p.fixed[0] == 0
    assert model.sim.dt == pytest.approx(1e-4 / 50, rel=1e-15)
    assert [w.kind for w in model.walls] == ["half_spaces", "half_spaces"]
    z0 = model.walls[1].surface()[0][:, 2].copy()
    model.sim.run_steps(50)
    z1 = model.walls[1].surface()[0][:, 2]
    # the lid moves along the normalised direction (0, 0, 1) at -0.5 m/s
    assert np.allclose(z1 - z0, -0.5 * model.sim.time, rtol=1e-9)


def test_mesh_wall_from_file_with_placement(core, tmp_path):
    if not hasattr(core, "MeshWall"):
        pytest.skip("the MeshWall binding (python/src/bind_mesh.cpp) is not in this build yet")
    (tmp_path / "tri.stl").write_text(STL)
    d = minimal()
    d["walls"].append({"type": "mesh", "file": "tri.stl", "placement": {"translate_m": [0, 0, 0.2],
                       "rotation_axis": [0, 0, 1], "rotation_angle_rad": math.pi / 2}})
    model = Scene.from_dict(d, base_dir=tmp_path).build()
    v, t = model.walls[1].surface()
    # placement: rotate 90 degrees about z, then lift by 0.2 m: (1, 0, 0) -> (0, 1, 0.2)
    assert np.allclose(sorted(map(tuple, v)), sorted([(0, 0, 0.2), (0, 1, 0.2), (-1, 0, 0.2)]), atol=1e-15)


def test_tilted_mesh_wall_keeps_its_rotation_in_its_pose(core):
    """A meshed wall's placement rotation lives in its pose, not its vertices, so that a face
    authored axis-aligned stays in an axis plane of the contact index (the screen bars' top
    faces). Contacts must be those of the same face with its vertices rotated by hand, to the
    rounding of the frame change (1e-15 m), and the world surface must be the placed one."""
    angle = math.radians(15.0)
    axis = [0.0, 1.0, 0.0]
    quad = np.array([[-0.2, -0.1, 0.012], [0.2, -0.1, 0.012], [0.2, 0.1, 0.012], [-0.2, 0.1, 0.012]])
    tris = [[0, 1, 2], [0, 2, 3]]
    from tetwear.model.walls.base import rotation_matrix
    R = rotation_matrix(axis, angle)
    T, C = np.array([0.0, 0.04, 0.5]), np.array([0.1, 0.0, 0.3])
    placed_quad = C + (quad - C) @ R.T + T
    d = minimal()
    d["walls"] = [{"type": "mesh", "vertices": quad.tolist(), "triangles": tris,
                   "placement": {"rotation_axis": axis, "rotation_angle_rad": angle, "translate_m": T.tolist(),
                                 "rotation_centre_m": C.tolist()}},
                  {"type": "mesh", "vertices": placed_quad.tolist(), "triangles": tris}]
    model = Scene.from_dict(d).build()
    framed, placed = model.walls
    # body frame: the file's orientation (top face in the plane z = const), shifted by R^T T
    vb = np.asarray(framed.mesh.vertices)
    assert np.ptp(vb[:, 2]) == 0.0
    np.testing.assert_allclose(np.asarray(framed.surface()[0]), placed_quad, atol=1e-15)
    n = R @ [0.0, 0.0, 1.0]
    for u, v, h in ((0.0, 0.0, 0.02), (0.13, -0.05, 0.024), (-0.19, 0.09, 0.01)):
        x = C + R @ (np.array([u, v, 0.012]) - C) + T + h * n
        a, b = framed.touches(tuple(x), 0.025), placed.touches(tuple(x), 0.025)
        assert len(a) == len(b) == 1
        assert a[0]["overlap"] == pytest.approx(b[0]["overlap"], abs=1e-15)
        np.testing.assert_allclose(a[0]["normal"], b[0]["normal"], atol=1e-15)
        np.testing.assert_allclose(a[0]["point"], b[0]["point"], atol=1e-15)


def test_hertz_time_step_is_the_engines_default(core):
    d = minimal(contact={"model": "hertz_mindlin", "youngs_modulus_pa": 1e8})
    s = Scene.from_dict(d)
    c = core
    sp = c.SimulationParams()
    sp.contact = s._contact_params()
    sim = c.Simulation(sp)
    assert s.collision_time_s() == sim.collision_time_for(0.01, 1000.0)
    assert s.with_overrides({"simulation.dt_fraction": 0.1}).dt_s() == pytest.approx(0.1 * s.collision_time_s())


def test_placement_ignored_by_a_builder_is_an_error(core, monkeypatch):
    from tetwear.model.walls import WALL_BUILDERS
    from tetwear.model.walls.base import WallType
    monkeypatch.setitem(WALL_BUILDERS, "fixed_plane",
                        WallType("fixed_plane", [], lambda t, ctx: ctx.core.HalfSpaceWall([((0, 0, 1), 0.0)])))
    d = minimal()
    d["walls"] = [{"type": "fixed_plane", "placement": {"translate_m": [0, 0, 1]}}]
    with pytest.raises(SceneError) as e:
        Scene.from_dict(d).build()
    assert e.value.key == "walls[0].placement"


def test_sphere_comes_to_rest_on_an_inline_mesh_floor(core):
    """A scene-built mesh wall carries a sphere: it settles at height r less the static overlap
    m g / k = g (tc / pi)^2 ~ 1e-7 m for tc = 1e-3 s (linear law, undamped frequency pi / tc)."""
    d = {"simulation": {"end_time_s": 0.3},
         "contact": {"collision_time_s": 1e-3, "restitution": 0.3},
         "particles": [{"type": "list", "spheres": [[0.01, 0.02, 0.03, 0.01]], "density_kg_m3": 1000.0}],
         "walls": [{"type": "mesh", "vertices": [[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]],
                    "triangles": [[0, 1, 2], [0, 2, 3]]}]}
    s = Scene.from_dict(d)
    model = s.build()
    model.sim.run_steps(s.end_step())
    z = model.sim.particles.position[0, 2]
    assert abs(z - 0.01) < 1e-6
    assert np.abs(model.sim.particles.velocity[0]).max() < 1e-3
