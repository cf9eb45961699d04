"""`tetwear bench settle`: spheres of one radius settle into a box on a plane floor; throughput once
the bed is in dense contact. Sliding friction with tangential spring history is on (mu = 0.5).

The settle scene is reused by other benchmarks (build_settle_scene), which swap the floor."""
from __future__ import annotations

import math
import time

import numpy as np

from tetwear.experiments.bench.common import add_bed_args, peak_rss_mb, report, timed_steps

RADIUS_M = 0.005
DENSITY = 2500.0
COLLISION_TIME_S = 1e-3


def add_parser(sub) -> None:
    p = sub.add_parser("settle", help="particle-steps per second of a settled bed on a plane floor")
    add_bed_args(p, particles=20000, steps=400, repeats=3, settle_time=0.15,
                 repeats_help="timed blocks; the fastest counts")
    p.add_argument("--vs-threads", type=int, default=0, metavar="M",
                   help="also time M threads on the same bed, in blocks interleaved with --threads, and print "
                        "the speed-up (results do not depend on the thread count, so both time one trajectory)")
    p.set_defaults(func=run)


def settle_params(threads: int = 1, friction: float = 0.5):
    from tetwear import _core as c
    cp = c.ContactParams()
    cp.collision_time_s = COLLISION_TIME_S
    cp.restitution = 0.3
    cp.sliding_friction = friction
    sp = c.SimulationParams()
    sp.contact = cp
    sp.dt_s = COLLISION_TIME_S / 50
    sp.threads = threads
    return sp


def box_size(n: int) -> tuple[int, int, int]:
    """Lattice of n spheres: a square footprint about as wide as the column is tall."""
    side = max(1, round(n ** (1 / 3)))
    layers = math.ceil(n / (side * side))
    return side, side, layers


def build_settle_scene(n: int, threads: int = 1, floor=None, friction: float = 0.5, seed: int = 1, params=None):
    """n spheres on a loose lattice (gap 10% of the radius, random jitter) inside four side planes,
    above `floor` (default: the analytic plane z = 0). `params`: SimulationParams to use instead of
    settle_params(threads, friction). Returns (simulation, footprint side m)."""
    from tetwear import _core as c
    sim = c.Simulation(params if params is not None else settle_params(threads, friction))
    nx, ny, nz = box_size(n)
    pitch = 2.1 * RADIUS_M
    width = nx * pitch
    sim.add_wall(floor if floor is not None else c.HalfSpaceWall([((0, 0, 1), 0.0)]))
    # Solids x <= 0, x >= width, y <= 0, y >= width (a half-space wall is {n . x <= c}).
    for normal, offset in (((1, 0, 0), 0.0), ((-1, 0, 0), -width), ((0, 1, 0), 0.0), ((0, -1, 0), -width)):
        sim.add_wall(c.HalfSpaceWall([(normal, offset)]))
    rng = np.random.default_rng(seed)
    jitter = 0.04 * RADIUS_M
    placed = 0
    for k in range(nz):
        for j in range(ny):
            for i in range(nx):
                if placed == n:
                    break
                x = (np.array([i, j, k]) + 0.5) * pitch + rng.uniform(-jitter, jitter, 3)
                sim.add_particle(tuple(x), RADIUS_M, DENSITY)
                placed += 1
    return sim, width


def run(args) -> int:
    if args.vs_threads < 0:
        raise SystemExit("bench settle: --vs-threads: expected M >= 1 (or 0 for none)")
    sim, _ = build_settle_scene(args.particles, args.threads)
    sim.run_until(args.settle_time)
    contacts = sim.stats().particle_contacts
    n = len(sim.particles)
    counts = [args.threads] + ([args.vs_threads] if args.vs_threads else [])
    best = {t: float("inf") for t in counts}
    best_cpu = math.inf
    for _ in range(args.repeats):  # interleaved: both thread counts see the same machine load
        for t in counts:
            sim.set_threads(t)
            c0 = time.thread_time()
            best[t] = min(best[t], timed_steps(sim, args.steps))
            if t == 1 == args.threads:
                best_cpu = min(best_cpu, time.thread_time() - c0)
    seconds = best[args.threads]
    rate = n * args.steps / seconds
    figures = {
        "particles": n,
        "threads": args.threads,
        "contacts_per_particle": 2.0 * contacts / n,
        "particle_steps_per_s": rate,
        "ms_per_step": 1e3 * seconds / args.steps,
        "peak_rss_mb": peak_rss_mb(),
    }
    rows = [
        ("particles", n, ""),
        ("contacts per particle", figures["contacts_per_particle"], ""),
        ("throughput", rate, "particle-steps/s"),
        ("step time", figures["ms_per_step"], "ms"),
    ]
    if math.isfinite(best_cpu):
        # One thread: the engine steps in the calling thread, so its CPU time leaves out the time spent
        # waiting for a core on a machine with more runnable jobs than cores (elapsed time counts it).
        figures["particle_steps_per_s_cpu"] = n * args.steps / best_cpu
        figures["cpu_ms_per_step"] = 1e3 * best_cpu / args.steps
        rows.append(("throughput (CPU time)", figures["particle_steps_per_s_cpu"], "particle-steps/s"))
    if args.vs_threads:
        m = args.vs_threads
        other = n * args.steps / best[m]
        figures[f"particle_steps_per_s_{m}_threads"] = other
        figures[f"ratio_{m}_threads_vs_{args.threads}"] = other / rate
        rows += [(f"throughput, {m} threads", other, "particle-steps/s"),
                 (f"speed-up {m} vs {args.threads} threads", other / rate, "x")]
    rows.append(("peak memory", figures["peak_rss_mb"], "MB"))
    report(f"bench settle: {n} spheres, {args.threads} thread(s), friction with history", rows, figures, args.json)
    return 0
