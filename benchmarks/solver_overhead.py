"""Per-call overhead of every available solver, and time per solve against Siconos's C.

    python benchmarks/solver_overhead.py [--calls 300] [--doc docs/solvers.md]
                                         [--siconos-doc docs/solvers.md] [--clock cpu]

Two problems, solved with ``solve_contact`` (the time-stepper's call):

- 1x1: one frictionless contact (a ball on the floor), ``G = [1/m]``;
- 4x4: two frictional contacts of a box on a floor (2 normal and 2 tangent rows).

For each solver the median wall time of ``--calls`` calls (after 20 warm-up
calls; the solvers with a compiled form run it) is printed and
written into the table between the ``overhead`` markers of ``--doc``, with the
same for ``solve(M, q)`` on a 6x6 positive definite LCP.

Then the time of one ``solve(M, q)`` from Python (median of ``--calls`` calls,
fewer for the large problems) on the problems whose Siconos numerics 4.5 medians
(C, Release build, one thread) are published in :data:`SICONOS_US`: the Siconos
collection files (``../shared/data/siconos-lcp``) and generated problems of the
same kinds and sizes (Murty's example n = 12, a random P-matrix n = 30, a chain
n = 200: the tridiagonal Laplacian plus identity with ``q`` of both signs). The
ratios to the Siconos medians and their geometric means (all pairs that both
solve, and those with n >= 12) go between the ``siconos`` markers of
``--siconos-doc``. Siconos is not run here: its numbers are the published
medians, so the ratios compare two machines and say an order of magnitude.

Each call is timed by the process's CPU time (``time.process_time``, ``--clock
cpu``, the default), which other processes on a shared machine disturb far
less than the wall clock (``--clock wall``); a call does not wait for anything,
so the two agree on a quiet machine. The cost of reading the clock (the median
of two back-to-back readings) is subtracted from each median.

``--crossover`` prints instead the median time per solve of ``enum`` and
``lemke`` on random P-matrix LCPs of n = 2..14 (where ``auto`` switches).
"""

from __future__ import annotations

import argparse
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from nsdyn.solvers import available, get_solver  # noqa: E402

from nsdyn.contact_problem import ContactProblem  # noqa: E402

START, END = "<!-- overhead:start -->", "<!-- overhead:end -->"
SICONOS_START, SICONOS_END = "<!-- siconos:start -->", "<!-- siconos:end -->"

#: Medians of one Siconos numerics 4.5 call [us] (C, Release build, one thread), by solver and
#: problem; ranges are given as their midpoint.
SICONOS_US = {
    "lemke": {
        "lcp_CPS_1": 0.19,
        "lcp_ortiz": 0.31,
        "lcp_trivial": 1.39,
        "lcp_exp_murty2": 3.05,
        "lcp_mmc": 14.0,
        "lcp_tobenna": 249.0,
        "pmatrix30": 14.8,
        "murty12": 825.0,
        "chain200": 4300.0,
    },
    "pgs": {"lcp_mmc": 286.0, "chain200": 206500.0},
    "newton-fb": {"lcp_mmc": 60.0, "pmatrix30": 58.0, "chain200": 7400.0},
}


def siconos_problems() -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """The problems of :data:`SICONOS_US`: collection files (when present) and generated ones."""
    from nsdyn.lcpfile import read_lcp

    out = {}
    directory = REPO.parent / "shared" / "data" / "siconos-lcp"
    for name in sorted({p for table in SICONOS_US.values() for p in table}):
        path = directory / f"{name}.dat"
        if path.exists():
            lcp = read_lcp(path)
            out[name] = (np.asarray(lcp.M, dtype=float), np.asarray(lcp.q, dtype=float))
    n = 12
    out["murty12"] = (
        np.eye(n) + 2.0 * np.triu(np.ones((n, n)), 1),
        -np.array([sum(2.0**k for k in range(i + 1, n + 1)) for i in range(n)]),
    )
    rng = np.random.default_rng(30)
    A = rng.uniform(-1.0, 1.0, (30, 30))
    B = rng.uniform(-1.0, 1.0, (30, 30))
    out["pmatrix30"] = (A @ A.T + np.eye(30) + (B - B.T), rng.uniform(-1.0, 1.0, 30))
    n = 200
    chain = 3.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1)
    out["chain200"] = (chain, np.sin(np.arange(n) * 0.37) - 0.2)
    return out


CLOCK = {"cpu": time.process_time, "wall": time.perf_counter}
clock = time.process_time
_CLOCK_NOTE = {time.process_time: "the process's CPU time", time.perf_counter: "wall time"}


def clock_cost(samples: int = 2000) -> float:
    """Median time between two back-to-back :data:`clock` readings [s] (subtracted from each call's)."""
    times = []
    for _ in range(samples):
        t0 = clock()
        times.append(clock() - t0)
    return statistics.median(times)


def median_solve(solver, M, q, calls: int) -> tuple[float, bool]:
    """Median time of one ``solve(M, q)`` call [s] (:data:`clock`) and whether it solved."""
    result = solver.solve(M, q)
    times = []
    budget = time.perf_counter() + 2.0
    for _ in range(calls):
        t0 = clock()
        solver.solve(M, q)
        times.append(clock() - t0)
        if time.perf_counter() > budget and len(times) >= 5:
            break
    return statistics.median(times) - clock_cost(), result.ok


def siconos_table(calls: int) -> str:
    """The comparison with the Siconos medians, as Markdown between the markers."""
    problems = siconos_problems()
    lines = [
        SICONOS_START,
        "",
        f"Median time of one `solve(M, q)` from Python against the published Siconos numerics 4.5 "
        f"median of the same call in C, measured by `python benchmarks/solver_overhead.py --calls "
        f"{calls}` on {platform.machine()}, Python {platform.python_version()} (2 shared cores; "
        f"{_CLOCK_NOTE[clock]}; Siconos was not run on this machine, so a ratio compares two machines).",
        "",
        "| solver | problem | n | nsdyn [us] | Siconos [us] | ratio |",
        "|---|---|---:|---:|---:|---:|",
    ]
    ratios, large = [], []
    for name, table in SICONOS_US.items():
        solver = get_solver(name)
        for problem, ref in table.items():
            if problem not in problems:
                continue
            M, q = problems[problem]
            t, ok = median_solve(solver, M, q, calls)
            ratio = t * 1e6 / ref
            if ok:
                ratios.append(ratio)
                if q.size >= 12:
                    large.append(ratio)
            cell = f"{ratio:.2f}" if ok else "not solved"
            lines.append(f"| `{name}` | {problem} | {q.size} | {t * 1e6:.1f} | {ref:g} | {cell} |")
            print(lines[-1])

    def gm(values):
        return math.exp(sum(math.log(v) for v in values) / len(values)) if values else math.nan

    lines += [
        "",
        f"Geometric mean of the ratios over the {len(ratios)} pairs that both solve: "
        f"**{gm(ratios):.2f}**; over the {len(large)} with n >= 12: **{gm(large):.2f}**.",
        "",
        SICONOS_END,
    ]
    return "\n".join(lines)


def lcp_overhead(calls: int) -> list[str]:
    """Rows of ``solve(M, q)`` on a 6x6 positive definite LCP, per available solver."""
    rng = np.random.default_rng(6)
    A = rng.uniform(-1.0, 1.0, (6, 6))
    M, q = A @ A.T + np.eye(6), rng.uniform(-1.0, 1.0, 6)
    return [f"{median_solve(get_solver(name), M, q, calls)[0] * 1e6:.1f}" for name in available()]


def crossover(sizes=range(2, 15), count: int = 40) -> list[str]:
    """Median time per ``solve`` of ``enum`` and ``lemke`` on random P-matrix LCPs of each size.

    ``A A^T + I`` plus a skew part, ``q`` uniform in [-1, 1]: about half the unknowns
    positive at the solution, on a support that none of enumeration's guesses need hit
    (the case that sets the crossover of ``auto``).
    """
    rng = np.random.default_rng(11)
    enum, lemke = get_solver("enum"), get_solver("lemke")
    rows = ["| n | enum [us] | lemke [us] | enum supports (median) |", "|---:|---:|---:|---:|"]
    for n in sizes:
        te, tl, tried = [], [], []
        for _ in range(count):
            A = rng.uniform(-1.0, 1.0, (n, n))
            B = rng.uniform(-1.0, 1.0, (n, n))
            M, q = A @ A.T + np.eye(n) + (B - B.T), rng.uniform(-1.0, 1.0, n)
            te.append(median_solve(enum, M, q, 7)[0])
            tl.append(median_solve(lemke, M, q, 7)[0])
            tried.append(enum.solve(M, q).iterations)
        rows.append(
            f"| {n} | {statistics.median(te) * 1e6:.1f} | {statistics.median(tl) * 1e6:.1f} "
            f"| {statistics.median(tried):.0f} |"
        )
        print(rows[-1])
    return rows


def write_between(path: Path, start: str, end: str, table: str) -> None:
    """Replace the text between the markers ``start`` and ``end`` of ``path`` by ``table``."""
    if path.exists() and start in path.read_text():
        text = path.read_text()
        head, rest = text.split(start, 1)
        _, tail = rest.split(end, 1)
        path.write_text(head + table + tail)
        print(f"updated {path}", file=sys.stderr)
    else:
        print(f"note: {path} has no {start} marker; table not written", file=sys.stderr)


def problems() -> dict[str, ContactProblem]:
    """The 1x1 and 4x4 contact problems."""
    one = ContactProblem.from_arrays(np.array([[1.0]]), np.array([-0.5]), 1)
    # a box (m = 1 kg, J = m (w^2 + h^2) / 12, w = 0.2, h = 0.1) on two corners, sliding
    m, J, w, h = 1.0, (0.2**2 + 0.1**2) / 12, 0.2, 0.1
    Minv = np.diag([1 / m, 1 / m, 1 / J])
    corners = [(-w / 2, -h / 2), (w / 2, -h / 2)]
    WN = np.array([[0.0, 1.0, dx] for dx, _ in corners]).T
    WT = np.array([[1.0, 0.0, -dy] for _, dy in corners]).T
    W = np.hstack([WN, WT])
    G = W.T @ Minv @ W
    u = np.array([0.8, -0.3, 0.5])
    c = W.T @ u + W.T @ Minv @ np.array([0.0, -9.81, 0.0]) * 1e-3
    four = ContactProblem.from_arrays(G, c, 2, mu=[0.5, 0.5], normal_of=[0, 1])
    return {"1x1": one, "4x4": four}


def median_call(solver, problem: ContactProblem, calls: int) -> float:
    """Median time of one ``solve_contact`` call [s] (:data:`clock`)."""
    for _ in range(20):
        solver.solve_contact(problem)
    times = []
    for _ in range(calls):
        t0 = clock()
        solver.solve_contact(problem)
        times.append(clock() - t0)
    return statistics.median(times) - clock_cost()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--doc", default=str(REPO / "docs" / "solvers.md"))
    parser.add_argument("--siconos-doc", default=str(REPO / "docs" / "solvers.md"))
    parser.add_argument(
        "--crossover", action="store_true", help="only the enum/lemke crossover table (printed)"
    )
    parser.add_argument("--clock", choices=sorted(CLOCK), default="cpu", help="process CPU time or wall time")
    args = parser.parse_args(argv)
    global clock
    clock = CLOCK[args.clock]
    if args.crossover:
        crossover()
        return 0
    cases = problems()
    variants = [(name, {}) for name in available()]
    rows = []
    lcp_cells = lcp_overhead(args.calls)
    for (name, options), lcp_cell in zip(variants, lcp_cells, strict=True):
        solver = get_solver(name, **options)
        cells = [lcp_cell]
        for problem in cases.values():
            sol = solver.solve_contact(problem)
            t = median_call(solver, problem, args.calls)
            cells.append(f"{t * 1e6:.0f}" + ("" if sol.ok else " (not solved)"))
        label = name
        rows.append(f"| `{label}` | " + " | ".join(cells) + " |")
        print(rows[-1])
    table = "\n".join(
        [
            START,
            "",
            f"Median of {args.calls} calls of `solve(M, q)` (a 6x6 positive definite LCP) and of "
            f"`solve_contact`, in microseconds, measured by "
            f"`python benchmarks/solver_overhead.py --calls {args.calls}` on {platform.machine()}, "
            f"Python {platform.python_version()} (2 shared cores, {_CLOCK_NOTE[clock]}: indicative).",
            "",
            "| solver | solve 6x6 [us] | solve_contact 1x1 [us] | solve_contact 4x4 [us] |",
            "|---|---:|---:|---:|",
            *rows,
            "",
            END,
        ]
    )
    write_between(Path(args.doc), START, END, table)
    write_between(Path(args.siconos_doc), SICONOS_START, SICONOS_END, siconos_table(args.calls))
    return 0


if __name__ == "__main__":
    sys.exit(main())
