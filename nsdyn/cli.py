"""The ``nsdyn`` command line.

Each subcommand lives in a module of :mod:`nsdyn.commands` that defines
``add_parser(subparsers)`` and ``run(args) -> int``; this file only lists them.
"""

from __future__ import annotations

import argparse
import gc
import importlib
import re
import sys

from nsdyn.errors import NsdynError

#: Subcommand modules, one line each.
COMMANDS = [
    "nsdyn.commands.simulate",
    "nsdyn.commands.solvers",
    "nsdyn.commands.lcp",
    "nsdyn.commands.sweep",
    "nsdyn.commands.reproduce",
    "nsdyn.commands.bench",
]


#: What argparse takes for a negative number rather than an option, exponents included: before
#: Python 3.13 its own pattern missed ``-1e-3``, so ``--dt -1e-3`` was "expected one argument"
#: instead of the check of the value.
NEGATIVE_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every subcommand."""
    parser = argparse.ArgumentParser(
        prog="nsdyn",
        description="Nonsmooth mechanical systems: Moreau time-stepping with swappable contact solvers.",
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMANDS:
        module = importlib.import_module(name)
        p = module.add_parser(sub)
        p.set_defaults(_run=module.run)
        p._negative_number_matcher = NEGATIVE_NUMBER  # (argparse's own, per parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of the ``nsdyn`` command; returns the exit status."""
    from nsdyn.commands.running import INTERRUPTED, one_line_warnings

    parser = build_parser()
    args = parser.parse_args(argv)
    if argv is None:
        # the process is this command: what the imports made lives as long as it does, and the
        # collector need not walk it again and again (a sweep of fast values allocates at each
        # value: the walks cost it tens of microseconds a value); a call with arguments (a
        # caller's process) leaves the collector alone
        gc.freeze()
    try:
        with one_line_warnings(args.command):
            return int(args._run(args) or 0)
    except KeyboardInterrupt:  # sweep and reproduce say what their checkpoints kept
        print(f"nsdyn {args.command}: interrupted", file=sys.stderr)
        return INTERRUPTED
    except NsdynError as exc:
        notes = "".join(f" ({note})" for note in getattr(exc, "__notes__", ()))
        print(f"nsdyn {args.command}: error: {exc}{notes}", file=sys.stderr)
        return 2
    except MemoryError as exc:  # a scene or a run too large for this machine (--set n_hammers=100000)
        print(f"nsdyn {args.command}: error: out of memory: {exc or 'no detail'}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
