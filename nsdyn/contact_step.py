"""One step's contact solve, compiled once for both paths.

:func:`solve_lcp` is ``LCPSolver.solve`` for the solvers with a compiled form
(scaling to order one, the solver's kernel, the way back, the check);
:func:`solve_contact` is their ``solve_contact`` (standard form, solve,
impulses, the check against the contact laws; ``pgs`` works in contact form);
:func:`solve_step` is :meth:`MoreauMidpoint._solve
<nsdyn.stepping.MoreauMidpoint>`: the solver, the retry with other sign
guesses for bilateral frictional contacts (:func:`sign_candidate`), the
fallback solver, and the statistics. The Python stepper and the generated
kernels call these same functions; a solver is chosen by its
:class:`~nsdyn.solvers.kernels.Kind` and its option vector
(``LCPSolver.kernel``).

:func:`sticking` is the stick test of static friction after a step's solve
(which contacts use their static coefficient in the next step), for both
paths too.

The statistics vector ``stats`` has the slots :class:`Slot`.
"""

from __future__ import annotations

import enum

import numpy as np

from nsdyn.contact_problem import ContactSolution  # noqa: F401 - read by LCPSolver (one import)
from nsdyn.solvers.auto import auto_scaled
from nsdyn.solvers.enumeration import enum_by_size, enum_scaled
from nsdyn.solvers.kernels import (
    BAD_DATA,
    SINGULAR_BILATERAL,
    SOLVED,
    Kind,
    copy_into,
    finalize_contact,
    finalize_lcp,
    finalize_scaled,
    friction_bound,
    impulses,
    jit,
    lcp_unknowns,
    rescale,
    scale_lcp,
    to_lcp,
    usable_start,
)
from nsdyn.solvers.lemke import lemke_scaled
from nsdyn.solvers.newton_kernel import newton_scaled
from nsdyn.solvers.pgs import pgs_contact, pgs_scaled

__all__ = [
    "Slot",
    "solve_lcp",
    "solve_lcp_checked",
    "solve_lcp_batch",
    "solve_contact",
    "solve_step",
    "sign_candidate",
    "n_sign_candidates",
    "sticking",
    "sticks",
    "STICK_MARGIN",
]

ENUM = int(Kind.ENUM)
LEMKE = int(Kind.LEMKE)
PGS = int(Kind.PGS)
AUTO = int(Kind.AUTO)
NEWTON = int(Kind.NEWTON)
#: ``enum`` in the contact step: by support size, as the kernels' unrolled enumeration
ENUM_BY_SIZE = -2

#: ``aux`` of a ``BAD_DATA`` answer of :func:`solve_lcp_checked`: which array is not finite.
BAD_M = 1
BAD_Q = 2

#: Most bilateral frictional contacts whose sign combinations are all tried.
MAX_SIGN_COMBINATIONS = 4

#: A tangential impulse below ``(1 - STICK_MARGIN)`` times its bound counts as sticking.
STICK_MARGIN = 1e-9


class Slot(enum.IntEnum):
    """Slots of the statistics vector (the fields of :class:`~nsdyn.results.Stats`)."""

    STEPS = 0
    CONTACT_SOLVES = 1
    ITERATIONS = 2
    FAILURES = 3
    FALLBACKS = 4
    MAX_RESIDUAL = 5


_SOLVES = int(Slot.CONTACT_SOLVES)
_ITER = int(Slot.ITERATIONS)
_FAIL = int(Slot.FAILURES)
_FALLBACKS = int(Slot.FALLBACKS)
_MAXRES = int(Slot.MAX_RESIDUAL)


@jit
def _solve_scaled(kind, opt, Ms, qs, z0s, zs):
    if kind == ENUM:
        return enum_scaled(opt, Ms, qs, z0s, zs)
    if kind == ENUM_BY_SIZE:
        return enum_by_size(opt, Ms, qs, z0s, zs)
    if kind == LEMKE:
        return lemke_scaled(opt, Ms, qs, z0s, zs)
    if kind == AUTO:
        return auto_scaled(opt, Ms, qs, z0s, zs)
    if kind == NEWTON:
        return newton_scaled(opt, Ms, qs, z0s, zs)
    return pgs_scaled(opt, Ms, qs, z0s, zs)


@jit
def solve_lcp(kind, opt, M, q, z0, z):
    """LCP(M, q) by the solver ``kind``: ``(code, iterations, aux, residual, w, flag)``, ``z`` the answer.

    The problem is scaled to order one by powers of two, solved, mapped back
    and checked (:func:`~nsdyn.solvers.kernels.finalize_lcp`, whose ``flag``
    says why a claimed answer was refused); ``z0`` is a warm start (length 0
    for none); ``aux`` is the solver's own report (see its ``_message``).
    """
    n = q.shape[0]
    if n == 0:
        code, residual, w, flag = finalize_lcp(M, q, z, SOLVED, opt[0])
        return code, 0, 0, residual, w, flag
    Ms, qs, sm, sq = scale_lcp(M, q)
    z0s = np.empty(0)
    if z0.shape[0] == n:
        z0s = rescale(z0, sm, sq, np.empty(n))
    zs = np.zeros(n)
    code, it, aux = _solve_scaled(kind, opt, Ms, qs, z0s, zs)
    rescale(zs, sq, sm, z)
    code, residual, w, flag = finalize_scaled(M, q, Ms, qs, sm, sq, z, code, opt[0])
    return code, it, aux, residual, w, flag


@jit
def _bad_data(M, q):
    """:data:`BAD_M` or :data:`BAD_Q` for the first of ``M``, ``q`` holding a NaN or an infinity; 0."""
    n = q.shape[0]
    for i in range(n):
        for j in range(n):
            if not np.isfinite(M[i, j]):
                return BAD_M
    for i in range(n):
        if not np.isfinite(q[i]):
            return BAD_Q
    return 0


@jit
def solve_lcp_checked(kind, opt, M, q, z0):
    """:func:`solve_lcp` behind the finiteness check of the data: ``(code, iterations, aux, residual,
    z, w, flag)``.

    ``LCPSolver.solve``'s compiled call: ``code`` is ``BAD_DATA`` and ``aux``
    :data:`BAD_M` or :data:`BAD_Q` when ``M`` or ``q`` holds a NaN or an infinity.
    """
    n = q.shape[0]
    z = np.zeros(n)
    bad = _bad_data(M, q)
    if bad != 0:
        return BAD_DATA, 0, bad, np.inf, z, np.zeros(n), 0
    code, it, aux, residual, w, flag = solve_lcp(kind, opt, M, q, z0, z)
    return code, it, aux, residual, z, w, flag


@jit
def solve_lcp_batch(kind, opt, M, q, z0, Z, W, codes, its, auxs, res, flags):
    """:func:`solve_lcp` on each of ``k`` LCPs of one size: the index of the first problem whose data
    are not finite (its ``auxs`` entry :data:`BAD_M` or :data:`BAD_Q`), or -1.

    ``M`` has shape (k, n, n), ``q`` (k, n); ``z0`` has shape (k, n) (warm
    starts) or (0, n) (none). The answers go into ``Z``, ``W`` (shape (k, n)),
    ``codes``, ``its``, ``auxs``, ``res`` and ``flags`` (shape (k,)). Every
    datum is checked before any problem is solved.
    """
    k = q.shape[0]
    for b in range(k):
        bad = _bad_data(M[b], q[b])
        if bad != 0:
            auxs[b] = bad
            return b
    none = np.empty(0)
    for b in range(k):
        start = z0[b] if z0.shape[0] == k else none
        code, it, aux, r, w, flag = solve_lcp(kind, opt, M[b], q[b], start, Z[b])
        copy_into(W[b], w)
        codes[b] = code
        its[b] = it
        auxs[b] = aux
        res[b] = r
        flags[b] = flag
    return -1


@jit
def solve_contact(kind, opt, G, c, nn, bil, mu, nof, bound, sign, warm, imp):
    """One contact problem by the solver ``kind``: ``(code, iterations, aux, residual)``, impulses
    [N s] in ``imp``.

    ``pgs`` works in contact form from the warm start ``warm`` [N s]; ``auto``
    tries the support of ``warm`` (mapped to the LCP unknowns,
    :func:`~nsdyn.solvers.kernels.lcp_unknowns`) first, and the Newton methods
    start from it; ``enum`` enumerates by
    support size (:func:`~nsdyn.solvers.enumeration.enum_by_size`, the order of
    the kernels' unrolled enumeration); the others solve the standard form
    (:func:`~nsdyn.solvers.kernels.to_lcp`) and map the answer back. Every answer is checked
    against the contact laws
    (:func:`~nsdyn.solvers.kernels.finalize_contact`). ``code`` is
    ``BAD_DATA`` for a NaN or an infinity in the data and ``SINGULAR_BILATERAL``
    for a singular bilateral block.
    """
    m = c.shape[0]
    for i in range(m):
        if not np.isfinite(c[i]):
            return BAD_DATA, 0, 0, np.inf
    if kind == PGS:
        return pgs_contact(opt, G, c, nn, bil, mu, nof, bound, sign, warm, imp)
    code, M, q, X, x0, v_ref, p_ref = to_lcp(G, c, nn, bil, mu, nof, bound, sign)
    if code != SOLVED:
        return code, 0, 0, np.inf
    n = q.shape[0]
    for i in range(n):
        if not np.isfinite(q[i]):
            return BAD_DATA, 0, 0, np.inf
        for j in range(n):
            if not np.isfinite(M[i, j]):
                return BAD_DATA, 0, 0, np.inf
    # the warm start's support is auto's first guess (the last step's active set), and the
    # Newton methods' starting point (as LCPSolver.solve_contact maps it); enum keeps
    # the order by size of the kernels' unrolled enumeration, so that the two paths of a scene
    # try the same supports (and count the same iterations)
    z0 = np.empty(0)
    if kind == ENUM:
        kind = ENUM_BY_SIZE
    if (kind == AUTO or kind == NEWTON) and usable_start(warm, m):
        z0 = lcp_unknowns(G, c, nn, bil, mu, nof, bound, sign, v_ref, p_ref, warm)
    z = np.zeros(n)
    code, it, aux, _, _, _ = solve_lcp(kind, opt, M, q, z0, z)
    impulses(nn, mu, nof, bound, sign, X, x0, p_ref, z, imp)
    code, r = finalize_contact(code, G, c, nn, bil, mu, nof, bound, sign, imp, opt[0])
    return code, it, aux, r


@jit
def _sign_dependent(bil, nof, t):
    """Whether tangent row ``t``'s bound is ``mu s Lambda_N`` on a bilateral normal row."""
    return nof[t] >= 0 and bil[nof[t]]


@jit
def _sign_rows(nn, bil, nof):
    """The tangent rows whose bound is ``mu s Lambda_N`` on a bilateral normal row."""
    nt = nof.shape[0]
    rows = np.empty(nt, dtype=np.int64)
    k = 0
    for t in range(nt):
        if _sign_dependent(bil, nof, t):
            rows[k] = t
            k += 1
    return rows[:k]


@jit
def n_sign_candidates(nn, bil, nof):
    """How many sign guesses :func:`sign_candidate` has for a problem (1: the problem as it is)."""
    k = 0  # counted, not listed: every step asks
    for t in range(nof.shape[0]):
        k += _sign_dependent(bil, nof, t)
    if k == 0:
        return 1
    if 1 < k <= MAX_SIGN_COMBINATIONS:
        return 2 + (2**k - 2)
    return 2


@jit
def sign_candidate(index, nn, bil, nof, sign, out):
    """The ``index``-th guess of the expected signs into ``out``.

    The friction bound of a bilateral contact is ``mu |Lambda_N|``, which the
    standard form writes as ``mu s Lambda_N`` with the expected sign ``s``; a
    wrong guess makes the problem unsolvable. Guess 0 is ``sign`` itself (the
    last step's), guess 1 flips every sign-dependent row, and (for 2 to
    :data:`MAX_SIGN_COMBINATIONS` such rows) the guesses after it flip every
    other combination of them. Rows of given bounds keep their sign.
    """
    copy_into(out, sign)
    if index == 0:
        return out
    rows = _sign_rows(nn, bil, nof)
    combo = 2**rows.shape[0] - 1 if index == 1 else index - 1
    for bit in range(rows.shape[0]):
        if combo >> bit & 1:
            out[rows[bit]] = -out[rows[bit]]
    return out


@jit
def solve_step(kind, opt, kind2, opt2, G, c, nn, bil, mu, nof, bound, sign, warm, imp, stats):
    """The stepper's contact solve: ``(code, last code, last iterations, last residual)``.

    The first solver ``(kind, opt)`` with each sign guess in turn, then the
    fallback ``(kind2, opt2)`` (``kind2`` < 0 for none) likewise, until one is
    solved; ``sign`` is updated to the guess that solved, ``imp`` holds the
    impulses [N s], ``warm`` the warm start of every attempt (the last step's
    impulses), ``stats`` (slots :class:`Slot`) counts solves, iterations,
    failures, fallbacks and the largest residual. ``code`` is ``SOLVED``, the
    last attempt's code, or ``BAD_DATA`` / ``SINGULAR_BILATERAL`` at once.
    """
    stats[_SOLVES] += 1.0
    count = n_sign_candidates(nn, bil, nof)
    trial = np.empty(sign.shape[0])
    last = SOLVED
    last_it = 0
    last_r = np.inf
    for attempt in range(2):
        if attempt == 1 and kind2 < 0:
            break
        k = kind if attempt == 0 else kind2
        o = opt if attempt == 0 else opt2
        for index in range(count):
            sign_candidate(index, nn, bil, nof, sign, trial)
            code, it, aux, r = solve_contact(k, o, G, c, nn, bil, mu, nof, bound, trial, warm, imp)
            stats[_ITER] += it
            if code == BAD_DATA or code == SINGULAR_BILATERAL:
                return code, code, it, r
            if code == SOLVED:
                copy_into(sign, trial)
                if attempt == 1:
                    stats[_FALLBACKS] += 1.0
                stats[_MAXRES] = max(stats[_MAXRES], r)
                return SOLVED, SOLVED, it, r
            stats[_FAIL] += 1.0
            last, last_it, last_r = code, it, r
    return last, last, last_it, last_r


@jit
def sticking(nn, mu, nof, bound, sign, imp, beta, stuck):
    """Which tangent rows of a solved step problem stick: ``stuck`` (bool, shape (nt,)), returned.

    A row sticks when its tangential impulse is strictly inside its bound,
    :math:`|\\Lambda_T| < (1 - \\text{STICK_MARGIN})\\,|\\beta|` (slip sits on
    the bound), with :math:`\\beta` the bound of
    :func:`~nsdyn.solvers.kernels.friction_bound` [N s] (``mu s Lambda_N``,
    or the given ``bound``) at the impulses ``imp`` [N s] and the expected
    signs ``sign`` that solved the problem; ``beta`` (shape (nt,)) is scratch.
    A contact with static friction uses its static coefficient in the step
    after one in which it stuck (:class:`~nsdyn.stepping.MoreauMidpoint`, the
    compiled kernels).
    """
    friction_bound(nn, mu, nof, bound, sign, imp, beta)
    for t in range(mu.shape[0]):
        stuck[t] = sticks(imp[nn + t], beta[t])
    return stuck


@jit
def sticks(tangent, beta):
    """The stick test of one tangent row: its impulse ``tangent`` strictly inside its bound ``beta``
    [N s] (:func:`~nsdyn.solvers.kernels.row_bound`), by the relative margin :data:`STICK_MARGIN`."""
    return abs(tangent) < (1.0 - STICK_MARGIN) * abs(beta)
