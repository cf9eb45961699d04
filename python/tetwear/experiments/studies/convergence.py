"""Convergence of the vertex-moving solvers (thesis section 6.1, Fig. 6.3).

The thesis's test: "a randomised mesh is given random displacements and a target volume change,
where both are multiplied by the same factor" f; the number of (recursive) calls of its rescaling
iteration is plotted against f. It saw the calls grow without bound from f ~ 0.1 and hit a 10,001
cap from about 0.86. The thesis does not give its mesh or distributions; the ones used here:

    mesh          n x n cells of size h = 1/n on the unit square, corners jittered by U(-0.3, 0.3) h
                  sideways and U(0, 1) h in height (a bumpy, irregular surface), outward +z
    displacement  f A h (U(-1, 1), U(-1, 1), U(-1, 0)) per vertex, A = 5 element sizes: mostly into
                  the wall, with sideways parts as debris shares of tilted triangles have
    target        f A h U(0.5, 1.5) (m^3 over the unit area: a mean depth of f A h)

so f = 1 moves vertices by several element sizes (the regime of Fig. 6.3's right end; the exact
solver runs without the wall's per-update step limit here). For each f and seed it records: the thesis iteration's calls with the 10,001 cap of Fig. 6.3 and with the
thesis default limit (15 rescalings, 16 calls); the relative error of the signed swept volume
(what the wall really loses) against the target for both and for the exact solver.

A second part shows the regime of a real run (thesis section 6.2): tiny debris per update on a
mesh away from the origin, where the thesis's measure, computed from positions and started from the
debris vectors themselves, cannot resolve the volume to its own tolerance.

``run(out_dir)`` writes convergence.csv, rounding.csv and convergence.png (atomically).
"""
from __future__ import annotations

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tetwear.fsutil import atomic_write_bytes, atomic_write_text
from tetwear.post.pictures import png_bytes, pyplot

CAP_CALLS = 10_001          # thesis Fig. 6.3: the limit its calls reached
THESIS_RESCALINGS = 15      # thesis appendix D.2: its default limit
DISPLACEMENT_ELEMENTS = 5.0 # A: displacement amplitude at f = 1, in element sizes

COLUMNS = ["seed", "factor", "thesis_calls", "thesis_status", "thesis_rel_error", "thesis_measure_error",
           "thesis15_calls", "thesis15_status", "thesis15_rel_error",
           "exact_status", "exact_rel_error", "exact_iterations"]
ROUNDING_COLUMNS = ["debris_m3", "thesis_failed_fraction", "thesis_total_rel_error", "thesis_calls_mean",
                    "exact_failed_fraction", "exact_total_rel_error"]


def random_problem(seed: int, f: float, n: int = 8):
    """(vertices #V x 3, triangles #T x 3 int32, displacement #V x 3, target m^3) for factor f."""
    rng = np.random.default_rng(seed)
    h = 1.0 / n
    gi, gj = np.meshgrid(np.arange(n + 1), np.arange(n + 1), indexing="xy")
    v = np.stack([gi.ravel() * h, gj.ravel() * h, np.zeros(gi.size)], 1)
    v += np.column_stack([rng.uniform(-0.3, 0.3, (len(v), 2)) * h, rng.uniform(0.0, 1.0, len(v)) * h])
    tris = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            tris += [(a, a + 1, a + n + 2), (a, a + n + 2, a + n + 1)]
    t = np.asarray(tris, np.int32)
    d = np.column_stack([rng.uniform(-1, 1, (len(v), 2)), rng.uniform(-1, 0, len(v))])
    d *= f * DISPLACEMENT_ELEMENTS * h
    target = f * DISPLACEMENT_ELEMENTS * h * rng.uniform(0.5, 1.5)
    return np.ascontiguousarray(v), t, np.ascontiguousarray(d), float(target)


def _rel(swept, target):
    return abs(swept - target) / target


def solve_point(seed: int, f: float, n: int = 8, cap: int = CAP_CALLS) -> dict:
    from tetwear import _core as c
    v, t, d, target = random_problem(seed, f, n)
    _, th = c.solve_displacement(v, t, d, target, solver="thesis", max_rescalings=cap - 1)
    _, t15 = c.solve_displacement(v, t, d, target, solver="thesis", max_rescalings=THESIS_RESCALINGS)
    # The solver itself: the wall's step limit (no vertex farther than its shortest edge per update)
    # would refuse the large-f moves, which are several element sizes by design.
    _, ex = c.solve_displacement(v, t, d, target, solver="exact", max_move_edge_fraction=0.0)
    return {"seed": seed, "factor": f,
            "thesis_calls": th["evaluations"], "thesis_status": th["status"],
            "thesis_rel_error": _rel(th["swept_signed_m3"], target),
            "thesis_measure_error": _rel(th["matched_m3"], target),
            "thesis15_calls": t15["evaluations"], "thesis15_status": t15["status"],
            "thesis15_rel_error": _rel(t15["swept_signed_m3"], target),
            "exact_status": ex["status"], "exact_rel_error": _rel(ex["swept_signed_m3"], target),
            "exact_iterations": ex["rescalings"]}


def rounding_point(debris_m3: float, updates: int = 60, offset=(0.5, 0.1, 0.5)) -> dict:
    """A 0.75 m x 0.04 m strip (45 x 5 cells, like a grizzly bar's top) placed `offset` from the
    origin; each update receives one contact of ~debris_m3 at a random triangle's centre."""
    from tetwear import _core as c
    nx, ny, lx, ly = 45, 5, 0.75, 0.04
    gi, gj = np.meshgrid(np.arange(nx + 1), np.arange(ny + 1), indexing="xy")
    v = np.stack([gi.ravel() * lx / nx, gj.ravel() * ly / ny, np.zeros(gi.size)], 1) + np.asarray(offset, float)
    tris = []
    for j in range(ny):
        for i in range(nx):
            a = j * (nx + 1) + i
            tris += [(a, a + 1, a + nx + 2), (a, a + nx + 2, a + nx + 1)]
    t = np.asarray(tris, np.int32)
    out = {"debris_m3": debris_m3}
    for solver in ("thesis", "exact"):
        w = c.SurfaceWall(np.ascontiguousarray(v), t, solver=solver)
        rng = np.random.default_rng(1)
        for k in range(updates):
            tri = int(rng.integers(len(t)))
            w.deposit(tri, tuple(v[t[tri]].mean(0)), (0.0, 0.0, 1.0), debris_m3 * (0.5 + rng.random()))
            w.end_step(k * 1e-5, k)
        s = w.stats()
        out[f"{solver}_failed_fraction"] = s.solver_failures / s.updates
        out[f"{solver}_total_rel_error"] = _rel(s.swept_applied_m3, s.debris_received_m3)
        if solver == "thesis":
            out["thesis_calls_mean"] = s.evaluations / s.updates
    return out


@dataclass
class Result:
    rows: list = field(default_factory=list)
    rounding: list = field(default_factory=list)
    cap: int = CAP_CALLS

    def onset(self, seed, calls=10):
        """Smallest factor at which the thesis needed more than `calls` calls (None: never)."""
        fs = [r["factor"] for r in self.rows if r["seed"] == seed and r["thesis_calls"] > calls]
        return min(fs) if fs else None

    def capped_from(self, seed):
        """Smallest factor from which on every larger factor hit the cap (None: the last did not)."""
        rs = sorted((r for r in self.rows if r["seed"] == seed), key=lambda r: r["factor"])
        out = None
        for r in reversed(rs):
            if r["thesis_calls"] < self.cap:
                break
            out = r["factor"]
        return out

    def summary(self) -> str:
        lines = [f"thesis solver, cap {self.cap} calls (Fig. 6.3), default limit {THESIS_RESCALINGS} rescalings:"]
        for seed in sorted({r["seed"] for r in self.rows}):
            rs = [r for r in self.rows if r["seed"] == seed]
            first_cap = min((r["factor"] for r in rs if r["thesis_calls"] >= self.cap), default=None)
            fail15 = min((r["factor"] for r in rs if r["thesis15_status"] != "converged"), default=None)
            ex_bad = [r["factor"] for r in rs if r["exact_status"] != "converged"]
            ex_err = max((r["exact_rel_error"] for r in rs if r["exact_status"] == "converged"), default=float("nan"))
            small = min(rs, key=lambda r: r["factor"])
            lines.append(
                f"  seed {seed}: at f = {small['factor']:.2g} {small['thesis_calls']} calls, signed volume "
                f"error {small['thesis_rel_error']:.2g} (absolute tetrahedra count outward parts as removal); "
                f"> 10 calls from f = {_fmt(self.onset(seed, 10))}, > 100 from "
                f"{_fmt(self.onset(seed, 100))}, cap first at {_fmt(first_cap)}, always capped from "
                f"{_fmt(self.capped_from(seed))}; 15-rescaling limit first fails at f = {_fmt(fail15)}; "
                f"exact: max error {ex_err:.2g}" + (f", no root for f >= {_fmt(min(ex_bad))} "
                                                   f"({len(ex_bad)} factors)" if ex_bad else ""))
        for r in self.rounding:
            lines.append(f"  rounding regime, {r['debris_m3']:.0e} m^3 per update 0.5 m from the origin: thesis "
                         f"fails {100 * r['thesis_failed_fraction']:.0f}% (volume error "
                         f"{r['thesis_total_rel_error']:.2g}), exact {100 * r['exact_failed_fraction']:.0f}% "
                         f"({r['exact_total_rel_error']:.2g})")
        return "\n".join(lines)


def _fmt(x):
    return "never" if x is None else f"{x:.3g}"


def _csv(rows, columns) -> str:
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=columns, lineterminator="\n")
    w.writeheader()
    for r in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})
    return buf.getvalue()


def run(out_dir, factors=None, seeds=(1, 2, 3, 4, 5), n: int = 8, cap: int = CAP_CALLS,
        rounding_debris=(1e-10, 1e-12, 1e-14, 1e-16, 1e-18), progress=None, plot: bool = True) -> Result:
    """Runs the study and writes convergence.csv, rounding.csv and (plot) convergence.png in out_dir."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    if factors is None:
        factors = np.logspace(-4, 0, 41)
    res = Result(cap=cap)
    for seed in seeds:
        for f in factors:
            res.rows.append(solve_point(int(seed), float(f), n, cap))
            if progress:
                progress()
    for q in rounding_debris:
        res.rounding.append(rounding_point(float(q)))
    atomic_write_text(out / "convergence.csv", _csv(res.rows, COLUMNS))
    atomic_write_text(out / "rounding.csv", _csv(res.rounding, ROUNDING_COLUMNS))
    if plot:
        atomic_write_bytes(out / "convergence.png", _plot(res))
    return res


def _plot(res: Result) -> bytes:
    plt = pyplot()

    seeds = sorted({r["seed"] for r in res.rows})
    panels = 3 if res.rounding else 2
    fig, ax = plt.subplots(1, panels, figsize=(5.2 * panels, 4.8), constrained_layout=True)
    tiny = 1e-17   # errors of exactly 0 drawn at the bottom of the log axis
    for k, seed in enumerate(seeds):
        rs = sorted((r for r in res.rows if r["seed"] == seed), key=lambda r: r["factor"])
        f = [r["factor"] for r in rs]
        col = f"C{k}"
        ax[0].plot(f, [r["thesis_calls"] for r in rs], "-o", ms=3, color=col, label=f"seed {seed}")
        ax[1].plot(f, [max(r["thesis_rel_error"], tiny) for r in rs], "-", color=col,
                   label="thesis, cap" if k == 0 else None)
        ax[1].plot(f, [max(r["thesis15_rel_error"], tiny) for r in rs], ":", color=col,
                   label="thesis, 15 rescalings" if k == 0 else None)
        ax[1].plot(f, [max(r["thesis_measure_error"], tiny) for r in rs], "-.", lw=0.8, color=col,
                   label="thesis, its own (absolute) measure, cap" if k == 0 else None)
        ok = [r for r in rs if r["exact_status"] == "converged"]
        ax[1].plot([r["factor"] for r in ok], [max(r["exact_rel_error"], tiny) for r in ok], "s", ms=3,
                   color=col, label="exact (converged)" if k == 0 else None)
        bad = [r for r in rs if r["exact_status"] != "converged"]
        if bad:
            ax[1].plot([r["factor"] for r in bad], [max(r["exact_rel_error"], tiny) for r in bad], "x", ms=5,
                       color=col, label="exact: no root" if k == 0 else None)
    ax[0].axhline(res.cap, color="k", lw=0.8, ls="--")
    ax[0].text(1e-4, res.cap * 1.15, f"cap {res.cap} calls", fontsize=8)
    ax[0].axhline(THESIS_RESCALINGS + 1, color="0.5", lw=0.8, ls=":")
    ax[0].text(1e-4, (THESIS_RESCALINGS + 1) * 1.15, "thesis default limit (16 calls)", fontsize=8, color="0.4")
    for a in ax[:2]:
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_xlabel("factor f (displacements and target)")
        a.grid(True, which="both", alpha=0.25)
    ax[0].set_ylabel("thesis solver: volume evaluations (calls)")
    ax[0].set_title("Calls needed (cf. thesis Fig. 6.3)")
    ax[0].legend(fontsize=7)
    ax[1].axhline(1e-6, color="0.5", lw=0.8, ls=":")
    ax[1].axhline(1e-9, color="0.5", lw=0.8, ls="--")
    ax[1].set_ylabel("relative volume error |V - target| / target")
    ax[1].set_title("Final volume error")
    ax[1].legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2)
    if res.rounding:
        q = [r["debris_m3"] for r in res.rounding]
        ax[2].plot(q, [r["thesis_failed_fraction"] for r in res.rounding], "-o", label="thesis: updates failed")
        ax[2].plot(q, [r["exact_failed_fraction"] for r in res.rounding], "-s", label="exact: updates failed")
        ax[2].set_xscale("log")
        ax[2].set_ylim(-0.05, 1.05)
        ax[2].set_xlabel("debris per update (m^3), strip 0.5 m from the origin")
        ax[2].set_ylabel("fraction of updates failed")
        ax[2].set_title("Rounding regime of a real run")
        ax[2].grid(True, alpha=0.25)
        ax[2].legend(fontsize=7)
    return png_bytes(fig, dpi=130)


def add_study_parser(sub):
    p = sub.add_parser("convergence", help="thesis Fig. 6.3: rescalings needed and volume error against "
                                           "the severity factor, for the thesis and exact solvers",
                       description=__doc__.split("\n\n")[0])
    p.add_argument("--out", required=True, metavar="DIR", help="folder for convergence.csv/png, rounding.csv")
    p.add_argument("--seeds", type=int, default=5, help="number of random meshes (default 5)")
    p.add_argument("--points", type=int, default=41, help="factors log-spaced over [1e-4, 1] (default 41)")
    p.add_argument("--cells", type=int, default=8, help="mesh cells per side (default 8)")
    p.add_argument("--cap", type=int, default=CAP_CALLS, help=f"call cap of the thesis iteration (default {CAP_CALLS})")
    p.set_defaults(func=_command)
    return p


def _command(args):
    from tetwear.errors import InputError
    for name in ("seeds", "points", "cells", "cap"):
        if getattr(args, name) < (2 if name in ("points", "cap") else 1):
            raise InputError("<command line>", f"--{name}", "a larger positive integer", getattr(args, name))
    res = run(args.out, factors=np.logspace(-4, 0, args.points), seeds=range(1, args.seeds + 1),
              n=args.cells, cap=args.cap)
    print(res.summary())
    print(f"wrote {Path(args.out) / 'convergence.csv'}, rounding.csv, convergence.png")
    return 0
