"""`tetwear bench screen`: ms per step of the vibrating screen (meshes/screen/) once particles load
the bars, for each wall model with wear off and on, and for the surface wall at 90, 180 and 360
segments along the bar (wear on), all in one run from one snapshot of the loaded screen.

Every configuration is a fresh model of its scene with the same snapshot's particles
(tetwear.experiments.screen_case), warmed up, then timed over --repeats successive blocks of --steps
steps; by default 10 x 2,000 steps, one vibration period (0.2 s). The work per step follows the
period's phase (how many contacts slide on the bars, so how much wears: from the snapshot the moved
vertices per step go from about 60 to 200), so a configuration's figure is the mean over its blocks,
and a window shorter than a period is flagged: its ratios weigh only part of the period. The blocks
of all configurations are interleaved, so that load bursts do not fall on one of them; --rounds R
replays the whole window R times from the snapshot (the same steps, so the same work) and counts the
fastest of each block over the rounds, the least disturbed. Both the wall-clock time and the CPU time
of the stepping thread are reported (with --threads above 1, of the process): on a machine with more
runnable jobs than cores the wall time also counts the time spent waiting for a core, the CPU time
does not, so the ratios are taken from the CPU times. Wear on uses the scene's own parameters
(K = 1e-6, a = 1), the thesis's. The snapshot is the steady screen shipped in
meshes/screen/loaded_screen.npz (t = 4.0 s: 1,061 particles, 382 on the bars), or --snapshot
FILE, or one made here with --load-time T (the surface scene run with wear off to T; --save-snapshot
writes it). --update-intervals N,M adds the surface wall with wear on and its geometry updated
every N, M steps instead of every step (the thesis's): the speed side of that trade. The surface wall
with wear on is also timed with its `exact` solver (surface_exact_wear_on: the cubic in the scale
factor solved in a bracket instead of the thesis's iteration, and surface_exact_every{N}_wear_on for
each interval N); ratio_surface_exact_wear_on_over_off_cpu divides it by the surface wall with wear
off (the solver only acts when the wall wears)."""
from __future__ import annotations

import time

import numpy as np

from tetwear.experiments.bench.common import add_common_args, peak_rss_mb, report

SEGMENTS_ALONG = (90, 180, 360)


def add_parser(sub) -> None:
    p = sub.add_parser("screen", help="ms per step of the loaded vibrating screen: wall models, wear off/on, "
                                      "surface resolution")
    p.add_argument("--steps", type=int, default=2000, help="timed steps per block (default 2000)")
    p.add_argument("--repeats", type=int, default=10,
                   help="successive timed blocks per configuration, their mean counts (default 10: with 2000 "
                        "steps, one vibration period)")
    p.add_argument("--rounds", type=int, default=1,
                   help="replay the timed window this many times from the snapshot; each block's fastest round "
                        "counts (default 1)")
    p.add_argument("--warmup", type=int, default=300, help="steps before timing (contact histories rebuild)")
    p.add_argument("--load-time", type=float, default=None, metavar="T",
                   help="make the snapshot here: fill the screen for T s (whole vibration periods; default: use the "
                        "shipped steady screen)")
    p.add_argument("--snapshot", default=None, metavar="FILE.npz", help="use this loaded-screen snapshot")
    p.add_argument("--save-snapshot", default=None, metavar="FILE.npz", help="write the snapshot made here")
    p.add_argument("--models", default="surface,tet", help="wall models to time (default surface,tet)")
    p.add_argument("--update-intervals", default="1", metavar="N,M,...",
                   help="also time the surface wall with wear on and its geometry updated every N steps (the "
                        "scene's own interval, 1, is the thesis's; default: only that)")
    p.add_argument("--only", default=None, metavar="LABEL,...",
                   help="time only these configurations (labels as in the table, e.g. surface_wear_on): for "
                        "profilers and instruction counts")
    add_common_args(p)
    p.set_defaults(func=run)


def configurations(models, update_intervals=(1,)) -> list[dict]:
    """(label, scene model, overrides) of every timed configuration. update_intervals: the surface
    wall's geometry update intervals to time with wear on (1, the scene's own, is always timed)."""
    out = []
    for model in models:
        for wear in (False, True):
            out.append({"label": f"{model}_wear_{'on' if wear else 'off'}", "model": model, "wear": wear,
                        "segments_along": 180 if model == "surface" else None, "update_interval": 1})
    if "surface" in models:
        for n in SEGMENTS_ALONG:
            if n != 180:
                out.append({"label": f"surface{n}_wear_on", "model": "surface", "wear": True, "segments_along": n,
                            "update_interval": 1})
        for n in update_intervals:
            if n != 1:
                out.append({"label": f"surface_every{n}_wear_on", "model": "surface", "wear": True,
                            "segments_along": 180, "update_interval": n})
        out.append({"label": "surface_exact_wear_on", "model": "surface", "wear": True, "segments_along": 180,
                    "update_interval": 1, "solver": "exact"})
        for n in update_intervals:
            if n != 1:
                out.append({"label": f"surface_exact_every{n}_wear_on", "model": "surface", "wear": True,
                            "segments_along": 180, "update_interval": n, "solver": "exact"})
    return out


def overrides(cfg: dict) -> dict:
    o = {"wear.enabled": cfg["wear"]}
    for i in range(5):
        if cfg["segments_along"] is not None:
            o[f"walls[{i}].segments"] = [cfg["segments_along"], 5, 3]
        if cfg["update_interval"] != 1:
            o[f"walls[{i}].update_interval_steps"] = cfg["update_interval"]
        if cfg.get("solver"):
            o[f"walls[{i}].solver"] = cfg["solver"]
    return o


def parse_update_intervals(text: str) -> list[int]:
    from tetwear.errors import InputError
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        values = []
    if not values or any(v < 1 for v in values):
        raise InputError("<command line>", "--update-intervals", "a comma-separated list of whole numbers >= 1",
                         text)
    return sorted(set(values))


def timed_block(sim, steps: int, threads: int) -> tuple[float, float]:
    """(wall s, CPU s) of `steps` steps; CPU of this thread (the engine steps in the calling thread
    when threads = 1, and numpy's idle BLAS threads must not count) or of the process."""
    cpu = time.thread_time if threads == 1 else time.process_time
    w0, c0 = time.perf_counter(), cpu()
    sim.run_steps(steps)
    return time.perf_counter() - w0, cpu() - c0


def prepare_configuration(cfg: dict, snap, warmup: int, threads: int):
    """The configuration's model started from the snapshot and warmed up."""
    from tetwear.experiments import screen_case as sc
    scene = sc.load_scene(cfg["model"], overrides(cfg))
    model = sc.start_from(scene, snap, threads=threads)
    model.run_steps(warmup)
    return model


def window_ms_per_step(blocks: list, steps: int) -> tuple[float, float]:
    """(wall, CPU) ms per step over the window: blocks[round][k] is (wall s, CPU s) of block k of
    `steps` steps in that round; each block's fastest round counts, and the blocks are summed (they
    are successive phases of the cycle, not repeats of one)."""
    nblocks = len(blocks[0])
    wall = sum(min(r[k][0] for r in blocks) for k in range(nblocks))
    cpu = sum(min(r[k][1] for r in blocks) for k in range(nblocks))
    return 1e3 * wall / (steps * nblocks), 1e3 * cpu / (steps * nblocks)


def configuration_result(cfg: dict, model, blocks: list, steps: int) -> dict:
    from tetwear.experiments import screen_case as sc
    wall_ms, cpu_ms = window_ms_per_step(blocks, steps)
    flow = sc.flow_measures(model)
    tris = [len(np.asarray(model.walls[i].surface()[1])) for i in sc.BAR_WALLS]
    return {**cfg, "ms_per_step": wall_ms, "cpu_ms_per_step": cpu_ms,
            "particles": flow["particles"], "on_screen": flow["on_screen"], "wall_contacts": flow["wall_contacts"],
            "bar_triangles": int(np.mean(tris)),
            "cpu_us_per_particle_step": 1e3 * cpu_ms / max(1, flow["particles"])}


def time_configurations(cfgs: list, snap, steps: int, repeats: int, warmup: int, threads: int,
                        rounds: int = 1) -> list:
    """Every configuration's mean CPU and wall time per step over `repeats` successive blocks, each
    block's fastest of `rounds` replays from the snapshot. The blocks are interleaved (block k of
    every configuration, then block k + 1), so that a burst of load on a shared machine slows all
    of them alike instead of one, and the ratios between them stay meaningful."""
    blocks = [[] for _ in cfgs]
    for _ in range(rounds):
        models = [prepare_configuration(c, snap, warmup, threads) for c in cfgs]
        times = [[] for _ in cfgs]
        for _ in range(repeats):
            for k, model in enumerate(models):
                times[k].append(timed_block(model.sim, steps, threads))
        for k in range(len(cfgs)):
            blocks[k].append(times[k])
    # The flow figures (particles, contacts) are the last round's, at the window's end.
    return [configuration_result(c, m, b, steps) for c, m, b in zip(cfgs, models, blocks)]


def run(args) -> int:
    from tetwear.experiments import screen_case as sc
    from tetwear.errors import InputError
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    for m in models:
        if m not in sc.SCENES:
            raise InputError("<command line>", "--models", f"models among {', '.join(sc.SCENES)}", m)
    intervals = parse_update_intervals(args.update_intervals)
    if intervals != [1] and "surface" not in models:
        raise InputError("<command line>", "--update-intervals", "the surface model in --models (the intervals are "
                         "the surface wall's)", args.models)
    if args.steps < 1 or args.repeats < 1 or args.warmup < 0 or args.rounds < 1:
        raise InputError("<command line>", "--steps/--repeats/--warmup/--rounds",
                         "steps >= 1, repeats >= 1, warmup >= 0, rounds >= 1",
                         f"{args.steps}/{args.repeats}/{args.warmup}/{args.rounds}")
    t0 = time.perf_counter()
    load_s = 0.0
    if args.load_time is not None:
        if not args.load_time > 0:
            raise InputError("<command line>", "--load-time", "a time > 0 in s", args.load_time)
        snap = sc.make_snapshot(sc.load_scene("surface"), args.load_time)
        load_s = time.perf_counter() - t0
    else:
        snap = sc.Snapshot.read(args.snapshot) if args.snapshot else sc.shipped_snapshot()
    if args.save_snapshot:
        snap.save(args.save_snapshot)
    cfgs = configurations(models, intervals)
    if args.only:
        wanted = [w.strip() for w in args.only.split(",") if w.strip()]
        known = [c["label"] for c in cfgs]
        if not wanted or any(w not in known for w in wanted):
            raise InputError("<command line>", "--only", f"labels among {', '.join(known)}", args.only)
        cfgs = [c for c in cfgs if c["label"] in wanted]
    results = time_configurations(cfgs, snap, args.steps, args.repeats, args.warmup, args.threads, args.rounds)
    by = {r["label"]: r for r in results}

    scene = sc.load_scene(cfgs[0]["model"], overrides(cfgs[0]))
    period_steps = sc.vibration_period_s(scene) / scene.dt_s()
    window = args.steps * args.repeats
    periods = window / period_steps
    whole = window >= period_steps and abs(periods - round(periods)) < 1e-9
    figures = {"threads": args.threads, "snapshot_time_s": snap.time_s,
               "snapshot_particles": int(len(snap.radius)),
               "snapshot_on_screen": int(sc.on_screen_mask(snap.position).sum()),
               "snapshot_make_s": load_s, "timed_steps": window, "rounds": args.rounds,
               "timed_periods": periods}
    rows = [("snapshot", f"t = {snap.time_s:g} s", f"{len(snap.radius)} particles, "
             f"{figures['snapshot_on_screen']} on the bars"),
            ("timed window", periods, f"vibration periods ({window} steps from t = {snap.time_s:g} s + "
             f"{args.warmup} steps)" + ("" if whole else ": not whole periods, so the ratios weigh only part of "
                                        "the cycle"))]
    for r in results:
        key = r["label"]
        for name in ("ms_per_step", "cpu_ms_per_step", "cpu_us_per_particle_step", "particles", "wall_contacts",
                     "bar_triangles"):
            figures[f"{key}_{name}"] = r[name]
        rows.append((key, r["cpu_ms_per_step"], f"CPU ms/step (wall {r['ms_per_step']:.3g} ms; {r['particles']} "
                     f"particles, {r['wall_contacts']} wall contacts, {r['bar_triangles']} triangles per bar)"))
    def over_off(label: str, off: str, row: str, unit: str = "x (CPU)") -> None:
        if label in by and off in by:
            ratio = by[label]["cpu_ms_per_step"] / by[off]["cpu_ms_per_step"]
            figures[f"ratio_{label}_over_off_cpu"] = ratio
            rows.append((row, ratio, unit))

    for m in models:
        over_off(f"{m}_wear_on", f"{m}_wear_off", f"{m} wear on / off")
    over_off("surface_exact_wear_on", "surface_wear_off", "surface exact solver on / off")
    for n in intervals:
        if n == 1:
            continue
        for solver, tag in (("", ""), ("exact_", "exact solver ")):
            over_off(f"surface_{solver}every{n}_wear_on", "surface_wear_off", f"surface {tag}every {n} steps on / off",
                     f"x (CPU; geometry updated every {n} steps)")
    if all(k in by for k in ["surface_wear_on"] + [f"surface{n}_wear_on" for n in SEGMENTS_ALONG if n != 180]):
        base = by["surface_wear_on"]
        for n in SEGMENTS_ALONG:
            r = by["surface_wear_on"] if n == 180 else by[f"surface{n}_wear_on"]
            figures[f"ratio_surface{n}_over_surface180_cpu"] = r["cpu_ms_per_step"] / base["cpu_ms_per_step"]
            figures[f"ratio_surface{n}_over_surface180_triangles"] = r["bar_triangles"] / base["bar_triangles"]
            rows.append((f"surface {n} along / 180", r["cpu_ms_per_step"] / base["cpu_ms_per_step"],
                         f"x CPU time for {r['bar_triangles'] / base['bar_triangles']:.2f} x triangles"))
    figures["peak_rss_mb"] = peak_rss_mb()
    rows.append(("peak memory", figures["peak_rss_mb"], "MB"))
    report(f"bench screen: loaded vibrating screen, {args.threads} thread(s), mean of {args.repeats} x "
           f"{args.steps} steps" + (f", each block's fastest of {args.rounds} rounds" if args.rounds > 1 else ""),
           rows, figures, args.json)
    return 0
