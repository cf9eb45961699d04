"""CLI sub-command modules; each exposes add_parser(subparsers). cli.py imports these in order."""

COMMAND_MODULES = [
    "tetwear.cli.commands.run_cmd",
    "tetwear.cli.commands.demo_cmd",
    "tetwear.cli.commands.check_cmd",
    "tetwear.cli.commands.mesh_cmd",
    "tetwear.cli.commands.bench_cmd",
    "tetwear.cli.commands.study_cmd",
    "tetwear.cli.commands.compare_cmd",
    "tetwear.cli.commands.sweep_cmd",
    "tetwear.cli.commands.tradeoff_cmd",
]
