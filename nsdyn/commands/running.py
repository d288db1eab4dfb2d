"""What the long-running commands (``sweep``, ``reproduce``) share: where branches run
(``--jobs``, ``--scheduler``), one-line warnings, and a clean stop on Ctrl-C."""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import warnings
from collections.abc import Callable, Iterator, Sequence
from typing import Any

from nsdyn.errors import NsdynError, ParameterError

#: The exit status of a run stopped by Ctrl-C (128 + SIGINT, as shells report it).
INTERRUPTED = 130


def add_executor_options(p: argparse.ArgumentParser, default_jobs: int) -> None:
    """``--jobs N`` and ``--scheduler ADDRESS``."""
    meaning = "0: one per core" if default_jobs != 0 else "default 0: one per core"
    p.add_argument(
        "--jobs", type=int, default=None, metavar="N", help=f"branches run in parallel ({meaning})"
    )
    p.add_argument(
        "--scheduler",
        default=None,
        metavar="ADDRESS",
        help="run the branches on a running Dask cluster, e.g. tcp://host:8786 (needs nsdyn[dask])",
    )
    p.set_defaults(_default_jobs=default_jobs)


def run_options(args: argparse.Namespace) -> dict[str, Any]:
    """The numerics, solver, backend and checkpoint directory given on the command line."""
    names = ("transient_periods", "record_periods", "steps_per_period", "solver", "backend", "checkpoint_dir")
    return {name: getattr(args, name) for name in names}


@contextlib.contextmanager
def executor(args: argparse.Namespace) -> Iterator[Any]:
    """The executor that ``--jobs`` and ``--scheduler`` ask for (a dask Client is closed after)."""
    jobs = args.jobs
    if jobs is not None and jobs < 0:
        raise ParameterError(f"--jobs must be >= 0, got {jobs}")
    if args.scheduler is None:
        jobs = args._default_jobs if jobs is None else jobs
        yield None if jobs == 1 else jobs
        return
    if jobs is not None:
        raise ParameterError(f"give --jobs or --scheduler, not both (got --jobs {jobs})")
    try:
        from distributed import Client
    except ImportError:
        raise ParameterError(
            "--scheduler needs dask.distributed, which is not installed: pip install 'nsdyn[dask]'"
        ) from None
    try:
        client = Client(args.scheduler, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ParameterError(f"--scheduler {args.scheduler!r}: cannot connect ({reason})") from None
    # a lost scheduler is reported below in one line; the client's log of its attempts to reconnect
    # would put its tracebacks before it
    log = logging.getLogger("distributed.client")
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        yield client
    except Exception as exc:
        # the cluster's own failures (a lost scheduler, a worker killed again and again); a task's
        # error reaches here as itself and passes on
        if type(exc).__module__.split(".")[0] != "distributed":
            raise
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        where = getattr(args, "checkpoint_dir", None)
        kept = f"; the checkpoints in {where!r} keep the values done (the same command resumes)"
        kept = kept if where else ""
        raise NsdynError(
            f"--scheduler {args.scheduler!r}: the cluster failed ({type(exc).__name__}: {reason}){kept}"
        ) from None
    finally:
        client.close()
        log.setLevel(level)


@contextlib.contextmanager
def one_line_warnings(command: str) -> Iterator[None]:
    """Show warnings as ``nsdyn COMMAND: warning: message``, one line each."""

    def show(message, category, filename, lineno, file=None, line=None) -> None:
        print(f"nsdyn {command}: warning: {message}", file=file or sys.stderr)

    with warnings.catch_warnings():
        warnings.showwarning = show
        yield


def guarded(command: str, body: Callable[[argparse.Namespace], int], args: argparse.Namespace) -> int:
    """Run ``body(args)`` with one-line warnings; Ctrl-C gives one line and :data:`INTERRUPTED`."""
    with one_line_warnings(command):
        try:
            return body(args)
        except KeyboardInterrupt as exc:
            return interrupted(command, args.checkpoint_dir, getattr(exc, "__notes__", ()))


def interrupted(command: str, checkpoint_dir: str | None, notes: Sequence[str] = ()) -> int:
    """Report a Ctrl-C in one line (with ``notes``, what the command kept); returns the exit status."""
    if checkpoint_dir is not None:
        kept = f"the checkpoints in {checkpoint_dir!r} keep the values done (the same command resumes)"
        kept = "; ".join([kept, *notes])
    elif notes:
        kept = "; ".join(notes)
    else:
        kept = "nothing was kept (with --checkpoint-dir the values done are kept)"
    print(f"nsdyn {command}: interrupted; {kept}", file=sys.stderr)
    return INTERRUPTED
