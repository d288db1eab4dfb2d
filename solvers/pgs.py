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

The sweeps (:func:`pgs_kernel`, :func:`pgs_contact_kernel`) and the methods
around them (:func:`pgs_scaled`, :func:`pgs_contact`: the warm start, the
polishing, the final check) are compiled functions that the Python solver and
the generated stepping kernels call alike.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from nsdyn.errors import ParameterError

from .base import LCPSolver, Status
from .kernels import (
    MAX_ITERATIONS,
    NUMERICAL_FAILURE,
    SOLVED,
    Kind,
    contact_residual,
    contact_scales,
    copy_into,
    finalize_contact,
    jit,
    lcp_residual,
    lcp_scales,
    natural_map,
    refine,
    refine_contact,
    row_bound,
    row_velocity,
    usable_start,
)

#: Sweeps between two polishing attempts, and the residual below which one is tried.
_CHUNK = 50
_POLISH_BELOW = 1e-3

__all__ = [
    "PGS",
    "pgs_kernel",
    "pgs_contact_kernel",
    "pgs_scaled",
    "pgs_contact",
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

#: ``aux`` of :func:`pgs_scaled` and :func:`pgs_contact` when the support solve finished the job.
SOLVED_BY_SUPPORT = -2


@jit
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
        if change <= tol * scale and natural_map(M, q, z, np.empty(n)) <= tol * scale:
            return PGS_SOLVED, sweeps, -1
    # the last sweep's iterate may be a solution whose change was not yet small (a first sweep
    # that lands on it): checked as every other answer is
    if sweeps > 0 and natural_map(M, q, z, np.empty(n)) <= tol * scale:
        return PGS_SOLVED, sweeps, -1
    return PGS_MAX_ITER, sweeps, -1


@jit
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
                beta = row_bound(mu[t], sign[t], P[normal_of[t]] if normal_of[t] >= 0 else 0.0,
                                 normal_of[t], bound[t])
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
        if change <= tol and _contact_res(G, c, nn, bilateral, mu, normal_of, bound, sign, P) <= tol:
            return PGS_SOLVED, sweeps, -1
    # the last sweep's iterate may be a solution whose change was not yet small: checked too
    if sweeps > 0 and _contact_res(G, c, nn, bilateral, mu, normal_of, bound, sign, P) <= tol:
        return PGS_SOLVED, sweeps, -1
    return PGS_MAX_ITER, sweeps, -1


@jit
def _contact_res(G, c, nn, bilateral, mu, normal_of, bound, sign, P):
    """The contact residual :func:`pgs_contact_kernel` stops on (the rows' complementarity,
    the friction rows' distance to their projection and sign of their bound)."""
    m = c.shape[0]
    res = 0.0
    for i in range(m):
        xi = row_velocity(G, c, P, i)
        if i < nn:
            r = abs(xi) if bilateral[i] else abs(min(P[i], xi))
        else:
            t = i - nn
            beta = row_bound(mu[t], sign[t], P[normal_of[t]] if normal_of[t] >= 0 else 0.0,
                             normal_of[t], bound[t])
            b = abs(beta)
            proj = min(max(P[i] - xi, -b), b)
            r = max(abs(P[i] - proj), -beta)
        if r > res:
            res = r
    return res


@jit
def contact_order(n_normal, normal_of):
    """Row order of a contact sweep: each normal row followed by its tangent rows, then the
    tangent rows with a given bound.

    Returns
    -------
    ndarray of int64, shape (n_normal + len(normal_of),)
    """
    nt = normal_of.shape[0]
    order = np.empty(n_normal + nt, dtype=np.int64)
    k = 0
    for i in range(n_normal):
        order[k] = i
        k += 1
        for t in range(nt):
            if normal_of[t] == i:
                order[k] = n_normal + t
                k += 1
    for t in range(nt):
        if normal_of[t] < 0:
            order[k] = n_normal + t
            k += 1
    return order


@jit
def _code(kcode):
    if kcode == PGS_SOLVED:
        return SOLVED
    if kcode == PGS_MAX_ITER:
        return MAX_ITERATIONS
    return NUMERICAL_FAILURE


@jit
def pgs_scaled(opt, M, q, z0, z):
    """PGS/SOR on LCP(M, q) of order one: ``(code, sweeps, index)``; the answer in ``z``.

    ``opt = (tol, max_iter, relaxation, polish)`` (:meth:`PGS.kernel`); starts
    from ``z0`` when it is finite and of length ``n`` (else from zero);
    ``index`` is the offending row of a non-positive diagonal (-1 otherwise,
    :data:`SOLVED_BY_SUPPORT` when the support solve finished the job).
    """
    tol = opt[0]
    max_iter = int(opt[1])
    polish = opt[3] != 0.0
    n = q.shape[0]
    z[:] = 0.0
    if usable_start(z0, n):
        copy_into(z, z0)
    sweeps = 0
    while True:
        chunk = min(_CHUNK, max_iter - sweeps)
        kcode, done, index = pgs_kernel(M, q, z, opt[2], tol, chunk, 1.0)
        sweeps += done
        if kcode == PGS_SOLVED and sweeps < max_iter and not lcp_residual(M, q, z) <= tol:
            # the sweeps' test measures the rows at the problem's scale; finalize measures
            # each in its own units too: a claim it would refuse goes on sweeping
            continue
        if kcode != PGS_MAX_ITER or sweeps >= max_iter:
            break
        if polish and lcp_residual(M, q, z) <= _POLISH_BELOW:
            refined, improved = refine(M, q, z)
            if improved and lcp_residual(M, q, refined) <= tol:
                copy_into(z, refined)
                return SOLVED, sweeps, SOLVED_BY_SUPPORT
    return _code(kcode), sweeps, index


@jit
def pgs_contact(opt, G, c, nn, bil, mu, nof, bound, sign, warm, imp):
    """Prox/SOR on a contact problem: ``(code, sweeps, index, residual)``; impulses [N s] in ``imp``.

    ``opt`` as :func:`pgs_scaled`; ``warm`` the warm start [N s] (used when
    finite and of length ``m``). The answer is checked as ``finalize_contact`` does.
    """
    tol = opt[0]
    max_iter = int(opt[1])
    polish = opt[3] != 0.0
    m = c.shape[0]
    imp[:] = 0.0
    v_ref, p_ref, g_ref = contact_scales(G, c, nn, bound)
    if m == 0 or v_ref == 0.0:
        code, r = finalize_contact(SOLVED, G, c, nn, bil, mu, nof, bound, sign, imp, tol)
        return code, 0, -1, r
    nt = m - nn
    f = p_ref / v_ref
    work = np.empty(m * m + 2 * m + nt)  # Gs, cs, P, bs: one allocation
    Gs = work[: m * m].reshape((m, m))
    cs = work[m * m : m * m + m]
    P = work[m * m + m : m * m + 2 * m]
    bs = work[m * m + 2 * m :]
    for i in range(m):
        cs[i] = c[i] / v_ref
        P[i] = 0.0
        for j in range(m):
            Gs[i, j] = G[i, j] * f
    for t in range(nt):
        bs[t] = bound[t] / p_ref
    if usable_start(warm, m):
        for i in range(m):
            P[i] = warm[i] / p_ref
    order = contact_order(nn, nof)
    sweeps = 0
    while True:
        chunk = min(_CHUNK, max_iter - sweeps)
        kcode, done, index = pgs_contact_kernel(
            Gs, cs, nn, bil, mu, nof, bs, sign, order, P, opt[2], tol, chunk
        )
        sweeps += done
        if kcode != PGS_MAX_ITER or sweeps >= max_iter:
            break
        if polish:
            for i in range(m):
                imp[i] = P[i] * p_ref
            if contact_residual(G, c, nn, bil, mu, nof, bound, sign, imp) <= _POLISH_BELOW:
                refined = refine_contact(G, c, nn, bil, mu, nof, bound, sign, imp)
                r = contact_residual(G, c, nn, bil, mu, nof, bound, sign, refined)
                if r <= tol:
                    copy_into(imp, refined)
                    return SOLVED, sweeps, SOLVED_BY_SUPPORT, r
    for i in range(m):
        imp[i] = P[i] * p_ref
    code, r = finalize_contact(_code(kcode), G, c, nn, bil, mu, nof, bound, sign, imp, tol)
    return code, sweeps, index, r


class PGS(LCPSolver):
    """Projected Gauss-Seidel / SOR, in standard form and in contact form."""

    name = "pgs"
    requires = "numpy"
    # Cryer (1971): convergence for symmetric positive definite M, 0 < omega < 2
    exact_for = frozenset({"symmetric-pd"})
    #: works in contact form: :meth:`solve_contact` does not go through the standard form
    contact_form = True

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
        polish: bool = True

    def _validate_options(self) -> None:
        super()._validate_options()
        if not 0.0 < self.options.relaxation < 2.0:
            raise ParameterError(
                f"option `relaxation` of solver 'pgs' must be in (0, 2), got {self.options.relaxation}"
            )

    def kernel(self):
        """The compiled form: :func:`pgs_scaled` / :func:`pgs_contact` with
        ``(tol, max_iter, relaxation, polish)``."""
        o = self.options
        return Kind.PGS, np.array([o.tol, float(o.max_iter), o.relaxation, 1.0 if o.polish else 0.0])

    def _message(self, status, iterations, aux, data):
        if aux == SOLVED_BY_SUPPORT:
            return "solved by the support solve"
        if status is Status.MAX_ITERATIONS:
            return f"{self.options.max_iter} sweeps without meeting the tolerance"
        if status is Status.NUMERICAL_FAILURE:
            if aux < 0:
                return f"the iterates became non-finite at sweep {iterations}"
            if isinstance(data, np.ndarray):
                # the value as the method saw it, scaled to order one by a power of two
                value = data[aux, aux] / lcp_scales(data, np.zeros(1))[0]
                shown = "0" if value == 0 else f"negative ({value:.3g} with M scaled to order one)"
                return f"PGS needs a positive diagonal: M[{aux}, {aux}] is {shown}"
            return (
                f"PGS needs a positive diagonal: the Delassus diagonal of row {aux} "
                f"({data.names[aux]!r}) is {data.G[aux, aux]:.3g}"
            )
        return ""
