"""``nsdyn reproduce``: run the studies of Nagy et al. (ICRA 2010) and draw them.

    nsdyn reproduce ID... | all [--out DIR] [--jobs N] [--solver NAME]
                    [--transient-periods N] [--record-periods N] [--steps-per-period N]
                    [--checkpoint-dir DIR]

Study ids: fig4b, fig5, fig6a, fig6b, fig7, fig8, fig9a, fig9b, fig9c, fig9d
(see :mod:`nsdyn.reproduce`). Each writes ``DIR/ID.csv``, ``DIR/ID.png`` and
``DIR/ID.json`` (settings and measured times); ``DIR`` defaults to ``results``.
Without overrides the numerics are the paper's (30 transient periods, 20
recorded, 1000 steps per period).
"""

from __future__ import annotations

import argparse
import sys

from nsdyn.errors import ParameterError
from nsdyn.reproduce import STUDIES, reproduce
from nsdyn.stepping import DEFAULT_SOLVER


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``reproduce`` subcommand."""
    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's studies of the WRMMA (CSV + PNG)",
        description=f"Reproduce studies of Nagy et al. (ICRA 2010): {', '.join(STUDIES)}, or all.",
    )
    p.add_argument("ids", nargs="+", metavar="ID", help=f"study ids ({', '.join(STUDIES)}) or 'all'")
    p.add_argument("--out", default="results", metavar="DIR", help="output directory (default results/)")
    p.add_argument(
        "--jobs", type=int, default=0, metavar="N", help="branches run in parallel (default 0: one per core)"
    )
    p.add_argument("--solver", default=DEFAULT_SOLVER, metavar="NAME", help="contact solver")
    p.add_argument("--transient-periods", type=int, default=None, metavar="N", help="override (paper: 30)")
    p.add_argument("--record-periods", type=int, default=None, metavar="N", help="override (paper: 20)")
    p.add_argument("--steps-per-period", type=int, default=None, metavar="N", help="override (paper: 1000)")
    p.add_argument("--checkpoint-dir", default=None, metavar="DIR", help="keep branch states here; resume")
    # reduced runs for tests and quick looks: fewer values and periods
    p.add_argument("--scale", type=float, default=1.0, help=argparse.SUPPRESS)
    p.add_argument(
        "--backend", choices=("auto", "python", "compiled"), default="auto", help=argparse.SUPPRESS
    )
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``nsdyn reproduce``."""
    ids = args.ids
    if "all" in ids and len(ids) > 1:
        raise ParameterError(f"give study ids or 'all', not both: {ids}")
    if args.jobs < 0:
        raise ParameterError(f"--jobs must be >= 0, got {args.jobs}")
    outcomes = reproduce(
        ids,
        args.out,
        scale=args.scale,
        transient_periods=args.transient_periods,
        record_periods=args.record_periods,
        steps_per_period=args.steps_per_period,
        solver=args.solver,
        backend=args.backend,
        executor=None if args.jobs == 1 else args.jobs,
        checkpoint_dir=args.checkpoint_dir,
        progress=sys.stdout.isatty(),
    )
    for o in outcomes:
        s = o.study
        recorded = 1 if s.sweep is None else s.record_periods
        print(
            f"{s.id}: {o.steps} steps ({o.backend}, {s.steps_per_period} per period, "
            f"{s.transient_periods} transient + {recorded} recorded periods), "
            f"{o.compute_seconds:.1f} s compute; wrote {o.csv} and {o.png}"
        )
    return 0
