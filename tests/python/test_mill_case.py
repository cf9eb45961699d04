"""The pilot-mill case: the cylinder_fill source, the per-wall torque, one contact per sphere on the
liner across the periodic boundary, the charge-angle measurement on analytic charges, Morrell's
model's limits, and `tetwear study mill` through the installed command."""
import csv
import math
import subprocess
from pathlib import Path

import numpy as np
import pytest

from tetwear.errors import SceneError
from tetwear.experiments import mill_case as mc
from tetwear.model import cylinder_fill
from tetwear.model.scene import Scene, cylinder_fill_spheres

REPO = Path(__file__).resolve().parents[2]
MILL = REPO / "meshes" / "mill"
L = 0.1


def fill_scene(**fill):
    src = {"type": "cylinder_fill", "axis": "y", "radius_m": 0.3, "clear_radius_m": 0.27, "fill_fraction": 0.3,
           "radius_min_m": 0.010, "radius_max_m": 0.015, "density_kg_m3": 7800.0}
    src.update(fill)
    return {"simulation": {"end_time_s": 0.01, "dt_s": 1e-5}, "domain": {"periodic": {"y": [0.0, L]}},
            "particles": [src]}


# --- cylinder_fill -----------------------------------------------------------------------------------

@pytest.mark.parametrize("fill", [0.2, 0.3, 0.4])
def test_cylinder_fill_holds_the_charge_of_its_fill_fraction_without_overlaps(fill):
    scene = Scene.from_dict(fill_scene(fill_fraction=fill))
    s = scene.particles[0]
    sph = cylinder_fill_spheres(scene, s, 1)
    vol = 4 / 3 * np.pi * sph[:, 3] ** 3
    target = fill * 0.6 * np.pi * 0.3 ** 2 * L
    # The charge's solid volume is J (1 - porosity) pi R^2 L, at most one sphere over.
    assert target <= vol.sum() < target + 4 / 3 * np.pi * 0.015 ** 3
    assert sph[:, 3].min() >= 0.010 and sph[:, 3].max() <= 0.015
    # Whole spheres inside the clear radius, centres inside the period.
    assert np.all(np.hypot(sph[:, 0], sph[:, 2]) + sph[:, 3] <= 0.27 + 1e-12)
    assert np.all((sph[:, 1] >= 0) & (sph[:, 1] < L))
    # No two spheres overlap, periodic images across y = 0 / L included.
    d = sph[:, None, :3] - sph[None, :, :3]
    d[..., 1] -= L * np.round(d[..., 1] / L)
    dist = np.linalg.norm(d, axis=2) + np.eye(len(sph)) * 1e9
    assert np.all(dist >= sph[:, None, 3] + sph[None, :, 3])
    # The lowest sites: no unused site lies below a used one.
    sites = cylinder_fill.lattice_sites(s, 1, (0.0, L), (0, 0, -9.81))
    assert sites[len(sph) - 1, 2] <= sites[len(sph):, 2].min() + 1e-12
    np.testing.assert_array_equal(sph[:, :3], sites[: len(sph)])


def test_cylinder_fill_is_reproducible_and_follows_its_seed():
    scene = Scene.from_dict(fill_scene())
    a = cylinder_fill_spheres(scene, scene.particles[0], 1)
    b = cylinder_fill_spheres(scene, scene.particles[0], 1)
    c = cylinder_fill_spheres(scene, scene.particles[0], 2)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[:, 3], c[: len(a), 3])


@pytest.mark.parametrize("change, key, words", [
    ({"domain": {}}, "particles[0].axis", "periodic"),
    ({"simulation": {"end_time_s": 0.01, "dt_s": 1e-5, "gravity_m_s2": [0.0, -9.81, 0.0]}}, "particles[0].axis",
     "perpendicular"),
    ({"fill": {"fill_fraction": 0.95}}, "particles[0].fill_fraction", "lattice"),
    ({"fill": {"clear_radius_m": 0.31}}, "particles[0].clear_radius_m", "radius_m"),
    ({"fill": {"radius_max_m": 0.005}}, "particles[0].radius_max_m", "radius_min_m"),
    ({"fill": {"bed_porosity": 1.0}}, "particles[0].bed_porosity", "< 1"),
])
def test_cylinder_fill_bad_input_names_the_key(change, key, words):
    change = dict(change)
    d = fill_scene(**change.pop("fill", {}))
    d.update(change)
    with pytest.raises(SceneError) as e:
        Scene.from_dict(d, "mill.toml")
    assert e.value.field == key
    assert words in str(e.value)


# --- engine: wall torque, and one contact across the periodic boundary ---------------------------------

def test_wall_torque_is_the_moment_of_the_contact_forces_about_the_origin():
    # A spinning sphere on a floor: friction makes a tangential force at the contact point, which
    # lies below the centre; the torque on the wall about the origin is x_c x F_wall (exact up to
    # rounding: the engine sums x_i x F_i + tau_i, the same moment).
    c = pytest.importorskip("tetwear._core")
    cp = c.ContactParams()
    cp.collision_time_s = 1e-3
    cp.restitution = 0.5
    cp.sliding_friction = 0.4
    sp = c.SimulationParams()
    sp.contact = cp
    sp.dt_s = 2e-5
    sim = c.Simulation(sp)
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    sim.add_wall(c.MeshWall(v, np.array([[0, 1, 2], [0, 2, 3]])))
    r = 0.05
    sim.add_particle((0.3, 0.2, r - 0.001), r, 1000.0, (0.1, 0.0, 0.0))
    sim.particles.omega[0] = (3.0, -2.0, 0.5)
    for _ in range(20):
        sim.run_steps(5)
        x = np.asarray(sim.particles.position[0])
        f = np.asarray(sim.wall_force(0))
        assert np.hypot(f[0], f[1]) > 0.1 * abs(f[2])          # a real tangential force
        expected = np.cross([x[0], x[1], 0.0], f)
        np.testing.assert_allclose(sim.wall_torque(0), expected, rtol=1e-9, atol=1e-12 * np.abs(expected).max())


def test_spheres_on_the_liner_near_the_periodic_ends_touch_it_once():
    # The liner spans the periodic axis: its end faces lie inside the liner's own cross-section,
    # where no sphere goes, so a sphere at y = 0 or y = L (or within 1e-9 of it) touches the plate
    # face once, as in the middle. 8 spheres in the 8 gaps between lifters, 0.1 mm clear of the
    # plate face, move outwards at 0.5 m/s without gravity; 30 steps later (0.14 mm of travel,
    # shorter than a collision) every one is pressing on the plate: 8 contacts, each pushing its
    # sphere inwards along the facet normal (within 2 deg of radial: facets of 12 mm on a 0.3 m
    # radius tilt by up to 1.1 deg).
    pytest.importorskip("tetwear._core")
    ys = [0.0, 1e-9, 4e-4, 0.012, L / 2, L - 4e-4, L - 1e-9, 0.0999]
    spheres, vels = [], []
    r, R = 0.012, 0.3
    for k, y in enumerate(ys):
        th = math.radians(22.5 + 45 * k)
        rho = R - r - 1e-4
        spheres.append([rho * math.cos(th), y, rho * math.sin(th), r])
    d = {"simulation": {"end_time_s": 1e-4, "dt_fraction": 0.02, "gravity_m_s2": [0.0, 0.0, 0.0]},
         "contact": {"model": "hertz_mindlin", "youngs_modulus_pa": 1e9, "poisson_ratio": 0.3},
         "domain": {"periodic": {"y": [0.0, L]}},
         "particles": [{"type": "list", "spheres": spheres, "density_kg_m3": 7800.0}],
         "walls": [{"type": "tet", "geo": str(MILL / "mill_liner.geo")}]}
    m = Scene.from_dict(d).build()
    p0 = np.asarray(m.sim.particles.position)
    out = np.column_stack([p0[:, 0], np.zeros(len(ys)), p0[:, 2]])
    m.sim.particles.velocity[:] = 0.5 * out / np.linalg.norm(out, axis=1)[:, None]
    m.sim.run_steps(30)
    assert m.sim.stats().wall_contacts == len(ys)
    f = np.asarray(m.sim.particles.force)
    p = np.asarray(m.sim.particles.position)
    inward = -p[:, [0, 2]] / np.linalg.norm(p[:, [0, 2]], axis=1)[:, None]
    mag = np.linalg.norm(f, axis=1)
    assert np.all(mag > 0)
    assert np.all(np.einsum("ij,ij->i", f[:, [0, 2]], inward) / mag > math.cos(math.radians(2.0)))
    assert np.all(np.abs(f[:, 1]) < 0.04 * mag)


def test_the_liner_slice_s_end_faces_are_its_periodic_cut():
    # The scene finds the liner's faces at y = 0 and y = L (meshed alike, translates by the period)
    # and, in removal mode, joins them (TetWall.JoinedEndsAreNoSurface): they leave the contact
    # surface, and they are periodic cut faces, no side of the real wall (a channel of removed
    # elements from one end to the other is a tunnel, TetWall.ChannelAlongThePeriodIsATunnel).
    # periodic_ends = "cut" keeps them in the surface; collapse mode cannot join them.
    pytest.importorskip("tetwear._core")
    d = {"simulation": {"end_time_s": 1e-4},
         "contact": {"model": "hertz_mindlin", "youngs_modulus_pa": 1e9, "poisson_ratio": 0.3},
         "domain": {"periodic": {"y": [0.0, L]}},
         "particles": [{"type": "list", "spheres": [[0.0, L / 2, 0.0, 0.01]], "density_kg_m3": 7800.0}],
         "walls": [{"type": "tet", "geo": str(MILL / "mill_liner.geo")}]}

    def end_triangles(wall):
        verts, tris = (np.asarray(a) for a in wall.surface())
        y = verts[tris][:, :, 1]
        return int(np.sum(np.all(np.abs(y) < 1e-9, axis=1) | np.all(np.abs(y - L) < 1e-9, axis=1)))

    joined = Scene.from_dict(d).build().walls[0]
    d["walls"][0]["periodic_ends"] = "cut"
    cut = Scene.from_dict(d).build().walls[0]
    assert end_triangles(cut) > 100
    assert cut.periodic_cut_faces == end_triangles(cut) and not cut.periodic_ends_joined
    assert joined.periodic_ends_joined and end_triangles(joined) == 0
    assert joined.periodic_cut_faces == cut.periodic_cut_faces
    assert joined.verify(False) == ""
    d["walls"][0].update(periodic_ends="joined", mode="collapse")
    with pytest.raises(SceneError) as e:
        Scene.from_dict(d).build()
    assert "walls[0].periodic_ends" in str(e.value) and "collapse" in str(e.value)
    d["walls"][0].update(periodic_ends="auto")
    assert not Scene.from_dict(d).build().walls[0].periodic_ends_joined
    d["walls"][0].update(mode="remove", periodic_ends="joined",
                         motion={"axis": [0.0, 0.0, 1.0], "angular_speed_rad_s": 1.0})
    with pytest.raises(SceneError) as e:
        Scene.from_dict(d).build()
    assert "walls[0].motion.axis" in str(e.value)
    d["walls"][0].pop("motion")
    d.pop("domain")
    with pytest.raises(SceneError) as e:   # nothing to join without the periodic axis
        Scene.from_dict(d).build()
    assert "walls[0].periodic_ends" in str(e.value) and "along 0 axes" in str(e.value)
    d["walls"][0]["periodic_ends"] = "auto"
    assert Scene.from_dict(d).build().walls[0].periodic_cut_faces == 0


# --- the charge angles on analytic charges ------------------------------------------------------------

def synthetic_charge(toe, shoulder, notch=None, seed=0):
    """Points standing for spheres of radius 5 mm: a bed of solid fraction 0.6 between radii 0.18
    and 0.29 from the toe to the shoulder (counter-clockwise), a dilute spray (0.05) elsewhere in
    the same ring, and optionally a dilute notch (a lifter's place) inside the bed."""
    rng = np.random.default_rng(seed)
    rr = 0.005
    vol = 4 / 3 * np.pi * rr ** 3
    r_in, r_out = 0.18, 0.29
    ring_area = np.pi * (r_out ** 2 - r_in ** 2)
    n_ring = int(0.6 * ring_area * L / vol)      # enough for the bed's density everywhere
    th = rng.uniform(0, 360, n_ring)
    rho = np.sqrt(rng.uniform(r_in ** 2, r_out ** 2, n_ring))
    in_bed = ((th - toe) % 360) <= ((shoulder - toe) % 360)
    if notch is not None:
        in_bed &= ~(((th - notch[0]) % 360) < notch[1])
    keep = in_bed | (rng.uniform(0, 1, n_ring) < 0.05 / 0.6)
    th, rho = np.radians(th[keep]), rho[keep]
    return rho * np.cos(th), rho * np.sin(th), np.full(th.size, rr)


@pytest.mark.parametrize("toe, shoulder", [(230.0, 50.0), (200.0, 20.0), (247.0, 343.0)])
def test_charge_angles_recover_the_edges_of_an_analytic_charge(toe, shoulder):
    # Interpolating the solid fraction between sector centres places a step edge within 0.1 of a
    # sector (0.5 deg for 5 deg sectors); counting noise (about 300 points a sector) adds less than
    # 0.3 deg: 1 deg is the tolerance.
    u, v, r = synthetic_charge(toe, shoulder)
    a = mc.charge_angles(u, v, r, 0.3, L, band_m=0.06, sector_deg=5.0, threshold=0.3)
    assert abs((a.toe_deg - toe + 180) % 360 - 180) < 1.0
    assert abs((a.shoulder_deg - shoulder + 180) % 360 - 180) < 1.0


def test_a_lifter_sized_gap_in_the_bed_does_not_cut_the_charge():
    u, v, r = synthetic_charge(230.0, 50.0, notch=(300.0, 10.0))
    a = mc.charge_angles(u, v, r, 0.3, L, max_gap_deg=15.0)
    assert abs(a.toe_deg - 230.0) < 1.0 and abs((a.shoulder_deg - 50.0 + 180) % 360 - 180) < 1.0
    # Without closing gaps the longest run is the part after the notch.
    b = mc.charge_angles(u, v, r, 0.3, L, max_gap_deg=0.0)
    assert abs(b.toe_deg - 310.0) < 1.0


def test_mean_angles_average_on_the_circle():
    mean, sd = mc.mean_angles([mc.Angles(230.0, 359.0), mc.Angles(232.0, 1.0)])
    assert mean.toe_deg == pytest.approx(231.0)
    assert (mean.shoulder_deg + 180) % 360 - 180 == pytest.approx(0.0, abs=1e-9)
    assert sd.shoulder_deg == pytest.approx(1.0)


def test_no_charge_edge_when_nothing_or_everything_is_dense():
    assert mc.angles_from_fractions(np.zeros(72), 0.3) is None
    assert mc.angles_from_fractions(np.full(72, 0.6), 0.3) is None


# --- Morrell's model ---------------------------------------------------------------------------------

def test_morrell_charge_centrifuges_at_its_critical_fraction():
    # At phi >= phi_c = 0.35 (3.364 - J) Morrell's toe and shoulder both reach the top of the mill's
    # side (pi / 2): the charge has centrifuged.
    for j in (0.2, 0.3, 0.4):
        a = mc.morrell_angles(j, 0.35 * (3.364 - j))
        assert a.toe_deg == pytest.approx(90.0) and a.shoulder_deg == pytest.approx(90.0)


def test_morrell_toe_and_shoulder_move_with_the_rotation_as_speed_rises():
    lo, hi = mc.morrell_angles(0.3, 0.65), mc.morrell_angles(0.3, 0.85)
    assert hi.shoulder_deg > lo.shoulder_deg           # lifted higher
    assert 180 < hi.toe_deg <= lo.toe_deg < 270         # toe unchanged or earlier


def test_morrell_power_grows_with_speed_and_length():
    p = [mc.morrell_net_power_w(0.3, L, 0.3, phi, 4680.0) for phi in (0.65, 0.75, 0.85)]
    assert p[0] < p[1] < p[2]
    assert mc.morrell_net_power_w(0.3, 2 * L, 0.3, 0.75, 4680.0) == pytest.approx(2 * p[1])


def test_critical_speed_is_42_3_over_root_d_rpm():
    assert mc.critical_speed_rad_s(0.3) * 60 / (2 * math.pi) == pytest.approx(42.3 / math.sqrt(0.6), rel=1e-3)


# --- the study through the installed command ------------------------------------------------------------

TETWEAR = REPO / ".venv" / "bin" / "tetwear"


def test_study_mill_smoke_through_the_cli(tmp_path):
    # A fifth of a revolution: long enough for the bed to settle onto the liner (so the angles are
    # measured) and to exercise every output; far too short to validate anything.
    out = tmp_path / "mill"
    p = subprocess.run([str(TETWEAR), "study", "mill", "--out", str(out), "--speeds", "0.75", "--fills", "0.3",
                        "--revolutions", "0.2", "--startup", "0.15", "--quiet"],
                       capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    rows = list(csv.DictReader((out / "mill_charge.csv").open()))
    assert len(rows) == 1
    row = rows[0]
    for key in ("toe_deg", "shoulder_deg", "power_w", "gravity_power_w", "morrell_power_w", "ms_per_step"):
        assert math.isfinite(float(row[key])), key
    assert float(row["power_w"]) > 0 and int(row["particles"]) > 500
    assert (out / "charge.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "Morrell" in p.stdout


@pytest.mark.parametrize("args, key", [(["--speeds", "1.2"], "--speeds"), (["--fills", "0"], "--fills"),
                                       (["--revolutions", "1", "--startup", "1"], "--startup")])
def test_study_mill_bad_options_exit_2_and_write_nothing(tmp_path, args, key):
    out = tmp_path / "mill"
    p = subprocess.run([str(TETWEAR), "study", "mill", "--out", str(out), *args], capture_output=True, text=True,
                       timeout=120)
    assert p.returncode == 2 and key in p.stderr
    assert not out.exists()


def test_bench_mill_json_names_its_figures_with_units():
    p = subprocess.run([str(TETWEAR), "bench", "mill", "--warmup-revolutions", "0", "--steps", "20", "--repeats", "1",
                        "--json"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    import json
    fig = json.loads(p.stdout)
    for key in ("ms_per_step", "cpu_ms_per_step", "steps_per_rev", "cpu_s_per_rev", "particle_steps_per_s_cpu",
                "peak_rss_mb"):
        assert fig[key] > 0, key
    # 2 pi / (omega dt): omega = 0.75 sqrt(g / 0.3), dt = 1/50 of the Hertz collision time.
    assert fig["steps_per_rev"] == pytest.approx(2 * math.pi / (0.75 * math.sqrt(9.81 / 0.3)) / fig["dt_s"])
