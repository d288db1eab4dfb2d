"""Exact solution by enumeration of supports (``enum``).

For each support ``S`` (the set of indices where ``z > 0``), solve
:math:`M_{SS} z_S = -q_S`, set :math:`z_{\\bar S} = 0`, and accept the first
``z`` with :math:`z \\ge 0`, :math:`w = M z + q \\ge 0` and
:math:`\\min(z, w) = 0` (within ``tol``, on the problem scaled to order one).
Supports are tried in an order that finds the common solutions early
(``z = 0`` where ``q >= 0``, the warm start's support, the support of the
unconstrained solution :math:`-M^{-1} q`, the full support, the empty one),
then every support by
increasing size, each at most once (:func:`enum_scaled`). The worst case, an
infeasible problem or a solution on none of the guessed supports, costs
:math:`2^n` small linear solves, so it is meant for the small problems of
contact scenes (and as an oracle in tests); ``max_size`` caps ``n``, and the
``auto`` solver switches to Lemke's method beyond a few unknowns. In the
time-stepper (``solve_contact``) ``enum`` enumerates by size only
(:func:`enum_by_size`), the order of the kernels' unrolled enumeration, so
that a scene's two paths try the same supports; ``auto`` uses the guesses and
the last step's impulses there.

When no support gives a solution the problem has none (up to the tolerance
and to singular principal blocks, which are skipped): the status is
``INFEASIBLE``.

The search is :func:`enum_scaled`, a compiled function that the Python solver
and the generated stepping kernels call alike.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from .base import LCPSolver, Status, alternatives
from .kernels import (
    INFEASIBLE,
    SOLVED,
    TOO_LARGE,
    Kind,
    block_solve_into,
    jit,
    refine_scaled,
    row_residual_at,
)

__all__ = ["Enumeration", "enum_scaled", "enum_by_size", "enum_search", "enum_search_into"]


@jit
def _accept(M, q, idx, size, tol, z, work, piv, x, rows):
    """Try the support ``idx[:size]``: True (and ``z``, clipped) if it solves LCP(M, q) within ``tol``.

    ``work`` (``n**2`` floats), ``piv`` and ``x`` (``n`` each) are the search's arrays for
    the block solve (:func:`~nsdyn.solvers.kernels.block_solve_into`). With ``rows``, each row
    must also hold in its own units (:func:`~nsdyn.solvers.kernels.row_residual_at`), as
    ``finalize`` checks an LCP's answer: a row of entries 1e-126 beside others of order one
    would otherwise take a candidate that finalize refuses, ending the search on it.
    """
    n = q.shape[0]
    z[:] = 0.0
    if size > 0:
        for a in range(size):
            x[a] = -q[idx[a]]
        if not block_solve_into(M, idx, size, x, work, piv, x):
            return False
        for a in range(size):
            if not math.isfinite(x[a]):
                return False
            z[idx[a]] = x[a]
    # complementarity too: on a nearly singular block, w_S = M_S z + q_S is not 0 but the
    # round-off of a huge z, and finalize would refuse what was accepted here
    gap = 0.0
    for i in range(n):
        w = q[i]
        for j in range(n):
            w += M[i, j] * z[j]
        if not (z[i] >= -tol and w >= -tol):
            return False
        gap = max(gap, abs(min(z[i], w)))
    if not gap <= tol:
        return False
    for i in range(n):
        z[i] = max(z[i], 0.0)
    return not rows or row_residual_at(M, q, z, z, 1.0, 1.0) <= tol


@jit
def _support_of(x, idx):
    """The indices where ``x > 0`` into ``idx``; their count (-1 if ``x`` is not finite)."""
    size = 0
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return -1
        if x[i] > 0.0:
            idx[size] = i
            size += 1
    return size


@jit
def _warm_support(M, q, z0, idx):
    """The support ``{i : z0_i > w0_i}``, ``w0 = M z0 + q``, into ``idx``; its size (-1 if not finite).

    The natural map's choice (as :func:`~nsdyn.solvers.kernels.support_solve`): a round-off
    positive entry beside a clearly positive ``w0_i`` (a sticking contact's slip) stays out.
    """
    n = q.shape[0]
    size = 0
    for i in range(n):
        if not math.isfinite(z0[i]):
            return -1
    for i in range(n):
        w = q[i]
        for j in range(n):
            w += M[i, j] * z0[j]
        if z0[i] > w:
            idx[size] = i
            size += 1
    return size


@jit
def _seen(tried, count, idx, size, mark):
    """True if the support ``idx[:size]`` is one of the first ``count`` rows of ``tried``."""
    n = mark.shape[0]
    mark[:] = False
    for a in range(size):
        mark[idx[a]] = True
    for k in range(count):
        same = True
        for i in range(n):
            if tried[k, i] != mark[i]:
                same = False
                break
        if same:
            return True
    return False


@jit
def _remember(tried, count, idx, size):
    tried[count, :] = False
    for a in range(size):
        tried[count, idx[a]] = True
    return count + 1


@jit
def enum_scaled(opt, M, q, z0, z):
    """Enumeration on LCP(M, q) of order one: ``(code, supports tried, 0)``; the answer in ``z``.

    The guessed supports first, then the exhaustive order (:func:`enum_search`).
    """
    return enum_search(opt, M, q, z0, z, True)


@jit
def enum_by_size(opt, M, q, z0, z):
    """Enumeration by increasing support size only (:func:`enum_search` without the guesses):
    the order of the kernels' unrolled enumeration (:mod:`nsdyn.compiled.codegen`), which the
    time-stepper's ``enum`` keeps so that both paths try the same supports."""
    return enum_search(opt, M, q, z0, z, False)


#: Largest solution (of the problem scaled to order one) that a guessed support may give: beyond,
#: the guess comes from a nearly singular block and the exhaustive order decides.
_GUESS_LIMIT = 1e8


@jit
def enum_search(opt, M, q, z0, z, guesses):
    r"""Enumeration on LCP(M, q) of order one: ``(code, supports tried, 0)``; the answer in ``z``.

    ``opt = (tol, max_size, polish)`` (:meth:`Enumeration.kernel`); ``z0`` a
    warm start (length 0 for none). The supports are tried in this order,
    each at most once:

    0. where ``q >= -tol``, the empty support: ``z = 0`` is then the answer
       (of a problem with several, the one without impulses);
    1. the support of ``z0`` (when given, finite and of length ``n``):
       :math:`\{i : z_{0,i} > (M z_0 + q)_i\}`;
    2. the support of the unconstrained solution :math:`-M^{-1} q` (when
       ``M`` is nonsingular), which is the answer whenever the active set is
       what the free motion suggests;
    3. the full support and the empty one;
    4. every support by increasing size, lexicographically within a size,
       skipping those tried already.

    A guess whose solution exceeds ``1e8`` (in these units: it solves only
    through a nearly singular block, to the rounding of its own terms) is not
    taken; the exhaustive order tries its support again in its turn.

    Without ``guesses``, only step 4, from the empty support to the full one.

    With ``guesses`` (the LCP solver, :func:`enum_scaled`, whose answer
    ``finalize`` checks row by row) a support is taken only where every row
    also holds in its own units; by size (the time-stepper, whose answers
    ``finalize_contact`` checks in contact units, and the kernels' unrolled
    enumeration) at the problem's scale.

    At most :math:`2^n` supports (each a solve of order at most ``n``), which
    is the cost of an infeasible problem.
    """
    n = q.shape[0]
    return enum_search_into(
        opt, M, q, z0, z, guesses,
        np.empty(2 * n, dtype=np.int64), np.empty(n * n + n), np.empty(5 * n, dtype=np.bool_),
    )  # fmt: skip


@jit
def enum_search_into(opt, M, q, z0, z, guesses, iw, fw, bw):
    """:func:`enum_search` in the caller's arrays, which it allocates nothing beside.

    ``iw`` (int64, at least ``2 n``: a support and the pivots of its solve), ``fw``
    (float, at least ``n**2 + n``: the block's factors and the solution on it) and ``bw``
    (bool, at least ``5 n``: the guesses tried and a mask). A kernel that solves the same
    active set every step makes them once and calls this function.
    """
    tol = opt[0]
    max_size = int(opt[1])
    polish = opt[2] != 0.0
    n = q.shape[0]
    z[:] = 0.0
    if n > max_size:
        return TOO_LARGE, 0, 0
    idx = iw[:n]
    piv = iw[n : 2 * n]
    work = fw[: n * n + n]
    x = work[n * n :]
    tried = bw[: 4 * n].reshape((4, n))  # rows read only once written (count)
    mark = bw[4 * n : 5 * n]
    count = 0
    found = False
    support = 0  # the size of the accepted support (idx[:support])
    # the guesses, before the exhaustive order
    qmin = 0.0
    for i in range(n):
        qmin = min(qmin, q[i])
    for guess in range(-1, 4) if guesses else range(0):
        size = -1
        if guess == -1:
            # q >= 0: z = 0 is the answer (of a problem with several, the one without impulses),
            # tried first: exact, no rounding of another answer mapped back can spoil it
            if qmin >= -tol:
                size = 0
        elif guess == 0:
            if z0.shape[0] == n and n > 0:
                size = _warm_support(M, q, z0, idx)
        elif guess == 1:
            if n > 0:
                for i in range(n):
                    idx[i] = i
                    x[i] = -q[i]
                if block_solve_into(M, idx, n, x, work, piv, x):
                    size = _support_of(x, idx)
        elif guess == 2:
            for i in range(n):
                idx[i] = i
            size = n
        else:
            size = 0
        if size < 0 or _seen(tried, count, idx, size, mark):
            continue
        count = _remember(tried, count, idx, size)
        if _accept(M, q, idx, size, tol, z, work, piv, x, guesses):
            big = 0.0
            for i in range(n):
                big = max(big, abs(z[i]))
            if big <= _GUESS_LIMIT:
                found = True
                support = size
                break
            # a guess that solves only through a nearly singular block (a solution of 1e16 on
            # data of order one, right to the rounding of its own terms): the exhaustive order
            # tries it again in its turn, after the smaller supports, as the search did before
            count -= 1
            z[:] = 0.0
    tries = count
    size = 1 if guesses else 0
    while not found and size <= n:
        # the supports of this size in lexicographic order (with the guesses, size 0 was tried
        # above, and size n too unless its solution was beyond _GUESS_LIMIT: then it is tried
        # again here, in its turn)
        for i in range(size):
            idx[i] = i
        while True:
            if not _seen(tried, count, idx, size, mark):
                tries += 1
                if _accept(M, q, idx, size, tol, z, work, piv, x, guesses):
                    found = True
                    support = size
                    break
            j = size - 1
            while j >= 0 and idx[j] == n - size + j:
                j -= 1
            if j < 0:
                break
            idx[j] += 1
            for i in range(j + 1, size):
                idx[i] = idx[i - 1] + 1
        size += 1
    if not found:
        z[:] = 0.0
        return INFEASIBLE, tries, 0
    if polish and not _support_kept(M, q, z, idx, support, mark):
        refine_scaled(M, q, z)
    return SOLVED, tries, 0


@jit
def _support_kept(M, q, z, idx, size, mark):
    """Whether the polish would keep ``z``, the answer on the support ``idx[:size]``: True when
    the support of its natural map, ``{i : z_i > w_i}`` (``w = M z + q``), is that one.

    :func:`~nsdyn.solvers.kernels.refine_scaled` solves on that support first, the same
    block solve on the same indices in the same order (the same bits, clipped at zero as
    :func:`_accept` clips), and keeps the point; only a support that differs (a row at zero
    on both sides, rare) can move it. A point whose residual ``max |min(z, w)|`` is zero
    is kept too, as :func:`~nsdyn.solvers.kernels.refine_scaled` keeps it.
    """
    n = q.shape[0]
    mark[:] = False
    for a in range(size):
        mark[idx[a]] = True
    same = True
    residual = 0.0
    for i in range(n):
        w = q[i]
        for j in range(n):
            w += M[i, j] * z[j]
        if (z[i] > w) != mark[i]:
            same = False
        residual = max(residual, abs(min(z[i], w)))
    # refine_scaled keeps a point of residual zero as it is (nothing to improve)
    return same or residual == 0.0


class Enumeration(LCPSolver):
    """Enumeration of supports: exact, exponential in ``n``."""

    name = "enum"
    requires = "numpy"
    # every solvable LCP with a solution on a nonsingular principal block, n <= max_size
    exact_for = frozenset({"any"})

    @dataclasses.dataclass(frozen=True)
    class Options:
        """Options of ``enum``.

        Attributes
        ----------
        tol : float
            Accepted sign tolerance on ``z`` and ``w``, on the problem scaled
            to order one (:func:`~nsdyn.solvers.base.scale_lcp`).
        max_size : int
            Largest ``n`` accepted (``2^n`` supports).
        polish : bool
            Re-solve on the support the accepted point suggests
            (:func:`~nsdyn.solvers.base.refine_on_support`) and keep it if its
            residual is smaller. The first support within ``tol`` can leave a
            row at ``-tol`` that a larger support solves exactly (a contact
            with ``xi_N = -1e-12 m/s`` and no impulse), which matters when the
            answer is checked in other units (the contact residual).
        """

        tol: float = 1e-10
        max_size: int = 16
        polish: bool = True

    def _validate_options(self) -> None:
        super()._validate_options()
        size = self.options.max_size
        if not size >= 0:
            from nsdyn.errors import ParameterError

            raise ParameterError(f"option `max_size` of solver 'enum' must be >= 0, got {size}")

    def kernel(self):
        """The compiled form: :func:`enum_scaled` with ``(tol, max_size, polish)``."""
        o = self.options
        return Kind.ENUM, np.array([o.tol, o.max_size, 1.0 if o.polish else 0.0])

    def _message(self, status, iterations, aux, data):
        if status is Status.TOO_LARGE:
            n = data.shape[0] if isinstance(data, np.ndarray) else data.to_lcp().q.size
            return (
                f"n = {n} > max_size = {self.options.max_size} (enumeration costs up to 2^n "
                f"support solves); {alternatives(self.name)}"
            )
        if status is Status.INFEASIBLE:
            return "no support gives a solution"
        return ""
