"""``nsdyn lcp``: solve one LCP read from a Siconos ``.dat`` file.

    nsdyn lcp FILE [--solver NAME] [--tol TOL] [--json]

Prints the status, the solution ``z``, ``w = M z + q``, the residual, the
iteration count and the solve time; ``--json`` prints one JSON object with the
keys ``solver``, ``status``, ``z``, ``w``, ``residual``, ``iterations``,
``time_s`` (and ``file``, ``n``, ``message``), strict JSON (a value that is
not finite, as the residual of a failed solve may be, is ``null``). The exit status is 0 when the
problem was solved, 1 when it was not, 2 on a usage or file error.

The problem is solved twice (:func:`timed_solve`): the first call compiles the
solver's kernel (numba) or imports its backend, and the time reported, ``time_s``
[s], is the wall time of the second call, the solve alone.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

import numpy as np

from nsdyn.lcpfile import read_lcp
from nsdyn.solvers import LCPResult, LCPSolver, get_solver

#: The solver used when ``--solver`` is not given.
DEFAULT_LCP_SOLVER = "lemke"


def _finite(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _finite(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_finite(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def strict_json(value: Any) -> str:
    """``value`` as JSON that strict readers accept: NaN and infinities become ``null``."""
    return json.dumps(_finite(value), allow_nan=False)


def timed_solve(solver: LCPSolver, M: np.ndarray, q: np.ndarray) -> LCPResult:
    """Solve LCP(M, q) after a warm-up solve of the same problem, so that ``time_s`` is the solve alone.

    The first call of a solver in a process compiles its kernel (numba, seconds)
    or imports its backend; that call's answer is discarded.

    Parameters
    ----------
    solver : LCPSolver
    M : ndarray, shape (n, n)
        The LCP matrix.
    q : ndarray, shape (n,)
        The LCP vector.

    Returns
    -------
    LCPResult
        The second call's, whose ``time_s`` [s] is the wall time of that solve.
    """
    solver.solve(M, q)  # warm-up: compilation and imports
    return solver.solve(M, q)


def add_parser(sub: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Register the ``lcp`` subcommand."""
    p = sub.add_parser(
        "lcp",
        help="solve an LCP from a Siconos .dat file",
        description="Solve an LCP read from a Siconos .dat file. The reported time (time_s in --json) "
        "is the wall time of the solve alone [s]: the problem is solved once first, to compile the "
        "solver's kernel or import its backend, and the second solve is timed and reported.",
    )
    p.add_argument("file", metavar="FILE", help="the .dat file")
    p.add_argument(
        "--solver",
        default=DEFAULT_LCP_SOLVER,
        metavar="NAME",
        help=f"solver name (default {DEFAULT_LCP_SOLVER}; see `nsdyn solvers`)",
    )
    p.add_argument(
        "--tol", type=float, default=None, metavar="TOL", help="accepted residual (solver default)"
    )
    p.add_argument(
        "--json",
        action="store_true",
        help="print one JSON object (time_s: the solve alone, after a warm-up solve, in seconds)",
    )
    return p


def run(args: argparse.Namespace) -> int:
    """Run ``nsdyn lcp``; 0 if solved, 1 if not."""
    lcp = read_lcp(args.file)
    options = {} if args.tol is None else {"tol": args.tol}
    solver = get_solver(args.solver, **options)
    result = timed_solve(solver, lcp.M, lcp.q)
    if args.json:
        out = result.to_dict()
        out.update(file=str(args.file), n=lcp.size, message=result.message)
        print(strict_json(out))
    else:
        with np.printoptions(precision=10, suppress=False, linewidth=100):
            print(f"{lcp.name} (n = {lcp.size}): {result.describe()}")
            print(f"z = {result.z}")
            print(f"w = {result.w}")
            print(f"solve time {result.time_s * 1e3:.3f} ms (after a warm-up solve)")
    return 0 if result.ok else 1
