"""`tetwear check SCENE.toml [--build]`: validate a scene and print a summary; writes nothing."""


def add_parser(subparsers):
    p = subparsers.add_parser(
        "check", help="validate a scene file and print a summary",
        description="Validate SCENE.toml (unknown keys, missing fields, wrong types, out-of-range values) "
                    "and print what it sets up. Exit status 2 on the first problem, with its key.")
    p.add_argument("scene", metavar="SCENE.toml", nargs="?", help="scene file")
    p.add_argument("--build", action="store_true",
                   help="also build the simulation (reads and meshes wall files) without stepping it")
    p.add_argument("--reference", action="store_true", help="print the scene-format reference (Markdown)")
    p.set_defaults(func=run, _parser=p)
    return p


def run(args) -> int:
    if args.reference:
        from tetwear.model.scene_schema import reference_markdown
        print(reference_markdown())   # a reader that stops early is the CLI's to handle (cli/__init__.py)
        return 0
    if args.scene is None:
        args._parser.print_usage()
        print("tetwear check: error: SCENE.toml is required (or --reference)")
        return 2
    from tetwear.model.scene import Scene
    from tetwear.model.walls.base import wall_type_of
    scene = Scene.from_toml(args.scene)
    print(scene.summary())
    for text in scene.output_warnings():
        print(f"  warning: {text}")
    if args.build:
        model = scene.build()
        print(f"  built: {len(model.sim.particles.radius)} particles placed, {len(model.walls)} walls")
        for i, wall in enumerate(model.walls):
            wt = wall_type_of(wall)
            if wt is not None and wt.describe is not None:
                print(f"  walls[{i}]: {wt.describe(wall)}")
        for text in model.stability_warnings:   # the same warnings as `tetwear run` prints
            print(f"  warning: {text}")
    print("ok")
    return 0

