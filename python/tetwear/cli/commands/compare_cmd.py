"""`tetwear compare SCENE.toml [--out DIR] ...`: the scene with the tetrahedral and the surface wall."""
from pathlib import Path

from tetwear.argtypes import positive_float


def _segments(text: str):
    import argparse
    try:
        vals = [int(x) for x in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated whole numbers such as 180,5,3 (got {text!r})") from None
    if len(vals) not in (2, 3) or min(vals) < 1:
        raise argparse.ArgumentTypeError(f"expected 2 (plate) or 3 (grizzly bar) counts >= 1 (got {text!r})")
    return vals


def add_parser(subparsers):
    p = subparsers.add_parser(
        "compare", help="run a scene with the tetrahedral wall and with the surface wall, and compare",
        description="Run SCENE.toml twice, once with its wearable wall as a tetrahedral wall and once as a "
                    "triangle-surface wall on the same geometry (same particles, seed, contact and wear "
                    "parameters), each in its own process; write removed volume against time (CSV, PNG), "
                    "the cost of each (wall time, ms per step, peak memory), the worn profiles along the "
                    "scene's section over the initial one (CSV, PNG) and their RMS and maximum depth "
                    "difference (compare.json).")
    p.add_argument("scene", metavar="SCENE.toml", help="scene with one tet or surface wall and a section on it")
    p.add_argument("--out", metavar="DIR", default=None, help="output folder (default runs/compare_<scene name>)")
    p.add_argument("--wall", type=int, default=None, metavar="I", help="index of the wearable wall (default: the only one)")
    p.add_argument("--section", default=None, metavar="NAME", help="[[output.sections]] name (default: the first on the wall)")
    p.add_argument("--surface-structured", choices=("plate", "grizzly_bar"), default=None,
                   help="surface model from this structured surface instead of the tet mesh's boundary")
    p.add_argument("--segments", type=_segments, default=None, metavar="A,B[,C]",
                   help="segment counts of the structured surface (plate: x,y; grizzly_bar: along,across,up)")
    p.add_argument("--tet-geo", default=None, metavar="FILE",
                   help="the .geo of a structured surface's shape, for the tet model")
    p.add_argument("--solver", choices=("thesis", "exact"), default=None,
                   help="surface wall solver (default: the scene's, else the wall's default)")
    p.add_argument("--until", type=positive_float, default=None, metavar="T", help="stop both runs at T s")
    p.add_argument("--vtu", action="store_true", help="also write each run's ParaView series")
    p.add_argument("--reuse", action="store_true",
                   help="keep a model's earlier run in DIR if it ran the same scene (redo the analysis only)")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from tetwear.experiments.compare import analyse, prepare, report
    from tetwear.experiments.compare import run as run_both
    out = args.out if args.out is not None else str(Path("runs") / f"compare_{Path(args.scene).stem}")
    setup = prepare(args.scene, out, wall=args.wall, section=args.section,
                    surface_structured=args.surface_structured, segments=args.segments, tet_geo=args.tet_geo,
                    solver=args.solver, vtu=args.vtu, until=args.until)
    costs = run_both(setup, reuse=args.reuse)
    doc = analyse(setup, costs)
    print(report(doc))
    print(f"wrote {', '.join(doc['files'])} and compare.json to {out}")
    return 0
