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
"""

from __future__ import annotations

import dataclasses
import itertools

import numpy as np

from .base import LCPSolver, Status, refine_on_support

__all__ = ["Enumeration"]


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

    def _solve(self, M, q, z0):
        n = q.size
        if n > self.options.max_size:
            return np.zeros(n), Status.TOO_LARGE, 0, f"n = {n} > max_size = {self.options.max_size}"
        tol = self.options.tol  # M and q arrive scaled to order one (LCPSolver.solve)
        tried = 0
        first: list[tuple[int, ...]] = []
        if z0 is not None and np.all(np.isfinite(z0)):
            first.append(tuple(np.nonzero(z0 > 0)[0]))
        supports = itertools.chain(
            first, (s for k in range(n + 1) for s in itertools.combinations(range(n), k))
        )
        for support in supports:
            tried += 1
            z = np.zeros(n)
            if support:
                idx = np.asarray(support)
                block = M[np.ix_(idx, idx)]
                try:
                    zs = np.linalg.solve(block, -q[idx])
                except np.linalg.LinAlgError:
                    continue
                if not np.all(np.isfinite(zs)):
                    continue
                z[idx] = zs
            w = M @ z + q
            # complementarity too: on a nearly singular block, w_S = M_S z + q_S is not 0 but
            # the round-off of a huge z, and finalize would refuse what was accepted here
            if np.all(z >= -tol) and np.all(w >= -tol) and np.max(np.abs(np.minimum(z, w))) <= tol:
                z = np.maximum(z, 0.0)
                if self.options.polish:
                    z = refine_on_support(M, q, z)
                return z, Status.SOLVED, tried, ""
        return np.zeros(n), Status.INFEASIBLE, tried, "no support gives a solution"
