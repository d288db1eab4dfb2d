"""Lemke's complementary pivoting method (``lemke``).

The method augments LCP(M, q) with an artificial variable :math:`z_0` and a
covering vector :math:`d > 0`:

.. math::

    w = M z + d\\, z_0 + q, \\qquad w, z, z_0 \\ge 0, \\qquad z^\\top w = 0 ,

starts from the almost-complementary basis where :math:`z_0` has just made
``w`` nonnegative, and pivots along the path of almost-complementary bases: the
complement of the variable that left the basis enters next. It stops with a
solution when :math:`z_0` leaves, or on a *secondary ray* when the entering
column has no positive entry. The last point of a ray solves the LCP perturbed
by :math:`d\\, z_0`; when its residual is within ``tol`` (:math:`z_0`
negligible) it is reported as the solution.

What it is exact for (Cottle, Pang & Stone 1992, sec. 4.4): Lemke's method
processes every LCP whose matrix is a P-matrix (a unique solution for every
``q``) and every copositive-plus matrix (for those, ray termination proves
that the LCP is infeasible); more generally strictly semimonotone matrices. On
other classes a secondary ray is possible even when a solution exists
(``lcp_CPS_3.dat`` is the classical example).

Degeneracy is resolved by the lexicographic minimum ratio test: ties of the
ratio :math:`\\bar q_i / a_i` are broken by the rows of :math:`B^{-1}`
divided by :math:`a_i`, which makes the bases of the path distinct, so the
method cannot cycle. Murty's example needs :math:`2^n` pivots, so the default
cap is ``max(4096, 50 n)``.

The pivoting core :func:`lemke_kernel` and the method around it
(:func:`lemke_scaled`: covering vector, the handling of a secondary ray, the
polish) are compiled functions that the Python solver and the generated
stepping kernels call alike.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .base import LCPSolver, Status
from .kernels import (
    MAX_ITERATIONS,
    NUMERICAL_FAILURE,
    RAY_TERMINATION,
    SOLVED,
    Kind,
    copy_into,
    jit,
    lcp_residual,
    refine_scaled,
)

__all__ = [
    "Lemke",
    "lemke_kernel",
    "lemke_scaled",
    "LEMKE_SOLVED",
    "LEMKE_RAY",
    "LEMKE_MAX_ITER",
    "LEMKE_FAILURE",
]

#: Return codes of :func:`lemke_kernel`.
LEMKE_SOLVED = 0
LEMKE_RAY = 1
LEMKE_MAX_ITER = 2
LEMKE_FAILURE = 3

#: What :func:`lemke_scaled` reports besides its code (``aux``).
RAY_POINT_SOLVES = 1
RAY_ZERO_SOLVES = 2
RAY_NO_SOLUTION = 3


@jit
def lemke_kernel(M, q, d, z_out, max_iter, piv_tol):
    """Lemke's method with the lexicographic ratio test, on the condensed tableau.

    The tableau :math:`B^{-1} [I, -M, -d \\mid q]` of the basis ``B`` holds a unit
    column for each of the ``n`` basic variables; only the ``n + 1`` columns of
    the nonbasic variables and the right-hand side are stored (a pivot exchanges
    the entering and the leaving variable's columns), so a pivot costs
    :math:`n (n + 2)` updates instead of :math:`n (2n + 2)`. Each stored entry
    is computed by the same expression as in the full tableau, so the path and
    the answer are those of the full tableau to the last bit; the rows of
    :math:`B^{-1}` for the lexicographic test are read from the stored columns
    of the basic ``w`` and from the unit columns of the nonbasic ones.

    Parameters
    ----------
    M : ndarray of float64, shape (n, n)
    q : ndarray of float64, shape (n,)
    d : ndarray of float64, shape (n,)
        Covering vector, all entries > 0.
    z_out : ndarray of float64, shape (n,)
        Output: the solution; on a secondary ray the last point of the path
        (the ``z`` part of the last almost-complementary basis); zeros otherwise.
    max_iter : int
        Pivot cap.
    piv_tol : float
        Relative pivot tolerance: an entry of the entering column is a pivot
        candidate only if it exceeds ``piv_tol`` times the column's largest
        magnitude (and ``piv_tol`` in absolute value, which assumes data of
        order one: :class:`Lemke` hands in the problem scaled by
        :func:`~nsdyn.solvers.base.scale_lcp`; on unscaled data of magnitude
        below ``piv_tol`` every column would look empty and the method would
        end on a false secondary ray). Ratio ties are detected with the same
        relative tolerance.

    Returns
    -------
    status : int
        :data:`LEMKE_SOLVED`, :data:`LEMKE_RAY`, :data:`LEMKE_MAX_ITER` or
        :data:`LEMKE_FAILURE`.
    pivots : int
        Number of pivots done.
    """
    n = q.shape[0]
    for i in range(n):
        z_out[i] = 0.0
    # q >= 0: z = 0 solves
    qmin = 0.0
    for i in range(n):
        if q[i] < qmin:
            qmin = q[i]
    if qmin >= 0.0:
        return LEMKE_SOLVED, 0
    # variables: 0..n-1 w, n..2n-1 z, 2n z0. Stored columns: n + 1 nonbasic variables
    # (column k holds variable nonbasic[k]) and the right-hand side (column n + 1);
    # where[v] is the stored column of a nonbasic v, or -1 - row for a basic one
    z0 = 2 * n
    rhs = n + 1
    C = np.empty((n, n + 2))
    nonbasic = np.empty(n + 1, dtype=np.int64)
    where = np.empty(2 * n + 1, dtype=np.int64)
    for i in range(n):
        for j in range(n):
            C[i, j] = -M[i, j]
        C[i, n] = -d[i]
        C[i, rhs] = q[i]
    basis = np.empty(n, dtype=np.int64)
    for i in range(n):
        basis[i] = i
        where[i] = -1 - i
    for k in range(n + 1):
        nonbasic[k] = n + k
        where[n + k] = k
    tie = piv_tol
    # first pivot: z0 enters and the row with the most negative q_i / d_i leaves; only rows
    # with q_i < 0 are candidates (a round-off-negative q_i must not tie with a zero one), and
    # ties are relative, broken lexicographically: for i > r, e_i / d_i < e_r / d_r
    r = -1
    for i in range(n):
        if not q[i] < 0.0:
            continue
        if r < 0:
            r = i
            continue
        ri = q[i] / d[i]
        rk = q[r] / d[r]
        if ri < rk - tie * abs(rk):
            r = i
        elif ri <= rk + tie * abs(rk):
            r = i
    enter = z0
    pivots = 0
    while True:
        # pivot on (r, enter): the entering column becomes the unit column e_r (not stored),
        # the leaving variable's unit column takes its place (the full tableau's 1 / p and
        # 0 - f / p there)
        c = where[enter]
        p = C[r, c]
        if not (abs(p) > 0.0) or not np.isfinite(p):
            return LEMKE_FAILURE, pivots
        inv = 1.0 / p
        for j in range(n + 2):
            C[r, j] /= p
        C[r, c] = inv
        for i in range(n):
            if i != r:
                f = C[i, c]
                if f != 0.0:
                    for j in range(n + 2):
                        C[i, j] -= f * C[r, j]
                    C[i, c] = 0.0 - f * inv
                else:
                    C[i, c] = 0.0
        leaving = basis[r]
        basis[r] = enter
        nonbasic[c] = leaving
        where[leaving] = c
        where[enter] = -1 - r
        pivots += 1
        if leaving == z0:
            break
        if pivots >= max_iter:
            return LEMKE_MAX_ITER, pivots
        # the complement of the leaving variable enters
        if leaving < n:
            enter = leaving + n
        else:
            enter = leaving - n
        c = where[enter]
        colmax = 0.0
        for i in range(n):
            a = abs(C[i, c])
            if a > colmax:
                colmax = a
        if not np.isfinite(colmax):
            return LEMKE_FAILURE, pivots
        thresh = max(piv_tol * colmax, piv_tol)
        # lexicographic minimum ratio test: compare (rhs_i, (B^-1)_i) / a_i, the rows of B^-1
        # being the tableau's w-columns (stored, or unit columns of basic w); closer than
        # `tie` is equal
        r = -1
        for i in range(n):
            ai = C[i, c]
            if ai <= thresh:
                continue
            if r < 0:
                r = i
                continue
            ak = C[r, c]
            smaller = False
            for j in range(-1, n):
                if j < 0:
                    vi = C[i, rhs]
                    vk = C[r, rhs]
                else:
                    k = where[j]
                    if k >= 0:
                        vi = C[i, k]
                        vk = C[r, k]
                    else:
                        vi = 1.0 if i == -1 - k else 0.0
                        vk = 1.0 if r == -1 - k else 0.0
                ri = vi / ai
                rk = vk / ak
                scale = max(1.0, abs(ri), abs(rk))
                if ri < rk - tie * scale:
                    smaller = True
                    break
                if ri > rk + tie * scale:
                    break
            if smaller:
                r = i
        if r < 0:
            # the last point of the path: a solution of the augmented problem with z0 > 0,
            # of the LCP itself if z0 is negligible (the caller checks its residual)
            for i in range(n):
                b = basis[i]
                if n <= b < 2 * n:
                    v = C[i, rhs]
                    z_out[b - n] = v if v > 0.0 else 0.0
            return LEMKE_RAY, pivots
    for i in range(n):
        b = basis[i]
        if n <= b < 2 * n:
            v = C[i, rhs]
            z_out[b - n] = v if v > 0.0 else 0.0
    for i in range(n):
        if not np.isfinite(z_out[i]):
            return LEMKE_FAILURE, pivots
    return LEMKE_SOLVED, pivots


@jit
def lemke_scaled(opt, M, q, z0, z):
    """Lemke's method on LCP(M, q) of order one: ``(code, pivots, aux)``; the answer in ``z``.

    ``opt = (tol, max_iter, pivot_tol, covering, polish)`` (:meth:`Lemke.kernel`;
    ``max_iter`` < 0 for ``max(4096, 50 n)``, ``covering`` 1 for "row-scaled").
    ``z0`` is not used (the path starts from the almost-complementary basis).

    A ray proves infeasibility (copositive-plus ``M``) in exact arithmetic
    only. Its last point solves the LCP perturbed by ``d z0``, so when ``z0``
    is negligible (a row negligible against the others, whose entries in the
    entering column are below the pivot tolerance) the point itself is a
    solution within tol (``aux`` :data:`RAY_POINT_SOLVES`). Only then is it
    polished: polishing any ray point could find a solution the path did not
    reach, which would no longer be Lemke's method. A pivot below the
    tolerance can also end the path on a ray when ``q`` is negative only at
    the level of round-off; then ``z = 0`` (polished) is the solution within
    tol (:data:`RAY_ZERO_SOLVES`).
    """
    tol = opt[0]
    n = q.shape[0]
    max_iter = int(opt[1]) if opt[1] >= 0 else max(4096, 50 * n)
    d = np.ones(n)
    if opt[3] != 0.0:
        big = 0.0
        for i in range(n):
            di = 0.0
            for j in range(n):
                di = max(di, abs(M[i, j]))
            d[i] = di if di != 0.0 else 1.0
            big = max(big, d[i])
        for i in range(n):
            d[i] = d[i] / big
    polish = opt[4] != 0.0
    kcode, pivots = lemke_kernel(M, q, d, z, max_iter, opt[2])
    aux = 0
    if kcode == LEMKE_SOLVED:
        code = SOLVED
        if polish:
            refine_scaled(M, q, z)
    elif kcode == LEMKE_RAY:
        code = RAY_TERMINATION
        aux = RAY_NO_SOLUTION
        if lcp_residual(M, q, z) <= tol:
            code = SOLVED
            aux = RAY_POINT_SOLVES
            if polish:
                refine_scaled(M, q, z)
        else:
            # judged after the polish: the row-wise residual counts a row whose q is tiny
            # beside its entries, and only a q negative at the level of round-off qualifies
            z[:] = 0.0
            cand = z.copy()
            if polish:
                refine_scaled(M, q, cand)
            qmin = 0.0
            qmax = 0.0
            for i in range(n):
                qmin = min(qmin, q[i])
                qmax = max(qmax, abs(q[i]))
            if qmin >= -tol * qmax and lcp_residual(M, q, cand) <= tol:
                code = SOLVED
                aux = RAY_ZERO_SOLVES
                copy_into(z, cand)
    elif kcode == LEMKE_MAX_ITER:
        code = MAX_ITERATIONS
    else:
        code = NUMERICAL_FAILURE
    return code, pivots, aux


class Lemke(LCPSolver):
    """Lemke's complementary pivoting method with lexicographic degeneracy resolution."""

    name = "lemke"
    requires = "numpy"
    # P-matrices and copositive-plus ones (PSD matrices are copositive-plus)
    exact_for = frozenset({"P", "copositive-plus", "monotone", "symmetric-psd", "symmetric-pd"})

    @dataclasses.dataclass(frozen=True)
    class Options:
        """Options of ``lemke``.

        Attributes
        ----------
        tol : float
            Accepted residual (:func:`~nsdyn.solvers.base.lcp_residual`,
            relative to the data).
        max_iter : int or None
            Pivot cap; ``None`` means ``max(4096, 50 n)`` (Murty's example of
            size ``n`` needs :math:`2^n` pivots).
        pivot_tol : float
            Relative pivot and tie tolerance of the ratio test (see
            :func:`lemke_kernel`).
        covering : {"ones", "row-scaled"}
            Covering vector ``d``: all ones, or ``d_i = max_j |M_ij|`` (1 on a
            zero row), which makes the first pivot invariant to row scaling.
        polish : bool
            After termination, re-solve :math:`M_{SS} z_S = -q_S` on the final
            support and keep it if its residual is smaller (removes the
            round-off of many pivots).
        """

        tol: float = 1e-10
        max_iter: int | None = None
        pivot_tol: float = 1e-12
        covering: str = "ones"
        polish: bool = True

    def _validate_options(self) -> None:
        super()._validate_options()
        from nsdyn.errors import ParameterError

        if self.options.covering not in ("ones", "row-scaled"):
            raise ParameterError(
                f"option `covering` of solver 'lemke' must be 'ones' or 'row-scaled', "
                f"got {self.options.covering!r}"
            )
        if not 0 < self.options.pivot_tol < 1:
            raise ParameterError(
                f"option `pivot_tol` of solver 'lemke' must be in (0, 1), got {self.options.pivot_tol}"
            )

    def kernel(self):
        """The compiled form: :func:`lemke_scaled` with ``(tol, max_iter, pivot_tol, covering, polish)``."""
        o = self.options
        return Kind.LEMKE, np.array(
            [
                o.tol,
                -1.0 if o.max_iter is None else float(o.max_iter),
                o.pivot_tol,
                1.0 if o.covering == "row-scaled" else 0.0,
                1.0 if o.polish else 0.0,
            ]
        )

    def _message(self, status, iterations, aux, data):
        if aux == RAY_POINT_SOLVES:
            return f"secondary ray after {iterations} pivots, at a point that solves the LCP within tol"
        if aux == RAY_ZERO_SOLVES:
            after = " after polishing" if self.options.polish else ""
            return f"secondary ray after {iterations} pivots, z = 0 solves the LCP within tol{after}"
        if aux == RAY_NO_SOLUTION:
            return f"secondary ray after {iterations} pivots"
        if status is Status.MAX_ITERATIONS:
            n = data.shape[0] if isinstance(data, np.ndarray) else data.to_lcp().q.size
            cap = self.options.max_iter if self.options.max_iter is not None else max(4096, 50 * n)
            return f"pivot cap {cap} reached"
        return ""
