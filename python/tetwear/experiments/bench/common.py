"""Shared benchmark plumbing: common options, peak memory, timing, one table or one JSON object.

Machines here are shared and noisy: benchmarks that compare configurations measure them in one run
and report ratios; each figure's key names its unit (particle_steps_per_s, ms_per_step, ...)."""
from __future__ import annotations

import json
import resource
import sys
import time


def add_common_args(p) -> None:
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a table")
    p.add_argument("--threads", type=int, default=1, help="OpenMP threads (default 1)")


def add_bed_args(p, particles: int, steps: int, repeats: int, settle_time: float,
                 repeats_help: str = "timed blocks; the fastest counts") -> None:
    """The options of the benchmarks on a settled bed of spheres (settle, mesh, wear, costs), with
    each benchmark's own defaults, and the common ones."""
    p.add_argument("--particles", type=int, default=particles)
    p.add_argument("--steps", type=int, default=steps, help=f"timed steps per block (default {steps})")
    p.add_argument("--repeats", type=int, default=repeats, help=repeats_help)
    p.add_argument("--settle-time", type=float, default=settle_time, help="simulated seconds before timing")
    add_common_args(p)


def peak_rss_mb() -> float:
    """Peak resident memory of this process so far (Linux reports KiB)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def timed_steps(sim, steps: int) -> float:
    """Wall seconds for `steps` steps (the GIL is released inside)."""
    t0 = time.perf_counter()
    sim.run_steps(steps)
    return time.perf_counter() - t0


def report(title: str, rows: list[tuple[str, object, str]], figures: dict, as_json: bool,
           out=None) -> None:
    """rows: (label, value, unit) for the table; figures: unit-named keys for JSON."""
    out = out if out is not None else sys.stdout  # looked up per call: tests swap sys.stdout
    if as_json:
        out.write(json.dumps(figures, sort_keys=False) + "\n")
        return
    width = max(len(r[0]) for r in rows) if rows else 10
    out.write(f"{title}\n{'-' * len(title)}\n")
    for label, value, unit in rows:
        if isinstance(value, float):
            text = f"{value:.4g}" if abs(value) < 1e5 else f"{value:.3e}"
        else:
            text = str(value)
        out.write(f"  {label:<{width}}  {text:>12}  {unit}\n")
