"""`tetwear tradeoff RESULTS_DIR [--reference LABEL] [--cost KIND] [--json] [--out DIR] [--no-plots]`."""
import json


def add_parser(subparsers):
    from tetwear.experiments.tradeoff import COSTS
    p = subparsers.add_parser(
        "tradeoff", help="error against cost of every run of a sweep, with the Pareto front",
        description="Compare every finished run in RESULTS_DIR (written by tetwear sweep) with the reference "
                    "run: errors in removed volume per equivalent time, worn profile (RMS and maximum depth "
                    "difference along the section) and time of the first hole; costs as wall time, ms per "
                    "step and peak memory. Prints the table, writes tradeoff.csv/.json and one "
                    "pareto_<error>.png per error measure.")
    p.add_argument("results", metavar="RESULTS_DIR", help="the --out folder of tetwear sweep")
    p.add_argument("--reference", metavar="LABEL", default=None,
                   help="reference run (default: the sweep's, else finest element size, smallest acceleration, "
                        "smallest time step)")
    p.add_argument("--cost", choices=sorted(COSTS), default="wall_s", help="cost axis of the plots (default wall_s)")
    p.add_argument("--out", metavar="DIR", default=None, help="where the table and plots go (default RESULTS_DIR)")
    p.add_argument("--json", action="store_true", help="print the rows as JSON instead of the table")
    p.add_argument("--no-plots", action="store_true", help="tables only")
    p.set_defaults(func=run)
    return p


def run(args) -> int:
    from tetwear.experiments.tradeoff import clean_json, failures_text, table, tradeoff
    doc = tradeoff(args.results, reference=args.reference, cost=args.cost, plots_dir=args.out,
                   plots=not args.no_plots)
    if args.json:
        print(json.dumps(clean_json(doc), indent=1))
        return 0
    print(f"reference run: {doc['reference']}")
    print(table(doc["rows"]))
    if doc["failed"]:
        print(f"{len(doc['failed'])} run(s) without a result, stopped by a guard or failed (not in the table):")
        print(failures_text(doc["failed"]))
    for p in doc["plots"]:
        print(f"wrote {p}")
    return 0
