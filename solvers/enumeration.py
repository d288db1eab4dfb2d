"""Exact solution by enumeration of supports (``enum``).

For each support ``S`` (the set of indices where ``z > 0``), solve
:math:`M_{SS} z_S = -q_S`, set :math:`z_{\\bar S} = 0`, and accept the first
``z`` with :math:`z \\ge 0`, :math:`w = M z + q \\ge 0` and
:math:`\\min(z, w) = 0` (within ``tol``, on the problem scaled to order one).
Supports are tried in order of size, smallest first, starting with the
warm-start support if one is given. It costs up to
:math:`2^n` small linear solves, so it is meant for the tiny problems of
contact scenes (and as an oracle in tests); ``max_size`` caps ``n``.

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

from .base import LCPSolver, Status
from .kernels import INFEASIBLE, SOLVED, TOO_LARGE, Kind, block_solve, jit, refine_scaled

__all__ = ["Enumeration", "enum_scaled"]


@jit
def _accept(M, q, idx, size, tol, z):
    """Try the support ``idx[:size]``: True (and ``z``, clipped) if it solves LCP(M, q) within ``tol``."""
    n = q.shape[0]
    z[:] = 0.0
    if size > 0:
        rhs = np.empty(size)
        for a in range(size):
            rhs[a] = -q[idx[a]]
        ok, x = block_solve(M, idx, size, rhs)
        if not ok:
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
    return True


@jit
def enum_scaled(opt, M, q, z0, z):
    """Enumeration on LCP(M, q) of order one: ``(code, supports tried, 0)``; the answer in ``z``.

    ``opt = (tol, max_size, polish)`` (:meth:`Enumeration.kernel`); ``z0`` a
    warm start (length 0 for none) whose support is tried first.
    """
    tol = opt[0]
    max_size = int(opt[1])
    polish = opt[2] != 0.0
    n = q.shape[0]
    z[:] = 0.0
    if n > max_size:
        return TOO_LARGE, 0, 0
    idx = np.empty(n, dtype=np.int64)
    tried = 0
    found = False
    if z0.shape[0] == n and n > 0:
        finite = True
        for i in range(n):
            finite = finite and math.isfinite(z0[i])
        if finite:
            size = 0
            for i in range(n):
                if z0[i] > 0.0:
                    idx[size] = i
                    size += 1
            tried += 1
            found = _accept(M, q, idx, size, tol, z)
    size = 0
    while not found and size <= n:
        # the supports of this size in lexicographic order
        for i in range(size):
            idx[i] = i
        while True:
            tried += 1
            if _accept(M, q, idx, size, tol, z):
                found = True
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
        return INFEASIBLE, tried, 0
    if polish:
        refine_scaled(M, q, z)
    return SOLVED, tried, 0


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

    def kernel(self):
        """The compiled form: :func:`enum_scaled` with ``(tol, max_size, polish)``."""
        o = self.options
        return Kind.ENUM, np.array([o.tol, o.max_size, 1.0 if o.polish else 0.0])

    def _message(self, status, iterations, aux, data):
        if status is Status.TOO_LARGE:
            n = data.shape[0] if isinstance(data, np.ndarray) else data.to_lcp().q.size
            return f"n = {n} > max_size = {self.options.max_size}"
        if status is Status.INFEASIBLE:
            return "no support gives a solution"
        return ""
