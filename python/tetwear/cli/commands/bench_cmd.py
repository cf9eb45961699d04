"""`tetwear bench NAME ...`: the benchmarks, one module each in tetwear.experiments.bench."""
from __future__ import annotations

import importlib


def add_parser(subparsers) -> None:
    from tetwear.experiments.bench import BENCH_MODULES
    p = subparsers.add_parser("bench", help="run a benchmark (tables; --json for one JSON object)",
                              description="Benchmarks print a readable table, or with --json one JSON "
                                          "object whose keys name each figure with its unit.")
    sub = p.add_subparsers(dest="bench", metavar="NAME")
    for name in BENCH_MODULES:
        importlib.import_module(name).add_parser(sub)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
