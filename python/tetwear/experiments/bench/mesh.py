"""`tetwear bench mesh`: the settle scene (tetwear.experiments.bench.settle) with its floor as an analytic plane
and as triangle meshes of about 2e3, 2e4 and 2e5 triangles, all in one run.

Targets (issue 3): the 2e5-triangle floor costs at most 1.5x the analytic plane per step, and the
step time varies by at most 10% from 2e3 to 2e5 triangles. The four scenes are built and settled
first, then timed in interleaved blocks (plane, 2e3, 2e4, 2e5, then the reverse order, ...) so that
load from other processes on a shared machine falls on all of them alike; the fastest block of
each counts. ms_per_step_* is CPU time of this process per step (robust on a shared machine, the
figure the targets use); wall_ms_per_step_* is elapsed time."""
from __future__ import annotations

import math
import time

import numpy as np

from tetwear.experiments.bench.common import add_bed_args, peak_rss_mb, report
from tetwear.experiments.bench.settle import RADIUS_M, build_settle_scene

SIZES = (("2e3", 2_000), ("2e4", 20_000), ("2e5", 200_000))
TARGET_RATIO_TO_PLANE = 1.5
TARGET_VARIATION = 0.10


def add_parser(sub) -> None:
    p = sub.add_parser("mesh", help="settle scene on a plane floor vs triangle-mesh floors of 2e3..2e5 triangles")
    add_bed_args(p, particles=20000, steps=300, repeats=3, settle_time=0.03,
                 repeats_help="timed blocks per floor; the fastest counts")
    p.set_defaults(func=run)


def square_floor(lo: float, hi: float, triangles: int) -> tuple[np.ndarray, np.ndarray]:
    """The square [lo, hi]^2 at z = 0 as k x k cells of two triangles, k = round(sqrt(triangles / 2)),
    normals +z: vertices (V,3) float64, triangles (T,3) int32."""
    k = max(1, round(math.sqrt(triangles / 2)))
    x = np.linspace(lo, hi, k + 1)
    X, Y = np.meshgrid(x, x)
    vertices = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    i, j = np.meshgrid(np.arange(k), np.arange(k))
    a = (j * (k + 1) + i).ravel()
    b, c, d = a + 1, a + k + 2, a + k + 1
    tris = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])]).astype(np.int32)
    return vertices, tris


def run(args) -> int:
    from tetwear import _core as c
    # The plane scene first: its footprint sizes the mesh floors (two radii of margin all round).
    sims = {}
    sims["plane"], width = build_settle_scene(args.particles, args.threads)
    lo, hi = -2 * RADIUS_M, width + 2 * RADIUS_M
    cases = [("plane", 0, 0.0)]
    for label, n in SIZES:
        v, t = square_floor(lo, hi, n)
        t0 = time.perf_counter()
        wall = c.MeshWall(v, t)
        cases.append((f"tri_{label}", len(t), time.perf_counter() - t0))
        sims[f"tri_{label}"], _ = build_settle_scene(args.particles, args.threads, floor=wall)
    for sim in sims.values():
        sim.run_until(args.settle_time)
    best = {name: math.inf for name in sims}
    best_wall = {name: math.inf for name in sims}
    order = list(sims)
    for r in range(args.repeats):
        for name in (order if r % 2 == 0 else order[::-1]):
            t0, w0 = time.process_time(), time.perf_counter()
            sims[name].run_steps(args.steps)
            best[name] = min(best[name], time.process_time() - t0)
            best_wall[name] = min(best_wall[name], time.perf_counter() - w0)
    ms = {name: 1e3 * best[name] / args.steps for name in sims}
    wall_ms = {name: 1e3 * best_wall[name] / args.steps for name in sims}
    mesh_names = [f"tri_{label}" for label, _ in SIZES]
    ratio = ms["tri_2e5"] / ms["plane"]
    variation = max(ms[n] for n in mesh_names) / min(ms[n] for n in mesh_names) - 1.0
    figures = {
        "particles": len(sims["plane"].particles),
        "threads": args.threads,
        "steps_per_block": args.steps,
        "wall_contacts_plane": int(sims["plane"].stats().wall_contacts),  # floor and side walls
    }
    for name, ntri, build_s in cases:
        figures[f"ms_per_step_{name}"] = ms[name]
        figures[f"wall_ms_per_step_{name}"] = wall_ms[name]
        if ntri:
            figures[f"triangles_{name}"] = ntri
            figures[f"index_build_s_{name}"] = build_s
    for name in mesh_names:
        figures[f"ratio_{name}_to_plane"] = ms[name] / ms["plane"]
    figures["variation_tri_2e3_to_2e5"] = variation
    figures["meets_ratio_target"] = ratio <= TARGET_RATIO_TO_PLANE
    figures["meets_variation_target"] = variation <= TARGET_VARIATION
    figures["peak_rss_mb"] = peak_rss_mb()

    rows = [("particles", figures["particles"], ""), ("plane floor", ms["plane"], "ms/step (CPU)")]
    for name, ntri, _ in cases[1:]:
        rows.append((f"mesh floor, {ntri} triangles", ms[name], f"ms/step (CPU)  {ms[name] / ms['plane']:.3f} x plane"))
    rows += [
        ("2e5 floor / plane", ratio, f"(target <= {TARGET_RATIO_TO_PLANE})"),
        ("variation 2e3..2e5", variation, f"(target <= {TARGET_VARIATION})"),
        ("plane floor, wall clock", wall_ms["plane"], "ms/step"),
        ("2e5 floor, wall clock", wall_ms["tri_2e5"], "ms/step"),
        ("index build, 2e5 triangles", figures["index_build_s_tri_2e5"], "s"),
        ("peak memory", figures["peak_rss_mb"], "MB"),
    ]
    report(f"bench mesh: {figures['particles']} spheres settled, {args.threads} thread(s), "
           f"best of {args.repeats} x {args.steps} steps", rows, figures, args.json)
    return 0
