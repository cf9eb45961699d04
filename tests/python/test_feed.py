"""The screen's feed against the thesis's own driver (MercuryDPM, Drivers/USER/JanWillem/Screen.cpp,
run with its defaults: `Screen -tmax 0.9`, particles counted in its .data snapshots).

The driver's insertion is a CubeInsertionBoundary with maxFailed = 1: sphere centres uniform in its
box, radii uniform in [20, 30] mm, and every step it places spheres until two successive tries fail,
a sphere that failed keeping its radius for the next try. box_insert with max_failed and
centres_in_box does the same; its default way (a fresh radius at every try) favours small spheres
in the crowded box and fed 26 % more particles (docs/validation.md, the feed against the thesis driver).

Reference, the driver (particles in the system at t = 0.1 ... 0.9 s):
    198 262 321 360 402 448 488 524 555
tetwear, screen_surface.toml with wear off, seeds 1..6 (seed 1 is the scene's):
    seed 1: 193 254 311 350 403 434 469 506 545
    seed 2: 201 259 312 359 399 437 478 515 555
    seed 3: 218 279 340 383 432 466 509 546 591
    seed 4: 200 268 317 356 407 451 492 530 566
    seed 5: 195 258 312 362 400 447 487 520 557
    seed 6: 206 271 320 368 415 451 496 537 576
The replicas' spread, which sets the tolerances below (3 standard deviations of the six):
  * fill, N(0.2 s): 254 ... 279, sd 9.4 (driver 262): tolerance 30;
  * feed rate (N(0.9 s) - N(0.2 s)) / 0.7 s: 416 ... 446 /s, sd 10.5 (driver 419 /s): tolerance 32 /s;
  * the whole curve: sd at most 16.5 (at 0.9 s): every N(t) within 50 of the driver's;
  * mean sphere volume / that of radii uniform in [20, 30] mm: 0.967 ... 1.015; its sampling error
    for ~550 spheres is 0.015 (the coefficient of variation of r^3, 0.34, over sqrt(550)), so 1 +- 0.06.
The default insertion (attempts_per_step = 1, whole spheres in a box grown by 25 mm) gave, seed 1,
N(0.2 s) = 316, 547 /s, N(0.9 s) = 699 and a volume ratio 0.757: it fails all four.
"""
import numpy as np
import pytest

c = pytest.importorskip("tetwear._core")

from tetwear.experiments import screen_case as sc  # noqa: E402

DRIVER_T_S = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]
DRIVER_N = [198, 262, 321, 360, 402, 448, 488, 524, 555]
UNIFORM_MEAN_R3 = (0.03 ** 4 - 0.02 ** 4) / (4 * 0.01)     # <r^3> of r uniform in [0.02, 0.03] m


@pytest.fixture(scope="module")
def feed():
    m = sc.load_scene("surface", {"wear.enabled": False}).build()
    every = int(round(0.1 / m.sim.dt))
    counts, r3 = [], []
    for _ in DRIVER_T_S:
        m.run_steps(every)
        r = np.asarray(m.sim.particles.radius)
        counts.append(len(r))
        r3.append(float(np.mean(r ** 3)) / UNIFORM_MEAN_R3)
    assert m.sim.time == pytest.approx(0.9, abs=1e-9)
    return np.array(counts), np.array(r3)


def test_the_first_fill_is_the_drivers(feed):
    counts, _ = feed
    assert abs(counts[1] - DRIVER_N[1]) <= 30, counts


def test_the_feed_rate_is_the_drivers(feed):
    counts, _ = feed
    rate = (counts[8] - counts[1]) / 0.7
    driver = (DRIVER_N[8] - DRIVER_N[1]) / 0.7
    assert abs(rate - driver) <= 32, (rate, driver, counts)


def test_the_count_follows_the_drivers_over_the_first_second(feed):
    counts, _ = feed
    assert np.max(np.abs(counts - np.array(DRIVER_N))) <= 50, counts


def test_inserted_radii_stay_uniform(feed):
    _, r3 = feed
    assert np.all(np.abs(r3 - 1.0) <= 0.06), r3


def _crowded_box(**kw):
    """A small box without gravity filled for 500 steps: it jams, so most tries fail."""
    p = c.SimulationParams()
    p.contact.collision_time_s = 1e-3
    p.dt_s = 1e-5
    p.gravity = (0.0, 0.0, 0.0)
    sim = c.Simulation(p)
    sim.add_inserter(c.BoxInserter((0, 0, 0), (0.1, 0.1, 0.1), 0.004, 0.012, 1000.0, seed=3, **kw))
    for _ in range(500):
        sim.step()
    return np.asarray(sim.particles.radius), np.asarray(sim.particles.position)


def test_max_failed_keeps_each_drawn_radius_and_a_fresh_radius_per_try_favours_small_spheres():
    # With max_failed every drawn radius is placed in draw order, so the placed radii are a uniform
    # sample: their mean is 8 mm within 4 standard errors (sd of U[4, 12] mm = 2.31 mm). A fresh
    # radius per try takes small spheres more often once the box is crowded: mean well below 8 mm.
    kept, x = _crowded_box(max_failed=1, centres_in_box=True)
    fresh, _ = _crowded_box(attempts_per_step=100)
    n = len(kept)
    assert n > 100
    assert abs(kept.mean() - 0.008) <= 4 * 0.00231 / np.sqrt(n), (kept.mean(), n)
    assert fresh.mean() < 0.008 - 6 * 0.00231 / np.sqrt(len(fresh)), fresh.mean()
    # centres_in_box: centres fill the whole box, spheres may stick out of it by their radius
    assert np.all((x >= 0) & (x <= 0.1))
    assert np.any(x - kept[:, None] < 0) and np.any(x + kept[:, None] > 0.1)
    # no two spheres overlap
    d = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2) - (kept[:, None] + kept[None, :])
    np.fill_diagonal(d, 1.0)
    assert d.min() >= -1e-12


def test_max_failed_state_survives_a_checkpoint():
    # The pending radius (a sphere drawn but not yet placed) is part of the inserter's state: a run
    # resumed from save_state goes on bit for bit as the uninterrupted one.
    def fresh():
        p = c.SimulationParams()
        p.contact.collision_time_s = 1e-3
        p.dt_s = 1e-5
        sim = c.Simulation(p)
        sim.add_inserter(c.BoxInserter((0, 0, 0), (0.05, 0.05, 0.05), 0.004, 0.012, 1000.0, seed=5,
                                       max_failed=0, centres_in_box=True))
        return sim
    a = fresh()
    for _ in range(300):
        a.step()
    b = fresh()
    b.load_state(a.save_state())
    for _ in range(300):
        a.step()
        b.step()
    np.testing.assert_array_equal(np.asarray(a.particles.radius), np.asarray(b.particles.radius))
    np.testing.assert_array_equal(np.asarray(a.particles.position), np.asarray(b.particles.position))
