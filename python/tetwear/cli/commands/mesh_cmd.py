"""`tetwear mesh FILE.geo [--size H] [-o OUT.msh] [--json]`: mesh a geometry and report its quality."""

import json
import time

# Below this minimum dihedral angle an element is a sliver: its volume is tiny against its faces,
# so wear removes it almost at once and its faces give poorly conditioned contacts.
SLIVER_WARNING_DEG = 5.0


def add_parser(subparsers):
    p = subparsers.add_parser(
        "mesh", help="mesh a .geo with gmsh (or read a .msh) and print its quality report",
        description="Mesh FILE.geo into tetrahedra with gmsh, or read FILE.msh, validate it and "
                    "print nodes, tetrahedra, exposed faces, volume, dihedral angles and edge lengths.")
    p.add_argument("file", help="a .geo geometry to mesh, or a .msh mesh to check")
    p.add_argument("--size", type=float, default=None, metavar="H",
                   help="uniform element size in m, replacing the file's characteristic lengths")
    p.add_argument("--size-factor", type=float, default=None, metavar="F",
                   help="multiply the file's own element sizes by F instead")
    p.add_argument("-o", "--output", default=None, metavar="OUT.msh",
                   help="write the validated mesh (gmsh 4.1 binary, with its physical groups)")
    p.add_argument("--json", action="store_true", help="print the report as JSON instead of a table")
    p.set_defaults(func=run)
    return p


def run(args):
    """Handler: returns the exit status; bad input raises tetwear.errors.InputError (exit 2 in cli)."""
    from tetwear.model import meshing
    from tetwear.model.mesh_quality import format_report

    t0 = time.perf_counter()
    mesh = meshing.load_mesh(args.file, args.size, size_factor=args.size_factor)
    elapsed = time.perf_counter() - t0
    report = mesh.report(mesh_time_s=elapsed)
    warnings = []
    if report.min_dihedral_deg < SLIVER_WARNING_DEG:
        warnings.append(f"slivers: minimum dihedral angle {report.min_dihedral_deg:.3g} deg < "
                        f"{SLIVER_WARNING_DEG:g} deg; try Mesh.Algorithm3D = 10 (HXT) or another --size")
    if "anchor" not in mesh.surface_groups:
        warnings.append("no physical surface 'anchor': the largest connected part will be the anchored one")
    if args.output:
        meshing.write_msh(mesh, args.output)
    if args.json:
        out = report.to_dict()
        out["warnings"] = warnings
        out["output"] = args.output
        print(json.dumps(out, indent=2))
    else:
        print(format_report(report))
        for w in warnings:
            print(f"warning: {w}")
        if args.output:
            print(f"wrote {args.output}")
    return 0
