"""Semismooth Newton methods (``newton-fb``, ``newton-min``).

``newton-fb`` solves the nonsmooth equation :math:`\\Phi(z) = 0` built from the
Fischer-Burmeister function

.. math::

    \\varphi(a, b) = \\sqrt{a^2 + b^2} - a - b, \\qquad
    \\Phi_i(z) = \\varphi(z_i, w_i), \\quad w = M z + q,

whose zeros are exactly the solutions of LCP(M, q), globalised as De Luca,
Facchinei & Kanzow (1996) do: the merit function
:math:`\\Psi = \\tfrac12 \\|\\Phi\\|^2` is continuously differentiable with
:math:`\\nabla\\Psi = H^\\top \\Phi` for any :math:`H \\in \\partial \\Phi`. Each
step solves :math:`H d = -\\Phi` with the element

.. math::

    H = D_a + D_b M, \\qquad (D_a)_{ii} = \\frac{z_i}{\\|(z_i, w_i)\\|} - 1, \\quad
    (D_b)_{ii} = \\frac{w_i}{\\|(z_i, w_i)\\|} - 1,

(at a degenerate index :math:`z_i = w_i = 0` the pair :math:`(z_i, w_i)` is
replaced by :math:`(1, (M y)_i)`, ``y`` the indicator of the degenerate set),
takes the gradient step :math:`d = -\\nabla\\Psi` when ``H`` is singular or
``d`` is not a sufficient descent direction
(:math:`\\nabla\\Psi^\\top d > -\\rho \\|d\\|^{p}`), and backtracks until the Armijo
condition :math:`\\Psi(z + t d) \\le \\Psi(z) + \\sigma t \\nabla\\Psi^\\top d` holds.

What it is exact for: every stationary point of :math:`\\Psi` solves the LCP
when ``M`` is a :math:`P_0`-matrix (Facchinei & Soares 1997), and the method
converges to the unique solution of a P-matrix LCP, locally quadratically.
Elsewhere it may stop at a stationary point that is not a solution (status
``NOT_CONVERGED``).

``newton-min`` takes the Newton direction of the min map
:math:`\\min(z, w) = 0` instead (row ``i`` of ``H`` is :math:`e_i^\\top` where
:math:`z_i \\le w_i`, else :math:`M_i`), with the same Fischer-Burmeister merit
for the line search and the same gradient fallback (the "NewtonMinFB" hybrid of
Siconos): min-map steps identify the active set in finitely many steps on
P-matrices, the FB merit makes them global.

Both stop on the residual of :func:`~nsdyn.solvers.base.lcp_residual`
(``<= tol``); a NaN or an infinity is a failure, never a solution.

Both run compiled (:func:`~nsdyn.solvers.newton_kernel.newton_scaled`, from
Python as in the generated stepping kernels); ``NewtonFB._solve`` is the NumPy
reference of the same method, which a subclass that changes the method (its own
``_solve`` or ``_direction``) runs instead.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .base import LCPSolver, Status, lcp_residual, refine_on_support
from .kernels import Kind, row_residual_at, usable_start
from .newton_kernel import (
    DIRECTION_FB,
    DIRECTION_MIN,
    LINE_SEARCH_FAILED,
    NON_FINITE,
    POLISH_BELOW,
    SOLVED_BY_SUPPORT,
)

#: Residual below which the support solve is tried (the compiled form's).
_POLISH_BELOW = POLISH_BELOW

__all__ = ["NewtonFB", "NewtonMin"]


def _fb(z: np.ndarray, w: np.ndarray) -> np.ndarray:
    return np.sqrt(z * z + w * w) - z - w


class NewtonFB(LCPSolver):
    """Semismooth Newton on the Fischer-Burmeister reformulation, with an Armijo line search."""

    name = "newton-fb"
    requires = "numpy"
    # none within an iteration cap: on P-matrices the FB merit has bounded level sets and every
    # stationary point is a solution, so the method converges, but gradient steps can take far
    # longer than max_iter (newton-min on a 4 x 4 P-matrix: 646 of them; diag(1e-9, 1): the cap)
    exact_for: frozenset[str] = frozenset()

    @dataclasses.dataclass(frozen=True)
    class Options:
        """Options of ``newton-fb`` and ``newton-min``.

        Attributes
        ----------
        tol : float
            Accepted residual (:func:`~nsdyn.solvers.base.lcp_residual`).
        max_iter : int
            Cap on Newton (or gradient) steps.
        sigma : float
            Armijo sufficient-decrease constant, in (0, 1/2).
        backtrack : float
            Step-length reduction factor of the line search, in (0, 1).
        rho : float
            Sufficient-descent constant of the Newton direction, > 0.
        p : float
            Exponent of the sufficient-descent test, > 2.
        min_step : float
            Smallest step length of the line search before it fails.
        polish : bool
            Once the residual is below 1e-3, also try the exact solve on the
            support the iterate suggests
            (:func:`~nsdyn.solvers.base.refine_on_support`; again only when the
            support has changed) and stop if it meets ``tol``: the cure for the slow convergence on degenerate
            problems (redundant contacts), where the Jacobian is singular at
            the solution.
        """

        tol: float = 1e-10
        max_iter: int = 200
        sigma: float = 1e-4
        backtrack: float = 0.5
        rho: float = 1e-8
        p: float = 2.1
        min_step: float = 1e-12
        polish: bool = True

    def _validate_options(self) -> None:
        super()._validate_options()
        from nsdyn.errors import ParameterError

        o = self.options
        checks = [
            ("sigma", 0 < o.sigma < 0.5, "in (0, 0.5)"),
            ("backtrack", 0 < o.backtrack < 1, "in (0, 1)"),
            ("rho", o.rho > 0, "> 0"),
            ("p", o.p > 2, "> 2"),
            ("min_step", 0 < o.min_step < 1, "in (0, 1)"),
        ]
        for field, ok, expected in checks:
            if not ok:
                raise ParameterError(
                    f"option `{field}` of solver {self.name!r} must be {expected}, got {getattr(o, field)}"
                )

    #: The direction of the compiled form (:data:`~nsdyn.solvers.newton_kernel.DIRECTION_FB`).
    _kernel_direction = DIRECTION_FB

    def kernel(self):
        """The compiled form: :func:`~nsdyn.solvers.newton_kernel.newton_scaled` with
        ``(tol, max_iter, sigma, backtrack, rho, p, min_step, polish, direction)``; None for a
        subclass with a ``_direction`` of its own (it runs the NumPy reference)."""
        owner = next(k for k in type(self).__mro__ if "_direction" in vars(k))
        if owner not in (NewtonFB, NewtonMin):
            return None
        o = self.options
        return Kind.NEWTON, np.array(
            [
                o.tol,
                float(o.max_iter),
                o.sigma,
                o.backtrack,
                o.rho,
                o.p,
                o.min_step,
                1.0 if o.polish else 0.0,
                float(owner._kernel_direction),
            ]
        )

    def _message(self, status, iterations, aux, data):
        if aux == SOLVED_BY_SUPPORT:
            return "solved by the support solve"
        if aux == LINE_SEARCH_FAILED:
            return (
                f"line search failed at step {iterations}: a stationary point of the merit "
                "function that is not a solution"
            )
        if aux == NON_FINITE:
            return f"non-finite iterate at step {iterations}"
        if status is Status.MAX_ITERATIONS:
            return f"{self.options.max_iter} steps"
        return f"{aux} gradient steps" if aux > 0 else ""

    def _direction(self, M: np.ndarray, z: np.ndarray, w: np.ndarray, phi: np.ndarray, H: np.ndarray):
        """The Newton direction (``None`` if the system is singular)."""
        try:
            d = np.linalg.solve(H, -phi)
        except np.linalg.LinAlgError:
            return None
        return d if np.all(np.isfinite(d)) else None

    def _solve(self, M, q, z0):
        o = self.options
        n = q.size
        # M and q arrive scaled to order one (LCPSolver.solve), so max|min(z, w)| below is
        # lcp_residual itself: the stopping test and the final check agree
        qs = q
        z = np.zeros(n)
        if z0 is not None:
            start = np.asarray(z0, dtype=float).ravel()
            if np.shape(z0) == (n,) and usable_start(start, n):
                z = np.maximum(start, 0.0)
        gradient_steps = 0
        tried = None
        for k in range(o.max_iter + 1):
            w = M @ z + qs
            if not (np.all(np.isfinite(z)) and np.all(np.isfinite(w))):
                return z, Status.NUMERICAL_FAILURE, k, f"non-finite iterate at step {k}"
            res = float(np.max(np.abs(np.minimum(z, w))))
            # as the compiled form: finalize's measure, each row in its own units too
            if res <= o.tol and row_residual_at(M, qs, z, z, 1.0, 1.0) <= o.tol:
                msg = f"{gradient_steps} gradient steps" if gradient_steps else ""
                z = np.maximum(z, 0.0)
                if o.polish:
                    # finished on the support the iterate suggests, as the other methods are: an
                    # answer within tol here (a warm start can be one at once) can miss it by a
                    # few per cent in the contact laws' units
                    z = refine_on_support(M, qs, z)
                return z, Status.SOLVED, k, msg
            if k == o.max_iter:
                break
            if o.polish and res <= _POLISH_BELOW and (tried is None or np.any((z > w) != tried)):
                # the support solve depends on the support {z > w} only: one that failed is
                # not tried again until the support changes
                tried = z > w
                refined = refine_on_support(M, qs, z)
                if refined is not z and lcp_residual(M, qs, refined) <= o.tol:
                    return refined, Status.SOLVED, k, "solved by the support solve"
            phi = _fb(z, w)
            psi = 0.5 * float(phi @ phi)
            r = np.sqrt(z * z + w * w)
            degenerate = r <= 1e-14
            a, b = z.copy(), w.copy()
            if degenerate.any():
                a[degenerate] = 1.0
                b[degenerate] = (M @ degenerate.astype(float))[degenerate]
                r = np.sqrt(a * a + b * b)
            Da = a / r - 1.0
            Db = b / r - 1.0
            H_fb = np.diag(Da) + Db[:, None] * M
            grad = H_fb.T @ phi
            d = self._direction(M, z, w, phi, H_fb)
            if d is not None:
                # numpy arithmetic: a direction too long for ||d||^p (a nearly singular H)
                # gives inf and fails the test, where float ** float would raise OverflowError
                with np.errstate(over="ignore", invalid="ignore"):
                    slope_d = grad @ d
                    descent = bool(slope_d <= -o.rho * np.linalg.norm(d) ** o.p)
            if d is None or not descent:
                d = -grad
                gradient_steps += 1
            slope = float(grad @ d)
            t = 1.0
            while True:
                trial = z + t * d
                phi_t = _fb(trial, M @ trial + qs)
                psi_t = 0.5 * float(phi_t @ phi_t)
                if np.isfinite(psi_t) and psi_t <= psi + o.sigma * t * slope:
                    break
                t *= o.backtrack
                if t < o.min_step:
                    return (
                        z,
                        Status.NOT_CONVERGED,
                        k,
                        (
                            f"line search failed at step {k}: a stationary point of the merit "
                            "function that is not a solution"
                        ),
                    )
            z = trial
        return z, Status.MAX_ITERATIONS, o.max_iter, f"{o.max_iter} steps"


class NewtonMin(NewtonFB):
    """Semismooth Newton on the min map, globalised by the Fischer-Burmeister merit."""

    name = "newton-min"
    _kernel_direction = DIRECTION_MIN

    def _direction(self, M, z, w, phi, H):
        m = np.minimum(z, w)
        Hm = np.where((z <= w)[:, None], np.eye(z.size), M)
        try:
            d = np.linalg.solve(Hm, -m)
        except np.linalg.LinAlgError:
            return None
        return d if np.all(np.isfinite(d)) else None
