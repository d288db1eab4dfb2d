"""The solver that suits the problem's size (``auto``).

Enumeration of supports (:mod:`~nsdyn.solvers.enumeration`) is exact for every
LCP and, with its guessed supports first, the fastest method on the few
unknowns of a typical contact step; its worst case is exponential. Lemke's
method (:mod:`~nsdyn.solvers.lemke`) costs a few pivots per unknown on the
problems of mechanics (P-matrices, copositive-plus matrices). ``auto`` runs

- enumeration when ``n <= enum_below`` and, if it finds no solution, Lemke's method;
- Lemke's method when ``n > enum_below`` and, if it ends without a solution
  (a secondary ray, the pivot cap) and ``n <= enum_max_size``, enumeration, which
  settles the problem exactly: it finds a solution or proves there is none
  (up to singular principal blocks).

So it is exact where enumeration is (``n <= enum_max_size``) and costs Lemke's
price on the large problems. The default crossover ``enum_below = 4`` is
the largest size at which enumeration costs no more than Lemke's method from
Python on random P-matrix LCPs whose solution is on about half the unknowns,
on none of enumeration's guesses (measured by
``python benchmarks/solver_overhead.py --crossover``; the table is on the
solvers page); with a warm start on the right support, or a solution on a
guessed one, enumeration is one support solve at any size. The compiled form
(:func:`auto_scaled`) runs in the generated stepping kernels too.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from nsdyn.errors import ParameterError

from .base import LCPSolver, Status
from .enumeration import Enumeration, enum_scaled
from .kernels import SOLVED, Kind, copy_into, jit, lcp_residual
from .lemke import Lemke, lemke_scaled

__all__ = ["Auto", "auto_scaled"]

#: ``aux`` of :func:`auto_scaled`: which method gave the answer.
BY_ENUM = 0
BY_LEMKE = 1
BY_ENUM_AFTER_LEMKE = 2
BY_LEMKE_AFTER_ENUM = 3


@jit
def _settled(code, M, q, z, tol):
    """True if a method claims a solution and its residual (:func:`~nsdyn.solvers.kernels.lcp_residual`,
    the measure of the check) is within ``tol``."""
    return code == SOLVED and lcp_residual(M, q, z) <= tol


@jit
def auto_scaled(opt, M, q, z0, z):
    """The ``auto`` choice on LCP(M, q) of order one: ``(code, iterations, method)``; ``z`` the answer.

    ``opt = (tol, enum_below, polish, max_iter, pivot_tol, covering, enum_max_size)``
    (:meth:`Auto.kernel`; the first three are the option vector of
    :func:`~nsdyn.solvers.enumeration.enum_scaled` with ``max_size = enum_below``).
    ``iterations`` adds the supports tried and the pivots; ``method`` is
    :data:`BY_ENUM`, :data:`BY_LEMKE`, :data:`BY_ENUM_AFTER_LEMKE` or
    :data:`BY_LEMKE_AFTER_ENUM`.
    """
    n = q.shape[0]
    tol = opt[0]
    lemke_opt = np.array([opt[0], opt[3], opt[4], opt[5], opt[2]])
    if n <= int(opt[1]):
        code, it, _ = enum_scaled(opt[:3], M, q, z0, z)
        if _settled(code, M, q, z, tol):
            return code, it, BY_ENUM
        # no solution, or a claimed one that the check will refuse (a support block singular to
        # rounding can give a point far out along its null space): Lemke's method next
        claim = z.copy()
        code2, it2, _ = lemke_scaled(lemke_opt, M, q, z0, z)
        if _settled(code2, M, q, z, tol):
            return code2, it + it2, BY_LEMKE_AFTER_ENUM
        if code == SOLVED:
            copy_into(z, claim)  # for the check to refuse, with its residual
        else:
            z[:] = 0.0
        return code, it + it2, BY_ENUM
    code, it, aux = lemke_scaled(lemke_opt, M, q, z0, z)
    if _settled(code, M, q, z, tol) or n > int(opt[6]):
        return code, it, BY_LEMKE
    claim = z.copy()
    enum_opt = np.array([opt[0], opt[6], opt[2]])
    code2, it2, _ = enum_scaled(enum_opt, M, q, z0, z)
    if code == SOLVED and not _settled(code2, M, q, z, tol):
        copy_into(z, claim)
        return code, it + it2, BY_LEMKE
    return code2, it + it2, BY_ENUM_AFTER_LEMKE


class Auto(LCPSolver):
    """Enumeration for small problems, Lemke's method beyond, each the other's fallback."""

    name = "auto"
    requires = "numpy"
    # enumeration settles every problem with n <= enum_max_size
    exact_for = frozenset({"any"})

    @dataclasses.dataclass(frozen=True)
    class Options:
        """Options of ``auto``.

        Attributes
        ----------
        tol : float
            Accepted residual (dimensionless, on the problem scaled to order
            one), for both methods.
        enum_below : int
            Largest ``n`` solved by enumeration first.
        enum_max_size : int
            Largest ``n`` on which enumeration settles a problem that
            Lemke's method did not solve (``2^n`` supports at worst).
        max_iter : int or None
            Lemke's pivot cap (``None``: ``max(4096, 50 n)``).
        pivot_tol : float
            Lemke's relative pivot tolerance.
        polish : bool
            Re-solve on the support of the answer (both methods).
        """

        tol: float = 1e-10
        enum_below: int = 4
        enum_max_size: int = 16
        max_iter: int | None = None
        pivot_tol: float = 1e-12
        polish: bool = True

    def _validate_options(self) -> None:
        super()._validate_options()
        o = self.options
        if not 0 <= o.enum_below <= o.enum_max_size:
            raise ParameterError(
                f"options of solver 'auto' must satisfy 0 <= enum_below <= enum_max_size, "
                f"got enum_below = {o.enum_below}, enum_max_size = {o.enum_max_size}"
            )
        # the checks of the two methods, with their messages
        Lemke(tol=o.tol, max_iter=o.max_iter, pivot_tol=o.pivot_tol)
        Enumeration(tol=o.tol, max_size=o.enum_max_size)

    def kernel(self):
        """The compiled form: :func:`auto_scaled` with
        ``(tol, enum_below, polish, max_iter, pivot_tol, covering, enum_max_size)``."""
        o = self.options
        return Kind.AUTO, np.array(
            [
                o.tol,
                float(o.enum_below),
                1.0 if o.polish else 0.0,
                -1.0 if o.max_iter is None else float(o.max_iter),
                o.pivot_tol,
                0.0,
                float(o.enum_max_size),
            ]
        )

    def method(self, n: int) -> str:
        """The name of the method tried first on an LCP of ``n`` unknowns."""
        return "enum" if n <= self.options.enum_below else "lemke"

    def _message(self, status, iterations, aux, data):
        by = {
            BY_ENUM: "enumeration",
            BY_LEMKE: "Lemke's method",
            BY_ENUM_AFTER_LEMKE: "enumeration after Lemke's method failed",
            BY_LEMKE_AFTER_ENUM: "Lemke's method after enumeration failed",
        }[aux]
        # the status itself is in the result (describe() prints it): the message says which method
        return f"by {by}" if status is Status.SOLVED else f"from {by}"
