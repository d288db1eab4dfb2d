"""Compiled kernel against the Python path over whole sweeps of the paper's studies.

    python benchmarks/validate_sweep.py fig6a fig9c --scale 0.1 [--solver enum] [--jobs 2]

For each study (reduced by ``Study.scaled(scale)``: fewer values, periods and
steps per period, the same continuation), every branch is run on both
backends; the script prints the largest relative difference of the
observables and of the continuation states, whether the statistics and the
active sets agree, and whether the band edges agree. The contract
(docs/performance.md): on non-chaotic studies a relative difference <= 1e-9;
on chaotic ones (``--chaotic``, default fig9b), where single samples part
ways, the band edges (first and last values of each run of values whose
recorded periods differ) within one grid step. The Python path costs a few
tens of microseconds per step, so the reduced sizes are what makes this
feasible.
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


def band_edges(values: np.ndarray, n_values: int, spread: float = 1e-6) -> list[int]:
    """Indices where a run of values whose recorded periods differ (a band) starts or ends."""
    rows = values.reshape(n_values, -1, values.shape[-1])
    lo, hi = rows.min(axis=1), rows.max(axis=1)
    scale = np.maximum(np.abs(hi), np.abs(lo))
    band = np.any(hi - lo > spread * np.maximum(scale, 1e-300), axis=1).astype(int)
    return list(np.nonzero(np.diff(np.concatenate([[0], band, [0]])))[0])


def edges_agree(a: list[int], b: list[int]) -> bool:
    """The same number of band edges, each within one grid step."""
    return len(a) == len(b) and all(abs(x - y) <= 1 for x, y in zip(a, b, strict=True))


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("studies", nargs="+", help="study ids (see nsdyn reproduce) or 'all'")
    p.add_argument("--scale", type=float, default=0.1, help="Study.scaled(scale) (default 0.1)")
    p.add_argument("--solver", default="enum")
    p.add_argument("--jobs", type=int, default=None, help="worker processes for the Python branches")
    p.add_argument("--chaotic", default="fig9b", help="comma-separated studies judged by their band edges")
    args = p.parse_args(argv)
    chaotic = set(args.chaotic.split(",")) if args.chaotic else set()
    ok = True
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
        counts = ("steps", "contact_solves", "solver_iterations", "failures", "fallbacks")
        same_stats = all(
            all(getattr(f.stats, k) == getattr(r.stats, k) for k in counts)
            for f, r in zip(fast, ref, strict=True)
        )
        same_active = all(np.array_equal(f.active, r.active) for f, r in zip(fast, ref, strict=True))
        branches = study.branches(args.solver, "compiled")
        edges = all(
            edges_agree(band_edges(f.values, len(b.values)), band_edges(r.values, len(b.values)))
            for f, r, b in zip(fast, ref, branches, strict=True)
        )
        n_values = sum(len(b.values) for b in branches)
        if sid in chaotic:
            ok = ok and edges
        else:
            worst = max(worst, rel)
            ok = ok and rel <= 1e-9 and same_active
        print(
            f"{sid}{' (chaotic)' if sid in chaotic else ''}: {len(fast)} branches, {n_values} values, "
            f"{steps} steps; max relative difference {rel:.3g}; counts equal {same_stats}; "
            f"active sets equal {same_active}; band edges within a grid step {edges}; "
            f"compiled {t_fast:.1f} s, python {t_ref:.1f} s"
        )
    print(f"worst relative difference of the non-chaotic studies: {worst:.3g} (contract: <= 1e-9)")
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
