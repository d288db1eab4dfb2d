"""Compiled helpers shared by every generated kernel.

- :func:`pow2`, :func:`sin_positive`: scalar helpers of the step.
- The *dynamic contact path*: one step's contact problem in arrays, written as
  the standard-form LCP exactly as :meth:`nsdyn.contact_problem.ContactLCP.from_problem`
  does it (power-of-two scaling, bilateral rows eliminated by a Schur
  complement), solved by the compiled counterpart of a registered solver, and
  mapped back to impulses; :func:`solve_step` adds the stepper's sign retry
  for bilateral friction and the fallback solver
  (:meth:`nsdyn.stepping.MoreauMidpoint._solve`).

Every product and solve goes through :mod:`nsdyn.compiled.blas`, so the results
are those of the Python path bit for bit (within the limits stated there).
Generated kernels use this path for ``lemke`` and ``pgs``, and for ``enum`` on
active sets whose LCP matrix changes at run time; the common ``enum`` cases are
unrolled by the code generator instead.

Status codes (:data:`STATUS_NAMES` maps them to :class:`~nsdyn.solvers.base.Status`).
"""

from __future__ import annotations

import math

import numpy as np
from llvmlite import ir
from numba import njit, objmode, types
from numba.extending import intrinsic

from nsdyn.solvers import pgs as _pgs_module
from nsdyn.solvers.base import _REFINE_ROUNDS
from nsdyn.solvers.lemke import lemke_kernel
from nsdyn.solvers.pgs import pgs_contact_kernel

from .blas import dot_c, getf2, getrs1, getrs_multi, lu_solve

__all__ = [
    "ENUM",
    "LEMKE",
    "PGS",
    "SOLVED",
    "STATUS_NAMES",
    "pow2",
    "pow2_pair",
    "sin_positive",
    "make_work",
    "solve_contact_enum",
    "solve_contact_lemke",
    "solve_contact_pgs",
]

# solver kinds
ENUM = 0
LEMKE = 1
PGS = 2

# status codes
SOLVED = 0
MAX_ITERATIONS = 1
RAY_TERMINATION = 2
INFEASIBLE = 3
NUMERICAL_FAILURE = 4
NOT_CONVERGED = 5
TOO_LARGE = 6
BAD_DATA = 7  # NaN or inf in the LCP: the Python path raises ParameterError
SINGULAR_BILATERAL = 8  # the Python path raises ModelError

#: Status code -> name of the :class:`~nsdyn.solvers.base.Status` member.
STATUS_NAMES = {
    SOLVED: "SOLVED",
    MAX_ITERATIONS: "MAX_ITERATIONS",
    RAY_TERMINATION: "RAY_TERMINATION",
    INFEASIBLE: "INFEASIBLE",
    NUMERICAL_FAILURE: "NUMERICAL_FAILURE",
    NOT_CONVERGED: "NOT_CONVERGED",
    TOO_LARGE: "TOO_LARGE",
}


_PI = math.pi
_EPS = float(np.finfo(np.float64).eps)
# PGS polishing (nsdyn.solvers.pgs): sweeps between attempts, residual below which one is tried
_PGS_CHUNK = getattr(_pgs_module, "_CHUNK", 50)
_PGS_POLISH_BELOW = getattr(_pgs_module, "_POLISH_BELOW", 1e-3)
_INV_PI = 1.0 / math.pi


@njit(cache=True, error_model="numpy")
def pow2(x):
    """The power of two nearest to ``x`` > 0, 1 otherwise (``contact_problem._pow2``)."""
    if not (x > 0.0 and math.isfinite(x)):
        return 1.0
    return math.ldexp(1.0, int(np.rint(math.log2(x))))


@intrinsic
def _bits(typingctx, x):
    """The IEEE bits of a float64 as an int64."""
    sig = types.int64(types.float64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.IntType(64))

    return sig, codegen


@intrinsic
def _from_bits(typingctx, b):
    """The float64 with the IEEE bits ``b``."""
    sig = types.float64(types.int64)

    def codegen(context, builder, signature, args):
        return builder.bitcast(args[0], ir.DoubleType())

    return sig, codegen


_MANT = (1 << 52) - 1
# mantissa bits of sqrt(2) = 1.0110101000001001111...: 1.f >= sqrt(2) rounds log2 up
_F_SQRT2 = 0x6A09E667F3BCD
_NEAR = 1 << 14  # mantissas this close to sqrt(2) (relative 4e-12) go through log2


@njit(cache=True, error_model="numpy")
def pow2_pair(x):
    """``(pow2(x), 1 / pow2(x))`` for a finite ``x`` > 0, from the binary exponent.

    With ``x = 1.f * 2**E``, ``round(log2(x))`` is ``E`` or ``E + 1`` as ``1.f``
    is below or above ``sqrt(2)``; close to that threshold, and for subnormal
    or huge ``x``, the logarithm decides, as in :func:`pow2`. Both results are
    exact powers of two; no library call on the common path.
    """
    b = _bits(x)
    E = ((b >> 52) & 0x7FF) - 1023
    f = b & _MANT
    if E <= -1000 or E >= 1000 or abs(f - _F_SQRT2) < _NEAR:
        k = int(np.rint(math.log2(x)))
        return math.ldexp(1.0, k), math.ldexp(1.0, -k)
    k = E + (f > _F_SQRT2)  # no branch: the mantissa is as good as random
    return _from_bits((k + 1023) << 52), _from_bits((1023 - k) << 52)


@njit(cache=True, error_model="numpy")
def pow2_nearest(x):
    """:func:`pow2_frexp` from the bits where ``x`` is normal (no library call)."""
    b = _bits(x)
    E = (b >> 52) & 0x7FF
    if not (x > 0.0) or E == 0 or E == 0x7FF:
        return pow2_frexp(x)
    k = E - 1023 + ((b & _MANT) >= _F_SQRT2)
    return _from_bits((k + 1023) << 52)


@njit(cache=True, error_model="numpy")
def frexp_fast(x):
    """``math.frexp(x)`` for a finite ``x`` > 0, from the bits where ``x`` is normal."""
    b = _bits(x)
    E = (b >> 52) & 0x7FF
    if E == 0 or E == 0x7FF:
        return math.frexp(x)
    return _from_bits((b & _MANT) | (1022 << 52)), E - 1022


@njit(cache=True, error_model="numpy")
def scale2(x, r, e):
    """``math.ldexp(x * r, e)``: a product with an exact power of two where it is normal."""
    y = x * r
    if -1000 < e < 1000:
        return y * _from_bits((e + 1023) << 52)
    return math.ldexp(y, e)


@njit(cache=True, error_model="numpy")
def sin_positive(x):
    """``math.sin(x) > 0.0``, without calling ``sin`` where the sign is certain.

    The argument is reduced by ``pi``; when the remainder is more than 1e-7
    from a zero crossing (the reduction error is below 1e-9 for
    ``|x| < 1e6``), the sign of ``sin`` follows from the parity of the
    quotient. Otherwise ``sin`` decides, so the answer is always that of
    ``math.sin(x) > 0.0``.
    """
    if -1e6 < x < 1e6:
        k = math.floor(x * _INV_PI)
        r = x - k * _PI
        if 1e-7 < r < _PI - 1e-7:
            return (int(k) & 1) == 0
    return math.sin(x) > 0.0


@njit(cache=True, error_model="numpy")
def make_work(m):
    """Scratch arrays for contact problems of up to ``m`` rows: ``(matrices, vectors, indices)``.

    Matrices: 0 the standard form (then the LCP scaled to order one), 1 the
    LCP matrix, 2 the back map, 3 LU scratch, 4 the scaled Delassus matrix /
    bilateral solves, 5 scaled matrix of a residual. Vectors: 0 b, 1 q, 2 x0,
    3 z, 4 w, 5 right-hand side, 6 scratch, 7 candidate, 8 beta0, 9 impulses
    of a retry, 10 flipped signs, 11-13 scaled q, z, w of a residual (and of
    the point refined by ``_refine``). Indices: 0 support, 1 pivots, 2 free
    rows, 3 kept rows, 4 row order, 5 the support of the last refinement.
    """
    mf = 2 * m
    return np.zeros((6, mf, mf)), np.zeros((14, mf)), np.zeros((6, mf), dtype=np.int64)


@njit(cache=True, error_model="numpy")
def _scales(m, nn, G, c, bound):
    # ContactProblem.scales
    nt = m - nn
    gmax = G[0, 0]
    for i in range(1, m):
        if G[i, i] > gmax:
            gmax = G[i, i]
    g_ref = pow2(gmax)
    v_ref = 0.0
    for i in range(m):
        if abs(c[i]) > v_ref:
            v_ref = abs(c[i])
    if nt > 0:
        bmax = 0.0
        for t in range(nt):
            if abs(bound[t]) > bmax:
                bmax = abs(bound[t])
        v_ref = max(v_ref, g_ref * bmax)
    if v_ref == 0.0:
        return 0.0, 0.0, g_ref
    v_ref = pow2(v_ref)
    return v_ref, v_ref / g_ref, g_ref


@njit(cache=True, error_model="numpy")
def contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, imp, tmp):
    """:meth:`ContactProblem.residual` of ``imp`` (dimensionless)."""
    if m == 0:
        return 0.0
    for i in range(m):
        if not math.isfinite(imp[i]):
            return math.inf
    v_ref, p_ref, g_ref = _scales(m, nn, G, c, bound)
    if v_ref == 0.0:
        r = 0.0
        for i in range(m):
            r = max(r, abs(imp[i]))
        return r
    r = 0.0
    for i in range(m):
        tmp[i] = (dot_c(G, i, imp, m, m) + c[i]) / v_ref
    for i in range(nn):
        if bil[i]:
            ri = abs(tmp[i])
        else:
            ri = abs(min(imp[i] / p_ref, tmp[i]))
        r = max(r, ri)
    nt = m - nn
    for t in range(nt):
        if nof[t] >= 0:
            beta = mu[t] * sign[t] * imp[nof[t]]
        else:
            beta = bound[t]
        beta = beta / p_ref
        lt = imp[nn + t] / p_ref
        b = abs(beta)
        proj = min(max(lt - tmp[nn + t], -b), b)
        rt = abs(lt - proj)
        rt = max(rt, max(-beta, 0.0))
        r = max(r, rt)
    return r


@njit(cache=True, error_model="numpy")
def pow2_frexp(x):
    """``nsdyn.solvers.base._pow2``: the power of two nearest to ``x`` > 0 (1 otherwise), by ``frexp``."""
    if not (x > 0.0 and math.isfinite(x)):
        return 1.0
    m, e = math.frexp(x)
    return math.ldexp(1.0, e if m >= 0.7071067811865476 else e - 1)


@njit(cache=True, error_model="numpy")
def lcp_scales(M, q, n):
    """``nsdyn.solvers.base.lcp_scales``: the powers of two nearest to ``max |M|``, ``max |q|`` (1 for 0)."""
    sm = 0.0
    sq = 0.0
    for i in range(n):
        sq = max(sq, abs(q[i]))
        for j in range(n):
            sm = max(sm, abs(M[i, j]))
    return pow2_frexp(sm), pow2_frexp(sq)


@njit(cache=True, error_model="numpy")
def rescale(x, n, num, den, out):
    """``nsdyn.solvers.base.rescale``: ``out = x num / den`` (mantissas divided, exponents exact)."""
    if num == den:
        for i in range(n):
            out[i] = x[i]
        return
    mn, en = math.frexp(num)
    md, ed = math.frexp(den)
    r = mn / md
    e = en - ed
    for i in range(n):
        out[i] = math.ldexp(x[i] * r, e)


@njit(cache=True, error_model="numpy")
def _scale_into(M, q, n, sm, sq, Ms, qs):
    # scale_lcp: M / s_M, q / s_q (no division by 1)
    for i in range(n):
        qs[i] = q[i] / sq if sq != 1.0 else q[i]
        for j in range(n):
            Ms[i, j] = M[i, j] / sm if sm != 1.0 else M[i, j]


@njit(cache=True, error_model="numpy")
def _scaled_map(M, q, z, n, work):
    # _scaled_natural_map: z' and w' = M' z' + q' in work[1][12], work[1][13]
    Ms = work[0][5]
    qs = work[1][11]
    zs = work[1][12]
    ws = work[1][13]
    sm, sq = lcp_scales(M, q, n)
    _scale_into(M, q, n, sm, sq, Ms, qs)
    rescale(z, n, sm, sq, zs)
    for i in range(n):
        ws[i] = dot_c(Ms, i, zs, n, n) + qs[i]
    return sq


@njit(cache=True, error_model="numpy")
def lcp_residual_scaled(M, q, z, n, work):
    """``nsdyn.solvers.base.lcp_residual``: the natural-map residual of the LCP scaled by ``scale_lcp``."""
    if n == 0:
        return 0.0
    _scaled_map(M, q, z, n, work)
    zs = work[1][12]
    ws = work[1][13]
    r = 0.0
    for i in range(n):
        if not (math.isfinite(zs[i]) and math.isfinite(ws[i])):
            return math.inf
    for i in range(n):
        r = max(r, abs(min(zs[i], ws[i])))
    return r


@njit(cache=True, error_model="numpy")
def _finalize_scaled(M, q, z, n, status, tol, work):
    # finalize: the residual relative to the data (lcp_residual)
    if status != SOLVED or n == 0:
        return status
    _scaled_map(M, q, z, n, work)
    zs = work[1][12]
    ws = work[1][13]
    r = 0.0
    for i in range(n):
        if not (math.isfinite(zs[i]) and math.isfinite(ws[i]) and math.isfinite(z[i])):
            return NUMERICAL_FAILURE
    for i in range(n):
        r = max(r, abs(min(zs[i], ws[i])))
    if r > tol:
        return NOT_CONVERGED
    return SOLVED


@njit(cache=True, error_model="numpy")
def to_lcp(m, nn, G, c, bil, mu, nof, bound, sign, work):
    """Assemble the standard form (``ContactLCP.from_problem``) into ``work``.

    Returns ``(status, nl, nk_f, v_ref, p_ref)``: ``nl`` LCP unknowns, the LCP in
    ``work[0][1]`` (M), ``work[1][1]`` (q), the back map in ``work[0][2]`` (X),
    ``work[1][2]`` (x0), full size ``nn + 2 nt``.
    """
    A = work[0][0]
    Mm = work[0][1]
    X = work[0][2]
    Gs = work[0][4]
    b = work[1][0]
    q = work[1][1]
    x0 = work[1][2]
    beta0 = work[1][8]
    free = work[2][2]
    kept = work[2][3]
    nt = m - nn
    mf = nn + 2 * nt
    v_ref, p_ref, g_ref = _scales(m, nn, G, c, bound)
    if v_ref == 0.0:
        v_ref = 1.0
        p_ref = 1.0 / g_ref
    g2 = v_ref / p_ref
    for i in range(m):
        for j in range(m):
            Gs[i, j] = G[i, j] / g2
    for t in range(nt):
        beta0[t] = 0.0 if nof[t] >= 0 else bound[t] / p_ref
    for i in range(mf):
        for j in range(mf):
            A[i, j] = 0.0
    # GNN - GNT E and GTN - GTT E: E has one entry mu*sign per bounded tangent row
    for i in range(nn):
        for j in range(nn):
            A[i, j] = Gs[i, j]
    for t in range(nt):
        for j in range(nn):
            A[nn + t, j] = Gs[nn + t, j]
    for j in range(nn):
        # column j of GNT E (a single product: one tangent row per contact)
        for i in range(nn):
            s = 0.0
            first = True
            for t in range(nt):
                if nof[t] == j:
                    p = Gs[i, nn + t] * (mu[t] * sign[t])
                    s = p if first else s + p
                    first = False
            A[i, j] = A[i, j] - s
        for tt in range(nt):
            s = 0.0
            first = True
            for t in range(nt):
                if nof[t] == j:
                    p = Gs[nn + tt, nn + t] * (mu[t] * sign[t])
                    s = p if first else s + p
                    first = False
            A[nn + tt, j] = A[nn + tt, j] - s
    for i in range(nn):
        for t in range(nt):
            A[i, nn + t] = Gs[i, nn + t]
    for t in range(nt):
        for tt in range(nt):
            A[nn + t, nn + tt] = Gs[nn + t, nn + tt]
        A[nn + t, nn + nt + t] = 1.0
        if nof[t] >= 0:
            A[nn + nt + t, nof[t]] = 2.0 * (mu[t] * sign[t])
        A[nn + nt + t, nn + t] = -1.0
    # b
    for i in range(nn):
        b[i] = c[i] / v_ref - dot_c(Gs[:nn, nn:], i, beta0, nn, nt)
    for t in range(nt):
        b[nn + t] = c[nn + t] / v_ref - dot_c(Gs[nn:, nn:], t, beta0, nt, nt)
        b[nn + nt + t] = 2.0 * beta0[t]
    nf = 0
    nk = 0
    for i in range(mf):
        if i < nn and bil[i]:
            free[nf] = i
            nf += 1
        else:
            kept[nk] = i
            nk += 1
    if nf == 0:
        for i in range(mf):
            q[i] = b[i]
            x0[i] = 0.0
            for j in range(mf):
                Mm[i, j] = A[i, j]
                X[i, j] = 1.0 if i == j else 0.0
        return SOLVED, mf, 0, v_ref, p_ref
    # eliminate the bilateral rows: S = Aff^-1 [A_fk, b_f]
    LU = work[0][3]
    ipiv = work[2][1]
    for i in range(nf):
        for j in range(nf):
            LU[i, j] = A[free[i], free[j]]
    if getf2(LU, nf, ipiv) != 0:
        return SINGULAR_BILATERAL, 0, 0, v_ref, p_ref
    S = work[0][4]  # Gs is no longer needed
    col = work[1][5]
    for j in range(nk + 1):
        for i in range(nf):
            col[i] = A[free[i], kept[j]] if j < nk else b[free[i]]
        if nk + 1 == 1:
            getrs1(LU, nf, ipiv, col)
        else:
            getrs_multi(LU, nf, ipiv, col)
        for i in range(nf):
            S[i, j] = col[i]
    # M = A_kk - A_kf Sz, q = b_k - A_kf s0 (A_kf Sz: single products for one bilateral row)
    Akf = work[0][3]
    for i in range(nk):
        for j in range(nf):
            Akf[i, j] = A[kept[i], free[j]]
    tmpv = work[1][6]
    for i in range(nk):
        for j in range(nk):
            for r in range(nf):
                tmpv[r] = S[r, j]
            Mm[i, j] = A[kept[i], kept[j]] - dot_c(Akf, i, tmpv, nk, nf)
        for r in range(nf):
            tmpv[r] = S[r, nk]
        q[i] = b[kept[i]] - dot_c(Akf, i, tmpv, nk, nf)
    for i in range(mf):
        x0[i] = 0.0
        for j in range(nk):
            X[i, j] = 0.0
    for j in range(nk):
        X[kept[j], j] = 1.0
    for i in range(nf):
        for j in range(nk):
            X[free[i], j] = -S[i, j]
        x0[free[i]] = -S[i, nk]
    return SOLVED, nk, nf, v_ref, p_ref


@njit(cache=True, error_model="numpy")
def impulses(m, nn, mu, nof, bound, sign, nl, v_ref, p_ref, work, imp):
    """``ContactLCP.impulses``: physical impulses from ``work[1][3]`` (z) into ``imp``."""
    X = work[0][2]
    x0 = work[1][2]
    z = work[1][3]
    nt = m - nn
    mf = nn + 2 * nt
    for i in range(nl):
        if not math.isfinite(z[i]):
            for r in range(m):
                imp[r] = math.nan
            return
    for i in range(nn):
        imp[i] = (dot_c(X, i, z, mf, nl) + x0[i]) * p_ref
    for t in range(nt):
        lam_r = (dot_c(X, nn + t, z, mf, nl) + x0[nn + t]) * p_ref
        if nof[t] >= 0:
            beta = mu[t] * sign[t] * imp[nof[t]]
        else:
            beta = bound[t]
        imp[nn + t] = lam_r - beta


@njit(cache=True, error_model="numpy")
def _enum_core(M, q, n, tola, work):
    # Enumeration._solve's loop on LCP(M, q) with the absolute tolerance tola:
    # (found, tried), z (clipped at 0 when found) in work[1][3]
    z = work[1][3]
    rhs = work[1][5]
    sol = work[1][6]
    LU = work[0][3]
    idx = work[2][0]
    ipiv = work[2][1]
    tried = 0
    for size in range(n + 1):
        # supports of this size in lexicographic order
        for i in range(size):
            idx[i] = i
        while True:
            tried += 1
            for i in range(n):
                z[i] = 0.0
            ok = True
            if size > 0:
                for i in range(size):
                    rhs[i] = -q[idx[i]]
                if not lu_solve(M, idx, size, rhs, LU, ipiv, sol):
                    ok = False
                else:
                    for i in range(size):
                        if not math.isfinite(sol[i]):
                            ok = False
                    if ok:
                        for i in range(size):
                            z[idx[i]] = sol[i]
            if ok:
                good = True
                gap = 0.0
                for i in range(n):
                    wi = dot_c(M, i, z, n, n) + q[i]
                    if not (z[i] >= -tola and wi >= -tola):
                        good = False
                    gap = max(gap, abs(min(z[i], wi)))
                if not gap <= tola:
                    good = False
                if good:
                    for i in range(n):
                        z[i] = max(z[i], 0.0)
                    return True, tried
            # next combination
            j = size - 1
            while j >= 0 and idx[j] == n - size + j:
                j -= 1
            if j < 0:
                break
            idx[j] += 1
            for i in range(j + 1, size):
                idx[i] = idx[i - 1] + 1
    for i in range(n):
        z[i] = 0.0
    return False, tried


@njit(cache=True, error_model="numpy")
def enum_lcp(M, q, n, tol, max_size, polish, work):
    """``Enumeration.solve`` (with ``finalize``) on LCP(M[:n,:n], q[:n]); z in ``work[1][3]``.

    The enumeration runs on the problem scaled to order one (``scale_lcp``)
    with the absolute tolerance ``tol``; ``polish`` is the option of that name
    (``refine_on_support`` on the solution found). Returns ``(status, supports tried)``.
    """
    z = work[1][3]
    if n == 0:
        return SOLVED, 0
    if n > max_size:
        for i in range(n):
            z[i] = 0.0
        return TOO_LARGE, 0
    sm, sq = lcp_scales(M, q, n)
    Ms = work[0][0]
    qs = work[1][8]
    _scale_into(M, q, n, sm, sq, Ms, qs)
    found, tried = _enum_core(Ms, qs, n, tol, work)
    if not found:
        return INFEASIBLE, tried
    if polish:
        _refine(Ms, qs, z, n, work)
    rescale(z, n, sq, sm, z)
    return _finalize_scaled(M, q, z, n, SOLVED, tol, work), tried


_lemke = njit(cache=True, error_model="numpy")(lemke_kernel)
_pgs_contact = njit(cache=True, error_model="numpy")(pgs_contact_kernel)


#: ``nsdyn.solvers.base._REFINE_ROUNDS``: support solves after the first, while each improves.
REFINE_ROUNDS = _REFINE_ROUNDS


@njit(cache=True, error_model="numpy")
def _natural(M, q, z, w, n):
    # w = M z + q; max |min(z, w)|, inf if z or w has a NaN or an infinity
    for i in range(n):
        w[i] = dot_c(M, i, z, n, n) + q[i]
    for i in range(n):
        if not (math.isfinite(z[i]) and math.isfinite(w[i])):
            return math.inf
    r = 0.0
    for i in range(n):
        r = max(r, abs(min(z[i], w[i])))
    return r


def _lstsq(block: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.lstsq(block, b, rcond=None)[0]`` (called from the compiled code in object mode)."""
    return np.ascontiguousarray(np.linalg.lstsq(block, b, rcond=None)[0], dtype=np.float64)


@njit(cache=True, error_model="numpy")
def _support_solve(M, q, z, w, n, cand, work):
    """``nsdyn.solvers.base._support_solve`` into ``cand``; False where it returns None."""
    rhs = work[1][5]
    sol = work[1][6]
    idx = work[2][0]
    ns = 0
    for i in range(n):
        cand[i] = 0.0
        if z[i] > w[i]:
            idx[ns] = i
            ns += 1
    if ns == 0:
        return True
    for i in range(ns):
        rhs[i] = -q[idx[i]]
    if not lu_solve(M, idx, ns, rhs, work[0][3], work[2][1], sol):
        # a singular block: the least-squares solution nearest to the candidate,
        # z_S + lstsq(B, -q_S - B z_S)
        block = np.empty((ns, ns))
        b = np.empty(ns)
        start = np.empty(ns)
        for i in range(ns):
            start[i] = z[idx[i]]
            for j in range(ns):
                block[i, j] = M[idx[i], idx[j]]
        for i in range(ns):
            b[i] = rhs[i] - dot_c(block, i, start, ns, ns)
        # numpy's own lstsq (its LAPACK build, not the one numba links): the same bits as the
        # Python path; a singular block is rare, so the cost of object mode does not matter
        with objmode(x="float64[:]"):
            x = _lstsq(block, b)
        for i in range(ns):
            sol[i] = start[i] + x[i]
    for i in range(ns):
        if not math.isfinite(sol[i]):
            return False
    for i in range(ns):
        cand[idx[i]] = max(sol[i], 0.0)
    return True


@njit(cache=True, error_model="numpy")
def _refine(M, q, z, n, work):
    """``nsdyn.solvers.base.refine_on_support`` in place on ``z``; True if the refined point replaced it.

    In the units of ``scale_lcp``: the support ``z' > w'`` is solved, and
    solved again while it changes and the residual strictly decreases (the
    first solve may keep the residual), at most ``1 + REFINE_ROUNDS`` times.
    """
    if n == 0:
        return False
    for i in range(n):
        if not math.isfinite(z[i]):
            return False
    Ms = work[0][5]
    qs = work[1][11]
    best = work[1][12]
    w = work[1][13]
    cand = work[1][7]
    wc = work[1][4]
    prev = work[2][5]
    sm, sq = lcp_scales(M, q, n)
    _scale_into(M, q, n, sm, sq, Ms, qs)
    rescale(z, n, sm, sq, best)
    best_r = _natural(Ms, qs, best, w, n)
    if best_r == 0.0:
        return False
    improved = False
    for rounds in range(1 + REFINE_ROUNDS):
        if rounds > 0:
            same = True
            for i in range(n):
                if (best[i] > w[i]) != (prev[i] != 0):
                    same = False
            if same:
                break  # the same support gives the same point
        for i in range(n):
            prev[i] = 1 if best[i] > w[i] else 0
        if not _support_solve(Ms, qs, best, w, n, cand, work):
            break
        r = _natural(Ms, qs, cand, wc, n)
        if not math.isfinite(r):
            break
        if not (r < best_r or (rounds == 0 and r <= best_r)):
            break
        for i in range(n):
            best[i] = cand[i]
            w[i] = wc[i]
        best_r = r
        improved = True
        if best_r == 0.0:
            break
    if improved:
        rescale(best, n, sq, sm, z)
    return improved


def refine_static(n: int, matrix: tuple, q: tuple, z: tuple) -> tuple:
    """``nsdyn.solvers.base.refine_on_support`` on an LCP of order one given as tuples.

    Called in object mode by the unrolled enumeration of a kernel, on the rare
    step whose polishing changes the support: ``matrix`` holds the ``n x n``
    scaled LCP matrix row by row, ``q`` and ``z`` the scaled vector and point.
    Returns the refined point (``z`` itself where nothing improves on it).
    """
    from nsdyn.solvers.base import refine_on_support

    M = np.array(matrix, dtype=np.float64).reshape(n, n)
    out = refine_on_support(M, np.array(q, dtype=np.float64), np.array(z, dtype=np.float64))
    return tuple(float(v) for v in out)


@njit(cache=True, error_model="numpy")
def lemke_lcp(M, q, n, tol, max_iter, pivot_tol, covering, polish, work):
    """``Lemke.solve`` (with ``finalize``); z in ``work[1][3]``. Returns ``(status, pivots)``.

    ``covering``: 1 for ``"row-scaled"``, 0 for ``"ones"``; ``max_iter`` < 0
    for the default cap ``max(4096, 50 n)``.
    """
    z = work[1][3]
    if n == 0:
        return SOLVED, 0
    if max_iter < 0:
        max_iter = max(4096, 50 * n)
    sm, sq = lcp_scales(M, q, n)
    A = work[0][0]
    qa = np.empty(n)
    _scale_into(M, q, n, sm, sq, A, qa)
    d = np.ones(n)
    if covering == 1:
        big = 0.0
        for i in range(n):
            di = 0.0
            for j in range(n):
                di = max(di, abs(A[i, j]))
            d[i] = di
        for i in range(n):
            if d[i] == 0.0:
                d[i] = 1.0
        for i in range(n):
            big = max(big, d[i])
        for i in range(n):
            d[i] = d[i] / big
    Mc = np.ascontiguousarray(A[:n, :n])
    zz = np.zeros(n)
    code, pivots = _lemke(Mc, qa.copy(), d, zz, max_iter, pivot_tol)
    for i in range(n):
        z[i] = zz[i]
    if code == 0:
        status = SOLVED
        if polish:
            _refine(A, qa, z, n, work)
    elif code == 1:
        # Lemke._solve: the last point of the ray, else z = 0, if it solves the LCP within tol
        status = RAY_TERMINATION
        if lcp_residual_scaled(A, qa, z, n, work) > tol:
            for i in range(n):
                z[i] = 0.0
        if lcp_residual_scaled(A, qa, z, n, work) <= tol:
            status = SOLVED
            if polish:
                _refine(A, qa, z, n, work)
    elif code == 2:
        status = MAX_ITERATIONS
    else:
        status = NUMERICAL_FAILURE
    rescale(z, n, sq, sm, z)
    return _finalize_scaled(M, q, z, n, status, tol, work), pivots


@njit(cache=True, error_model="numpy")
def contact_unknowns(m, nn, G, c, bil, mu, nof, bound, sign, v_ref, p_ref, imp, z):
    """``ContactLCP.unknowns``: LCP unknowns of impulses ``imp`` into ``z``; returns their number."""
    nt = m - nn
    k = 0
    for i in range(nn):
        if not bil[i]:
            z[k] = imp[i] / p_ref
            k += 1
    for t in range(nt):
        if nof[t] >= 0:
            beta = mu[t] * sign[t] * imp[nof[t]]
        else:
            beta = bound[t]
        z[k] = (beta + imp[nn + t]) / p_ref
        k += 1
    for t in range(nt):
        xi = (dot_c(G, nn + t, imp, m, m) + c[nn + t]) / v_ref
        z[k] = max(0.0, -xi)
        k += 1
    return k


@njit(cache=True, error_model="numpy")
def refine_contact(m, nn, G, c, bil, mu, nof, bound, sign, imp, work, out):
    """``nsdyn.solvers.base.refine_contact``: refined impulses of ``imp`` into ``out``."""
    for i in range(m):
        out[i] = imp[i]
    for i in range(m):
        if not math.isfinite(imp[i]):
            return
    status, nl, nf, v_ref, p_ref = to_lcp(m, nn, G, c, bil, mu, nof, bound, sign, work)
    if status != SOLVED:
        return
    z = work[1][3]
    contact_unknowns(m, nn, G, c, bil, mu, nof, bound, sign, v_ref, p_ref, imp, z)
    # mapped back even when z is kept: the eliminated bilateral impulses are recomputed from z
    _refine(work[0][1], work[1][1], z, nl, work)
    cand = np.empty(m)
    impulses(m, nn, mu, nof, bound, sign, nl, v_ref, p_ref, work, cand)
    tmp = work[1][6]
    rc = contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, cand, tmp)
    ri = contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, imp, tmp)
    if rc <= ri:
        for i in range(m):
            out[i] = cand[i]


@njit(cache=True, error_model="numpy")
def pgs_contact(m, nn, G, c, bil, mu, nof, bound, sign, tol, max_iter, omega, polish, work, imp):
    """``PGS.solve_contact`` (contact form, polished) into ``imp``; returns ``(status, sweeps)``.

    ``imp`` holds the warm start on entry (``impulse0``; ignored unless finite).
    """
    tmp = work[1][6]
    if m == 0:
        return SOLVED, 0
    v_ref, p_ref, g_ref = _scales(m, nn, G, c, bound)
    if v_ref == 0.0:
        for i in range(m):
            imp[i] = 0.0
        r = contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, imp, tmp)
        return (SOLVED if r <= tol else NOT_CONVERGED), 0
    nt = m - nn
    Gs = np.empty((m, m))
    cs = np.empty(m)
    f = p_ref / v_ref
    for i in range(m):
        cs[i] = c[i] / v_ref
        for j in range(m):
            Gs[i, j] = G[i, j] * f
    bs = np.empty(nt)
    for t in range(nt):
        bs[t] = bound[t] / p_ref
    order = np.empty(m, dtype=np.int64)
    k = 0
    for i in range(nn):
        order[k] = i
        k += 1
        for t in range(nt):
            if nof[t] == i:
                order[k] = nn + t
                k += 1
    for t in range(nt):
        if nof[t] < 0:
            order[k] = nn + t
            k += 1
    bil_c = bil[:nn].copy()
    mu_c = mu[:nt].copy()
    nof_c = nof[:nt].copy()
    sign_c = sign[:nt].copy()
    P = np.zeros(m)
    finite = True
    for i in range(m):
        if not math.isfinite(imp[i]):
            finite = False
    if finite:
        for i in range(m):
            P[i] = imp[i] / p_ref
    cand = np.empty(m)
    refined = np.empty(m)
    sweeps = 0
    code = 0
    while True:
        chunk = min(_PGS_CHUNK, max_iter - sweeps)
        code, done, index = _pgs_contact(
            Gs, cs, nn, bil_c, mu_c, nof_c, bs, sign_c, order, P, omega, tol, chunk
        )
        sweeps += done
        if code != 2 or sweeps >= max_iter:
            break
        if polish:
            for i in range(m):
                cand[i] = P[i] * p_ref
            if contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, cand, tmp) <= _PGS_POLISH_BELOW:
                refine_contact(m, nn, G, c, bil, mu, nof, bound, sign, cand, work, refined)
                r = contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, refined, tmp)
                if r <= tol:
                    for i in range(m):
                        imp[i] = refined[i]
                    return SOLVED, sweeps
    for i in range(m):
        imp[i] = P[i] * p_ref
    if code == 0:
        status = SOLVED
    elif code == 2:
        status = MAX_ITERATIONS
    else:
        status = NUMERICAL_FAILURE
    if status == SOLVED:
        r = contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, imp, tmp)
        if not math.isfinite(r):
            status = NUMERICAL_FAILURE
        elif r > tol:
            status = NOT_CONVERGED
    return status, sweeps


@njit(cache=True, error_model="numpy")
def _lcp_data(m, nn, G, c, bil, mu, nof, bound, sign, work):
    # check_lcp and ContactLCP.from_problem; returns (status, nl, v_ref, p_ref)
    for i in range(m):
        if not math.isfinite(c[i]):
            return BAD_DATA, 0, 1.0, 1.0
    status, nl, nf, v_ref, p_ref = to_lcp(m, nn, G, c, bil, mu, nof, bound, sign, work)
    if status != SOLVED:
        return status, 0, v_ref, p_ref
    Mm = work[0][1]
    q = work[1][1]
    for i in range(nl):
        if not math.isfinite(q[i]):
            return BAD_DATA, 0, v_ref, p_ref
        for j in range(nl):
            if not math.isfinite(Mm[i, j]):
                return BAD_DATA, 0, v_ref, p_ref
    return SOLVED, nl, v_ref, p_ref


@njit(cache=True, error_model="numpy")
def _finalize_contact(status, m, nn, G, c, bil, mu, nof, bound, sign, tol, work, imp):
    # finalize_contact: the contact residual of the impulses
    if status != SOLVED:
        return status
    r = contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, imp, work[1][6])
    if not math.isfinite(r):
        return NUMERICAL_FAILURE
    if r > tol:
        return NOT_CONVERGED
    return SOLVED


@njit(cache=True, error_model="numpy")
def solve_contact_enum(opt, m, nn, G, c, bil, mu, nof, bound, sign, work, imp):
    """``Enumeration.solve_contact``; ``opt = (tol, max_size, polish)``. Returns ``(status, iterations)``."""
    status, nl, v_ref, p_ref = _lcp_data(m, nn, G, c, bil, mu, nof, bound, sign, work)
    if status != SOLVED:
        return status, 0
    status, it = enum_lcp(work[0][1], work[1][1], nl, opt[0], int(opt[1]), opt[2] != 0.0, work)
    impulses(m, nn, mu, nof, bound, sign, nl, v_ref, p_ref, work, imp)
    status = _finalize_contact(status, m, nn, G, c, bil, mu, nof, bound, sign, opt[0], work, imp)
    return status, it


@njit(cache=True, error_model="numpy")
def solve_contact_lemke(opt, m, nn, G, c, bil, mu, nof, bound, sign, work, imp):
    """``Lemke.solve_contact``; ``opt = (tol, max_iter, pivot_tol, covering, polish)``."""
    status, nl, v_ref, p_ref = _lcp_data(m, nn, G, c, bil, mu, nof, bound, sign, work)
    if status != SOLVED:
        return status, 0
    status, it = lemke_lcp(
        work[0][1], work[1][1], nl, opt[0], int(opt[1]), opt[2], int(opt[3]), opt[4] != 0.0, work
    )
    impulses(m, nn, mu, nof, bound, sign, nl, v_ref, p_ref, work, imp)
    status = _finalize_contact(status, m, nn, G, c, bil, mu, nof, bound, sign, opt[0], work, imp)
    return status, it


@njit(cache=True, error_model="numpy")
def solve_contact_pgs(opt, m, nn, G, c, bil, mu, nof, bound, sign, work, imp):
    """``PGS.solve_contact``; ``opt = (tol, max_iter, relaxation, polish)``."""
    return pgs_contact(
        m, nn, G, c, bil, mu, nof, bound, sign, opt[0], int(opt[1]), opt[2], opt[3] != 0.0, work, imp
    )


#: The run-time entry point of each solver kind (used by the generated step solver).
SOLVE_CONTACT = {ENUM: "solve_contact_enum", LEMKE: "solve_contact_lemke", PGS: "solve_contact_pgs"}

#: Source of the step solver (MoreauMidpoint._solve) that the code generator
#: writes into a kernel module, with FIRST and SECOND the solvers' entry points.
SOLVE_STEP_TEMPLATE = """
@njit(cache=True, nogil=True, error_model="numpy")
def solve_step(opt, opt2, m, nn, G, c, bil, mu, nof, bound, sign, work, imp, stats):
    # MoreauMidpoint._solve: first solver, sign retry, fallback; counters in stats
    # ([steps, ...]); imp holds the warm start on entry and the impulses on return
    # ([steps, contact_solves, iterations, failures, fallbacks, max_residual]).
    # Returns (status, flipped); flipped: negate the expected signs of the active
    # frictional contacts.
    stats[1] += 1.0
    nt = m - nn
    bil_friction = False
    for t in range(nt):
        if nof[t] >= 0 and bil[nof[t]]:
            bil_friction = True
    sign2 = work[1][10]
    imp2 = work[1][9]
    warm = imp.copy()  # the warm start (the last step's impulses), the same for every attempt
    last = 0
    flipped = False
    for attempt in range(NATTEMPTS):
        for i in range(m):
            imp[i] = warm[i]
            imp2[i] = warm[i]
        if attempt == 0:
            status, it = FIRST(opt, m, nn, G, c, bil, mu, nof, bound, sign, work, imp)
        else:
            status, it = SECOND(opt2, m, nn, G, c, bil, mu, nof, bound, sign, work, imp)
        stats[2] += it
        if status != 0 and bil_friction and status != 7 and status != 8:
            for t in range(nt):
                sign2[t] = -sign[t]
            if attempt == 0:
                status2, it2 = FIRST(opt, m, nn, G, c, bil, mu, nof, bound, sign2, work, imp2)
            else:
                status2, it2 = SECOND(opt2, m, nn, G, c, bil, mu, nof, bound, sign2, work, imp2)
            stats[2] += it2
            if status2 == 0:
                flipped = True
                for t in range(nt):
                    sign[t] = sign2[t]
                for i in range(m):
                    imp[i] = imp2[i]
                stats[3] += 1.0
                status = 0
        if status == 7 or status == 8:
            return status, flipped
        if status == 0:
            if attempt == 1:
                stats[4] += 1.0
            r = contact_residual(m, nn, G, c, bil, mu, nof, bound, sign, imp, work[1][6])
            stats[5] = max(stats[5], r)
            return 0, flipped
        stats[3] += 1.0
        last = status
    return last, flipped
"""
