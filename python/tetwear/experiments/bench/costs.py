"""`tetwear bench costs`: a scene pays only for what it declares. The settle scene of
tetwear.experiments.bench.settle (friction with tangential history, no rolling or torsion, no wear, plane floor)
is the plain engine; each variant adds one declaration that should cost nothing:

  wear_law_no_wall        a wear law set, but no wall can wear
  wear_walls_untouched    the wear law plus a wearable wall (a tetrahedral block) far above the
                          bed, which no sphere touches
  rolling_torsion_zero    rolling and torsion resistance declared with zero coefficients (their
                          stiffness and damping ratios set)

and, for information, one that does cost:

  rolling_torsion_on      rolling 0.4 and torsion 0.1 (the thesis screen's values)

Target: the first three within 3% of the plain engine. All five are built and settled alike, then
timed in interleaved blocks (the order reversed every other round, so that load from other
processes on a shared machine falls on all of them alike); the fastest block of each counts. Cost
is the process's CPU time per step (ms_per_step_*): on a shared machine it leaves out the time
other processes hold the cores, which wall time (wall_ms_per_step_*, also reported) does not. The
first three must also stay bit for bit on the plain engine's trajectory: declaring what is not used
may not change the answer either."""
from __future__ import annotations

import math
import sys
import time

import numpy as np

from tetwear.experiments.bench.common import add_bed_args, peak_rss_mb, report
from tetwear.experiments.bench.settle import build_settle_scene

TARGET = 0.03
FREE = ("wear_law_no_wall", "wear_walls_untouched", "rolling_torsion_zero")
CASES = ("plain", *FREE, "rolling_torsion_on")


def add_parser(sub) -> None:
    p = sub.add_parser("costs", help="plain engine vs declared-but-unused wear, wearable walls, rolling/torsion")
    add_bed_args(p, particles=5000, steps=200, repeats=7, settle_time=0.05,
                 repeats_help="rounds of blocks; the fastest block counts")
    p.set_defaults(func=run)


def far_wall(width_m: float):
    """A tetrahedral block (8 x 8 x 2 cubes, 768 tets) 10 m above the bed: wearable, never touched."""
    from tetwear import _core as c
    from tetwear.experiments.studies.extreme_meshes import box_tets, faces_on_plane
    z = 10.0
    nodes, tets = box_tets(8, 8, 2, width_m / 8, (0.0, 0.0, z))
    return c.TetWall(np.ascontiguousarray(nodes), np.ascontiguousarray(tets),
                     np.ascontiguousarray(faces_on_plane(nodes, tets, 2, z)))


def build_case(name: str, n: int, threads: int):
    from tetwear import _core as c
    sim, width = build_settle_scene(n, threads)
    if name in ("wear_law_no_wall", "wear_walls_untouched"):
        sim.set_wear_law(c.ArchardWear(coefficient=1e-6, hardness_pa=1.0, acceleration=1.0))
    if name == "wear_walls_untouched":
        sim.add_wall(far_wall(width))
    return sim


def _with_rolling(n: int, threads: int, rolling: float, torsion: float):
    """The settle scene with rolling and torsion resistance declared (coefficients as given)."""
    from tetwear.experiments.bench import settle
    params = settle.settle_params(threads)
    params.contact.rolling_friction = rolling
    params.contact.torsion_friction = torsion
    params.contact.rolling_stiffness_ratio = 2.0 / 7.0
    params.contact.rolling_damping_ratio = 2.0 / 7.0
    params.contact.torsion_stiffness_ratio = 2.0 / 7.0
    params.contact.torsion_damping_ratio = 2.0 / 7.0
    return settle.build_settle_scene(n, threads, params=params)[0]


def make(name: str, n: int, threads: int):
    if name == "rolling_torsion_zero":
        return _with_rolling(n, threads, 0.0, 0.0)
    if name == "rolling_torsion_on":
        return _with_rolling(n, threads, 0.4, 0.1)
    return build_case(name, n, threads)


def run(args) -> int:
    sims = {}
    for name in CASES:
        sim = make(name, args.particles, args.threads)
        sim.run_until(args.settle_time)
        sims[name] = sim
    best = {name: math.inf for name in CASES}
    best_wall = {name: math.inf for name in CASES}
    builds0 = {name: sims[name].neighbor_builds for name in CASES}
    order = list(CASES)
    for r in range(args.repeats):
        for name in (order if r % 2 == 0 else order[::-1]):
            t0, w0 = time.process_time(), time.perf_counter()
            sims[name].run_steps(args.steps)
            best[name] = min(best[name], time.process_time() - t0)
            best_wall[name] = min(best_wall[name], time.perf_counter() - w0)
    timed = args.repeats * args.steps
    rebuilds = {name: 100.0 * (sims[name].neighbor_builds - builds0[name]) / timed for name in CASES}
    ms = {name: 1e3 * best[name] / args.steps for name in CASES}
    wall_ms = {name: 1e3 * best_wall[name] / args.steps for name in CASES}
    ratio = {name: ms[name] / ms["plain"] for name in CASES}
    x0 = np.asarray(sims["plain"].particles.position)
    same = {name: bool(np.array_equal(np.asarray(sims[name].particles.position), x0)) for name in FREE}

    figures = {"particles": len(sims["plain"].particles), "threads": args.threads, "steps_per_block": args.steps,
               "repeats": args.repeats, "contacts_per_particle": 2.0 * sims["plain"].stats().particle_contacts
               / len(sims["plain"].particles)}
    for name in CASES:
        figures[f"ms_per_step_{name}"] = ms[name]
    for name in CASES:
        figures[f"wall_ms_per_step_{name}"] = wall_ms[name]
    for name in CASES:
        figures[f"neighbor_builds_per_100_steps_{name}"] = rebuilds[name]
    for name in CASES[1:]:
        figures[f"ratio_{name}"] = ratio[name]
    for name in FREE:
        figures[f"identical_trajectory_{name}"] = same[name]
    figures["target_ratio_max"] = 1.0 + TARGET
    figures["meets_target"] = all(ratio[name] <= 1.0 + TARGET for name in FREE)
    figures["peak_rss_mb"] = peak_rss_mb()

    rows = [("particles", figures["particles"], ""), ("plain engine", ms["plain"], "ms/step (CPU)")]
    for name in CASES[1:]:
        extra = (f"  ({'same' if same[name] else 'DIFFERENT'} trajectory)" if name in FREE else
                 f"  (for information; its bed differs: {rebuilds[name]:.2g} vs {rebuilds['plain']:.2g} "
                 f"neighbour-list builds per 100 steps)")
        rows.append((name.replace("_", " "), ratio[name], f"x plain{extra}"))
    missed = "" if figures["meets_target"] else "  MISSED"
    rows.append(("target for the first three", 1.0 + TARGET, "x plain" + missed))
    report(f"bench costs: {figures['particles']} spheres settled, {args.threads} thread(s), best of "
           f"{args.repeats} interleaved blocks of {args.steps} steps", rows, figures, args.json,
           out=sys.stdout)   # the stream of now (common.report's default is bound at import)
    return 0
