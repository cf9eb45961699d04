"""Benchmarks: one module per benchmark, each with add_parser(subparsers) setting `func`.
Shared helpers (tables, JSON, memory) live in tetwear.bench.common."""

BENCH_MODULES = [
    "tetwear.bench.settle",
    "tetwear.bench.mesh",
    "tetwear.bench.wear",
    "tetwear.bench.screen",
    "tetwear.bench.costs",
    "tetwear.bench.peer",
]
