"""`tetwear sweep SWEEP.toml [--out DIR] [--scheduler ADDRESS] [--workers N]`."""
from pathlib import Path

from tetwear.argtypes import positive_int


def add_parser(subparsers):
    p = subparsers.add_parser(
        "sweep", help="run a base scene with a grid or list of knob settings on Dask",
        description="Validate SWEEP.toml and every run's scene (a bad file exits with status 2 and runs "
                    "nothing), then run each run in its own folder DIR/runs/<label> on Dask distributed: a "
                    "local cluster (processes, one thread each) by default, or the scheduler at ADDRESS "
                    "(its workers must see DIR and import tetwear). Finished runs are skipped on a rerun. A run "
                    "that a stability guard stops (a knob beyond its safe range) is a result, reported "
                    "with its safe range; a run that fails (bad input, a crash) is reported and the others "
                    "go on (exit status 1 if any failed).")
    p.add_argument("sweep", metavar="SWEEP.toml", help="sweep file")
    p.add_argument("--out", metavar="DIR", default=None, help="results folder (default sweeps/<sweep file name>)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="Dask scheduler address such as tcp://host:8786 ('synchronous': no Dask, one run "
                        "after the other)")
    p.add_argument("--workers", type=positive_int, default=None, metavar="N",
                   help="workers of the local cluster (default: the CPU count, at most the number of runs)")
    p.add_argument("--dry-run", action="store_true", help="validate and list the runs, run nothing")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from tetwear.experiments.sweep import is_finished, load_sweep, run_sweep, summary
    sweep = load_sweep(args.sweep)
    out = Path(args.out) if args.out is not None else Path("sweeps") / Path(args.sweep).stem
    if args.dry_run:
        for r in sweep.runs:
            state = "finished" if is_finished(out / "runs" / r.label, r.scene.resolved_toml()) else "to run"
            print(f"{r.label}  ({r.origin}, {state})")
        print(f"{len(sweep.runs)} runs of {sweep.name} -> {out}")
        return 0
    statuses = run_sweep(sweep, out, scheduler=args.scheduler, workers=args.workers)
    print(summary(statuses))
    print(f"results in {out} (tetwear tradeoff {out})")
    return 1 if any(s["status"] == "failed" for s in statuses) else 0
