"""Per-call overhead of every available solver on the smallest contact problems.

    python benchmarks/solver_overhead.py [--calls 300] [--doc docs/solvers.md]

Two problems, solved with ``solve_contact`` (the time-stepper's call):

- 1x1: one frictionless contact (a ball on the floor), ``G = [1/m]``;
- 4x4: two frictional contacts of a box on a floor (2 normal and 2 tangent rows).

For each solver the median wall time of ``--calls`` calls (after 20 warm-up
calls; ``enum``, ``lemke`` and ``pgs`` run their compiled forms) is printed and
written into the table between the ``overhead`` markers of ``--doc``.
"""

from __future__ import annotations

import argparse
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
    """Median wall time of one ``solve_contact`` call [s]."""
    for _ in range(20):
        solver.solve_contact(problem)
    times = []
    for _ in range(calls):
        t0 = time.perf_counter()
        solver.solve_contact(problem)
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=300)
    parser.add_argument("--doc", default=str(REPO / "docs" / "solvers.md"))
    args = parser.parse_args(argv)
    cases = problems()
    variants = [(name, {}) for name in available()]
    rows = []
    for name, options in variants:
        solver = get_solver(name, **options)
        cells = []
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
            f"Median of {args.calls} calls of `solve_contact`, in microseconds, measured by "
            f"`python benchmarks/solver_overhead.py --calls {args.calls}` on {platform.machine()}, "
            f"Python {platform.python_version()} (2 shared cores: indicative).",
            "",
            "| solver | 1x1 [us] | 4x4 [us] |",
            "|---|---:|---:|",
            *rows,
            "",
            END,
        ]
    )
    doc = Path(args.doc)
    if doc.exists() and START in doc.read_text():
        text = doc.read_text()
        head, rest = text.split(START, 1)
        _, tail = rest.split(END, 1)
        doc.write_text(head + table + tail)
        print(f"updated {doc}", file=sys.stderr)
    else:
        print(f"note: {doc} has no {START} marker; table not written", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
