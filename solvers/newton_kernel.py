"""The compiled form of the semismooth Newton methods (``newton-fb``, ``newton-min``).

:func:`newton_scaled` is the method of :mod:`nsdyn.solvers.newton` (the
Fischer-Burmeister equation, its generalized Jacobian, the gradient fallback,
the Armijo line search, the support solve once the residual is small) on plain
arrays, for the problem scaled to order one. The Python solver and the
generated stepping kernels call it through :mod:`nsdyn.contact_step`; the
scaling, the residual, the support solve and the final check are the shared
functions of :mod:`nsdyn.solvers.kernels`. The NumPy implementation
``NewtonFB._solve`` is the reference it is tested against (agreement to
rounding: the sums are loops here, BLAS there).

All work arrays are allocated once per solve, and one step costs one LU
factorization of the ``n x n`` Jacobian (:func:`~nsdyn.solvers.kernels.lu_factor`,
which skips zero multipliers, so a banded Jacobian costs little more than its
band), one product with ``M`` per trial point of the line search, and nothing else
of order above ``n^2``.
"""

from __future__ import annotations

import math

import numpy as np

from .kernels import (
    MAX_ITERATIONS,
    NOT_CONVERGED,
    NUMERICAL_FAILURE,
    SOLVED,
    affine,
    copy_into,
    jit,
    lcp_residual,
    lu_factor,
    lu_solve,
    refine_scaled,
    row_residual_at,
    usable_start,
)

__all__ = [
    "newton_scaled",
    "DIRECTION_FB",
    "DIRECTION_MIN",
    "SOLVED_BY_SUPPORT",
    "LINE_SEARCH_FAILED",
    "NON_FINITE",
]

#: The Newton direction: of the Fischer-Burmeister equation, or of the min map.
DIRECTION_FB = 0
DIRECTION_MIN = 1

#: ``aux`` of :func:`newton_scaled` besides the number of gradient steps (>= 0).
SOLVED_BY_SUPPORT = -2
LINE_SEARCH_FAILED = -3
NON_FINITE = -4

#: Residual below which the support solve is tried (``newton._POLISH_BELOW``).
POLISH_BELOW = 1e-3

#: ``sqrt(z_i^2 + w_i^2)`` at or below which an index counts as degenerate.
DEGENERATE = 1e-14


@jit
def _merit(M, q, x, w, phi):
    """``w = M x + q``, ``phi = FB(x, w)`` into the arrays; returns ``1/2 |phi|^2``."""
    n = q.shape[0]
    affine(M, q, x, w)
    s = 0.0
    for i in range(n):
        f = math.sqrt(x[i] * x[i] + w[i] * w[i]) - x[i] - w[i]
        phi[i] = f
        s += f * f
    return 0.5 * s


@jit
def newton_scaled(opt, M, q, z0, z):
    """Semismooth Newton on LCP(M, q) of order one: ``(code, steps, aux)``; the answer in ``z``.

    ``opt = (tol, max_iter, sigma, backtrack, rho, p, min_step, polish, direction)``
    (``NewtonFB.kernel``; ``direction`` :data:`DIRECTION_FB` or
    :data:`DIRECTION_MIN`). Starts from ``max(z0, 0)`` when ``z0`` is finite and
    of length ``n`` (else from zero). ``aux`` is the number of gradient steps,
    or :data:`SOLVED_BY_SUPPORT`, :data:`LINE_SEARCH_FAILED` (a stationary point
    of the merit function that is not a solution: ``NOT_CONVERGED``) or
    :data:`NON_FINITE` (``NUMERICAL_FAILURE``).
    """
    tol = opt[0]
    max_iter = int(opt[1])
    sigma = opt[2]
    backtrack = opt[3]
    rho = opt[4]
    p = opt[5]
    min_step = opt[6]
    polish = opt[7] != 0.0
    by_min = int(opt[8]) == DIRECTION_MIN
    n = q.shape[0]
    z[:] = 0.0
    if usable_start(z0, n):
        for i in range(n):
            z[i] = max(z0[i], 0.0)
    w = np.empty(n)
    phi = np.empty(n)
    a = np.empty(n)
    b = np.empty(n)
    grad = np.empty(n)
    d = np.empty(n)
    trial = np.empty(n)
    wt = np.empty(n)
    phit = np.empty(n)
    cand = np.empty(n)
    deg = np.zeros(n, dtype=np.bool_)
    support = np.zeros(n, dtype=np.bool_)
    tried = False
    H = np.empty((n, n))
    piv = np.empty(n, dtype=np.int64)
    gradient_steps = 0
    for k in range(max_iter + 1):
        psi = _merit(M, q, z, w, phi)
        res = 0.0
        for i in range(n):
            if not (math.isfinite(z[i]) and math.isfinite(w[i])):
                return NUMERICAL_FAILURE, k, NON_FINITE
            res = max(res, abs(min(z[i], w[i])))
        # the stop is finalize's measure: at the problem's scale and each row in its own units
        # (z = 0 beside a row of entries 1e-11 passes the first and misses the second)
        if res <= tol and row_residual_at(M, q, z, z, 1.0, 1.0) <= tol:
            for i in range(n):
                z[i] = max(z[i], 0.0)
            if polish:
                # finished on the support the iterate suggests, as the other methods are: an
                # answer within tol here (a warm start can be one at once) can miss it by a
                # few per cent in the contact laws' units
                refine_scaled(M, q, z)
            return SOLVED, k, gradient_steps
        if k == max_iter:
            break
        if polish and res <= POLISH_BELOW:
            # the support solve depends on the support {z > w} only: one that failed is not
            # tried again until the support changes
            same = tried
            for i in range(n):
                if (z[i] > w[i]) != support[i]:
                    same = False
                support[i] = z[i] > w[i]
            if not same:
                tried = True
                copy_into(cand, z)
                if refine_scaled(M, q, cand) and lcp_residual(M, q, cand) <= tol:
                    copy_into(z, cand)
                    return SOLVED, k, SOLVED_BY_SUPPORT
        # the element H = D_a + D_b M of the generalized Jacobian, with (1, (M y)_i) in place
        # of (z_i, w_i) at a degenerate index (y the indicator of the degenerate set)
        degenerate = False
        for i in range(n):
            a[i] = z[i]
            b[i] = w[i]
            deg[i] = math.sqrt(z[i] * z[i] + w[i] * w[i]) <= DEGENERATE
            degenerate = degenerate or deg[i]
        if degenerate:
            for i in range(n):
                if deg[i]:
                    s = 0.0
                    for j in range(n):
                        if deg[j]:
                            s += M[i, j]
                    a[i] = 1.0
                    b[i] = s
        for i in range(n):
            r = math.sqrt(a[i] * a[i] + b[i] * b[i])
            a[i] = a[i] / r - 1.0
            b[i] = b[i] / r - 1.0
        for i in range(n):
            for j in range(n):
                H[i, j] = b[i] * M[i, j]
            H[i, i] += a[i]
        # grad Psi = H^T phi, before H is factored in place
        for j in range(n):
            grad[j] = 0.0
        for i in range(n):
            f = phi[i]
            for j in range(n):
                grad[j] += H[i, j] * f
        if by_min:
            # the min map's Newton system: row i is e_i where z_i <= w_i, else M_i
            for i in range(n):
                for j in range(n):
                    H[i, j] = 0.0 if z[i] <= w[i] else M[i, j]
                if z[i] <= w[i]:
                    H[i, i] = 1.0
                d[i] = -min(z[i], w[i])
        else:
            for i in range(n):
                d[i] = -phi[i]
        newton = lu_factor(H, piv)
        if newton:
            lu_solve(H, piv, d)
            for i in range(n):
                newton = newton and math.isfinite(d[i])
        if newton:
            slope_d = 0.0
            norm2 = 0.0
            for i in range(n):
                slope_d += grad[i] * d[i]
                norm2 += d[i] * d[i]
            # a direction too long for ||d||^p (a nearly singular H) gives inf and fails the test
            newton = slope_d <= -rho * math.sqrt(norm2) ** p
        if not newton:
            for i in range(n):
                d[i] = -grad[i]
            gradient_steps += 1
        slope = 0.0
        for i in range(n):
            slope += grad[i] * d[i]
        t = 1.0
        while True:
            for i in range(n):
                trial[i] = z[i] + t * d[i]
            psi_t = _merit(M, q, trial, wt, phit)
            if math.isfinite(psi_t) and psi_t <= psi + sigma * t * slope:
                break
            t *= backtrack
            if t < min_step:
                return NOT_CONVERGED, k, LINE_SEARCH_FAILED
        copy_into(z, trial)
    return MAX_ITERATIONS, max_iter, gradient_steps
