"""`tetwear demo [--out DIR]`: run the built-in demo scene (python/tetwear/scenes/demo.toml)."""
from pathlib import Path

from tetwear.cli.commands.run_cmd import add_run_options, execute

DEMO_SCENE = Path(__file__).resolve().parents[2] / "scenes" / "demo.toml"


def add_parser(subparsers):
    p = subparsers.add_parser("demo", help="run the small built-in demo scene (under a minute)",
                              description=f"Run the built-in demo scene ({DEMO_SCENE.name}) and write its "
                                          "ParaView series and statistics to DIR.")
    p.add_argument("--out", metavar="DIR", default="runs/demo", help="output folder (default runs/demo)")
    add_run_options(p, scene=False)
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from tetwear.model.scene import Scene
    from tetwear.post.wall_pictures import surface_picture
    status = execute(Scene.from_toml(DEMO_SCENE), args.out, args)
    if status == 0:
        # The demo's point is the hole: show the sheet as it ends, seen from above.
        picture = surface_picture(args.out, 0, "demo: the worn sheet at the end of the run")
        if picture is not None:
            print(f"picture of the sheet: {picture}")
    return status
