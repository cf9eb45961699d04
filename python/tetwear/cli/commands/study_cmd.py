"""`tetwear study NAME --out DIR`: scripted studies (tetwear.experiments.studies.STUDY_MODULES) that write CSV
tables and plots."""
import importlib


def add_parser(subparsers):
    from tetwear.experiments.studies import STUDY_MODULES
    p = subparsers.add_parser("study", help="run a study that writes CSV tables and a plot",
                              description="Scripted studies; each writes its CSV and PNG into --out.")
    sub = p.add_subparsers(dest="study", metavar="STUDY")
    for name in STUDY_MODULES:
        importlib.import_module(name).add_study_parser(sub)
    p.set_defaults(func=lambda args: (p.print_help(), 2)[1])
    return p
