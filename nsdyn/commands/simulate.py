"""``nsdyn simulate``: integrate a model and write its trajectory as CSV.

    nsdyn simulate MODEL [--set NAME=VALUE ...] (--t-end SECONDS | --periods N)
                   [--dt SECONDS | --steps-per-period N] [--solver NAME] [--theta THETA]
                   [--record-every K] --out FILE.csv

The CSV has a header row: ``t``, every generalized coordinate under its name,
then every generalized velocity as ``u_<name>``; one row every ``K`` steps (and
the last). It is written as the run goes, in chunks
(:func:`nsdyn.streaming.simulate_to_csv`): a run of any length holds one
chunk in memory, and a run that fails leaves the rows before it in the file;
on a full disk the rows the file could not take are written to another file,
which the error names.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from nsdyn.commands import add_backend_option
from nsdyn.errors import ParameterError
from nsdyn.modelfile import load_model, parse_assignments
from nsdyn.stepping import DEFAULT_SOLVER
from nsdyn.streaming import simulate_to_csv


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``simulate`` subcommand."""
    p = sub.add_parser("simulate", help="integrate a model and write its trajectory (CSV)")
    p.add_argument("model", metavar="MODEL", help="a model file's path or a bundled model's name")
    p.add_argument(
        "--set", action="append", default=[], metavar="NAME=VALUE", help="a model parameter (SI units)"
    )
    end = p.add_mutually_exclusive_group(required=True)
    end.add_argument("--t-end", type=float, metavar="SECONDS", help="end time [s]")
    end.add_argument(
        "--periods", type=int, metavar="N", help="number of forcing periods (models with a period)"
    )
    step = p.add_mutually_exclusive_group()
    step.add_argument("--dt", type=float, metavar="SECONDS", help="time step [s]")
    step.add_argument("--steps-per-period", type=int, metavar="N", help="time steps per forcing period")
    p.add_argument(
        "--solver", default=None, metavar="NAME",
        help=f"contact solver (default: the model's DEFAULT_SOLVER, else {DEFAULT_SOLVER})"
    )
    p.add_argument(
        "--fallback", default=None, metavar="NAME", help="second solver tried when the first fails"
    )
    add_backend_option(p)
    p.add_argument(
        "--theta",
        type=float,
        default=None,
        metavar="THETA",
        help="Moreau-Jean's theta method for linear springs and dampers, in [0, 1] "
        "(0.5 keeps their energy and is stable for any step; Python path)",
    )
    p.add_argument(
        "--record-every",
        type=int,
        default=1,
        metavar="K",
        help="write every K-th state (and the last; default 1: every step)",
    )
    p.add_argument("--out", required=True, metavar="FILE.csv", help="output CSV file")
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``nsdyn simulate``."""
    model = load_model(args.model)
    scene = model.build(**parse_assignments(model, args.set))
    period = scene.period
    needs_period = args.periods is not None or args.steps_per_period is not None
    if needs_period and period is None:
        raise ParameterError(
            f"model {model.name!r} declares no forcing period, so --periods and "
            "--steps-per-period cannot be used; give --t-end and --dt"
        )
    if args.periods is not None and args.periods < 1:
        raise ParameterError(f"--periods must be >= 1, got {args.periods}")
    if args.steps_per_period is not None:
        if args.steps_per_period < 1:
            raise ParameterError(f"--steps-per-period must be >= 1, got {args.steps_per_period}")
        dt = period / args.steps_per_period
    elif args.dt is not None:
        dt = args.dt
    elif getattr(model.module, "DEFAULT_DT", None) is not None:
        dt = model.module.DEFAULT_DT
    elif period is not None:
        dt = period / 1000
    else:
        raise ParameterError(f"give --dt: model {model.name!r} has no default time step")
    solver = args.solver or getattr(model.module, "DEFAULT_SOLVER", None) or DEFAULT_SOLVER
    from nsdyn.sweep import check_output

    if Path(args.out).suffix.lower() == ".nc":  # a sweep's .nc is NetCDF: this would be CSV under that name
        raise ParameterError(f"--out {args.out!r}: nsdyn simulate writes CSV, not NetCDF; give a .csv name")
    check_output(args.out, inputs=[args.model])  # before the run, not after it
    duration = (
        {"steps": args.periods * (args.steps_per_period or int(round(period / dt)))}
        if args.periods is not None
        else {"t_end": args.t_end}
    )
    done = simulate_to_csv(
        scene, args.out, dt=dt, solver=solver, fallback=args.fallback, backend=args.backend,
        theta=args.theta, record_every=args.record_every, **duration,
    )  # fmt: skip
    s = done.stats
    # the first solver's failures that the fallback solved: said, not passed over
    rescued = f", {s.fallbacks} of them by the fallback {args.fallback}" if s.fallbacks else ""
    print(
        f"{model.name}: {s.steps} steps of {dt:.6g} s, {s.contact_solves} contact solves{rescued} "
        f"({done.settings['solver']}, {done.settings['path']} path), {done.rows} rows written to {args.out}"
    )
    return 0
