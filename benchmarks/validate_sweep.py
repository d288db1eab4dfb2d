"""Compiled kernel == Python path over whole sweeps of the paper's studies.

    python benchmarks/validate_sweep.py fig6a fig9c --scale 0.1 [--solver enum] [--jobs 2]

For each study (reduced by ``Study.scaled(scale)``: fewer values, periods and
steps per period, the same continuation), every branch is run on both
backends; the script prints the largest relative difference of the
observables and of the continuation states, and whether the statistics agree.
The contract is <= 1e-12; the kernels reproduce numpy's arithmetic, so the
difference is expected to be 0. The Python path costs ~0.3 ms per step, so the
reduced sizes are what makes this feasible (``--scale 1`` is ~1e7 steps per
study: a day of Python).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from nsdyn.reproduce import STUDIES
from nsdyn.sweep import run_branches


def max_rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    scale = np.maximum(np.abs(a), np.abs(b))
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, np.abs(a - b) / scale, 0.0)
    return float(rel.max()) if rel.size else 0.0


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("studies", nargs="+", help="study ids (see nsdyn reproduce) or 'all'")
    p.add_argument("--scale", type=float, default=0.1, help="Study.scaled(scale) (default 0.1)")
    p.add_argument("--solver", default="enum")
    p.add_argument("--jobs", type=int, default=None, help="worker processes for the Python branches")
    args = p.parse_args(argv)
    ids = list(STUDIES) if args.studies == ["all"] else args.studies
    worst = 0.0
    for sid in ids:
        study = STUDIES[sid].scaled(args.scale)
        if study.sweep is None:
            continue
        t = time.perf_counter()
        fast = run_branches(study.branches(args.solver, "compiled"))
        t_fast = time.perf_counter() - t
        t = time.perf_counter()
        ref = run_branches(study.branches(args.solver, "python"), executor=args.jobs)
        t_ref = time.perf_counter() - t
        steps = sum(r.stats.steps for r in ref)
        rel = max(
            max(max_rel(f.values, r.values), max_rel(f.q, r.q), max_rel(f.u, r.u))
            for f, r in zip(fast, ref, strict=True)
        )
        same_stats = all(f.stats == r.stats for f, r in zip(fast, ref, strict=True))
        same_active = all(np.array_equal(f.active, r.active) for f, r in zip(fast, ref, strict=True))
        worst = max(worst, rel)
        n_values = sum(len(b.values) for b in study.branches(args.solver, "compiled"))
        print(
            f"{sid}: {len(fast)} branches, {n_values} values, {steps} steps; max relative difference "
            f"{rel:.3g}; stats equal {same_stats}; active sets equal {same_active}; "
            f"compiled {t_fast:.1f} s, python {t_ref:.1f} s"
        )
    print(f"worst relative difference: {worst:.3g} (contract: <= 1e-12)")
    return 0 if worst <= 1e-12 else 1


if __name__ == "__main__":
    raise SystemExit(main())
