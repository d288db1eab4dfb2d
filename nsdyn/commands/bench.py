"""``nsdyn bench``: benchmarks of accuracy against cost.

    nsdyn bench work-precision [--quick] [--cases NAME,...] [--solvers NAME,...]
                               [--no-lcp] [--repeats N] [--budget S] --out DIR
    nsdyn bench summary DIR [--target 0.01]
    nsdyn bench folds [--studies fig5,fig6a] [--steps 1000,16000] --out FILE.json

``work-precision`` writes ``DIR/work_precision.csv`` (one row per case, axis,
solver, setting and point; see :data:`nsdyn.workprecision.COLUMNS`),
``DIR/lcp_work_precision.csv`` (per LCP problem), ``DIR/wp_<case>.png`` and
``DIR/wp_lcp.png`` (error against time, log-log). ``folds`` compares the jumps
of sweep studies at several steps per period (:func:`nsdyn.workprecision.fold_shift`).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from nsdyn.errors import ParameterError


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``bench`` subcommand group."""
    p = sub.add_parser(
        "bench",
        help="benchmarks: work-precision diagrams, fold positions against the step",
        description="Benchmarks of accuracy against cost.",
    )
    bench = p.add_subparsers(dest="bench", required=True, metavar="BENCHMARK")
    wp = bench.add_parser(
        "work-precision",
        help="error against run time over step sizes and solver tolerances (CSV and plots)",
        description="Error against run time for every case, over step sizes (tight tolerance) and "
        "solver tolerances (fixed step), and at the LCP level; writes DIR/work_precision.csv and plots.",
    )
    wp.add_argument("--quick", action="store_true", help="a reduced run (a few minutes)")
    wp.add_argument("--cases", default=None, metavar="NAME,...", help="cases to run (default: all)")
    wp.add_argument("--solvers", default=None, metavar="NAME,...", help="solvers (default: every registered)")
    wp.add_argument("--steps", default=None, metavar="N,...", help="steps per time scale of the step axis")
    wp.add_argument("--tols", default=None, metavar="TOL,...", help="tolerances of the tolerance axis")
    wp.add_argument("--repeats", type=int, default=None, metavar="N", help="timed runs per point")
    wp.add_argument("--budget", type=float, default=None, metavar="S", help="time budget of one run [s]")
    wp.add_argument("--no-lcp", action="store_true", help="leave out the LCP level")
    wp.add_argument("--siconos", default=None, metavar="DIR", help="the Siconos LCP collection (LCP level)")
    wp.add_argument("--out", required=True, metavar="DIR", help="output directory")
    wp.set_defaults(_bench=_work_precision)
    su = bench.add_parser(
        "summary",
        help="the numbers and plots of a work-precision table (observed orders, cheapest run within 1 %%)",
        description="Read DIR/work_precision.csv; print its numbers, write summary.json, redraw the plots.",
    )
    su.add_argument("dir", metavar="DIR", help="the --out directory of a work-precision run")
    su.add_argument("--target", type=float, default=0.01, metavar="ERR", help="error target (default 0.01)")
    su.set_defaults(_bench=_summary)
    fo = bench.add_parser(
        "folds",
        help="do the folds of a sweep study move with the step size?",
        description="Run sweep studies (both directions) at several steps per period; compare their jumps.",
    )
    fo.add_argument("--studies", default="fig5,fig6a", metavar="ID,...", help="sweep studies")
    fo.add_argument("--steps", default="1000,16000", metavar="N,...", help="steps per period (first vs last)")
    fo.add_argument("--solver", default="enum", metavar="NAME", help="contact solver")
    fo.add_argument("--out", required=True, metavar="FILE.json", help="output JSON file")
    fo.set_defaults(_bench=_folds)
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``nsdyn bench``."""
    return args._bench(args)


def _numbers(option: str, text: str | None, kind):
    if text is None:
        return None
    try:
        return [kind(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise ParameterError(f"{option} expects comma-separated numbers, got {text!r}") from None


def _default_siconos() -> Path | None:
    here = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "siconos-lcp"
    return here if here.is_dir() else None


def _work_precision(args: argparse.Namespace) -> int:
    from nsdyn import workprecision as wp

    plan = wp.plan(
        cases=args.cases,
        solvers=args.solvers,
        quick=args.quick,
        step_N=_numbers("--steps", args.steps, int),
        tols=_numbers("--tols", args.tols, float),
        repeats=args.repeats,
        budget_s=args.budget,
    )
    out = Path(args.out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ParameterError(f"--out: cannot create {str(out)!r}: {exc.strerror}") from None
    progress = sys.stderr.isatty()
    start = time.perf_counter()
    rows = wp.run_cases(plan, progress=progress, partial=out / "work_precision.csv")
    if not args.no_lcp:
        siconos = args.siconos or _default_siconos()
        lcp_rows = wp.run_lcp(
            plan.solvers,
            plan.tols,
            repeats=plan.repeats,
            quick=args.quick,
            siconos=siconos,
            progress=progress,
        )
        wp.write_lcp_csv(lcp_rows, out / "lcp_work_precision.csv")
        rows += wp.lcp_summary(lcp_rows)
    path = wp.write_csv(rows, out / "work_precision.csv")
    plots = wp.plot_cases(rows, out, plan.cases)
    if not args.no_lcp:
        plots.append(wp.plot_lcp(rows, out / "wp_lcp.png"))
    _write_summary(wp.summarize(rows), out)
    wall = time.perf_counter() - start
    counts = {s: sum(r.status == s for r in rows) for s in ("ok", "unstable", "failed", "skipped")}
    print(
        f"{len(plan.cases)} case(s), {len(plan.solvers)} solver(s): {len(rows)} rows "
        f"({', '.join(f'{n} {s}' for s, n in counts.items())}) in {wall:.1f} s; "
        f"wrote {path} and {len(plots)} plot(s) in {out}"
    )
    return 0


def _write_summary(summary: dict, out: Path) -> None:
    from nsdyn import workprecision as wp

    print(wp.format_summary(summary))
    (out / "summary.json").write_text(json.dumps(summary, indent=1))


def _summary(args: argparse.Namespace) -> int:
    from nsdyn import workprecision as wp

    out = Path(args.dir)
    table = out / "work_precision.csv"
    if not table.is_file():
        raise ParameterError(f"DIR: no work_precision.csv in {str(out)!r}")
    rows = wp.read_csv(table)
    _write_summary(wp.summarize(rows, target=args.target), out)
    plots = wp.plot_cases(rows, out, [c for c in dict.fromkeys(r.case for r in rows) if c in wp.CASES])
    if any(r.case == "lcp_suite" for r in rows):
        plots.append(wp.plot_lcp(rows, out / "wp_lcp.png"))
    print(f"wrote {out / 'summary.json'} and {len(plots)} plot(s)")
    return 0


def _folds(args: argparse.Namespace) -> int:
    from nsdyn import workprecision as wp
    from nsdyn.reproduce import STUDIES

    studies = [s.strip() for s in args.studies.split(",") if s.strip()]
    unknown = [s for s in studies if s not in STUDIES]
    if unknown:
        raise ParameterError(f"unknown studies {unknown}; choices: {', '.join(STUDIES)}")
    steps = _numbers("--steps", args.steps, int)
    if not steps or len(steps) < 2 or min(steps) < 1:
        raise ParameterError(f"--steps needs at least two counts >= 1, got {args.steps!r}")
    results = []
    for sid in studies:
        r = wp.fold_shift(sid, steps, solver=args.solver, progress=sys.stderr.isatty())
        results.append(r)
        for d, shift in r["shift"].items():
            moved = "numbers of folds differ" if math.isinf(shift) else f"largest shift {shift:g} grid steps"
            print(
                f"{sid} {d}: folds at {steps[0]}: {r['folds'][steps[0]][d]}; at {steps[-1]}: "
                f"{r['folds'][steps[-1]][d]}; {moved} (grid step {r['grid_step']:g})"
            )
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(results, indent=1))
    print(f"wrote {out}")
    return 0
