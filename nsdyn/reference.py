"""Reference solutions: exact ones, and an event-driven integration of the tethered WRMMA.

These are the yardsticks against which the time-stepper is measured, in the
tests and in the work-precision benchmark (:mod:`nsdyn.workprecision`); each
is written once, here.

- :func:`bouncing_ball_impacts`: impact times and the accumulation (Zeno) time
  of a ball dropped on a rigid floor with Newton restitution.
- :func:`sliding_stop`: stop time and distance of a body sliding to rest
  under Coulomb friction.
- :func:`linear_free_response`: the exact free response of an undamped linear
  oscillator chain ``M q'' + K q = f`` (by its normal modes).
- :func:`tethered_wrmma`: the tethered WRMMA (a single impact oscillator),
  integrated between events with :func:`scipy.integrate.solve_ivp`.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from nsdyn.errors import ParameterError

__all__ = [
    "TetheredReference",
    "bouncing_ball_impacts",
    "linear_free_response",
    "sliding_stop",
    "tethered_wrmma",
]


def bouncing_ball_impacts(h0: float, e: float, g: float, count: int) -> tuple[np.ndarray, float]:
    """The first ``count`` impact times [s] and the Zeno time [s] of a dropped ball.

    The ball falls from rest at height ``h0`` [m]; each impact multiplies the
    speed by the restitution ``e``. With :math:`t_1 = \\sqrt{2 h_0 / g}`:

    .. math::

        t_k = t_1 \\Big(1 + 2 \\sum_{j=1}^{k-1} e^j\\Big), \\qquad
        t_\\infty = t_1 \\frac{1 + e}{1 - e} .

    Parameters
    ----------
    h0 : float
        Drop height [m], > 0.
    e : float
        Restitution [-], in [0, 1).
    g : float
        Gravitational acceleration [m/s^2], > 0.
    count : int
        Number of impact times, >= 1.

    Returns
    -------
    times : ndarray, shape (count,)
        Impact times [s].
    zeno : float
        The accumulation time of the impacts [s].
    """
    if not (h0 > 0 and g > 0 and 0 <= e < 1):
        raise ParameterError(f"need h0 > 0, g > 0 and 0 <= e < 1, got h0={h0!r}, g={g!r}, e={e!r}")
    t1 = math.sqrt(2.0 * h0 / g)
    times = t1 * (1.0 + 2.0 * np.concatenate([[0.0], np.cumsum(e ** np.arange(1, count))]))
    return times, t1 * (1.0 + e) / (1.0 - e)


def sliding_stop(v0: float, mu: float, g: float) -> tuple[float, float]:
    """Stop time [s] and distance [m] of a body sliding at ``v0`` [m/s] on a floor with friction ``mu``.

    The deceleration is :math:`\\mu g`: :math:`t_s = v_0 / (\\mu g)`,
    :math:`d_s = v_0^2 / (2 \\mu g)`.
    """
    if not (mu > 0 and g > 0):
        raise ParameterError(f"need mu > 0 and g > 0, got mu={mu!r}, g={g!r}")
    a = mu * g
    return abs(v0) / a, v0 * v0 / (2.0 * a)


def linear_free_response(
    M: Any, K: Any, f: Any, q0: Any, u0: Any, t: Any
) -> tuple[np.ndarray, np.ndarray]:
    """Exact response of ``M q'' + K q = f`` (constant ``f``, no damping) at times ``t``.

    Parameters
    ----------
    M, K : array_like, shape (n, n)
        Symmetric positive definite mass [kg] and stiffness [N/m] matrices.
    f : array_like, shape (n,)
        Constant force [N].
    q0, u0 : array_like, shape (n,)
        Initial positions [m] and velocities [m/s].
    t : array_like, shape (K,)
        Times [s].

    Returns
    -------
    q, u : ndarray, shape (K, n)
        Positions [m] and velocities [m/s].
    """
    M, K = np.asarray(M, float), np.asarray(K, float)
    t = np.asarray(t, float)
    q_static = np.linalg.solve(K, np.asarray(f, float))
    # M^{-1/2} K M^{-1/2} = V diag(w^2) V^T: the normal modes
    L = np.linalg.cholesky(M)
    Linv = np.linalg.inv(L)
    w2, V = np.linalg.eigh(Linv @ K @ Linv.T)
    if np.any(w2 <= 0):
        raise ParameterError("`K` must be positive definite")
    w = np.sqrt(w2)
    S = Linv.T @ V  # modal coordinates: q - q_static = S eta
    eta0 = np.linalg.solve(S, np.asarray(q0, float) - q_static)
    deta0 = np.linalg.solve(S, np.asarray(u0, float))
    wt = np.outer(t, w)
    eta = eta0 * np.cos(wt) + deta0 / w * np.sin(wt)
    deta = -eta0 * w * np.sin(wt) + deta0 * np.cos(wt)
    return q_static + eta @ S.T, deta @ S.T


@dataclasses.dataclass(frozen=True)
class TetheredReference:
    """Per-period results of :func:`tethered_wrmma`.

    Attributes
    ----------
    gap_end : ndarray, shape (periods,)
        Gap at the end of each period [m].
    gap_max : ndarray, shape (periods,)
        Largest gap in each period [m].
    v_max : ndarray, shape (periods,)
        Largest hammer speed in each period [m/s].
    impacts : ndarray of int, shape (periods,)
        Impacts in each period.
    """

    gap_end: np.ndarray
    gap_max: np.ndarray
    v_max: np.ndarray
    impacts: np.ndarray


def tethered_wrmma(params: dict[str, Any], periods: int, samples: int = 400) -> TetheredReference:
    """Event-driven integration of the tethered WRMMA from rest at the rest gap.

    With the body fixed, the hammer is a single impact oscillator in the gap
    ``g = x2 - L``:

    .. math::

        m \\ddot g = -k (g - g_0) - c \\dot g - F_m(g)\\, s(t), \\qquad
        g \\ge 0, \\quad \\dot g^+ = -\\varepsilon \\dot g^- \\text{ when } g = 0,

    with :math:`s(t) = [\\sin 2\\pi f t > 0]`. The smooth pieces are integrated
    with :func:`scipy.integrate.solve_ivp` (``rtol = 1e-11``), broken at every
    switching time ``t = n T / 2`` of the square wave and stopped at each impact
    (an event on ``g = 0``, falling), where Newton's impact map is applied.
    The model's spring beats the magnet at contact (``k g0 > p B^2 / q2``), so
    impacts do not accumulate and no sticking phase is needed; a parameter set
    where they would is refused.

    Parameters
    ----------
    params : dict
        The tethered scene's parameters (``m, k, c, g0, p, q1, q2, eps, B, f``, SI units).
    periods : int
        Forcing periods to integrate, >= 1.
    samples : int
        Dense-output samples per smooth piece for the extremes.

    Returns
    -------
    TetheredReference
    """
    m, k, c, g0 = params["m"], params["k"], params["c"], params["g0"]
    p, q1, q2, eps = params["p"], params["q1"], params["q2"], params["eps"]
    a = p * params["B"] ** 2
    if a / q2 >= k * g0:
        raise ParameterError(
            f"the magnet at contact ({a / q2:.3g} N) beats the spring ({k * g0:.3g} N): the hammer "
            "would stick to the body, which this reference does not integrate"
        )
    T = 1.0 / params["f"]
    from scipy.integrate import solve_ivp

    def rhs(magnet_on):
        def f(t, y):
            g, v = y
            x = max(g, 0.0)
            fm = a / (x * x + q1 * x + q2) if magnet_on else 0.0
            return [v, (-k * (g - g0) - c * v - fm) / m]

        return f

    def impact(t, y):
        return y[0]

    impact.terminal = True
    impact.direction = -1

    y = np.array([g0, 0.0])
    out = np.zeros((periods, 4))
    for n in range(periods):
        gmax, vmax, impacts = -np.inf, 0.0, 0
        for half in (0, 1):
            t, t_end = n * T + half * T / 2, n * T + (half + 1) * T / 2
            while t < t_end:
                sol = solve_ivp(rhs(half == 0), (t, t_end), y, rtol=1e-11, atol=[1e-16, 1e-12],
                                events=impact, dense_output=True)  # fmt: skip
                ts = np.linspace(t, sol.t[-1], samples)
                ys = sol.sol(ts)
                gmax = max(gmax, ys[0].max())
                vmax = max(vmax, np.abs(ys[1]).max())
                y = sol.y[:, -1].copy()
                t = sol.t[-1]
                if sol.status == 1:  # impact: Newton's law
                    y[0] = 0.0
                    y[1] = -eps * y[1]
                    impacts += 1
        out[n] = (y[0], gmax, vmax, impacts)
    return TetheredReference(out[:, 0], out[:, 1], out[:, 2], out[:, 3].astype(int))
