"""`tetwear bench wear`: the cost of wear on the tetrahedral wall, wear off and on in one run.

Scene: the settle scene (tetwear.experiments.bench.settle) with its floor a tetrahedral plate (structured,
each cube in six Kuhn tets) that vibrates like the thesis screen (screen_jerk along x, amplitude
10 mm, 3 Hz: docs/validation.md), so the bed slides on it as the screen's load does. Each floor mesh
size is built and settled once; its copies (the same state loaded into fresh simulations) then run
with wear off, with the thesis's wear (K = 1e-6, a = 1: debris booked, nothing removed in the
timed steps) and with an accelerated wear that removes elements every update. All are timed in
interleaved blocks so load from other processes falls on all alike; the fastest block counts, or
with `--statistic mean` the mean over the blocks. Fast wear eats a floor within a few hundred steps
(at a = 1e6 the 5 mm floor loses a third of its elements in the first block), and removal and
collapse reach each stage at different times, so there the fastest block picks one stage of each;
the mean over a window the modes both wear through compares the same work, and the JSON lists the
accelerated runs' blocks (docs/collapse_mode.md, "What `bench wear`'s accelerated floor measures").

Targets (issue 4): the thesis's wear adds at most 10% to the step time; the cost of an update
grows with the elements removed, not with the mesh size -- shown by the wall's own update time
(its clock around cascade, fragments, holes and surface update) per removed element on two mesh
sizes 8x the elements apart.

`--mode both` runs removal and collapse floors in the same interleaved blocks and reports
collapse / removal per step for each configuration (ratio_collapse_to_remove_*): on a shared,
noisy machine only such ratios from one run compare the modes. `--move-fraction` is the collapse
walls' collapse_move_fraction (docs/collapse_mode.md)."""
from __future__ import annotations

import time

import numpy as np

from tetwear.experiments.bench.common import add_bed_args, peak_rss_mb, report
from tetwear.experiments.bench.settle import RADIUS_M, box_size, build_settle_scene

TARGET_OVERHEAD = 0.10
PLATE_THICKNESS_M = 0.02


def add_parser(sub) -> None:
    p = sub.add_parser("wear", help="tet-wall floor: step time with wear off / thesis wear / accelerated wear, two mesh sizes")
    add_bed_args(p, particles=4000, steps=200, repeats=3, settle_time=0.05,
                 repeats_help="timed blocks per configuration; the fastest counts")
    p.add_argument("--element-size", type=float, nargs=2, default=(2 * RADIUS_M, RADIUS_M),
                   metavar=("COARSE", "FINE"), help="element sizes of the two floors, m (default 0.01 0.005)")
    p.add_argument("--acceleration", type=float, default=1e6,
                   help="wear acceleration factor of the accelerated runs (default 1e6)")
    p.add_argument("--mode", choices=("remove", "collapse", "both"), default="remove",
                   help="wall mode; both: removal and collapse floors timed in the same interleaved blocks")
    p.add_argument("--move-fraction", type=float, default=1e-3,
                   help="collapse walls' collapse_move_fraction (default 1e-3, the walls' own; 0: a move at every update)")
    p.add_argument("--statistic", choices=("fastest", "mean"), default="fastest",
                   help="what the blocks give: the fastest (default; steady work on a noisy machine) or their mean "
                        "(a floor that fast wear changes block by block)")
    p.set_defaults(func=run)


def kuhn_plate(lo: float, hi: float, h: float, thickness: float):
    """The box [lo, hi]^2 x [-thickness, 0] as cubes of edge ~h, six Kuhn tets each: nodes (N,3),
    tets (M,4) int64, bottom faces (F,3) int64 (the anchor: a liner bolted to the machine)."""
    from tetwear.experiments.studies.extreme_meshes import box_tets, faces_on_plane
    n = max(1, round((hi - lo) / h))
    nz = max(1, round(thickness / h))
    hx, hz = (hi - lo) / n, thickness / nz
    nodes, tets = box_tets(n, n, nz, (hx, hx, hz), origin=(lo, lo, -thickness))
    bottom = faces_on_plane(nodes, tets, 2, -thickness)
    return np.ascontiguousarray(nodes), np.ascontiguousarray(tets), np.ascontiguousarray(bottom)


def tet_floor(width: float, h: float, mode: str, move_fraction: float = 1e-3):
    from tetwear import _core as c
    nodes, tets, bottom = kuhn_plate(-0.05 * width, 1.05 * width, h, PLATE_THICKNESS_M)
    wall = c.TetWall(nodes, tets, bottom, mode=mode, collapse_move_fraction=move_fraction)
    wall.set_motion(c.Motion(direction=(1, 0, 0), law="screen_jerk", amplitude_m=0.01, frequency_hz=3.0,
                             return_phase_rad=0.2 * np.pi))
    return wall


def run(args) -> int:
    from tetwear import _core as c
    if not 0.0 <= args.move_fraction <= 1.0:
        raise SystemExit(f"bench wear: --move-fraction: expected a number in [0, 1], got {args.move_fraction:g}")
    modes = ("remove", "collapse") if args.mode == "both" else (args.mode,)
    configs = []   # (h, mode, wear acceleration or None, simulation, wall)
    for h in args.element_size:
        width = 2.1 * RADIUS_M * box_size(args.particles)[0]   # the settle scene's footprint
        for mode in modes:
            floor = lambda: tet_floor(width, h, mode, args.move_fraction)
            sim, _ = build_settle_scene(args.particles, args.threads, floor=floor())
            sim.run_until(args.settle_time)
            state = sim.save_state()
            for accel in (None, 1.0, args.acceleration):
                copy, _ = build_settle_scene(args.particles, args.threads, floor=floor())
                copy.load_state(state)
                if accel is not None:
                    copy.set_wear_law(c.ArchardWear(coefficient=1e-6, hardness_pa=1.0, acceleration=accel))
                configs.append((h, mode, accel, copy, copy.walls[0]))
            del sim

    block_s = [[] for _ in configs]        # per configuration, each block's time
    block_removed = [[] for _ in configs]  # and the elements it removed
    block_moves = [[] for _ in configs]    # collapse mode: its moves and rejected moves
    block_rejected = [[] for _ in configs]
    update_s = [0.0] * len(configs)
    for _ in range(args.repeats):
        for i, (h, mode, accel, sim, wall) in enumerate(configs):
            s0 = wall.stats()
            u0 = wall.timing()["update_time_s"]
            t0 = time.perf_counter()
            sim.run_steps(args.steps)
            block_s[i].append(time.perf_counter() - t0)
            s1 = wall.stats()
            block_removed[i].append(s1.removed_elements - s0.removed_elements)
            block_moves[i].append(s1.collapse_moves - s0.collapse_moves)
            block_rejected[i].append(s1.collapse_rejected_moves - s0.collapse_rejected_moves)
            update_s[i] += wall.timing()["update_time_s"] - u0   # the wall's own clock, all blocks
    removed_total = [sum(r) for r in block_removed]
    if args.statistic == "fastest":
        at = [int(np.argmin(b)) for b in block_s]
        block_time = [b[k] for b, k in zip(block_s, at)]
        removed = [r[k] for r, k in zip(block_removed, at)]
    else:
        block_time = [float(np.mean(b)) for b in block_s]
        removed = [float(np.mean(r)) for r in block_removed]

    figures = {"particles": len(configs[0][3].particles), "threads": args.threads, "mode": args.mode,
               "collapse_move_fraction": args.move_fraction, "statistic": args.statistic, "blocks": args.repeats,
               "steps_per_block": args.steps, "wear_acceleration": args.acceleration, "floors": []}
    rows = [("particles", figures["particles"], "")]
    for k, h in enumerate(args.element_size):
        by_mode = {}
        for m, mode in enumerate(modes):
            off, thesis, fast = ((k * len(modes) + m) * 3 + j for j in range(3))
            wall = configs[off][4]
            ms = [1e3 * block_time[i] / args.steps for i in (off, thesis, fast)]
            contacts = configs[off][3].stats().wall_contacts
            overhead = ms[1] / ms[0] - 1.0
            # The wall times its own updates (cascade, fragments, holes, surface): per removed element.
            per_element_us = 1e6 * update_s[fast] / removed_total[fast] if removed_total[fast] else float("nan")
            update_ms = 1e3 * update_s[fast] / (args.repeats * args.steps)
            floor = {"element_size_m": h, "mode": mode, "elements": int(wall.element_count),
                     "wall_contacts_per_step": contacts,
                     "ms_per_step_wear_off": ms[0], "ms_per_step_thesis_wear": ms[1],
                     "ms_per_step_accelerated": ms[2], "thesis_wear_overhead": overhead,
                     "elements_removed_per_step_accelerated": removed[fast] / args.steps,
                     "update_ms_per_step_accelerated": update_ms,
                     "update_us_per_removed_element": per_element_us,
                     "meets_overhead_target": bool(overhead <= TARGET_OVERHEAD),
                     "ms_per_step_accelerated_blocks": [1e3 * t / args.steps for t in block_s[fast]],
                     "elements_removed_accelerated_blocks": block_removed[fast]}
            if mode == "collapse":
                floor["collapse_moves_accelerated_blocks"] = block_moves[fast]
                floor["collapse_rejected_moves_accelerated_blocks"] = block_rejected[fast]
            figures["floors"].append(floor)
            by_mode[mode] = floor
            tag = f"h = {1e3 * h:g} mm ({floor['elements']} tets{', ' + mode if len(modes) > 1 else ''})"
            rows += [(f"{tag}: wall contacts", contacts, "per step"),
                     (f"{tag}: wear off", ms[0], "ms/step"),
                     (f"{tag}: thesis wear (a = 1)", ms[1], "ms/step"),
                     (f"{tag}: thesis wear overhead", 100 * overhead, f"% (target <= {100 * TARGET_OVERHEAD:g}%)"),
                     (f"{tag}: accelerated (a = {args.acceleration:g})", ms[2], "ms/step"),
                     (f"{tag}: elements removed", floor["elements_removed_per_step_accelerated"], "per step"),
                     (f"{tag}: geometry update time", update_ms, "ms/step"),
                     (f"{tag}: update time per removed element", per_element_us, "us")]
        if len(modes) > 1:
            r, col = by_mode["remove"], by_mode["collapse"]
            ratios = {f"ratio_collapse_to_remove_{key}": col[key] / r[key] if r[key] > 0 else float("nan")
                      for key in ("ms_per_step_wear_off", "ms_per_step_thesis_wear", "ms_per_step_accelerated",
                                  "update_ms_per_step_accelerated")}
            col.update(ratios)
            tag = f"h = {1e3 * h:g} mm: collapse / remove"
            rows += [(f"{tag}, wear off", ratios["ratio_collapse_to_remove_ms_per_step_wear_off"], "x"),
                     (f"{tag}, thesis wear", ratios["ratio_collapse_to_remove_ms_per_step_thesis_wear"], "x"),
                     (f"{tag}, accelerated", ratios["ratio_collapse_to_remove_ms_per_step_accelerated"], "x"),
                     (f"{tag}, update time", ratios["ratio_collapse_to_remove_update_ms_per_step_accelerated"], "x")]
    figures["peak_rss_mb"] = peak_rss_mb()
    rows.append(("peak memory", figures["peak_rss_mb"], "MB"))
    fraction = f", collapse_move_fraction {args.move_fraction:g}" if args.mode != "remove" else ""
    report(f"bench wear: tet-wall floor under a settled bed, {args.mode} mode{'s' if len(modes) > 1 else ''}"
           f"{fraction}, {args.threads} thread(s), {args.statistic} of {args.repeats} blocks of {args.steps} steps",
           rows, figures, args.json)
    return 0
