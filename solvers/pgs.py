"""Projected Gauss-Seidel with over-relaxation (``pgs``).

Standard form
-------------
One sweep updates each unknown in turn with the latest values of the others:

.. math::

    w_i = q_i + \\sum_j M_{ij} z_j, \\qquad
    z_i \\leftarrow \\max\\Big(0,\\; z_i - \\frac{\\omega}{M_{ii}}\\, w_i\\Big).

It converges for symmetric positive definite ``M`` and
:math:`0 < \\omega < 2` (Cryer 1971), and in practice for many diagonally
dominant matrices; it cannot start on a zero or negative diagonal entry
(:attr:`~nsdyn.solvers.base.Status.NUMERICAL_FAILURE`).

Contact form (prox / SOR, the Glocker school)
---------------------------------------------
:meth:`PGS.solve_contact` works on the contact problem directly, in the
dimensionless units of :meth:`ContactProblem.scales`. Per active contact,
first the normal row, then its tangent rows (rows with a given friction bound
come last), with :math:`r_i = \\omega / G_{ii}`:

.. math::

    \\Lambda_N &\\leftarrow \\max(0,\\; \\Lambda_N - r_N \\xi_N)
        \\quad (\\text{bilateral: no projection}), \\\\
    \\Lambda_T &\\leftarrow \\operatorname{clip}(\\Lambda_T - r_T \\xi_T,\\; -\\beta,\\; \\beta),
        \\qquad \\beta = \\mu s \\Lambda_N \\text{ or the given bound},

with :math:`\\xi = G \\Lambda + c` evaluated with the latest impulses.

Stopping rule (both forms)
--------------------------
A sweep is a candidate when the largest change of an unknown, measured in
residual units (:math:`|\\Delta z_i| M_{ii}`, dimensionless), is at most
``tol``; the candidate is accepted only if the full residual (the LCP natural
map, or the contact-law residual) is at most ``tol`` too, else the sweeps go on.
At ``max_iter`` sweeps the status is
:attr:`~nsdyn.solvers.base.Status.MAX_ITERATIONS`, never "solved".

The sweeps are plain functions on numpy arrays in the numba-compatible subset
(:func:`pgs_kernel`, :func:`pgs_contact_kernel`), so the compiled
time-stepping loop can ``numba.njit`` them; ``jit=True`` does so here.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from nsdyn.errors import ParameterError

from .base import (
    LCPSolver,
    Status,
    finalize_contact,
    lcp_residual,
    refine_contact,
    refine_on_support,
)

#: Sweeps between two polishing attempts, and the residual below which one is tried.
_CHUNK = 50
_POLISH_BELOW = 1e-3

__all__ = [
    "PGS",
    "pgs_kernel",
    "pgs_contact_kernel",
    "PGS_SOLVED",
    "PGS_MAX_ITER",
    "PGS_BAD_DIAGONAL",
    "PGS_NAN",
]

#: Return codes of the kernels.
PGS_SOLVED = 0
PGS_MAX_ITER = 2
PGS_BAD_DIAGONAL = 3
PGS_NAN = 4


def pgs_kernel(M, q, z, omega, tol, max_iter, scale):
    """Projected (S)SOR sweeps on LCP(M, q), in place on ``z``.

    Parameters
    ----------
    M : ndarray of float64, shape (n, n)
    q : ndarray of float64, shape (n,)
    z : ndarray of float64, shape (n,)
        Start on input (must be finite), last iterate on output.
    omega : float
        Relaxation, in (0, 2).
    tol : float
        Tolerance on the change per sweep and on the residual, both divided by ``scale``.
    max_iter : int
        Sweep cap.
    scale : float
        The residual's scale (1 for the order-one data :class:`PGS` hands in).

    Returns
    -------
    code : int
        :data:`PGS_SOLVED`, :data:`PGS_MAX_ITER`, :data:`PGS_BAD_DIAGONAL` or :data:`PGS_NAN`.
    sweeps : int
    index : int
        The offending row for :data:`PGS_BAD_DIAGONAL` (else -1).
    """
    n = q.shape[0]
    for i in range(n):
        if not M[i, i] > 0.0:
            return PGS_BAD_DIAGONAL, 0, i
        if z[i] < 0.0:
            z[i] = 0.0
    sweeps = 0
    while sweeps < max_iter:
        sweeps += 1
        change = 0.0
        for i in range(n):
            w = q[i]
            for j in range(n):
                w += M[i, j] * z[j]
            new = z[i] - omega * w / M[i, i]
            if new < 0.0:
                new = 0.0
            delta = abs(new - z[i]) * M[i, i]
            if delta > change:
                change = delta
            z[i] = new
        if not np.isfinite(change):
            return PGS_NAN, sweeps, -1
        if change <= tol * scale:
            res = 0.0
            for i in range(n):
                w = q[i]
                for j in range(n):
                    w += M[i, j] * z[j]
                r = abs(min(z[i], w))
                if r > res:
                    res = r
            if res <= tol * scale:
                return PGS_SOLVED, sweeps, -1
    return PGS_MAX_ITER, sweeps, -1


def pgs_contact_kernel(G, c, n_normal, bilateral, mu, normal_of, bound, sign, order, P, omega, tol, max_iter):
    """Prox/SOR sweeps on a dimensionless contact problem, in place on ``P``.

    Parameters
    ----------
    G : ndarray of float64, shape (m, m)
        Dimensionless Delassus matrix.
    c : ndarray of float64, shape (m,)
        Dimensionless free velocities.
    n_normal : int
    bilateral : ndarray of bool, shape (n_normal,)
    mu, bound, sign : ndarray of float64, shape (m - n_normal,)
        Friction coefficients, given (dimensionless) bounds, expected normal signs.
    normal_of : ndarray of int64, shape (m - n_normal,)
        Normal row of each tangent row, -1 for a given bound.
    order : ndarray of int64, shape (m,)
        The order of the row updates within a sweep.
    P : ndarray of float64, shape (m,)
        Start on input (finite), last iterate on output.
    omega : float
    tol : float
        Tolerance on the change per sweep (velocity units) and on the contact residual.
    max_iter : int

    Returns
    -------
    code : int
        As :func:`pgs_kernel`.
    sweeps : int
    index : int
        The offending row for :data:`PGS_BAD_DIAGONAL` (else -1).
    """
    m = c.shape[0]
    nn = n_normal
    for i in range(m):
        if not G[i, i] > 0.0:
            return PGS_BAD_DIAGONAL, 0, i
    sweeps = 0
    while sweeps < max_iter:
        sweeps += 1
        change = 0.0
        for k in range(m):
            i = order[k]
            xi = c[i]
            for j in range(m):
                xi += G[i, j] * P[j]
            new = P[i] - omega * xi / G[i, i]
            if i < nn:
                if not bilateral[i] and new < 0.0:
                    new = 0.0
            else:
                t = i - nn
                if normal_of[t] >= 0:
                    beta = mu[t] * sign[t] * P[normal_of[t]]
                else:
                    beta = bound[t]
                if beta < 0.0:
                    beta = 0.0
                if new > beta:
                    new = beta
                elif new < -beta:
                    new = -beta
            delta = abs(new - P[i]) * G[i, i]
            if delta > change:
                change = delta
            P[i] = new
        if not np.isfinite(change):
            return PGS_NAN, sweeps, -1
        if change <= tol:
            res = 0.0
            for i in range(m):
                xi = c[i]
                for j in range(m):
                    xi += G[i, j] * P[j]
                if i < nn:
                    r = abs(xi) if bilateral[i] else abs(min(P[i], xi))
                else:
                    t = i - nn
                    if normal_of[t] >= 0:
                        beta = mu[t] * sign[t] * P[normal_of[t]]
                    else:
                        beta = bound[t]
                    b = abs(beta)
                    proj = min(max(P[i] - xi, -b), b)
                    r = max(abs(P[i] - proj), -beta)
                if r > res:
                    res = r
            if res <= tol:
                return PGS_SOLVED, sweeps, -1
    return PGS_MAX_ITER, sweeps, -1


@functools.cache
def _jitted(which: str):
    import numba

    return numba.njit(cache=True)(pgs_kernel if which == "lcp" else pgs_contact_kernel)


def contact_order(n_normal: int, normal_of: np.ndarray) -> np.ndarray:
    """Row order of a contact sweep: each normal row followed by its tangent rows, then the
    tangent rows with a given bound.

    Returns
    -------
    ndarray of int64, shape (n_normal + len(normal_of),)
    """
    order = []
    for i in range(n_normal):
        order.append(i)
        order.extend(n_normal + np.nonzero(normal_of == i)[0])
    order.extend(n_normal + np.nonzero(normal_of < 0)[0])
    return np.asarray(order, dtype=np.int64)


class PGS(LCPSolver):
    """Projected Gauss-Seidel / SOR, in standard form and in contact form."""

    name = "pgs"
    requires = "numpy"
    # Cryer (1971): convergence for symmetric positive definite M, 0 < omega < 2
    exact_for = frozenset({"symmetric-pd"})

    @dataclasses.dataclass(frozen=True)
    class Options:
        """Options of ``pgs``.

        Attributes
        ----------
        tol : float
            Accepted change per sweep and residual (dimensionless: on the
            problem scaled to order one in standard form, in the units of
            :meth:`ContactProblem.scales` in contact form).
        max_iter : int
            Sweep cap.
        relaxation : float
            Over-relaxation factor :math:`\\omega \\in (0, 2)`; 1 is plain
            Gauss-Seidel.
        jit : bool
            Run the ``numba.njit`` versions of the sweeps (same arithmetic).
        polish : bool
            Every 50 sweeps, once the residual is below 1e-3, try the exact
            solve on the support the iterate suggests
            (:func:`~nsdyn.solvers.base.refine_on_support`, through the
            standard form in contact form) and stop if it meets ``tol``. PGS
            converges linearly, slowly on redundant contacts (a singular
            Delassus matrix); this finishes the job once the active set is
            identified.
        """

        tol: float = 1e-8
        max_iter: int = 10000
        relaxation: float = 1.0
        jit: bool = False
        polish: bool = True

    def _validate_options(self) -> None:
        super()._validate_options()
        if not 0.0 < self.options.relaxation < 2.0:
            raise ParameterError(
                f"option `relaxation` of solver 'pgs' must be in (0, 2), got {self.options.relaxation}"
            )

    def _solve(self, M, q, z0):
        opts = self.options
        z = np.zeros(q.size) if z0 is None else np.array(z0, dtype=float)
        if z.shape != q.shape or not np.all(np.isfinite(z)):
            z = np.zeros(q.size)
        kernel = _jitted("lcp") if opts.jit else pgs_kernel
        M = np.ascontiguousarray(M)
        # M and q arrive scaled to order one (LCPSolver.solve): residual units are lcp_residual's
        scale = 1.0
        sweeps = 0
        while True:
            chunk = min(_CHUNK, opts.max_iter - sweeps)
            with np.errstate(over="ignore", invalid="ignore"):  # divergence is reported as PGS_NAN
                code, done, index = kernel(M, q, z, float(opts.relaxation), float(opts.tol), chunk, scale)
            sweeps += done
            if code != PGS_MAX_ITER or sweeps >= opts.max_iter:
                break
            if opts.polish and lcp_residual(M, q, z) <= _POLISH_BELOW:
                refined = refine_on_support(M, q, z)
                if refined is not z and lcp_residual(M, q, refined) <= opts.tol:
                    return refined, Status.SOLVED, sweeps, "solved by the support solve"
        # M is scaled to order one here (by a power of two): the value is not the caller's
        value = M[index, index] if index >= 0 else 0.0
        shown = "0" if value == 0 else f"negative ({value:.3g} with M scaled to order one)"
        status, message = _status(code, sweeps, f"M[{index}, {index}]", shown, opts.max_iter)
        return z, status, sweeps, message

    def solve_contact(self, problem, impulse0: np.ndarray | None = None):
        """Solve a contact problem in contact form (prox/SOR sweeps).

        Parameters
        ----------
        problem : ContactProblem
        impulse0 : ndarray, shape (m,), optional
            Warm start [N s] (e.g. the previous step's impulses).

        Returns
        -------
        ContactSolution
        """
        opts = self.options
        m = problem.size
        if m == 0:
            return finalize_contact(self.name, problem, np.zeros(0), Status.SOLVED, 0, opts.tol)
        v_ref, p_ref = problem.scales()
        if v_ref == 0:
            return finalize_contact(self.name, problem, np.zeros(m), Status.SOLVED, 0, opts.tol)
        nn = problem.n_normal
        G = np.ascontiguousarray(problem.G * (p_ref / v_ref))
        c = problem.c / v_ref
        P = np.zeros(m)
        if impulse0 is not None:
            start = np.asarray(impulse0, dtype=float)
            if start.shape == (m,) and np.all(np.isfinite(start)):
                P = start / p_ref
        kernel = _jitted("contact") if opts.jit else pgs_contact_kernel
        args = (
            np.asarray(problem.bilateral, dtype=np.bool_),
            np.asarray(problem.mu, dtype=float),
            np.asarray(problem.normal_of, dtype=np.int64),
            np.asarray(problem.bound, dtype=float) / p_ref,
            np.asarray(problem.sign, dtype=float),
            contact_order(nn, np.asarray(problem.normal_of)),
        )
        sweeps = 0
        while True:
            chunk = min(_CHUNK, opts.max_iter - sweeps)
            with np.errstate(over="ignore", invalid="ignore"):
                code, done, index = kernel(G, c, nn, *args, P, float(opts.relaxation), float(opts.tol), chunk)
            sweeps += done
            if code != PGS_MAX_ITER or sweeps >= opts.max_iter:
                break
            if opts.polish and problem.residual(P * p_ref) <= _POLISH_BELOW:
                refined = refine_contact(problem, P * p_ref)
                if problem.residual(refined) <= opts.tol:
                    return finalize_contact(
                        self.name,
                        problem,
                        refined,
                        Status.SOLVED,
                        sweeps,
                        opts.tol,
                        "solved by the support solve",
                    )
        what = f"the Delassus diagonal of row {index} ({problem.names[index]!r})" if index >= 0 else ""
        value = problem.G[index, index] if index >= 0 else 0.0
        status, message = _status(code, sweeps, what, f"{value:.3g}", opts.max_iter)
        return finalize_contact(self.name, problem, P * p_ref, status, sweeps, opts.tol, message)


def _status(code: int, sweeps: int, what: str, value: str, max_iter: int) -> tuple[Status, str]:
    if code == PGS_SOLVED:
        return Status.SOLVED, ""
    if code == PGS_BAD_DIAGONAL:
        return Status.NUMERICAL_FAILURE, f"PGS needs a positive diagonal: {what} is {value}"
    if code == PGS_NAN:
        return Status.NUMERICAL_FAILURE, f"the iterates became non-finite at sweep {sweeps}"
    return Status.MAX_ITERATIONS, f"{max_iter} sweeps without meeting the tolerance"
