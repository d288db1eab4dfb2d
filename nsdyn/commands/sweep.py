"""``nsdyn sweep``: a continuation sweep of one model parameter, written as long-form CSV.

    nsdyn sweep MODEL --sweep NAME=START:STOP:STEP [--direction up|down|both]
                [--grid NAME=V1,V2,...]... [--set NAME=VALUE ...]
                [--transient-periods 30] [--record-periods 20] [--steps-per-period 1000]
                [--solver NAME] [--backend auto|python|compiled] [--theta THETA]
                [--jobs N | --scheduler ADDRESS] [--checkpoint-dir DIR]
                --out FILE.csv|FILE.nc

STOP is inclusive; several ranges and single values can be joined with commas
(``--sweep f_ratio=0.8:2:0.01,1.0:1.2:0.0025`` refines 1.0-1.2). The CSV has one
row per direction, swept value, grid combination and recorded period, with the
columns ``direction``, the swept parameter, each grid parameter, ``period``
(0 .. record-periods - 1), then the model's observables (SI units). An output
ending in ``.nc`` is written as NetCDF instead (:meth:`~nsdyn.sweep.SweepResult.to_xarray`).

The output is checked before anything runs and written atomically; if it
cannot be written after all, the results go to the temporary directory and the
message says where. Ctrl-C stops the run with one line and exit status 130,
keeping the checkpoints. A run stopped by an error or by Ctrl-C writes the
values done (the branches finished, and the failing branch's values before its
failure) to ``STEM.partial.SUFFIX`` beside the output, and its line says so.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from nsdyn.checkpoints import check_writable_dir
from nsdyn.commands import add_backend_option, running
from nsdyn.errors import NsdynError, ParameterError
from nsdyn.modelfile import load_model, parse_assignments
from nsdyn.stepping import DEFAULT_SOLVER
from nsdyn.sweep import PARTIAL, BranchResult, SweepResult, check_output, parse_values, save_result, sweep


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``sweep`` subcommand."""
    p = sub.add_parser(
        "sweep",
        help="continuation sweep of a model parameter (long-form CSV)",
        description="A continuation sweep of one model parameter, written as long-form CSV: one row per "
        "direction, swept value, grid combination and recorded period.",
    )
    p.add_argument("model", metavar="MODEL", help="a model file's path or a bundled model's name")
    p.add_argument(
        "--sweep",
        required=True,
        metavar="NAME=START:STOP:STEP",
        help="the swept parameter and its values (STOP inclusive; comma-separated ranges or values)",
    )
    p.add_argument("--direction", choices=("up", "down", "both"), default="up", help="sweep direction(s)")
    p.add_argument(
        "--grid",
        action="append",
        default=[],
        metavar="NAME=V1,V2,...",
        help="a further parameter: each of its values gets its own branches (repeatable)",
    )
    p.add_argument("--set", action="append", default=[], metavar="NAME=VALUE", help="a model parameter")
    p.add_argument("--transient-periods", type=int, default=30, metavar="N", help="periods before recording")
    p.add_argument("--record-periods", type=int, default=20, metavar="N", help="periods recorded per value")
    p.add_argument("--steps-per-period", type=int, default=1000, metavar="N", help="time steps per period")
    p.add_argument("--solver", default=DEFAULT_SOLVER, metavar="NAME", help="contact solver")
    add_backend_option(p)
    p.add_argument(
        "--theta",
        type=float,
        default=None,
        metavar="THETA",
        help="Moreau-Jean's theta method for linear springs and dampers, in [0, 1], as for "
        "nsdyn simulate (0.5 keeps their energy and is stable for any step; Python path)",
    )
    running.add_executor_options(p, default_jobs=1)
    p.add_argument(
        "--checkpoint-dir",
        default=None,
        metavar="DIR",
        help="keep each branch's state here and resume from it",
    )
    p.add_argument(
        "--out", required=True, metavar="FILE.csv", help="output file: CSV, or NetCDF if it ends in .nc"
    )
    return p


def _split(option: str, item: str) -> tuple[str, str]:
    name, sep, value = item.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise ParameterError(f"{option} expects NAME=VALUES, got {item!r}")
    return name.strip(), value.strip()


def run(args: argparse.Namespace) -> int:
    """Run ``nsdyn sweep``."""
    return running.guarded("sweep", _run, args)


def _run(args: argparse.Namespace) -> int:
    model = load_model(args.model)
    param, text = _split("--sweep", args.sweep)
    if param not in model.defaults:
        raise ParameterError(
            f"--sweep: unknown parameter {param!r} for model {model.name!r}; "
            f"its parameters are {sorted(model.defaults)}"
        )
    values = parse_values(param, text)
    grid: dict[str, list] = {}
    for item in args.grid:
        name, vtext = _split("--grid", item)
        if name in grid:
            raise ParameterError(f"--grid {name} is given twice")
        grid[name] = [model.convert(name, v.strip()) for v in vtext.split(",")]
    fixed = parse_assignments(model, args.set)
    inputs = [Path(args.model)] if Path(args.model).is_file() else []
    check_output(args.out, inputs=inputs)
    if args.checkpoint_dir is not None:
        check_writable_dir(args.checkpoint_dir, "--checkpoint-dir")
    start = time.perf_counter()
    done: list[BranchResult] = []
    try:
        with running.executor(args) as executor:
            result = sweep(
                model,
                param,
                values,
                direction=args.direction,
                grid=grid,
                fixed=fixed,
                executor=executor,
                progress=sys.stderr.isatty(),
                theta=args.theta,
                on_branch=done.append,
                **running.run_options(args),
            )
    except BaseException as exc:
        keep_partial(args.out, done, exc)
        raise
    wall = time.perf_counter() - start
    written = save_result(result, args.out)
    steps = sum(r.stats.steps for r in result.branches)
    backends = sorted({r.backend for r in result.branches})
    restored = sum(r.resumed for r in result.branches)
    total = sum(len(r.branch.values) for r in result.branches)
    resumed = f", {restored} of {total} values restored from checkpoints" if args.checkpoint_dir else ""
    print(
        f"{model.name}: {len(result.branches)} branch(es) x {len(values)} values of {param}, "
        f"{steps} steps ({', '.join(backends)}){resumed}, {wall:.1f} s; "
        f"{len(result)} rows written to {written}"
    )
    return 0


def keep_partial(out: str | Path, done: list[BranchResult], exc: BaseException) -> Path | None:
    """Write the values a sweep stopped by ``exc`` had done to ``STEM.partial.SUFFIX`` beside
    ``out``, and say where in a note of ``exc`` (the command's error line shows it).

    The values done are the branches finished before it (``done``) and those of the branch that
    failed, which the error holds (:data:`nsdyn.sweep.PARTIAL`). Returns the file written, or None
    (nothing was done, or nothing could be written: the note says which).
    """
    partial = getattr(exc, PARTIAL, None)
    kept = [*done, *([partial] if partial is not None else [])]
    if not kept:
        return None
    out = Path(out)
    path = out.with_name(f"{out.stem}.partial{out.suffix}")
    try:
        table = SweepResult.from_branches(kept)
        written = save_result(table, path)
    except (OSError, NsdynError) as err:
        exc.add_note(f"the values done could not be kept: {err}")
        return None
    values = sum(len(r.values) for r in kept)
    exc.add_note(
        f"the {values} values done, of {len(kept)} branch(es), are written to {str(written)!r}"
    )
    return written
