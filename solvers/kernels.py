"""The arithmetic of the contact step, written once.

Every piece of the contact step that both the Python stepper and the compiled
kernels need is a ``numba.njit`` function here, on plain arrays: the scales
and the scaling by powers of two, the natural-map residual, the support solve
and the refinement on a support, the check of a claimed answer (``finalize``),
and the contact form (its scales, residual, friction bounds, standard form
with the bilateral rows eliminated, the way back to impulses, the refinement
in contact form). The solvers' own kernels live in their files
(:mod:`~nsdyn.solvers.enumeration`, :mod:`~nsdyn.solvers.lemke`,
:mod:`~nsdyn.solvers.pgs`, :mod:`~nsdyn.solvers.newton_kernel`) and build on these; :mod:`nsdyn.contact_step`
dispatches between them and adds the stepper's sign retry.

The Python classes (:class:`~nsdyn.solvers.base.LCPSolver`,
:class:`~nsdyn.contact_problem.ContactProblem`) call these functions, and the
generated kernels call the same compiled functions, so the two paths do the
same arithmetic by construction. Nothing here depends on a BLAS library: the
sums are plain loops, the factorizations are written out (partial pivoting),
so a result does not change with the CPU's BLAS kernels; the least-squares
solve on a singular block is a complete orthogonal decomposition written
out too (:func:`lstsq_min_norm`).

Status codes are :class:`Code`; solver kinds are :class:`Kind`. Compiled code
reads them as integer constants (``SOLVED`` ...), defined from the enums.
"""

from __future__ import annotations

import enum
import math

import numpy as np

from nsdyn.numba_cache import cached_njit

__all__ = [
    "Code",
    "Kind",
    "pow2",
    "lcp_scales",
    "scale_lcp",
    "rescale",
    "affine",
    "natural_map",
    "row_velocity",
    "lcp_residual",
    "row_residual",
    "row_residual_at",
    "exact_inverse",
    "finalize_lcp",
    "finalize_scaled",
    "usable_start",
    "lu_factor",
    "lu_solve",
    "block_solve",
    "block_solve_into",
    "lstsq_min_norm",
    "support_solve",
    "refine_scaled",
    "refine",
    "contact_scales",
    "friction_bound",
    "row_bound",
    "contact_residual",
    "standard_matrix",
    "to_lcp",
    "lcp_unknowns",
    "impulses",
    "finalize_contact",
    "refine_contact",
]


class Code(enum.IntEnum):
    """Status codes of the compiled functions (the members of :class:`~nsdyn.solvers.base.Status`
    by name, and two outcomes that the Python layer raises as errors)."""

    SOLVED = 0
    MAX_ITERATIONS = 1
    RAY_TERMINATION = 2
    INFEASIBLE = 3
    NUMERICAL_FAILURE = 4
    NOT_CONVERGED = 5
    TOO_LARGE = 6
    BACKEND_ERROR = 7
    UNSUPPORTED = 8
    #: a NaN or an infinity in the problem's data (raised as ParameterError)
    BAD_DATA = 9
    #: redundant or inconsistent bilateral rows (raised as ModelError)
    SINGULAR_BILATERAL = 10


class Kind(enum.IntEnum):
    """The solvers that have a compiled form (see ``LCPSolver.kernel``)."""

    ENUM = 0
    LEMKE = 1
    PGS = 2
    AUTO = 3
    NEWTON = 4


# integer constants for the compiled code (numba freezes module globals)
SOLVED = int(Code.SOLVED)
MAX_ITERATIONS = int(Code.MAX_ITERATIONS)
RAY_TERMINATION = int(Code.RAY_TERMINATION)
INFEASIBLE = int(Code.INFEASIBLE)
NUMERICAL_FAILURE = int(Code.NUMERICAL_FAILURE)
NOT_CONVERGED = int(Code.NOT_CONVERGED)
TOO_LARGE = int(Code.TOO_LARGE)
BAD_DATA = int(Code.BAD_DATA)
SINGULAR_BILATERAL = int(Code.SINGULAR_BILATERAL)

#: finalize flags: why a claimed solution was not accepted
FLAG_NONE = 0
FLAG_OVERFLOW = 1
FLAG_RESIDUAL = 2
#: What a failed result's message adds where its last iterate (or impulses) is not finite: the
#: result then holds zeros, never a NaN or an infinity.
NOT_FINITE = "the last iterate is not finite (reported as zero)"

#: Support solves of :func:`refine_scaled` after the first, while each improves the residual.
REFINE_ROUNDS = 8

_SQRT_HALF = 0.7071067811865476
_EPS = float(np.finfo(np.float64).eps)

#: The decorator of nsdyn's compiled functions (numba, cached on disk where it can be).
jit = cached_njit(error_model="numpy")


# -- scales -----------------------------------------------------------------------------
@jit
def copy_into(dst, src):
    """``dst[:] = src`` for two arrays of the same length, as a loop: numba's slice assignment
    checks the shapes with an error message whose formatting took seconds to compile."""
    for i in range(src.shape[0]):
        dst[i] = src[i]


@jit
def pow2(x):
    """The power of two nearest to ``x`` > 0 (1 for zero, a negative or a non-finite ``x``).

    :func:`math.frexp` splits ``x`` exactly, subnormals included, where
    ``2 ** round(log2(x))`` could round the logarithm. The one rounding rule of nsdyn.
    """
    if not (x > 0.0 and math.isfinite(x)):
        return 1.0
    m, e = math.frexp(x)  # x = m 2^e, m in [1/2, 1)
    return math.ldexp(1.0, e if m >= _SQRT_HALF else e - 1)


@jit
def lcp_scales(M, q):
    """``(s_M, s_q)``: the powers of two nearest to ``max |M_ij|`` and ``max |q_i|`` (1 for zero)."""
    n = q.shape[0]
    sm = 0.0
    sq = 0.0
    for i in range(n):
        sq = max(sq, abs(q[i]))
        for j in range(n):
            sm = max(sm, abs(M[i, j]))
    return pow2(sm), pow2(sq)


@jit
def rescale(x, num, den, out):
    """``out = x num / den`` without intermediate overflow (exact when both are powers of two).

    The mantissas are divided and the binary exponents applied last
    (:func:`math.ldexp`); a result beyond the double range is an infinity or a zero.
    """
    n = x.shape[0]
    if num == den:
        for i in range(n):
            out[i] = x[i]
        return out
    mn, en = math.frexp(num)
    md, ed = math.frexp(den)
    r = mn / md
    e = en - ed
    for i in range(n):
        out[i] = math.ldexp(x[i] * r, e)
    return out


@jit
def exact_inverse(s):
    """``1 / s`` if it is exact (``s`` a power of two whose inverse is a double), else 0.

    Then ``x * exact_inverse(s)`` is ``x / s`` to the last bit (both are the
    correctly rounded value of the same real number), at the cost of a product.
    """
    inv = 1.0 / s
    if inv != 0.0 and math.isfinite(inv) and inv * s == 1.0 and math.frexp(inv)[0] == 0.5:
        return inv
    return 0.0


@jit
def scale_lcp(M, q):
    """``(M / s_M, q / s_q, s_M, s_q)`` (:func:`lcp_scales`): the LCP scaled to order one, exactly."""
    n = q.shape[0]
    sm, sq = lcp_scales(M, q)
    Ms = np.empty((n, n))
    qs = np.empty(n)
    im = exact_inverse(sm)
    iq = exact_inverse(sq)
    for i in range(n):
        qs[i] = q[i] * iq if iq != 0.0 else q[i] / sq
    if im != 0.0:
        for i in range(n):
            for j in range(n):
                Ms[i, j] = M[i, j] * im
    else:
        for i in range(n):
            for j in range(n):
                Ms[i, j] = M[i, j] / sm
    return Ms, qs, sm, sq


@jit
def affine(M, q, z, w):
    """``w = M z + q`` into ``w``, each row summed from ``q_i`` in the order of ``j``."""
    n = q.shape[0]
    for i in range(n):
        s = q[i]
        for j in range(n):
            s += M[i, j] * z[j]
        w[i] = s


@jit
def natural_map(M, q, z, w):
    """``w = M z + q`` into ``w``; returns ``max |min(z, w)|`` (``inf`` if anything is not finite)."""
    n = q.shape[0]
    affine(M, q, z, w)
    r = 0.0
    for i in range(n):
        if not (math.isfinite(z[i]) and math.isfinite(w[i])):
            return math.inf
        r = max(r, abs(min(z[i], w[i])))
    return r


@jit
def row_residual(M, q, z, zs):
    """The row-wise residual of ``z`` (:func:`row_residual_at`, with the scales of ``M`` and ``q``)."""
    sm, sq = lcp_scales(M, q)
    return row_residual_at(M, q, z, zs, sm, sq)


@jit
def row_residual_at(M, q, z, zs, sm, sq):
    """``max_i |min(z'_i, w_i / d_i)|``, each row of ``w = M z + q`` in its own units.

    ``d_i`` is the power of two nearest (by its binary exponent) to the
    largest of ``|q_i|``, ``|M_ij| s_q / s_M`` (the row's entries times the
    scale of ``z``, :func:`lcp_scales`) and ``|M_ij z_j|`` (the terms that make
    up ``w_i``, so that their rounding is a few units in the last place);
    ``zs`` is ``z`` in the units of :func:`scale_lcp`, ``sm`` and ``sq`` the
    scales of :func:`lcp_scales`. The global scaling
    leaves a row scaled by 1e-300 next to one scaled by 1e300 at zero, where a
    row violated by 100 % would count as solved; here it counts 1. ``inf`` if
    not finite.

    The largest ``|M_ij| s_q / s_M`` of a row is the scaled largest ``|M_ij|``
    (the scaling is monotone), and a product by ``2^-e`` is :func:`math.ldexp`
    to the last bit when ``2^-e`` is a double: one :func:`math.ldexp` per row,
    not two per entry, for the same digits.
    """
    n = q.shape[0]
    mn, en = math.frexp(sq)
    md, ed = math.frexp(sm)
    ratio = mn / md
    shift = en - ed
    r = 0.0
    for i in range(n):
        d = abs(q[i])
        rowmax = 0.0
        for j in range(n):
            d = max(d, abs(M[i, j] * z[j]))
            rowmax = max(rowmax, abs(M[i, j]))
        d = max(d, math.ldexp(rowmax * ratio, shift))
        if not math.isfinite(d):
            return math.inf
        if d == 0.0:
            continue
        _, e = math.frexp(d)
        f = math.ldexp(1.0, -e)
        if f != 0.0 and math.isfinite(f) and math.frexp(f)[0] == 0.5 and f * math.ldexp(1.0, e) == 1.0:
            w = q[i] * f
            for j in range(n):
                w += (M[i, j] * z[j]) * f
        else:
            w = math.ldexp(q[i], -e)
            for j in range(n):
                w += math.ldexp(M[i, j] * z[j], -e)
        if not math.isfinite(w):
            return math.inf
        r = max(r, abs(min(zs[i], w)))
    return r


@jit
def lcp_residual(M, q, z):
    """The natural-map residual of ``z`` on LCP(M, q) scaled to order one, and at least the same
    measure row by row (:func:`row_residual`); see ``base.lcp_residual``."""
    n = q.shape[0]
    if n == 0:
        return 0.0
    Ms, qs, sm, sq = scale_lcp(M, q)
    zs = rescale(z, sm, sq, np.empty(n))
    r = natural_map(Ms, qs, zs, np.empty(n))
    if not math.isfinite(r):
        return r
    return max(r, row_residual_at(M, q, z, zs, sm, sq))


@jit
def finalize_lcp(M, q, z, code, tol):
    """Check a claimed answer of LCP(M, q): ``(code, residual, w, flag)``.

    The residual is :func:`lcp_residual`'s; a claimed ``SOLVED`` becomes
    ``NUMERICAL_FAILURE`` when it is not finite (``flag`` :data:`FLAG_OVERFLOW`
    when only ``z`` itself overflows) and ``NOT_CONVERGED`` above ``tol``
    (``flag`` :data:`FLAG_RESIDUAL`). ``w = M z + q`` in the caller's units.
    """
    n = q.shape[0]
    if n == 0:
        return code, 0.0, np.zeros(0), FLAG_NONE
    Ms, qs, sm, sq = scale_lcp(M, q)
    return finalize_scaled(M, q, Ms, qs, sm, sq, z, code, tol)


@jit
def finalize_scaled(M, q, Ms, qs, sm, sq, z, code, tol):
    """:func:`finalize_lcp` when the scaled problem ``(Ms, qs, sm, sq)`` of :func:`scale_lcp` is at
    hand (as it is after a solve): the same answer, without scaling ``M`` a second time."""
    n = q.shape[0]
    w = np.zeros(n)
    if n == 0:
        return code, 0.0, w, FLAG_NONE
    zs = rescale(z, sm, sq, np.empty(n))
    residual = natural_map(Ms, qs, zs, w)  # w in the scaled units, mapped back below
    z_finite = True
    zs_finite = True
    for i in range(n):
        z_finite = z_finite and math.isfinite(z[i])
        zs_finite = zs_finite and math.isfinite(zs[i])
    if not z_finite:
        residual = math.inf
    elif math.isfinite(residual):
        residual = max(residual, row_residual_at(M, q, z, zs, sm, sq))
    rescale(w, sq, 1.0, w)
    flag = FLAG_NONE
    if code == SOLVED:
        if not math.isfinite(residual):
            code = NUMERICAL_FAILURE
            if zs_finite and not z_finite:
                flag = FLAG_OVERFLOW
        elif residual > tol:
            code = NOT_CONVERGED
            flag = FLAG_RESIDUAL
    return code, residual, w, flag


#: The largest entry of a usable starting point of a problem scaled to order one: ``1 / eps``.
#: A solution that large needs a matrix singular to working precision; a start beyond it (the
#: last answer of a problem whose scale changed by many orders) only sends an iterative method
#: far away, as Newton's hundreds of halvings from 1e136 on LCP(1, 5e-137).
START_LIMIT = 2.0**52


@jit
def usable_start(x, n):
    """Whether ``x`` can be a starting point of length ``n``: that length, every entry finite and
    at most :data:`START_LIMIT` in magnitude (for a problem of order one; impulses [N s] of a
    contact problem are far below it)."""
    if x.shape[0] != n:
        return False
    for i in range(n):
        if not abs(x[i]) <= START_LIMIT:  # NaN too
            return False
    return True


# -- dense solves -----------------------------------------------------------------------
@jit
def lu_factor(A, piv):
    """LU factorization with partial pivoting of the square ``A``, in place; False if singular.

    ``piv[k]`` is the row swapped with row ``k`` at step ``k``. A zero pivot
    (an exactly singular matrix, as LAPACK's ``getrf`` reports it) returns False.
    """
    n = A.shape[0]
    for k in range(n):
        p = k
        big = abs(A[k, k])
        for i in range(k + 1, n):
            if abs(A[i, k]) > big:
                big = abs(A[i, k])
                p = i
        piv[k] = p
        if big == 0.0 or not math.isfinite(big):
            return False
        if p != k:
            for j in range(n):
                A[k, j], A[p, j] = A[p, j], A[k, j]
        inv = A[k, k]
        for i in range(k + 1, n):
            f = A[i, k] / inv
            A[i, k] = f
            if f != 0.0:
                for j in range(k + 1, n):
                    A[i, j] -= f * A[k, j]
    return True


@jit
def lu_solve(LU, piv, b):
    """Solve ``A x = b`` in place on ``b`` with the factors of :func:`lu_factor`."""
    n = LU.shape[0]
    for k in range(n):
        p = piv[k]
        if p != k:
            b[k], b[p] = b[p], b[k]
    for i in range(n):
        s = b[i]
        for j in range(i):
            s -= LU[i, j] * b[j]
        b[i] = s
    for i in range(n - 1, -1, -1):
        s = b[i]
        for j in range(n - 1, i, -1):
            s -= LU[i, j] * b[j]
        b[i] = s / LU[i, i]
    return b


@jit
def block_solve(M, idx, size, rhs):
    """Solve ``M[idx, idx] x = rhs`` (the first ``size`` indices); ``(ok, x)``, ok False if singular."""
    x = np.empty(size)
    ok = block_solve_into(M, idx, size, rhs, np.empty(size * size), np.empty(size, dtype=np.int64), x)
    return ok, x


@jit
def block_solve_into(M, idx, size, rhs, work, piv, x):
    """:func:`block_solve` in the caller's arrays: ``x[:size]`` the solution; False if singular.

    ``work`` (at least ``size**2`` floats) holds the block's factors, ``piv`` (at least
    ``size``) the pivots: a search over many supports (the enumeration) solves each one
    in the same arrays, without allocating.
    """
    B = work[: size * size].reshape((size, size))
    for a in range(size):
        x[a] = rhs[a]
        for b in range(size):
            B[a, b] = M[idx[a], idx[b]]
    p = piv[:size]
    if not lu_factor(B, p):
        return False
    lu_solve(B, p, x[:size])
    return True


@jit
def _reflect(v, vv, lo, X, j0, j1, y):
    """Apply the reflection ``I - 2 v v^T / vv`` (``v`` zero before index ``lo``) to the rows
    ``j0`` to ``j1 - 1`` of ``X`` and to ``y`` (``y`` of length 0: none)."""
    n = v.shape[0]
    for j in range(j0, j1):
        s = 0.0
        for i in range(lo, n):
            s += v[i] * X[j, i]
        f = 2.0 * s / vv
        for i in range(lo, n):
            X[j, i] -= f * v[i]
    if y.shape[0]:
        s = 0.0
        for i in range(lo, n):
            s += v[i] * y[i]
        f = 2.0 * s / vv
        for i in range(lo, n):
            y[i] -= f * v[i]


@jit
def _reflector(a, lo, v):
    """The Householder vector ``v`` that maps ``a[lo:]`` onto ``alpha e_lo`` (``v`` zero before
    ``lo``): ``(alpha, |v|^2)``."""
    n = a.shape[0]
    ss = 0.0
    for i in range(lo, n):
        ss += a[i] * a[i]
    norm = math.sqrt(ss)
    alpha = -norm if a[lo] >= 0.0 else norm
    for i in range(n):
        v[i] = a[i] if i >= lo else 0.0
    v[lo] -= alpha
    vv = 0.0
    for i in range(lo, n):
        vv += v[i] * v[i]
    return alpha, vv


@jit
def lstsq_min_norm(B, r, rcond, x):
    """The minimum-norm least-squares solution of ``B x = r`` into ``x``; the rank of ``B``.

    ``B`` is square, shape (n, n), ``r`` and ``x`` shape (n,) (any units:
    ``x`` is in those of ``r`` over ``B``'s). The rank is the number of
    pivots of a QR factorization with column pivoting above ``rcond`` times
    the first (the largest column's norm), which is the numerical rank of
    ``numpy.linalg.lstsq(B, r, rcond)`` wherever the singular values are
    clear of that threshold, as they are for a singular block of a contact
    problem (redundant contacts: a gap of about 1e13); the answer is then
    LAPACK's to rounding. A complete orthogonal decomposition, in plain loops
    (no LAPACK: the same arithmetic on every machine, and no LAPACK binding to
    compile): ``B P = Q [R11 R12; 0 0]``, then ``[R11 R12]^T = Z [L; 0]``, so
    that ``x = P Z [L^-T (Q^T r)_1; 0]``. ``B`` is not changed; a zero ``B``
    gives ``x = 0`` and rank 0.
    """
    n = B.shape[0]
    # row j of A is column j of B (the inner loops run along memory; pivoting swaps rows)
    A = B.T.copy()
    perm = np.arange(n)
    y = r.copy()  # Q^T r, reflected with A
    v = np.empty(n)
    rank = 0
    first = 0.0
    for k in range(n):
        # the remaining column of largest norm below row k (norms recomputed, not downdated)
        p = k
        big = -1.0
        for j in range(k, n):
            ss = 0.0
            for i in range(k, n):
                ss += A[j, i] * A[j, i]
            if ss > big:
                big = ss
                p = j
        norm = math.sqrt(big)
        if k == 0:
            first = norm
        if norm == 0.0 or not norm > rcond * first:
            break
        if p != k:
            for i in range(n):
                A[k, i], A[p, i] = A[p, i], A[k, i]
            perm[k], perm[p] = perm[p], perm[k]
        alpha, vv = _reflector(A[k], k, v)
        _reflect(v, vv, k, A, k + 1, n, y)
        A[k, k] = alpha
        for i in range(k + 1, n):
            A[k, i] = 0.0
        rank = k + 1
    x[:] = 0.0
    m = rank
    if m == 0:
        return 0
    # T = [R11 R12]^T, row a holding column a (row a of R: R[a, j] = A[j, a]), reflected into
    # [L; 0] by the reflections Z, kept in W
    T = np.empty((m, n))
    for a in range(m):
        for j in range(n):
            T[a, j] = A[j, a]
    W = np.zeros((m, n))
    ww = np.zeros(m)
    none = np.empty(0)
    for a in range(m):
        alpha, ww[a] = _reflector(T[a], a, W[a])
        _reflect(W[a], ww[a], a, T, a + 1, m, none)
        T[a, a] = alpha
        for i in range(a + 1, n):
            T[a, i] = 0.0
    # L^T u = (Q^T r)_1, L[b, i] = T[i, b] upper triangular (T[i, i] = alpha of reflection i)
    u = np.zeros(n)
    for i in range(m):
        s = y[i]
        for b in range(i):
            s -= T[i, b] * u[b]
        u[i] = s / T[i, i]
    # Z [u; 0]: the reflections in reverse order
    for a in range(m - 1, -1, -1):
        _reflect(W[a], ww[a], a, u.reshape(1, n), 0, 1, none)
    for j in range(n):
        x[perm[j]] = u[j]
    return rank


@jit
def support_solve(M, q, z, w, cand):
    """One support solve of LCP(M, q) at ``z`` (``w = M z + q``), for order-one data.

    With ``S = {i : z_i > w_i}``, solve ``M_SS z_S = -q_S`` into ``cand``
    (clipped at 0, zero off ``S``). A singular block (redundant contacts, a
    degenerate friction row) takes the least-squares solution nearest to the
    candidate: the minimum-norm one would throw away the candidate's component
    in the null space of the block. False if the solution is not finite.
    """
    n = q.shape[0]
    idx = np.empty(n, dtype=np.int64)
    ns = 0
    for i in range(n):
        cand[i] = 0.0
        if z[i] > w[i]:
            idx[ns] = i
            ns += 1
    if ns == 0:
        return True
    rhs = np.empty(ns)
    for a in range(ns):
        rhs[a] = -q[idx[a]]
    ok, x = block_solve(M, idx, ns, rhs)
    if not ok:
        B = np.empty((ns, ns))
        r = np.empty(ns)
        for a in range(ns):
            s = rhs[a]
            for b in range(ns):
                B[a, b] = M[idx[a], idx[b]]
                s -= M[idx[a], idx[b]] * z[idx[b]]
            r[a] = s
        d = np.empty(ns)
        lstsq_min_norm(B, r, ns * _EPS, d)
        for a in range(ns):
            x[a] = z[idx[a]] + d[a]
    for a in range(ns):
        if not math.isfinite(x[a]):
            return False
    for a in range(ns):
        cand[idx[a]] = max(x[a], 0.0)
    return True


@jit
def refine_scaled(M, q, z):
    """Refine ``z`` on LCP(M, q) of order one, in place; True if a support solve replaced it.

    Solve on the support ``{z > w}``; keep the point if its residual is not
    larger; then solve on the support it suggests, up to :data:`REFINE_ROUNDS`
    more times, while the support changes and the residual strictly decreases
    (the primal-dual active-set iteration). A first solve that is worse than
    ``z`` still sets the next support (``z`` is kept unless a later solve is
    better): a candidate whose support is wrong on a row (an interior-point
    answer with ``z_i`` above a small ``w_i`` where the solution has ``z_i = 0``)
    gives a first solve that is clipped at ``z_i = 0`` with ``w_i > 0``, and the
    support of that point is the right one.
    """
    n = q.shape[0]
    if n == 0:
        return False
    for i in range(n):
        if not math.isfinite(z[i]):
            return False
    best = z.copy()
    w = np.empty(n)
    best_r = natural_map(M, q, best, w)
    if best_r == 0.0:
        return False
    cur = best.copy()
    wcur = w.copy()
    cand = np.empty(n)
    wc = np.empty(n)
    support = np.zeros(n, dtype=np.bool_)
    improved = False
    for rounds in range(1 + REFINE_ROUNDS):
        if rounds > 0:
            same = True
            for i in range(n):
                if (cur[i] > wcur[i]) != support[i]:
                    same = False
            if same:
                break  # the same support gives the same point
        for i in range(n):
            support[i] = cur[i] > wcur[i]
        if not support_solve(M, q, cur, wcur, cand):
            break
        r = natural_map(M, q, cand, wc)
        if not math.isfinite(r):
            break
        copy_into(cur, cand)
        copy_into(wcur, wc)
        if r < best_r or (rounds == 0 and r <= best_r):
            copy_into(best, cand)
            copy_into(w, wc)
            best_r = r
            improved = True
            if best_r == 0.0:
                break
        elif rounds > 0:
            break
    if improved:
        copy_into(z, best)
    return improved


@jit
def refine(M, q, z):
    """:func:`refine_scaled` on LCP(M, q) in the caller's units: ``(point, improved)``."""
    n = q.shape[0]
    out = z.copy()
    if n == 0:
        return out, False
    for i in range(n):
        if not math.isfinite(z[i]):
            return out, False
    Ms, qs, sm, sq = scale_lcp(M, q)
    zs = rescale(z, sm, sq, np.empty(n))
    if not refine_scaled(Ms, qs, zs):
        return out, False
    rescale(zs, sq, sm, out)
    return out, True


# -- the contact form -------------------------------------------------------------------
@jit
def contact_scales(G, c, nn, bound):
    """``(v_ref [m/s], p_ref [N s], g_ref [1/kg])`` of a contact problem (``ContactProblem.scales``).

    ``g_ref`` is the power of two nearest to the largest diagonal entry of
    ``G``, ``v_ref`` the one nearest to ``max(|c|_inf, g_ref |bound|_inf)``,
    ``p_ref = v_ref / g_ref``; ``v_ref = p_ref = 0`` for a problem whose solution is zero.
    """
    m = c.shape[0]
    if m == 0:
        return 0.0, 0.0, 1.0
    gmax = G[0, 0]
    for i in range(1, m):
        gmax = max(gmax, G[i, i])
    g_ref = pow2(gmax)
    v_ref = 0.0
    for i in range(m):
        v_ref = max(v_ref, abs(c[i]))
    for t in range(m - nn):
        v_ref = max(v_ref, g_ref * abs(bound[t]))
    if v_ref == 0.0:
        return 0.0, 0.0, g_ref
    v_ref = pow2(v_ref)
    return v_ref, v_ref / g_ref, g_ref


@jit
def row_bound(mu, sign, normal, nof, bound):
    """One tangent row's bound [N s]: ``mu s Lambda_N`` (``normal`` the impulse of its normal row
    ``nof`` >= 0), or the given ``bound`` (``nof`` < 0)."""
    return mu * sign * normal if nof >= 0 else bound


@jit
def friction_bound(nn, mu, nof, bound, sign, imp, beta):
    """The bound of each tangent row into ``beta`` [N s]: ``mu s Lambda_N``, or the given ``bound``
    (:func:`row_bound`)."""
    for t in range(mu.shape[0]):
        beta[t] = row_bound(mu[t], sign[t], imp[nof[t]] if nof[t] >= 0 else 0.0, nof[t], bound[t])
    return beta


@jit
def row_velocity(G, c, imp, i):
    """``c_i + sum_j G_ij imp_j`` [m/s], the relative velocity of row ``i`` after the impulses."""
    s = c[i]
    for j in range(c.shape[0]):
        s += G[i, j] * imp[j]
    return s


@jit
def contact_residual(G, c, nn, bil, mu, nof, bound, sign, imp):
    """Natural-map residual of the contact laws at ``imp`` (dimensionless; ``ContactProblem.residual``).

    In the units of :func:`contact_scales`: ``|min(Lambda_N, xi_N)|`` on
    unilateral rows, ``|xi_N|`` on bilateral rows,
    ``|Lambda_T - proj_[-beta, beta](Lambda_T - xi_T)|`` on tangent rows (a
    negative bound counts as a violation); ``inf`` if not finite.
    """
    m = c.shape[0]
    if m == 0:
        return 0.0
    for i in range(m):
        if not math.isfinite(imp[i]):
            return math.inf
    v_ref, p_ref, g_ref = contact_scales(G, c, nn, bound)
    r = 0.0
    if v_ref == 0.0:
        for i in range(m):
            r = max(r, abs(imp[i]))
        return r
    for i in range(nn):
        xi = row_velocity(G, c, imp, i) / v_ref
        ri = abs(xi) if bil[i] else abs(min(imp[i] / p_ref, xi))
        if not math.isfinite(ri):
            return math.inf
        r = max(r, ri)
    for t in range(m - nn):
        xi = row_velocity(G, c, imp, nn + t) / v_ref
        beta = row_bound(mu[t], sign[t], imp[nof[t]] if nof[t] >= 0 else 0.0, nof[t], bound[t]) / p_ref
        lt = imp[nn + t] / p_ref
        b = abs(beta)
        proj = min(max(lt - xi, -b), b)
        rt = max(abs(lt - proj), max(-beta, 0.0))
        if not math.isfinite(rt):
            return math.inf
        r = max(r, rt)
    return r


@jit
def standard_matrix(G, g2, nn, mu, nof, sign):
    """The matrix of the standard form (module docstring of :mod:`nsdyn.contact_problem`) with
    ``G / g2`` as the Delassus matrix: shape ``(nn + 2 nt, nn + 2 nt)``."""
    m = G.shape[0]
    nt = m - nn
    mf = nn + 2 * nt
    A = np.zeros((mf, mf))
    # the blocks of G, dimensionless; E has one entry mu s per bounded tangent row
    for i in range(m):
        for j in range(m):
            g = G[i, j] / g2
            if j < nn:
                A[i, j] += g
            else:
                A[i, j] = g
                if nof[j - nn] >= 0:
                    A[i, nof[j - nn]] -= g * (mu[j - nn] * sign[j - nn])
    for t in range(nt):
        A[nn + t, nn + nt + t] = 1.0
        if nof[t] >= 0:
            A[nn + nt + t, nof[t]] = 2.0 * (mu[t] * sign[t])
        A[nn + nt + t, nn + t] = -1.0
    return A


@jit
def to_lcp(G, c, nn, bil, mu, nof, bound, sign):
    """The dimensionless standard form of a contact problem (``ContactLCP.from_problem``).

    Returns ``(code, M, q, X, x0, v_ref, p_ref)``: LCP(M, q) in the unknowns
    ``z`` (``Lambda_N`` of the unilateral rows, ``Lambda_R = beta + Lambda_T``,
    ``xi_L``), the full unknowns ``x = X z + x0`` (the bilateral impulses from
    the eliminated equalities), and the scales. ``code`` is
    ``SINGULAR_BILATERAL`` when the bilateral block is singular.
    """
    m = c.shape[0]
    nt = m - nn
    v_ref, p_ref, g_ref = contact_scales(G, c, nn, bound)
    if v_ref == 0.0:
        v_ref = 1.0
        p_ref = 1.0 / g_ref
    g2 = v_ref / p_ref
    mf = nn + 2 * nt
    A = standard_matrix(G, g2, nn, mu, nof, sign)
    b = np.zeros(mf)
    beta0 = np.zeros(nt)
    for t in range(nt):
        if nof[t] < 0:
            beta0[t] = bound[t] / p_ref
    for i in range(m):
        s = c[i] / v_ref
        for t in range(nt):
            s -= G[i, nn + t] / g2 * beta0[t]
        b[i] = s
    for t in range(nt):
        b[nn + nt + t] = 2.0 * beta0[t]
    nf = 0
    for i in range(nn):
        if bil[i]:
            nf += 1
    nk = mf - nf
    X = np.zeros((mf, nk))
    x0 = np.zeros(mf)
    if nf == 0:
        # nothing eliminated: the standard form is (A, b) itself
        for i in range(mf):
            X[i, i] = 1.0
        return SOLVED, A, b, X, x0, v_ref, p_ref
    rows = np.empty(mf, dtype=np.int64)
    free = rows[:nf]
    kept = rows[nf:]
    a = 0
    k = 0
    for i in range(mf):
        if i < nn and bil[i]:
            free[a] = i
            a += 1
        else:
            kept[k] = i
            k += 1
    M = np.empty((nk, nk))
    q = np.empty(nk)
    # Lambda_B = -Aff^-1 (A_fk z + b_f): S = Aff^-1 [A_fk, b_f]
    work = np.empty(nf * nf + nf * (nk + 1) + nf)  # LU, S, col: one allocation
    LU = work[: nf * nf].reshape((nf, nf))
    S = work[nf * nf : nf * (nf + nk + 1)].reshape((nf, nk + 1))
    col = work[nf * (nf + nk + 1) :]
    for i in range(nf):
        for j in range(nf):
            LU[i, j] = A[free[i], free[j]]
    piv = np.empty(nf, dtype=np.int64)
    if not lu_factor(LU, piv):
        return SINGULAR_BILATERAL, M, q, X, x0, v_ref, p_ref
    for j in range(nk + 1):
        for i in range(nf):
            col[i] = A[free[i], kept[j]] if j < nk else b[free[i]]
        lu_solve(LU, piv, col)
        for i in range(nf):
            S[i, j] = col[i]
    for i in range(nk):
        for j in range(nk + 1):
            s = A[kept[i], kept[j]] if j < nk else b[kept[i]]
            for r in range(nf):
                s -= A[kept[i], free[r]] * S[r, j]
            if j < nk:
                M[i, j] = s
            else:
                q[i] = s
    for j in range(nk):
        X[kept[j], j] = 1.0
    for i in range(nf):
        for j in range(nk):
            X[free[i], j] = -S[i, j]
        x0[free[i]] = -S[i, nk]
    return SOLVED, M, q, X, x0, v_ref, p_ref


@jit
def lcp_unknowns(G, c, nn, bil, mu, nof, bound, sign, v_ref, p_ref, imp):
    """The LCP unknowns ``z`` of impulses ``imp`` [N s] (the inverse of :func:`impulses`)."""
    m = c.shape[0]
    nt = m - nn
    nu = 0
    for i in range(nn):
        if not bil[i]:
            nu += 1
    z = np.empty(nu + 2 * nt)
    k = 0
    for i in range(nn):
        if not bil[i]:
            z[k] = imp[i] / p_ref
            k += 1
    for t in range(nt):
        beta = row_bound(mu[t], sign[t], imp[nof[t]] if nof[t] >= 0 else 0.0, nof[t], bound[t])
        z[k] = (beta + imp[nn + t]) / p_ref
        k += 1
    for t in range(nt):
        s = c[nn + t]
        for j in range(m):
            s += G[nn + t, j] * imp[j]
        z[k] = max(0.0, -(s / v_ref))
        k += 1
    return z


@jit
def impulses(nn, mu, nof, bound, sign, X, x0, p_ref, z, imp):
    """Physical impulses ``(Lambda_N, Lambda_T)`` [N s] of LCP unknowns ``z`` into ``imp`` (NaN if
    ``z`` is not finite)."""
    m = imp.shape[0]
    nt = m - nn
    for j in range(z.shape[0]):
        if not math.isfinite(z[j]):
            imp[:] = math.nan
            return imp
    for i in range(m):
        s = x0[i]
        for j in range(z.shape[0]):
            s += X[i, j] * z[j]
        imp[i] = s * p_ref
    for t in range(nt):
        beta = row_bound(mu[t], sign[t], imp[nof[t]] if nof[t] >= 0 else 0.0, nof[t], bound[t])
        imp[nn + t] = imp[nn + t] - beta
    return imp


@jit
def finalize_contact(code, G, c, nn, bil, mu, nof, bound, sign, imp, tol):
    """Check a claimed contact answer: ``(code, residual)`` with :func:`contact_residual`;
    ``SOLVED`` becomes ``NUMERICAL_FAILURE`` (not finite) or ``NOT_CONVERGED`` (above ``tol``)."""
    r = contact_residual(G, c, nn, bil, mu, nof, bound, sign, imp)
    if code == SOLVED:
        if not math.isfinite(r):
            code = NUMERICAL_FAILURE
        elif r > tol:
            code = NOT_CONVERGED
    return code, r


@jit
def refine_contact(G, c, nn, bil, mu, nof, bound, sign, imp):
    """:func:`refine` through the standard form: refined impulses, or a copy of ``imp`` when the
    contact residual does not improve (``base.refine_contact``)."""
    m = c.shape[0]
    out = imp.copy()
    for i in range(m):
        if not math.isfinite(imp[i]):
            return out
    code, M, q, X, x0, v_ref, p_ref = to_lcp(G, c, nn, bil, mu, nof, bound, sign)
    if code != SOLVED:
        return out
    z = lcp_unknowns(G, c, nn, bil, mu, nof, bound, sign, v_ref, p_ref, imp)
    # mapped back even when z is kept: the eliminated bilateral impulses are recomputed from z,
    # and z = 0 can be an exact LCP solution whose impulses differ from the candidate's there
    zr, _ = refine(M, q, z)
    cand = impulses(nn, mu, nof, bound, sign, X, x0, p_ref, zr, np.empty(m))
    if contact_residual(G, c, nn, bil, mu, nof, bound, sign, cand) <= contact_residual(
        G, c, nn, bil, mu, nof, bound, sign, imp
    ):
        return cand
    return out
