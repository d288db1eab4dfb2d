"""The QP reformulation: the family ``qp:<backend>``.

Each member solves a convex quadratic program with one backend: the backends
of `qpsolvers <https://qpsolvers.github.io/qpsolvers/>`_ (``qp:osqp``,
``qp:clarabel``, ``qp:daqp``, ``qp:proxqp``, ``qp:quadprog``, ``qp:highs``,
``qp:piqp``, ``qp:scs``), and two that call the native APIs and keep the
backend's set-up between calls (``qp:osqp-native``, ``qp:clarabel-native``).
Every member is registered; :meth:`available` says whether its backend is
installed.

Standard-form LCP(M, q)
-----------------------
- ``M`` symmetric positive semidefinite: the LCP is the KKT system of

  .. math:: \\min_z \\tfrac12 z^\\top M z + q^\\top z \\quad \\text{s.t. } z \\ge 0

  (the multiplier of :math:`z \\ge 0` is ``w``): exact.
- ``M`` nonsymmetric with a positive semidefinite symmetric part (monotone):
  the LCP is solvable iff the convex QP

  .. math:: \\min_z z^\\top (M z + q) \\quad \\text{s.t. } z \\ge 0,\\; M z + q \\ge 0

  has optimal value 0, and its minimizers are then the solutions.
- Otherwise the QP is nonconvex, which no backend here handles: the status is
  :attr:`~nsdyn.solvers.base.Status.UNSUPPORTED`, without a call.

The data arrive scaled to order one (by the powers of two nearest to ``max|M|``
and ``max|q|``, :func:`~nsdyn.solvers.base.scale_lcp`). After
the backend returns, the candidate is polished by
:func:`~nsdyn.solvers.base.refine_on_support` (an exact solve on the support
it suggests), which turns an interior-point answer into a vertex answer. (OSQP's own
polishing is left off: OSQP 1.1 prints a line on stdout when it finds nothing to
polish, even with ``verbose=False``, and the support solve does the same job.)

Contact form
------------
:meth:`QPSolver.solve_contact` works on the contact problem in the
dimensionless units of :meth:`ContactProblem.scales`:

.. math::

    \\min_\\Lambda \\tfrac12 \\Lambda^\\top G \\Lambda + c^\\top \\Lambda \\quad
    \\text{s.t. } \\Lambda_N \\ge 0 \\text{ (unilateral)},\\;
    -\\beta \\le \\Lambda_T \\le \\beta ,

with bilateral normal impulses free. Its KKT conditions are the contact laws
exactly when every friction bound :math:`\\beta` is known: frictionless
contacts and friction with a given normal force. When :math:`\\beta = \\mu s
\\Lambda_N` depends on the unknown normal impulses, the problem is a fixed
point, solved by one of two strategies (option ``friction``):

- ``"tresca"`` (default): solve the QP above with the bounds frozen at
  :math:`\\mu s \\Lambda_N^{k}` from the last iterate (the first QP has zero
  bounds, i.e. it is the frictionless normal problem), update the bounds,
  repeat (the Tresca/Coulomb fixed point of Panagiotopoulos and Haslinger);
- ``"alternate"``: alternate a normal QP (tangent impulses fixed) and a friction
  QP (normal impulses fixed, bounds from them): a block Gauss-Seidel.

Both stop when :meth:`ContactProblem.residual` is at most ``tol`` (SOLVED),
when the iterates stop moving without that (NOT_CONVERGED), or after
``fixed_point_iter`` rounds (MAX_ITERATIONS). The fixed point is a contraction
for small :math:`\\mu`; for large friction coefficients it may not converge, and
the status says so.

Tolerances
----------
``tol`` is the accepted residual (the LCP natural-map residual or the contact
residual, dimensionless), checked by nsdyn. ``backend_tol`` is handed to the
backend under its own names: OSQP ``eps_abs``/``eps_rel``, Clarabel
``tol_gap_abs``/``tol_gap_rel``/``tol_feas``, DAQP ``primal_tol``/``dual_tol``,
ProxQP and PIQP and SCS ``eps_abs``/``eps_rel``, HiGHS
``primal_feasibility_tolerance``/``dual_feasibility_tolerance`` (at least
1e-10, HiGHS's floor); quadprog is a direct active-set method without one (and
it needs a positive *definite* Hessian).

Kept set-up (the ``-native`` members)
-------------------------------------
``qp:osqp-native`` keeps one ``osqp.OSQP`` object per solver instance. When
the next QP has the same Hessian and constraint matrix, it only calls
``update(q=..., l=..., u=...)``: the KKT factorization is kept and the solve is
warm-started from the last solution. ``qp:clarabel-native`` keeps one
``clarabel.DefaultSolver`` with presolve and structural-zero dropping off (the
conditions under which Clarabel allows data updates) and calls
``update(q=..., b=...)``. Clarabel is an interior-point method: each of its
iterations refactors the KKT matrix anyway, and it does not warm-start; what is
reused is the set-up (equilibration, symbolic analysis, allocations). The cache
belongs to the solver object, so two solvers never share one.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib.util
import os
import sys
import warnings
from collections.abc import Callable
from typing import Any, ClassVar

import numpy as np

from nsdyn.errors import ParameterError

from .base import (
    LCPSolver,
    Status,
    finalize_contact,
    lcp_residual,
    refine_contact,
    refine_on_support,
    warm_impulses,
)

__all__ = ["QPSolver", "QpsolversQP", "OSQPNative", "ClarabelNative", "family", "BACKEND_OPTIONS"]

#: qpsolvers backend name -> the backend's own tolerance and iteration settings.
BACKEND_OPTIONS: dict[str, Callable[[float, int], dict[str, Any]]] = {
    "osqp": lambda tol, it: {
        "eps_abs": tol,
        "eps_rel": tol,
        "max_iter": it,
        "polish": False,
        "raise_error": False,
    },
    "clarabel": lambda tol, it: {"tol_gap_abs": tol, "tol_gap_rel": tol, "tol_feas": tol, "max_iter": it},
    "daqp": lambda tol, it: {"primal_tol": tol, "dual_tol": tol, "iter_limit": it},
    "proxqp": lambda tol, it: {"eps_abs": tol, "eps_rel": 0.0, "max_iter": it},
    "quadprog": lambda tol, it: {},
    "highs": lambda tol, it: {
        "primal_feasibility_tolerance": max(tol, 1e-10),
        "dual_feasibility_tolerance": max(tol, 1e-10),
        "output_flag": False,
        "qp_iteration_limit": it,
    },
    "piqp": lambda tol, it: {"eps_abs": tol, "eps_rel": tol, "max_iter": it},
    "scs": lambda tol, it: {"eps_abs": tol, "eps_rel": tol, "max_iters": it},
}

# backends that take only scipy.sparse matrices (qpsolvers warns on dense input)
_SPARSE_ONLY = {"osqp", "clarabel", "highs", "scs"}
_PIP_NAME = {"proxqp": "proxsuite", "highs": "highspy"}


class QPSolver(LCPSolver):
    """Base of the QP family: the reformulations; subclasses supply :meth:`_qp`."""

    name = "qp"
    requires = "qpsolvers"
    # The reformulations are exact for symmetric PSD and for monotone M, but the backends'
    # numerics are not: on random degenerate instances (singular Hessians, feasible sets
    # without interior) HiGHS, OSQP and quadprog report "no solution" now and then.
    # Declared is what every backend meets: the strictly convex QP of a symmetric PD M.
    exact_for = frozenset({"symmetric-pd"})

    @dataclasses.dataclass(frozen=True)
    class Options:
        """Options of the ``qp:*`` solvers.

        Attributes
        ----------
        tol : float
            Accepted residual (LCP natural map, or contact residual;
            dimensionless), checked by nsdyn after the backend.
        backend_tol : float
            Tolerance handed to the backend under its own option names (see
            the module docstring).
        max_iter : int
            Backend iteration cap.
        friction : {"tresca", "alternate"}
            Strategy for friction bounded by unknown normal impulses.
        fixed_point_iter : int
            Cap on the rounds of that strategy.
        polish : bool
            Refine the backend's answer by an exact solve on its support.
        psd_tol : float
            Relative tolerance of the positive-semidefiniteness test of the
            symmetric part of ``M`` (smallest eigenvalue >= ``-psd_tol * max|M|``).
        """

        tol: float = 1e-6
        backend_tol: float = 1e-9
        max_iter: int = 10000
        friction: str = "tresca"
        fixed_point_iter: int = 100
        polish: bool = True
        psd_tol: float = 1e-10

    def _validate_options(self) -> None:
        super()._validate_options()
        o = self.options
        if o.friction not in ("tresca", "alternate"):
            raise ParameterError(
                f"option `friction` of solver {self.name!r} must be 'tresca' or 'alternate', "
                f"got {o.friction!r}"
            )
        if not o.psd_tol >= 0:
            raise ParameterError(f"option `psd_tol` of solver {self.name!r} must be >= 0, got {o.psd_tol}")
        if not o.backend_tol > 0:
            raise ParameterError(
                f"option `backend_tol` of solver {self.name!r} must be > 0, got {o.backend_tol}"
            )
        if not o.fixed_point_iter >= 1:
            raise ParameterError(
                f"option `fixed_point_iter` of solver {self.name!r} must be >= 1, got {o.fixed_point_iter}"
            )

    # -- the backend call -----------------------------------------------------------
    def _qp(
        self,
        P: np.ndarray,
        q: np.ndarray,
        lb: np.ndarray,
        ub: np.ndarray,
        G: np.ndarray | None = None,
        h: np.ndarray | None = None,
    ) -> tuple[np.ndarray | None, str]:  # pragma: no cover - abstract
        """Solve min 1/2 x'Px + q'x s.t. lb <= x <= ub (entries may be infinite), G x <= h.

        Returns the minimizer (``None`` if the backend found none) and a message,
        empty unless the backend called the point inexact; every answer is checked
        by nsdyn anyway.
        """
        raise NotImplementedError

    def _call(self, *args) -> tuple[np.ndarray | None, str, Status | None]:
        """:meth:`_qp` with the backend's exceptions turned into a status."""
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                x, message = self._qp(*args)
        except Exception as exc:  # a backend may raise anything; report it, do not crash the step
            return None, f"{type(exc).__name__}: {exc}", Status.BACKEND_ERROR
        if x is None or not np.all(np.isfinite(x)):
            return None, message or "the backend found no solution", Status.NOT_CONVERGED
        # a copy: some backends return a read-only array (PIQP) or a view of a buffer
        # that their next solve overwrites, and the iterate is updated in place
        return np.array(x, dtype=float), message, None

    # -- standard form -----------------------------------------------------------------
    def _solve(self, M, q, z0):
        opts = self.options
        n = q.size
        # M and q arrive scaled to order one (LCPSolver.solve)
        if np.all(q >= 0):
            return np.zeros(n), Status.SOLVED, 0, ""
        if not np.any(M):
            return np.zeros(n), Status.INFEASIBLE, 0, "M = 0 and q has a negative entry"
        Ms, qn = M, q
        sym = (Ms + Ms.T) / 2
        if np.linalg.eigvalsh(sym)[0] < -opts.psd_tol:
            return (
                np.zeros(n),
                Status.UNSUPPORTED,
                0,
                (
                    "the symmetric part of M is not positive semidefinite: the QP reformulation "
                    "would be nonconvex"
                ),
            )
        lb, ub = np.zeros(n), np.full(n, np.inf)
        # the symmetric QP when M is symmetric; the feasibility QP otherwise, and as the
        # second try when a backend fails on a singular Hessian without the extra rows
        forms = [(2 * sym, qn, lb, ub, -Ms, qn)]
        if np.max(np.abs(Ms - Ms.T)) <= 1e-12:
            forms.insert(0, (sym, qn, lb, ub))
        # a form is done when its (polished) answer meets tol; a backend's inexact answer
        # (see _qp) that does not, and a backend failure, hand over to the next form
        best = None
        for tries, data in enumerate(forms, start=1):
            x, message, status = self._call(*data)
            if status is not None:
                continue
            z = np.maximum(x, 0.0)
            if opts.polish:
                z = refine_on_support(M, q, z)
            residual = lcp_residual(M, q, z)
            if residual <= opts.tol:
                return z, Status.SOLVED, tries, message
            if best is None or residual < best[1]:
                best = (z, residual, message)
        if best is not None:
            z, residual, message = best
            return (
                z,
                Status.NOT_CONVERGED,
                len(forms),
                f"{message}; residual {residual:.3g} > tol {opts.tol:.3g}",
            )
        if status is Status.NOT_CONVERGED:
            message = f"{message} (for a monotone LCP: infeasible, or the backend failed)"
        return np.zeros(n), status, len(forms), message

    # -- contact form ------------------------------------------------------------------
    def solve_contact(self, problem, impulse0: np.ndarray | None = None):
        """Solve a contact problem in contact form (see the module docstring).

        Parameters
        ----------
        problem : ContactProblem
        impulse0 : ndarray, shape (m,), optional
            Checked as every solver checks it (:func:`~nsdyn.solvers.base.warm_impulses`), then
            ignored (accepted for a uniform interface with ``pgs``).

        Returns
        -------
        ContactSolution
            ``iterations`` counts the QPs solved.
        """
        warm_impulses(impulse0, problem)  # (checked as every solver checks it, then not used)
        opts = self.options
        m = problem.size
        if m == 0:
            return finalize_contact(self.name, problem, np.zeros(0), Status.SOLVED, 0, opts.tol)
        v_ref, p_ref = problem.scales()
        if v_ref == 0:
            return finalize_contact(self.name, problem, np.zeros(m), Status.SOLVED, 0, opts.tol)
        nn = problem.n_normal
        G = problem.G * (p_ref / v_ref)
        G = (G + G.T) / 2
        c = problem.c / v_ref
        if np.linalg.eigvalsh(G)[0] < -opts.psd_tol * float(np.max(np.abs(G))):
            return finalize_contact(
                self.name,
                problem,
                np.full(m, np.nan),
                Status.UNSUPPORTED,
                0,
                opts.tol,
                "the Delassus matrix is not positive semidefinite",
            )
        lb = np.full(m, -np.inf)
        ub = np.full(m, np.inf)
        lb[:nn] = np.where(problem.bilateral, -np.inf, 0.0)
        tangent = np.arange(nn, m)
        normal_of = np.asarray(problem.normal_of)
        coupled = normal_of >= 0
        given = np.asarray(problem.bound, dtype=float) / p_ref
        ub[nn:] = np.where(coupled, 0.0, given)
        lb[nn:] = -ub[nn:]
        rounds = 0
        status, message = Status.SOLVED, ""
        lam = np.zeros(m)
        if not coupled.any():
            x, message, fail = self._call(G, c, lb, ub)
            rounds = 1
            if fail is not None:
                return finalize_contact(self.name, problem, np.full(m, np.nan), fail, 1, opts.tol, message)
            lam = _feasible(problem, x * p_ref) / p_ref
        else:
            mu_s = np.asarray(problem.mu, dtype=float) * np.asarray(problem.sign, dtype=float)
            normal = np.arange(nn)
            status = Status.MAX_ITERATIONS
            message = f"{opts.fixed_point_iter} rounds of the friction fixed point"
            for rounds in range(1, opts.fixed_point_iter + 1):
                previous = lam.copy()
                if opts.friction == "tresca" or rounds == 1:
                    x, msg, fail = self._call(G, c, lb, ub)
                    if fail is None:
                        lam = x
                else:
                    # normal QP with the tangent impulses fixed, then the friction QP
                    x, msg, fail = self._call(
                        G[np.ix_(normal, normal)], c[:nn] + G[:nn, nn:] @ lam[nn:], lb[:nn], ub[:nn]
                    )
                    if fail is None:
                        lam[:nn] = x
                        beta = np.maximum(0.0, mu_s * lam[normal_of.clip(0)])
                        ub[nn:] = np.where(coupled, beta, given)
                        lb[nn:] = -ub[nn:]
                        x, msg, fail = self._call(
                            G[np.ix_(tangent, tangent)], c[nn:] + G[nn:, :nn] @ lam[:nn], lb[nn:], ub[nn:]
                        )
                        if fail is None:
                            lam[nn:] = x
                if fail is not None:
                    return finalize_contact(
                        self.name, problem, np.full(m, np.nan), fail, rounds, opts.tol, msg
                    )
                # the QP bounded the tangent impulses by the normal impulses of the round
                # before; the answer must satisfy the bounds of its own normal impulses
                lam = _feasible(problem, lam * p_ref) / p_ref
                if problem.residual(lam * p_ref) <= opts.tol:
                    status, message = Status.SOLVED, ""
                    break
                if rounds > 1 and np.max(np.abs(lam - previous)) <= opts.backend_tol:
                    status = Status.NOT_CONVERGED
                    message = f"the friction fixed point stalled after {rounds} rounds"
                    break
                beta = np.maximum(0.0, mu_s * lam[normal_of.clip(0)])
                ub[nn:] = np.where(coupled, beta, given)
                lb[nn:] = -ub[nn:]
        impulse = lam * p_ref
        if opts.polish:
            impulse = _feasible(problem, refine_contact(problem, impulse))
            if status is not Status.SOLVED and problem.residual(impulse) <= opts.tol:
                status, message = Status.SOLVED, "solved after polishing"
        return finalize_contact(self.name, problem, impulse, status, rounds, opts.tol, message)


def _feasible(problem, impulse: np.ndarray) -> np.ndarray:
    """Project impulses [N s] onto the sets of the contact laws.

    Unilateral normal impulses onto :math:`\\Lambda_N \\ge 0`, then each tangent
    impulse onto :math:`[-\\beta, \\beta]` with the bound :math:`\\beta \\ge 0` of
    these normal impulses (:meth:`ContactProblem.friction_bound`). A QP backend
    meets its bounds only to its own tolerance, and the Tresca fixed point bounds
    the tangent impulses of a round by the normal impulses of the round before;
    the natural-map residual accepts either violation up to ``tol``, but a
    friction force outside the cone or a pulling normal force is a wrong answer,
    not an inaccurate one. The projection is exact, moves each impulse by no
    more than its violation, and the residual is checked after it.
    """
    out = np.array(impulse, dtype=float)
    nn = problem.n_normal
    out[:nn] = np.where(problem.bilateral, out[:nn], np.maximum(out[:nn], 0.0))
    if problem.n_tangent:
        beta = np.maximum(problem.friction_bound(out), 0.0)
        out[nn:] = np.clip(out[nn:], -beta, beta)
    return out


# -- qpsolvers backends --------------------------------------------------------------------
class QpsolversQP(QPSolver):
    """A QP backend called through :func:`qpsolvers.solve_problem`."""

    backend: ClassVar[str] = ""

    @classmethod
    def available(cls) -> bool:
        """True if qpsolvers and this backend are installed."""
        if importlib.util.find_spec("qpsolvers") is None:
            return False
        import qpsolvers

        return cls.backend in qpsolvers.available_solvers

    def _qp(self, P, q, lb, ub, G=None, h=None):
        import qpsolvers

        if self.backend == "highs":
            _silence_highs_banner()
        if self.backend in _SPARSE_ONLY:
            import scipy.sparse as sp

            P = sp.csc_matrix(P)
            G = None if G is None else sp.csc_matrix(G)
        opts = BACKEND_OPTIONS[self.backend](self.options.backend_tol, self.options.max_iter)
        problem = qpsolvers.Problem(P, q, G, h, None, None, lb, ub)
        solution = qpsolvers.solve_problem(problem, solver=self.backend, verbose=False, **opts)
        if not solution.found:
            # qpsolvers calls "not found" what the native members accept as inexact
            # (Clarabel's AlmostSolved, e.g. on a box of width 1e-9): the last iterate is a
            # candidate like any other, projected, polished and checked by nsdyn
            x = solution.x
            if x is not None and np.all(np.isfinite(x)):
                return x, f"{self.backend} reports no solution; its last iterate was used"
            return None, f"{self.backend} reports no solution"
        return solution.x, ""


@functools.lru_cache(maxsize=1)
def _silence_highs_banner() -> None:
    """HiGHS prints its banner on stdout when the first ``Highs`` object of a process is made;
    make that one with stdout closed, so that ``nsdyn lcp --json`` prints JSON only."""
    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def _qpsolvers_member(backend: str) -> type[QpsolversQP]:
    pip = _PIP_NAME.get(backend, backend)
    return type(
        f"QP_{backend}",
        (QpsolversQP,),
        {
            "name": f"qp:{backend}",
            "backend": backend,
            "requires": f"qpsolvers, {pip}",
            "__doc__": f"The QP reformulation solved by {backend} through qpsolvers.",
            "__module__": __name__,
        },
    )


# -- native APIs that keep the set-up --------------------------------------------------------
def _stack(n: int, lb, ub, G, h):
    """Constraint rows ``l <= A x <= u``: the box, then ``G x <= h``."""
    A = np.eye(n) if G is None else np.vstack([np.eye(n), G])
    low = lb if G is None else np.concatenate([lb, np.full(G.shape[0], -np.inf)])
    up = ub if G is None else np.concatenate([ub, h])
    return A, low, up


#: OSQP's status value for "maximum iterations reached": -2 before osqp 1.0, 7 since
_OSQP_MAX_ITER = (-2, 7)


class OSQPNative(QPSolver):
    """OSQP through its own API, keeping the factorization between calls (``update(q, l, u)``)."""

    name = "qp:osqp-native"
    requires = "osqp"

    def __init__(self, **options: Any):
        super().__init__(**options)
        self._key: tuple | None = None
        self._osqp: Any = None

    @classmethod
    def available(cls) -> bool:
        """True if osqp is installed."""
        return importlib.util.find_spec("osqp") is not None

    def _qp(self, P, q, lb, ub, G=None, h=None):
        import osqp
        import scipy.sparse as sp

        A, low, up = _stack(q.size, lb, ub, G, h)
        key = (P.shape, P.tobytes(), A.shape, A.tobytes())
        if key == self._key:
            self._osqp.update(q=q, l=low, u=up)
        else:
            solver = osqp.OSQP()
            tol = self.options.backend_tol
            solver.setup(
                sp.triu(sp.csc_matrix(P), format="csc"),
                q,
                sp.csc_matrix(A),
                low,
                up,
                eps_abs=tol,
                eps_rel=tol,
                max_iter=self.options.max_iter,
                polish=False,
                verbose=False,
            )
            self._osqp, self._key = solver, key
        result = self._osqp.solve(raise_error=False)
        if result.info.status_val not in (1, 2):  # OSQP_SOLVED, OSQP_SOLVED_INACCURATE
            self._key = None  # do not warm-start from a failed solve
            x = result.x
            if result.info.status_val in _OSQP_MAX_ITER and x is not None and np.all(np.isfinite(x)):
                # maximum iterations (ADMM crawls on a box of width 1e-8): as for the
                # qpsolvers members, the last iterate is a candidate, polished and checked
                return x, f"osqp: {result.info.status}; its last iterate was used"
            return None, f"osqp: {result.info.status}"
        return result.x, ""


class ClarabelNative(QPSolver):
    """Clarabel through its own API, keeping the solver set-up between calls (``update(q, b)``)."""

    name = "qp:clarabel-native"
    requires = "clarabel"

    def __init__(self, **options: Any):
        super().__init__(**options)
        self._key: tuple | None = None
        self._solver: Any = None

    @classmethod
    def available(cls) -> bool:
        """True if clarabel is installed."""
        return importlib.util.find_spec("clarabel") is not None

    def _qp(self, P, q, lb, ub, G=None, h=None):
        import clarabel
        import scipy.sparse as sp

        n = q.size
        # A x + s = b, s >= 0: -x <= -lb, x <= ub (finite entries only), G x <= h
        rows, rhs = [], []
        fin_l, fin_u = np.isfinite(lb), np.isfinite(ub)
        rows.append(-np.eye(n)[fin_l])
        rhs.append(-lb[fin_l])
        rows.append(np.eye(n)[fin_u])
        rhs.append(ub[fin_u])
        if G is not None:
            rows.append(G)
            rhs.append(h)
        A = np.vstack(rows)
        b = np.concatenate(rhs)
        key = (P.shape, P.tobytes(), A.shape, A.tobytes())
        if key == self._key and self._solver.is_data_update_allowed():
            self._solver.update(q=q, b=b)
        else:
            settings = clarabel.DefaultSettings()
            settings.verbose = False
            settings.presolve_enable = False
            settings.input_sparse_dropzeros = False
            tol = self.options.backend_tol
            settings.tol_gap_abs = settings.tol_gap_rel = settings.tol_feas = tol
            settings.max_iter = self.options.max_iter
            self._solver = clarabel.DefaultSolver(
                sp.triu(sp.csc_matrix(P), format="csc"),
                q,
                sp.csc_matrix(A),
                b,
                [clarabel.NonnegativeConeT(A.shape[0])],
                settings,
            )
            self._key = key
        result = self._solver.solve()
        if str(result.status) not in ("Solved", "AlmostSolved"):
            return None, f"clarabel: {result.status}"
        return np.asarray(result.x), ""


#: The qpsolvers backends that take box bounds, in registry order.
QPSOLVERS_BACKENDS = ("osqp", "clarabel", "daqp", "proxqp", "quadprog", "highs", "piqp", "scs")


def family() -> list[type[QPSolver]]:
    """Every member of the ``qp:*`` family (installed or not)."""
    return [_qpsolvers_member(b) for b in QPSOLVERS_BACKENDS] + [OSQPNative, ClarabelNative]
