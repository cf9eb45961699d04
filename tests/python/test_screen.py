"""The vibrating-screen case (meshes/screen/, thesis chapter 6, docs/validation.md): the two scene
files validate and describe the same screen, the bars and the chute stand where the thesis driver
puts them, the vibration follows the thesis's formula, short runs of both wall models work and draw
their pictures, and the wear-coefficient study's normalisation holds in its linear regime."""
import math
from pathlib import Path

import numpy as np
import pytest

c = pytest.importorskip("tetwear._core")

from tetwear.post import plots
from tetwear.experiments import screen_case as sc  # noqa: E402
from tetwear.cli import main  # noqa: E402
from tetwear.run.runner import Run  # noqa: E402
from tetwear.model.scene import Scene  # noqa: E402

S15, C15 = math.sin(math.radians(15)), math.cos(math.radians(15))
BAR_NORMAL = np.array([S15, 0.0, C15])     # the bars' up direction after the 15 deg tilt
BAR_AXIS = np.array([C15, 0.0, -S15])      # back end -> tip, downhill


def bar_y(i):
    return (i + 0.5) * 0.08               # the thesis: bar i centred at y = (i + 0.5) 80 mm


def design_offset(t, a=0.01, f=3.0, s=0.2 * math.pi):
    """Thesis drive (docs/validation.md): m = 2 pi f t mod (pi + s); A (1 - cos m) for m < pi, else A (2 - 2 (m - pi) / s)."""
    m = math.fmod(2 * math.pi * f * t, math.pi + s)
    return a * (1 - math.cos(m)) if m < math.pi else a * (2 - 2 * (m - math.pi) / s)


def on_bar(i, xb, r, gap=0.0, yb=0.0):
    """[x, y, z, r] of a sphere touching the top of bar i (gap < 0: overlapping) at x_bar = xb."""
    h = 0.012 + r + gap
    return [xb * C15 + h * S15, bar_y(i) + yb, 0.5 - xb * S15 + h * C15, r]


@pytest.fixture(scope="module")
def surface_model():
    return sc.load_scene("surface").build()


def test_both_scene_files_validate_and_differ_only_in_the_bars():
    a, b = sc.load_scene("surface"), sc.load_scene("tet")
    assert [w["type"] for w in a.walls] == ["surface"] * 5 + ["half_spaces"]
    assert [w["type"] for w in b.walls] == ["tet"] * 5 + ["half_spaces"]
    assert a.walls[0]["segments"] == [180, 5, 3] and a.walls[0]["solver"] == "thesis"
    for key in ("simulation", "contact", "domain", "particles", "deletion", "wear", "output"):
        assert a.data[key] == b.data[key], key
    shared = ("name", "motion", "placement", "output")
    for wa, wb in zip(a.walls, b.walls):
        assert {k: wa[k] for k in shared} == {k: wb[k] for k in shared}
    # The thesis scene's facts (docs/validation.md) the scene must carry.
    sim, ct = a.simulation, a.contact
    assert sim["dt_s"] == 1e-5 and tuple(sim["gravity_m_s2"]) == (0.0, 0.0, -9.81)
    assert ct["collision_time_s"] == pytest.approx(20 * sim["dt_s"]) and ct["restitution"] == 0.1
    # the stiffness is set for the mean radius (thesis: getMassFromRadius(0.025)), density 1
    assert ct["reference_mass_kg"] == pytest.approx(4 / 3 * math.pi * 0.025 ** 3, rel=1e-12)
    assert (ct["sliding_friction"], ct["rolling_friction"], ct["torsion_friction"]) == (0.25, 0.4, 0.1)
    for k in ("tangential", "rolling", "torsion"):
        assert ct[f"{k}_stiffness_ratio"] == pytest.approx(2 / 7) and ct[f"{k}_damping_ratio"] == pytest.approx(2 / 7)
    assert tuple(a.domain["periodic"]["y"]) == (0.0, 0.4)
    assert a.wear["coefficient"] == 1e-6 and a.wear["hardness_pa"] == 1.0
    d = a.deletion[0]
    assert tuple(d["normal"]) == (0.0, 0.0, -1.0) and d["offset_m"] == 0.0
    src = a.particles[0]
    assert (src["radius_min_m"], src["radius_max_m"], src["density_kg_m3"]) == (0.02, 0.03, 1.0)
    # the thesis's CubeInsertionBoundary: its box bounds centres; maxFailed = 1
    lo, hi = np.asarray(src["box_m"][0]), np.asarray(src["box_m"][1])
    z_min = 0.5 + 0.074 * C15 + 0.75 * S15                     # chute point z + L sin 15 (thesis)
    assert src["centres_in_box"] and src["max_failed"] == 1 and src["attempts_per_step"] is None
    np.testing.assert_allclose(lo, [-0.75, 0.03, z_min], atol=1e-12)
    np.testing.assert_allclose(hi, [-0.375, 0.37, 1.0], atol=1e-12)


def test_bars_stand_tilted_at_their_rest_positions(surface_model):
    for i in range(5):
        v, _ = surface_model.walls[i].surface()
        rel = np.asarray(v) - [0.0, bar_y(i), 0.5]
        xb, yb, zb = rel @ BAR_AXIS, rel[:, 1], rel @ BAR_NORMAL   # back to the bar frame by hand
        assert xb.min() == pytest.approx(0.0, abs=1e-12) and xb.max() == pytest.approx(0.75, abs=1e-12)
        assert zb.min() == pytest.approx(0.0, abs=1e-12) and zb.max() == pytest.approx(0.012, abs=1e-12)
        half = 0.5 * (0.04 - 0.02 * xb / 0.75)                   # taper 40 -> 20 mm
        assert np.all(np.abs(yb) <= half + 1e-12)
        # the top corners of the back end and of the tip, where the thesis puts them
        for x_corner, w in ((0.0, 0.04), (0.75, 0.02)):
            for side in (-1, 1):
                want = np.array([x_corner * C15 + 0.012 * S15, bar_y(i) + side * w / 2,
                                 0.5 - x_corner * S15 + 0.012 * C15])
                assert np.min(np.linalg.norm(np.asarray(v) - want, axis=1)) < 1e-12
    # the tip end is 0.75 sin 15 = 0.194 m lower than the back end: a 15 deg tilt downhill in +x
    v, _ = surface_model.walls[2].surface()
    top = np.asarray(v)[np.abs((np.asarray(v) - [0, bar_y(2), 0.5]) @ BAR_NORMAL - 0.012) < 1e-12]
    slope = np.polyfit(top[:, 0], top[:, 2], 1)[0]
    assert math.degrees(math.atan(-slope)) == pytest.approx(15.0, abs=1e-9)


def test_chute_faces_are_where_the_thesis_driver_puts_them(surface_model):
    chute = surface_model.walls[5]
    p = np.array([0.074 * S15, 0.0, 0.5 + 0.074 * C15])   # rest + (0.05 + 2 x 0.012) along the bar normal
    np.testing.assert_allclose(p, [0.01915, 0.0, 0.57148], atol=5e-6)   # the thesis driver's numbers, rounded
    r, overlap = 0.025, 1e-4
    # top face: a sphere 0.3 m up the chute (chute frame x' = -0.3) pressed onto it
    on_top = p - 0.3 * BAR_AXIS + [0, 0.1, 0] + (r - overlap) * BAR_NORMAL
    t = chute.touches(tuple(on_top), r)
    assert len(t) == 1 and t[0]["overlap"] == pytest.approx(overlap, rel=1e-9)
    np.testing.assert_allclose(t[0]["normal"], BAR_NORMAL, atol=1e-12)
    # end face: a sphere just past the end, 0.2 m below the top face
    past_end = p - 0.2 * BAR_NORMAL + [0, 0.3, 0] + (r - overlap) * BAR_AXIS
    t = chute.touches(tuple(past_end), r)
    assert len(t) == 1 and t[0]["overlap"] == pytest.approx(overlap, rel=1e-9)
    np.testing.assert_allclose(t[0]["normal"], BAR_AXIS, atol=1e-12)
    # the chute's top face is parallel to the bars, 0.074 - 0.012 = 0.062 m above their top faces,
    # and its end face lies over the bars' back ends
    assert (p - [0, 0, 0.5]) @ BAR_NORMAL - 0.012 == pytest.approx(0.062, abs=1e-12)
    assert (p - [0, 0, 0.5]) @ BAR_AXIS == pytest.approx(0.0, abs=1e-12)
    over_bar = p + 0.021 * BAR_AXIS - 0.03 * BAR_NORMAL   # 1 mm clear of the end face
    assert chute.touches(tuple(over_bar), 0.02) == []


@pytest.mark.parametrize("t", [0.0, 0.013, 0.05, 1 / 6 - 1e-4, 1 / 6 + 0.004, 0.19, 0.2, 0.2 + 0.07, 1.234])
def test_bars_and_chute_vibrate_with_designs_offset(surface_model, t):
    bar, chute = surface_model.walls[1], surface_model.walls[5]
    bar.set_time(0.0)
    v0 = np.asarray(bar.surface()[0])
    bar.set_time(t)
    shift = np.asarray(bar.surface()[0]) - v0
    np.testing.assert_allclose(shift, np.tile([design_offset(t), 0.0, 0.0], (len(v0), 1)), atol=1e-14)
    # the chute moves with the bars: a sphere carried along touches its end face the same way
    p = np.array([0.074 * S15, 0.0, 0.5 + 0.074 * C15]) + [design_offset(t), 0.0, 0.0]
    chute.set_time(t)
    tt = chute.touches(tuple(p - 0.1 * BAR_NORMAL + 0.0249 * BAR_AXIS), 0.025)
    assert len(tt) == 1 and tt[0]["overlap"] == pytest.approx(1e-4, rel=1e-7)
    bar.set_time(0.0)
    chute.set_time(0.0)


def test_vibration_period_is_a_fifth_of_a_second():
    # (pi + 0.2 pi) / (2 pi 3 Hz) = 0.2 s: snapshots and outputs at multiples of it find the bars at rest
    assert sc.vibration_period_s(sc.load_scene("surface")) == pytest.approx(0.2, rel=1e-15)
    assert design_offset(0.2) == pytest.approx(0.0, abs=1e-15)


def few_spheres():
    """Four spheres resting on the tops of bars 1, 2 and 3 (one on bar 2 over its section at x_bar =
    0.1 m), pressed in by about their weight's overlap m g / k = 6.4e-4 N / 8.1e3 N/m = 8e-8 m."""
    return [on_bar(2, 0.1, 0.025, -1e-7, 0.004), on_bar(2, 0.2, 0.022, -1e-7), on_bar(1, 0.3, 0.02, -1e-7),
            on_bar(3, 0.5, 0.03, -1e-7)]


@pytest.mark.parametrize("model", ["surface", "tet"])
def test_short_run_of_each_wall_model_wears_the_bars_and_draws_pictures(model, tmp_path):
    # 400 steps, four spheres on the vibrating bars (which accelerate at A (2 pi f)^2 = 0.36 g > the
    # friction's 0.25 g at t = 0, so the spheres slide), wear accelerated 300 times.
    scene = sc.load_scene(model, {"particles": [{"type": "list", "spheres": few_spheres(), "density_kg_m3": 1.0}],
                                  "simulation.end_time_s": 0.004, "output.interval_s": 0.001,
                                  "wear.acceleration": 300.0})
    Run(scene, tmp_path, quiet=True).run()
    stats = plots.read_stats(tmp_path / "stats.csv")
    assert len(stats["time_s"]) == 5 and stats["time_s"][-1] == pytest.approx(0.004)
    assert np.all(stats["particles"] == 4)                       # nothing lost or blown away
    debris = stats["total_debris_m3"][-1]
    assert debris > 0
    removed = sum(stats[f"wall{i}_removed_volume_m3"][-1] for i in range(5))
    if model == "surface":
        # the thesis solver moves the vertices every step; the volume it removed misses the debris
        # handed to it by at most its summed |swept - target| (reported, not hidden)
        pending = sum(stats[f"wall{i}_debris_pending_m3"][-1] for i in range(5))
        error = sum(stats[f"wall{i}_volume_abs_error_m3"][-1] for i in range(5))
        assert abs(removed + pending - debris) <= error + 1e-12 * debris
    else:
        # nothing lost: removed + held + lost + unwearable = total debris, to rounding
        held = sum(stats[f"wall{i}_{k}"][-1] for i in range(5)
                   for k in ("held_debris_m3", "lost_debris_m3", "unwearable_debris_m3", "fragment_debris_m3"))
        assert removed + held == pytest.approx(debris, rel=1e-12)
    for name in ("worn_profile_bar2.png", "removed_volume.png"):
        assert (tmp_path / name).stat().st_size > 10_000
    log = (tmp_path / "run.log").read_text()
    assert "picture worn_profile_bar2.png" in log and "picture removed_volume.png" in log
    assert len(plots.section_files(tmp_path, "bar2")) == 5


def test_profile_depth_of_a_lowered_square_section():
    # An open U profile (sides and top of a 40 x 12 mm bar); the worn one has its top 0.5 mm lower.
    square = np.array([[-0.02, 0.0], [-0.02, 0.012], [0.02, 0.012], [0.02, 0.0]])
    seg0 = np.stack([square[:-1], square[1:]], axis=1)[[2, 0, 1]]      # shuffled order
    lines = plots._chain(seg0, 1e-9)
    assert len(lines) == 1 and len(lines[0]) == 4
    worn = np.array([[x, 0.0115] for x in np.linspace(-0.015, 0.015, 7)])
    s, d, _ = plots.profile_depth(lines, worn)
    np.testing.assert_allclose(d, 0.0005, rtol=1e-12)
    # arc position along a side then the top, from whichever open end the chain starts
    along = 0.012 + 0.02 + worn[:, 0]
    if s[0] > s[-1]:
        along = 0.064 - along
    np.testing.assert_allclose(s, along, rtol=1e-12)


def test_section_axes_run_across_and_up_a_bar():
    u, v = plots.section_axes(BAR_AXIS)
    np.testing.assert_allclose(u, [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(v, BAR_NORMAL, atol=1e-15)


def test_debris_divided_by_aK_is_one_curve_while_wear_is_small(tmp_path):
    # Archard debris per step is a K W L / H: with a K so small that the geometry hardly changes,
    # runs from the same particles differ only by that factor. Debris moves the surface by ~1e-12 m
    # against overlaps of ~1e-7 m, so forces, and debris / (a K), agree to ~1e-5 (1e-4 asserted).
    # The removed volume is the thesis solver's: at ~1e-17 m^3 per update, 0.5 m from the origin,
    # it stops at its rescaling limit every update (the rounding regime of `tetwear study
    # convergence`) and misses the debris by its reported summed error.
    from tetwear.experiments.studies import wear_coefficient as wc
    snap = sc.Snapshot(0.2, np.asarray(few_spheres())[:, :3], np.zeros((4, 3)), np.zeros((4, 3)),
                       np.asarray(few_spheres())[:, 3], 1.0)
    snap.save(tmp_path / "loaded_screen.npz")
    study = wc.run(tmp_path, models=("surface",), coefficients=(1e-6, 4e-6), accelerations=(1.0, 2.0),
                   duration_s=0.002, load_time_s=0.2, sample_s=0.0005, bin_steps=50, log=lambda *a: None)
    assert study.load_wall_s == 0.0                     # the snapshot in --out was reused
    base = study.runs[0]
    assert base.final["debris_m3"] > 0
    for r in study.runs:
        aK = r.acceleration * r.coefficient
        assert r.final["debris_m3"] / aK == pytest.approx(base.final["debris_m3"] / (base.acceleration * base.coefficient),
                                                          rel=1e-4)
        f = r.final
        assert abs(f["removed_volume_m3"] + f["pending_debris_m3"] - f["debris_m3"]) <= \
            f["volume_abs_error_m3"] + 1e-12 * f["debris_m3"]
        assert len(r.failure_bins) == 4                 # 200 steps in bins of 50
        assert sum(r.failure_bins) == f["solver_failures"]
        assert f["turned_over_triangles"] == 0          # ~1e-12 m moves fold nothing
    assert "turned" in study.summary() and "folded" not in study.summary()
    for name in ("wear_coefficient.csv", "failures.csv", "wear_coefficient.png", "normalised.png", "failures.png"):
        assert (tmp_path / name).stat().st_size > 0
    rows = (tmp_path / "wear_coefficient.csv").read_text().splitlines()
    assert rows[0].split(",") == wc.COLUMNS and len(rows) == 1 + 4 * 5


def test_agreement_study_books_the_tet_walls_held_debris_within_its_resolution(tmp_path):
    from tetwear.experiments.studies import screen_agreement as sa
    snap = sc.Snapshot(0.2, np.asarray(few_spheres())[:, :3], np.zeros((4, 3)), np.zeros((4, 3)),
                       np.asarray(few_spheres())[:, 3], 1.0)
    snap.save(tmp_path / "loaded_screen.npz")
    res = sa.run(tmp_path, flow_time_s=0.001, wear_time_s=0.002, load_time_s=0.2, coefficient=1e-6,
                 acceleration=300.0, sample_s=0.0005, log=lambda *a: None)
    assert set(res["flow"]) == {"surface", "surface_replica", "tet"}
    assert all(v["discharged"] == 0 for v in res["flow"].values())      # nothing falls in 1 ms
    tet, surf = res["wear"]["tet"], res["wear"]["surface"]
    assert tet["debris_m3"] > 0 and surf["debris_m3"] > 0
    # removal mode: debris either removed whole elements or is held by the elements that got it,
    # and what is held is less than those elements' volume
    assert tet["removed_volume_m3"] + tet["held_debris_m3"] == pytest.approx(tet["debris_m3"], rel=1e-12)
    assert 0 < tet["held_debris_m3"] < tet["resolution_bound_m3"]
    assert (tmp_path / "agreement.png").stat().st_size > 0
    assert "tet - surface" in sa.summary(res)


def test_shipped_snapshot_is_the_steady_screen_and_starts_both_models():
    snap = sc.shipped_snapshot()
    period = sc.vibration_period_s(sc.load_scene("surface"))
    assert snap.time_s / period == pytest.approx(round(snap.time_s / period), abs=1e-9)
    assert 1000 < len(snap.radius) < 2000 and np.all((snap.radius >= 0.02) & (snap.radius <= 0.03))
    assert 300 < sc.on_screen_mask(snap.position).sum() < 600          # the bars are loaded
    assert np.all(snap.position[:, 2] > 0) and np.all(np.isfinite(snap.velocity))
    m = sc.start_from(sc.load_scene("surface", {"wear.enabled": False}), snap)
    assert len(m.sim.particles.radius) == len(snap.radius)
    np.testing.assert_array_equal(np.asarray(m.sim.particles.omega), snap.omega)
    m.run_steps(20)
    assert sc.flow_measures(m)["wall_contacts"] > 50


def test_snapshot_time_must_be_whole_vibration_periods():
    snap = sc.Snapshot(0.1, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), 1.0)
    with pytest.raises(ValueError, match="whole number of vibration periods"):
        sc.start_from(sc.load_scene("surface"), snap)


def test_bench_configurations_are_valid_scenes():
    from tetwear.experiments.bench import screen as bs
    labels = [cfg["label"] for cfg in bs.configurations(["surface", "tet"])]
    assert labels == ["surface_wear_off", "surface_wear_on", "tet_wear_off", "tet_wear_on",
                      "surface90_wear_on", "surface360_wear_on", "surface_exact_wear_on"]
    for cfg in bs.configurations(["surface"]):
        scene = sc.load_scene(cfg["model"], bs.overrides(cfg))
        assert scene.walls[0]["segments"][0] == cfg["segments_along"] and (scene.wear is not None) == cfg["wear"]
        assert all(w["solver"] == cfg.get("solver", "thesis") for w in scene.walls[:5])


def test_bench_window_is_the_mean_of_its_blocks_each_at_its_fastest_round():
    # The blocks are successive phases of the vibration: their times add up; the rounds replay the
    # same steps, so only the fastest of each block counts. (wall s, CPU s) per block, steps 100.
    from tetwear.experiments.bench import screen as bs
    rounds = [[(0.010, 0.009), (0.030, 0.020), (0.020, 0.018)],
              [(0.012, 0.008), (0.025, 0.026), (0.021, 0.017)]]
    wall, cpu = bs.window_ms_per_step(rounds, 100)
    assert wall == pytest.approx(1e3 * (0.010 + 0.025 + 0.020) / 300)
    assert cpu == pytest.approx(1e3 * (0.008 + 0.020 + 0.017) / 300)
    assert bs.window_ms_per_step(rounds[:1], 100)[1] == pytest.approx(1e3 * 0.047 / 300)


def test_bench_update_intervals_are_the_surface_walls():
    from tetwear.experiments.bench import screen as bs
    cfgs = {cfg["label"]: cfg for cfg in bs.configurations(["surface"], [1, 5])}
    assert "surface_every5_wear_on" in cfgs and "surface_every1_wear_on" not in cfgs
    assert cfgs["surface_exact_every5_wear_on"]["solver"] == "exact" and "surface_exact_every1_wear_on" not in cfgs
    scene = sc.load_scene("surface", bs.overrides(cfgs["surface_exact_every5_wear_on"]))
    assert all(w["update_interval_steps"] == 5 and w["solver"] == "exact" for w in scene.walls[:5])
    scene = sc.load_scene("surface", bs.overrides(cfgs["surface_every5_wear_on"]))
    assert all(w["update_interval_steps"] == 5 for w in scene.walls[:5]) and scene.wear is not None
    scene = sc.load_scene("surface", bs.overrides(cfgs["surface_wear_on"]))
    assert all(w["update_interval_steps"] == 1 for w in scene.walls[:5])
    assert bs.parse_update_intervals("5,1,5") == [1, 5]


@pytest.mark.parametrize("argv", [["study", "wear-coefficient", "--out", "x", "--coefficients", "-1e-6"],
                                  ["study", "wear-coefficient", "--out", "x", "--models", "nurbs"],
                                  ["bench", "screen", "--models", "nurbs"],
                                  ["bench", "screen", "--snapshot", "missing.npz"],
                                  ["bench", "screen", "--update-intervals", "0"],
                                  ["bench", "screen", "--update-intervals", "five"],
                                  ["bench", "screen", "--models", "tet", "--update-intervals", "5"],
                                  ["bench", "screen", "--only", "surface_wear_sideways"],
                                  ["bench", "screen", "--rounds", "0"]])
def test_bad_command_lines_exit_2(argv, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    assert not Path(tmp_path / "x").exists()
