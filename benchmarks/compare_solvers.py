"""Compare every available contact solver on a test set, as qpbenchmark reports.

    python benchmarks/compare_solvers.py [--repeats 3] [--out docs/solver-comparison.md]
                                         [--plot docs/_static/solver_profile.png]

Problems
    - the Siconos LCP collection (``../shared/data/siconos-lcp``; skipped if absent);
    - generated families: Murty's exponential example (n = 4..10), the degenerate
      ``I + e e^T`` with a degenerate solution, random P-matrices (symmetric
      ``A A^T + d I`` and nonsymmetric with a positive definite symmetric part) and
      PSD matrices with a feasible point (n = 5, 20, 50), an infeasible
      copositive-plus problem, a banded SPD matrix (n = 200);
    - contact problems recorded from real scenes (bouncing ball, sliding block,
      the rail and stick-slip models if present), solved in contact form
      (``solve_contact``), the path the time-stepper takes.

Settings
    low, medium, high accuracy: ``tol`` = 1e-4, 1e-8, 1e-12 (QP backends get
    ``backend_tol = max(tol / 100, 1e-12)``).

Report
    success rate (status SOLVED *and* the residual, recomputed here, within
    ``tol``); the shifted geometric mean of the solve time (shift 10 ms, a failure
    counted as the time limit of 1 s, as qpbenchmark does), also relative to the
    best solver; a Dolan-More performance profile per setting. Times are the
    minimum over ``--repeats`` runs; the solvers that declare a compiled form
    (``enum``, ``lemke``, ``pgs``, ``auto``, ``newton-fb``, ``newton-min``) run it
    (compiled before timing). Next to the success rate, the
    time per call: its geometric mean over the problems the solver solved, and
    its median over all problems (one call of ``solve`` or ``solve_contact``
    from Python, everything included).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from nsdyn.solvers import available  # noqa: E402
from nsdyn.solvers.base import lcp_residual  # noqa: E402

from nsdyn.contact_problem import ContactProblem  # noqa: E402
from nsdyn.lcp_suite import Problem, generated_problems, scene_problems, solver_at_tolerance  # noqa: E402
from nsdyn.lcp_suite import siconos_problems as _siconos  # noqa: E402

SETTINGS = {"low": 1e-4, "medium": 1e-8, "high": 1e-12}
SHIFT_S = 10e-3
TIME_LIMIT_S = 1.0


def siconos_problems() -> list[Problem]:
    return _siconos(REPO.parent / "shared" / "data" / "siconos-lcp")


# -- running -----------------------------------------------------------------------------
def make_solver(name: str, tol: float):
    return solver_at_tolerance(name, tol)


def run_one(solver, problem: Problem, tol: float, repeats: int) -> tuple[bool, float, float]:
    """(success, time [s], residual) of one solver on one problem."""
    best = math.inf
    residual = math.inf
    ok = False
    for _ in range(repeats):
        t0 = time.perf_counter()
        if problem.contact is not None:
            sol = solver.solve_contact(problem.contact)
            elapsed = time.perf_counter() - t0
            residual = problem.contact.residual(sol.impulse)
        else:
            sol = solver.solve(problem.M, problem.q)
            elapsed = time.perf_counter() - t0
            residual = lcp_residual(problem.M, problem.q, sol.z)
        ok = bool(sol.ok and residual <= tol)
        best = min(best, elapsed)
        if elapsed > TIME_LIMIT_S:
            break
    return ok, best, residual


def shifted_geometric_mean(times: list[float], shift: float = SHIFT_S) -> float:
    """qpbenchmark's shifted geometric mean [s]."""
    logs = [math.log(t + shift) for t in times]
    return math.exp(sum(logs) / len(logs)) - shift


def performance_profile(times: dict[str, list[float]], ok: dict[str, list[bool]]):
    """Dolan-More: tau grid and, per solver, the fraction of problems within tau of the best."""
    names = list(times)
    T = np.array([[t if s else np.inf for t, s in zip(times[n], ok[n], strict=True)] for n in names])
    best = np.min(T, axis=0)
    solved_by_someone = np.isfinite(best)
    ratios = T[:, solved_by_someone] / best[solved_by_someone]
    finite = ratios[np.isfinite(ratios)]
    tau = np.logspace(0, np.log10(max(2.0, float(finite.max()) * 1.5 if finite.size else 2.0)), 200)
    total = T.shape[1]
    profile = {n: [(ratios[i] <= t).sum() / total for t in tau] for i, n in enumerate(names)}
    return tau, profile


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(REPO / "docs" / "solver-comparison.md"))
    parser.add_argument("--plot", default=str(REPO / "docs" / "_static" / "solver_profile.png"))
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    rng = np.random.default_rng(args.seed)
    problems = siconos_problems() + generated_problems(rng) + scene_problems()
    names = available()
    print(f"{len(problems)} problems, {len(names)} solvers: {', '.join(names)}", file=sys.stderr)
    # compile (or load) the compiled forms before timing
    compiled_names = [n for n in names if solver_at_tolerance(n, 1e-8).compiled_form() is not None]
    for name in compiled_names:
        make_solver(name, 1e-8).solve(np.eye(2), -np.ones(2))
        make_solver(name, 1e-8).solve_contact(ContactProblem.from_arrays(np.eye(1), [-1.0], 1))

    results: dict[str, dict[str, dict[str, tuple[bool, float, float]]]] = {}
    for setting, tol in SETTINGS.items():
        results[setting] = {}
        for name in names:
            solver = make_solver(name, tol)
            row = {}
            for p in problems:
                row[p.name] = run_one(solver, p, tol, args.repeats)
            results[setting][name] = row
            solved = sum(v[0] for v in row.values())
            print(f"{setting:6s} {name:20s} {solved}/{len(problems)}", file=sys.stderr)

    write_report(args, problems, names, results)
    plot_profiles(args.plot, problems, names, results)
    return 0


def _times(row, problems):
    return [row[p.name][1] if row[p.name][0] else TIME_LIMIT_S for p in problems]


def write_report(args, problems, names, results) -> None:
    compiled_names = [n for n in names if solver_at_tolerance(n, 1e-8).compiled_form() is not None]
    families: dict[str, list[Problem]] = {}
    for p in problems:
        families.setdefault(p.family, []).append(p)
    lines = [
        "# Solver comparison",
        "",
        "Generated by `benchmarks/compare_solvers.py` (do not edit by hand):",
        "",
        "```bash",
        f"python benchmarks/compare_solvers.py --repeats {args.repeats} --seed {args.seed}",
        "```",
        "",
        f"Machine: {platform.machine()}, {platform.python_implementation()} {platform.python_version()}, "
        f"numpy {np.__version__}; 2 cores shared with other jobs, so times are indicative.",
        "",
        f"{len(problems)} problems: "
        + ", ".join(f"{fam} ({len(ps)})" for fam, ps in families.items())
        + ". Contact problems from scenes are solved in contact form (`solve_contact`), "
        "the others in standard form (`solve`).",
        "",
        "Success: status `solved` and the residual, recomputed by the script, at most `tol`. "
        f"Time: shifted geometric mean (shift {SHIFT_S * 1e3:.0f} ms; a failure counts as "
        f"{TIME_LIMIT_S:.0f} s), and the same relative to the best solver of the setting (1.0 = best). "
        f"Each time is the minimum of {args.repeats} runs; "
        f"{', '.join(f'`{n}`' for n in compiled_names)} run their compiled forms.",
        "",
        "![Performance profiles](_static/solver_profile.png)",
        "",
    ]
    for setting, tol in SETTINGS.items():
        rows = results[setting]
        sgm = {n: shifted_geometric_mean(_times(rows[n], problems)) for n in names}
        best = min(sgm.values())
        lines += [
            f"## {setting.capitalize()} accuracy (tol = {tol:g})",
            "",
            "| solver | success rate | shifted GM time [ms] | relative | time per call, GM over solved [us] "
            "| median time per call [us] |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for n in sorted(names, key=lambda k: (-sum(v[0] for v in rows[k].values()), sgm[k])):
            rate = 100.0 * sum(v[0] for v in rows[n].values()) / len(problems)
            per_call = [v[1] for v in rows[n].values() if v[0]]
            gm = math.exp(sum(math.log(t) for t in per_call) / len(per_call)) if per_call else math.nan
            median = float(np.median([v[1] for v in rows[n].values()]))
            lines.append(
                f"| `{n}` | {rate:.0f}% | {sgm[n] * 1e3:.3f} | {sgm[n] / best:.1f} | {gm * 1e6:.1f} "
                f"| {median * 1e6:.1f} |"
            )
        lines += [
            "",
            "Solved per family:",
            "",
            "| solver | " + " | ".join(families) + " |",
            "|---|" + "---:|" * len(families),
        ]
        for n in names:
            cells = [f"{sum(rows[n][p.name][0] for p in ps)}/{len(ps)}" for ps in families.values()]
            lines.append(f"| `{n}` | " + " | ".join(cells) + " |")
        lines.append("")
    lines += [
        "## Reading the numbers",
        "",
        "- Nobody may solve `infeasible_copositive_plus` and `lcp_Pang_isolated_sol_perturbed`: both "
        "have no solution. The best possible success rate is therefore below 100%.",
        "- `enum` refuses n > 16 (`max_size`), PGS cannot start on a zero diagonal, and the QP family "
        "refuses matrices with an indefinite symmetric part (nonconvex QP): those are designed "
        "failures, see the [solver pages](solvers.md).",
        "- At tol = 1e-12 the residual is at the level of round-off for the larger problems; "
        "methods that finish with an exact solve on a support (Lemke, enum, the polished QP, "
        "PGS and Newton after their support solve) keep succeeding, the others cannot.",
        "- The time of one `solve(M, q)` from Python against the published medians of Siconos's "
        "C call (numerics 4.5) on the same collection files and generated problems of the same "
        "kinds and sizes is in the section *Against Siconos's C* of the [solvers page](solvers.md), "
        "measured by `python benchmarks/solver_overhead.py --calls 300`.",
        "",
    ]
    Path(args.out).write_text("\n".join(lines))
    print(f"wrote {args.out}", file=sys.stderr)


def plot_profiles(path: str, problems, names, results) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SETTINGS), figsize=(15, 4.8), sharey=True)
    cmap = plt.get_cmap("tab20")
    for ax, (setting, tol) in zip(axes, SETTINGS.items(), strict=True):
        rows = results[setting]
        times = {n: [rows[n][p.name][1] for p in problems] for n in names}
        ok = {n: [rows[n][p.name][0] for p in problems] for n in names}
        tau, profile = performance_profile(times, ok)
        for i, n in enumerate(names):
            ax.step(tau, profile[n], where="post", label=n, color=cmap(i % 20), lw=1.4)
        ax.set_xscale("log", base=2)
        ax.set_title(f"{setting} accuracy (tol = {tol:g})")
        ax.set_xlabel(r"$\tau$ (time / best time)")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("fraction of problems solved within $\\tau$ of the best")
    axes[-1].legend(loc="lower right", fontsize=7, ncol=2)
    fig.suptitle("Dolan-More performance profiles of the nsdyn contact solvers")
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    print(f"wrote {path}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
