"""The `tetwear` command. Sub-commands come from the modules listed in
tetwear.cli.commands.COMMAND_MODULES; each exposes add_parser(subparsers) and sets `func`, a handler
args -> exit status. Errors a user can fix (TetwearError) print one line on stderr and exit 2."""
from __future__ import annotations

import argparse
import importlib
import os
import signal
import sys

# numpy's OpenBLAS keeps a pool of threads that spin for a while after every call; the command's
# arrays are small, and on a machine with few cores those threads take cycles and cache from the
# engine's own (OpenMP) threads. Set before numpy is first imported; an explicit setting wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from tetwear import __version__
from tetwear.errors import TetwearError


def build_parser() -> argparse.ArgumentParser:
    from tetwear.cli.commands import COMMAND_MODULES
    parser = argparse.ArgumentParser(
        prog="tetwear", description="DEM simulation of granular flow wearing tetrahedral walls away.")
    parser.add_argument("--version", action="version", version=f"tetwear {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        importlib.import_module(name).add_parser(sub)
    return parser


def _terminate_like_ctrl_c(signum, frame):
    raise KeyboardInterrupt


def main(argv=None) -> int:
    # A batch scheduler ends a job with SIGTERM: treat it as Ctrl-C, so that a run checkpoints
    # where it stands and can be resumed (by default SIGTERM kills the process on the spot).
    try:
        signal.signal(signal.SIGTERM, _terminate_like_ctrl_c)
    except ValueError:   # main() called from another thread than the main one: signals are not ours
        pass
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:          # --help (0) or a usage error (2)
        return int(e.code or 0)
    func = getattr(args, "func", None)
    if func is None:
        parser.print_help(sys.stderr)
        return 2
    try:
        status = int(func(args) or 0)
        sys.stdout.flush()   # inside the try: a reader that left shows here, not at interpreter exit
        return status
    except TetwearError as e:
        print(f"tetwear: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("tetwear: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        # The reader stopped reading (`tetwear check --reference | head`): that is its choice, not
        # an error. Point stdout at nothing so that Python's exit flush does not raise again.
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0

