"""`tetwear run SCENE.toml [--out DIR] [--resume] [--quiet] [--threads N] [--until T]`."""
from pathlib import Path

from tetwear.argtypes import positive_float, positive_int


def add_parser(subparsers):
    p = subparsers.add_parser(
        "run", help="run a scene, writing a ParaView series, stats.csv and checkpoints",
        description="Validate SCENE.toml completely (a bad scene exits with status 2 and writes nothing), "
                    "then run it: ParaView series (.pvd over .vtu), stats.csv, run.log and checkpoints in DIR.")
    add_run_options(p, scene=True)
    p.set_defaults(func=run)
    return p


def add_run_options(p, scene: bool):
    if scene:
        p.add_argument("scene", metavar="SCENE.toml", help="scene file")
        p.add_argument("--out", metavar="DIR", default=None, help="output folder (default runs/<scene name>)")
    p.add_argument("--resume", action="store_true", help="continue from the last checkpoint in DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bar or summary")
    p.add_argument("--threads", type=positive_int, default=None, metavar="N",
                   help="threads (default: the scene's simulation.threads)")
    p.add_argument("--until", type=positive_float, default=None, metavar="T",
                   help="stop at simulated time T s instead of simulation.end_time_s")


def execute(scene, out, args) -> int:
    from tetwear.run.runner import Run
    r = Run(scene, out, resume=args.resume, quiet=args.quiet, threads=args.threads, until=args.until)
    model = r.run()
    if not args.quiet:
        series = sorted(p.name for p in Path(out).glob("*.pvd"))
        print(f"wrote {r.outputs_written} outputs to {out}: {', '.join(series + ['stats.csv'])} "
              f"(t = {model.sim.time:.6g} s, {model.sim.step_count} steps)")
    return 0


def run(args) -> int:
    from tetwear.model.scene import Scene
    scene = Scene.from_toml(args.scene)
    out = args.out if args.out is not None else str(Path("runs") / Path(args.scene).stem)
    return execute(scene, out, args)
