"""The LCP problem set of the solver comparison, and solvers configured at a tolerance.

The same problems serve ``benchmarks/compare_solvers.py`` (success rates and
performance profiles) and the LCP level of the work-precision benchmark
(:mod:`nsdyn.workprecision`: residual reached against time):

- the Siconos LCP collection (:func:`siconos_problems`, read from a folder);
- generated families (:func:`generated_problems`): Murty's exponential example
  (n = 4..10), the degenerate ``I + e e^T`` with a degenerate solution, random
  P-matrices (symmetric ``A A^T + d I`` and nonsymmetric with a positive
  definite symmetric part) and PSD matrices with a feasible point (n = 5, 20,
  50), an infeasible copositive-plus problem, a banded SPD matrix (n = 200);
- contact problems recorded from real scenes (:func:`scene_problems`), solved
  in contact form (``solve_contact``), the path the time-stepper takes.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np

from nsdyn.contact_problem import ContactProblem
from nsdyn.lcpfile import read_lcp
from nsdyn.solvers import LCPSolver, get_solver, lcp_residual, solver_class

__all__ = [
    "Problem",
    "generated_problems",
    "murty",
    "scene_problems",
    "siconos_problems",
    "solver_at_tolerance",
]


@dataclasses.dataclass
class Problem:
    """One benchmark problem: an LCP ``(M, q)`` or a contact problem.

    Attributes
    ----------
    name, family : str
    M : ndarray, shape (n, n), or None
    q : ndarray, shape (n,), or None
    contact : ContactProblem or None
        Set for problems recorded from scenes (then ``M`` and ``q`` are None).
    """

    name: str
    family: str
    M: np.ndarray | None = None
    q: np.ndarray | None = None
    contact: ContactProblem | None = None

    @property
    def size(self) -> int:
        """Number of unknowns."""
        return self.contact.size if self.contact is not None else self.q.size

    def solve(self, solver: LCPSolver):
        """Solve with ``solver``; returns ``(solution, residual)``, the residual recomputed here.

        Standard-form problems go to ``solver.solve`` and are measured by
        :func:`~nsdyn.solvers.lcp_residual`; contact problems go to
        ``solver.solve_contact`` and are measured by the problem's contact residual.
        """
        if self.contact is not None:
            sol = solver.solve_contact(self.contact)
            return sol, float(self.contact.residual(sol.impulse))
        sol = solver.solve(self.M, self.q)
        return sol, float(lcp_residual(self.M, self.q, sol.z))


def siconos_problems(folder: str | Path) -> list[Problem]:
    """The ``*.dat`` problems of the Siconos LCP collection in ``folder`` (empty, with a note, if absent)."""
    folder = Path(folder)
    if not folder.is_dir():
        print(f"note: {folder} is absent, the Siconos collection is skipped", file=sys.stderr)
        return []
    out = []
    for path in sorted(folder.glob("*.dat")):
        lcp = read_lcp(path)
        out.append(Problem(lcp.name, "siconos", lcp.M, lcp.q))
    return out


def murty(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Murty's example (1988, ch. 6): Lemke needs 2^n pivots."""
    M = np.eye(n) + 2.0 * np.triu(np.ones((n, n)), 1)
    q = -np.array([sum(2.0**k for k in range(i + 1, n + 1)) for i in range(n)])
    return M, q


def generated_problems(rng: np.random.Generator) -> list[Problem]:
    """The generated families (see the module docstring), drawn from ``rng``."""
    out = []
    for n in range(4, 11):
        out.append(Problem(f"murty_{n}", "murty", *murty(n)))
    for n in (5, 10, 20):
        M = np.eye(n) + np.ones((n, n))
        z = np.zeros(n)
        z[: n // 2] = 1.0  # w = 0 everywhere: z_i = w_i = 0 on the second half
        out.append(Problem(f"degenerate_{n}", "degenerate", M, -M @ z))
    for n in (5, 20, 50):
        A = rng.standard_normal((n, n))
        M = A @ A.T / n + 0.1 * np.eye(n)
        out.append(Problem(f"p_sym_{n}", "P-matrix", M, rng.standard_normal(n)))
        B = rng.standard_normal((n, n))
        out.append(Problem(f"p_nonsym_{n}", "P-matrix", M + (B - B.T) / n, rng.standard_normal(n)))
        k = max(1, n // 2)
        A = rng.standard_normal((n, k))
        M = A @ A.T / n
        support = rng.random(n) < 0.5
        z = np.where(support, rng.uniform(0.1, 2.0, n), 0.0)
        w = np.where(support, 0.0, rng.uniform(0.0, 2.0, n))
        out.append(Problem(f"psd_{n}", "PSD feasible", M, w - M @ z))
    M = np.array([[1.0, -1.0], [-1.0, 1.0]])
    out.append(Problem("infeasible_copositive_plus", "infeasible", M, np.array([-1.0, -1.0])))
    n = 200
    M = 4.0 * np.eye(n) - np.eye(n, k=1) - np.eye(n, k=-1) + 0.5 * (np.eye(n, k=2) + np.eye(n, k=-2))
    out.append(Problem("banded_spd_200", "banded SPD", M, rng.standard_normal(n)))
    return out


def box_on_floor():
    """A sliding, rocking box on a floor: two frictional corner contacts (4 x 4 problems)."""
    import nsdyn

    b = nsdyn.SceneBuilder("box_on_floor")
    m, w, h, g = 1.0, 0.2, 0.1, 9.81
    box = b.rigid_body("box", mass=m, inertia=m * (w**2 + h**2) / 12, x="bx", y="by", angle="th")
    floor = b.fixed_point()
    for side, dx in (("left", -w / 2), ("right", w / 2)):
        gap = b.gap(f"box_{side}", floor, box.point(dx, -h / 2))
        b.unilateral(f"box_{side}", gap, restitution=0.0, friction=0.5)
    b.constant_force("gravity", {"by": -m * g})
    b.initial(q={"by": h / 2 + 0.01, "th": 0.2}, u={"bx": 1.5, "th": -2.0})
    return b.build()


def scene_problems(per_scene: int = 4) -> list[Problem]:
    """Up to ``per_scene`` distinct contact problems met by the time-stepper on each model scene."""
    import nsdyn
    from nsdyn.errors import ModelError
    from nsdyn.modelfile import load_model
    from nsdyn.solvers.enumeration import Enumeration

    recorded: list[ContactProblem] = []

    class Recorder(Enumeration):
        name = "recorder"

        def solve_contact(self, problem, impulse0=None):
            recorded.append(problem)
            return super().solve_contact(problem)

    out = []
    runs = [
        ("bouncing_ball", 1e-3, 2.0),
        ("sliding_block", 1e-3, 0.6),
        ("rail", 1e-3, 1.0),
        ("stick_slip", 1e-3, 1.0),
        ("box_on_floor", 1e-3, 0.5),
    ]
    for model, dt, t_end in runs:
        try:
            scene = box_on_floor() if model == "box_on_floor" else load_model(model).build()
        except (ModelError, TypeError) as exc:
            print(f"note: model {model} skipped ({exc})", file=sys.stderr)
            continue
        recorded.clear()
        try:
            nsdyn.simulate(scene, dt=dt, t_end=t_end, solver=Recorder())
        except nsdyn.NsdynError as exc:
            print(f"note: model {model} stopped early ({exc})", file=sys.stderr)
        distinct = []
        for p in recorded:
            if all(p.size != d.size or not np.allclose(p.c, d.c, rtol=1e-3) for d in distinct):
                distinct.append(p)
        picks = np.linspace(0, len(distinct) - 1, min(per_scene, len(distinct))).astype(int)
        for j, i in enumerate(sorted(set(picks))):
            out.append(Problem(f"{model}_{j}", "contact (scene)", contact=distinct[i]))
    return out


def solver_at_tolerance(name: str, tol: float, **options) -> LCPSolver:
    """The solver ``name`` set to accept residuals up to ``tol``.

    The QP backends get ``backend_tol = max(tol / 100, 1e-12)`` (their own
    stopping tolerance, e.g. OSQP's and Clarabel's ``eps``), so that a
    converged backend answer passes nsdyn's check at ``tol``. (``enum``,
    ``lemke`` and ``pgs`` always run their compiled forms.)

    Parameters
    ----------
    name : str
        A registry name.
    tol : float
        The accepted residual (dimensionless), > 0.
    **options
        Further solver options (``polish=False``, ...).
    """
    from nsdyn.solvers.qp import QPSolver

    cls = solver_class(name)
    opts: dict = {"tol": tol}
    if issubclass(cls, QPSolver):
        opts["backend_tol"] = max(tol / 100, 1e-12)
    opts.update(options)
    return get_solver(name, **opts)
