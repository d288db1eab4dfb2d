"""``nsdyn reproduce``: run the studies of Nagy et al. (ICRA 2010) and draw them.

    nsdyn reproduce ID... | all [--out DIR] [--jobs N | --scheduler ADDRESS] [--solver NAME]
                    [--transient-periods N] [--record-periods N] [--steps-per-period N]
                    [--checkpoint-dir DIR]

Study ids: the paper's fig4b, fig5, fig6a, fig6b, fig7, fig8, fig9a, fig9b,
fig9c, fig9d, and beyond it hammers and hammers_phase; ``all`` runs the paper's
and hammers_phase (see :mod:`nsdyn.reproduce`). Each writes ``DIR/ID.csv``, ``DIR/ID.png`` and
``DIR/ID.json`` (settings and measured times); ``DIR`` defaults to ``results``.
Without overrides the numerics are the paper's (30 transient periods, 20
recorded, 1000 steps per period). ``--scheduler`` runs the branches on a Dask
cluster (see :doc:`/sweeps`). The output directory is checked before anything
runs; Ctrl-C stops with one line and exit status 130, keeping the checkpoints.
"""

from __future__ import annotations

import argparse
import sys

from nsdyn.checkpoints import check_writable_dir
from nsdyn.commands import add_backend_option, running
from nsdyn.errors import OutputError, ParameterError
from nsdyn.reproduce import BEYOND, IN_ALL, STUDIES, reproduce
from nsdyn.stepping import DEFAULT_SOLVER


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``reproduce`` subcommand."""
    p = sub.add_parser(
        "reproduce",
        help="reproduce the paper's studies of the WRMMA (CSV + PNG)",
        description=(
            f"Reproduce studies of Nagy et al. (ICRA 2010): {', '.join(STUDIES)}; beyond the paper: "
            f"{', '.join(BEYOND)}; or all ({', '.join(IN_ALL)})."
        ),
    )
    p.add_argument(
        "ids", nargs="+", metavar="ID", help=f"study ids ({', '.join([*STUDIES, *BEYOND])}) or 'all'"
    )
    p.add_argument("--out", default="results", metavar="DIR", help="output directory (default results/)")
    running.add_executor_options(p, default_jobs=0)
    p.add_argument("--solver", default=DEFAULT_SOLVER, metavar="NAME", help="contact solver")
    p.add_argument("--transient-periods", type=int, default=None, metavar="N", help="override (paper: 30)")
    p.add_argument("--record-periods", type=int, default=None, metavar="N", help="override (paper: 20)")
    p.add_argument("--steps-per-period", type=int, default=None, metavar="N", help="override (paper: 1000)")
    p.add_argument("--checkpoint-dir", default=None, metavar="DIR", help="keep branch states here; resume")
    p.add_argument(
        "--scale",
        type=float,
        default=1.0,
        metavar="S",
        help="in (0, 1]: a reduced run for a quick look (fewer values and periods, coarser steps); "
        "1 (default) is the paper's numerics",
    )
    add_backend_option(p)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``nsdyn reproduce``."""
    return running.guarded("reproduce", _run, args)


def _run(args: argparse.Namespace) -> int:
    ids = args.ids
    if "all" in ids and len(ids) > 1:
        raise ParameterError(f"give study ids or 'all', not both: {ids}")
    check_writable_dir(args.out, "--out")
    if args.checkpoint_dir is not None:
        check_writable_dir(args.checkpoint_dir, "--checkpoint-dir")
    with running.executor(args) as executor:
        try:
            outcomes = reproduce(
                ids,
                args.out,
                scale=args.scale,
                executor=executor,
                progress=sys.stdout.isatty(),
                **running.run_options(args),
            )
        except OSError as exc:
            kept = (
                f"the checkpoints in {args.checkpoint_dir!r} keep the branches done "
                "(the same command resumes)"
                if args.checkpoint_dir is not None
                else "with --checkpoint-dir the branches done would be kept"
            )
            where = f" {exc.filename!r}" if getattr(exc, "filename", None) else ""
            raise OutputError(f"cannot write{where} ({exc.strerror or exc}); {kept}") from None
    for o in outcomes:
        s = o.study
        recorded = 1 if s.sweep is None else s.record_periods
        print(
            f"{s.id}: {o.steps} steps ({o.backend}, {s.steps_per_period} per period, "
            f"{s.transient_periods} transient + {recorded} recorded periods), "
            f"{o.compute_seconds:.1f} s compute; wrote {o.csv} and {o.png}"
        )
    return 0
