"""A hand-written numba kernel for the unclamped, untethered WRMMA only (the speed reference).

What a careful person writes for this one scene: the three coordinates and the
forces as scalars, ``math.sin`` for the magnet's square wave (or, in
:func:`run_tight`, the square wave read off the step index), and the contact
problems solved in closed form in contact form:

- floor only (hammer open): the bilateral normal impulse makes ``v_y = 0``;
  the friction impulse sticks (``Lambda_T = -c_T / G_TT``) if that is within
  ``mu N dt``, else slides at the bound;
- floor and hammer (impact): the 2x2 problem of the hammer impulse
  ``Lambda_H >= 0`` and the friction impulse ``|Lambda_T| <= beta``, by cases
  (open / stick / slide either way).

It is not bit-identical to the Python path (the closed form is exact where the
LCP solver accepts within 1e-10), so it is only timed, and compared loosely.
It records the same observables per period as the model (``v_robot``,
``gap_min``, ``gap_max``, ``impacts``, ``v_hammer_max``).

Run ``python benchmarks/handwritten_wrmma.py`` for a quick check against the
generated kernel.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def _friction_only(cT, GTT, beta):
    lam = -cT / GTT
    if lam > beta:
        return beta
    if lam < -beta:
        return -beta
    return lam


@njit(cache=True)
def _impact(cH, cT, GHH, GHT, GTT, beta):
    # case 1: hammer open, friction alone
    lt = _friction_only(cT, GTT, beta)
    if cH + GHT * lt >= 0.0:
        return 0.0, lt
    # case 2: hammer closed and sticking: solve the 2x2 system
    det = GHH * GTT - GHT * GHT
    lh = (-cH * GTT + cT * GHT) / det
    lt = (-cT * GHH + cH * GHT) / det
    if lh >= 0.0 and -beta <= lt <= beta:
        return lh, lt
    # case 3: hammer closed, sliding at either bound
    for s in (-1.0, 1.0):
        lt = s * beta
        lh = -(cH + GHT * lt) / GHH
        xiT = cT + GHT * lh + GTT * lt
        if lh >= 0.0 and xiT * s <= 0.0:
            return lh, lt
    return 0.0, _friction_only(cT, GTT, beta)


@njit(cache=True)
def run(q, u, pars, n_transient, n_record, spp, period, dt, values, on_steps=-1):
    """Step the unclamped WRMMA; ``pars = (m, k, c, g0, L, a, q1, q2, w, mu, N, eps)``.

    With ``on_steps >= 0`` the magnet is on for the first ``on_steps`` steps of
    each period (the square wave read off the step index, see :func:`run_tight`);
    otherwise where ``sin(w tM) > 0``.
    """
    m, k, c, g0, L, a, q1, q2, w, mu, N, eps = (
        pars[0],
        pars[1],
        pars[2],
        pars[3],
        pars[4],
        pars[5],
        pars[6],
        pars[7],
        pars[8],
        pars[9],
        pars[10],
        pars[11],
    )
    inv_m = 1.0 / m
    x1, y1, x2 = q[0], q[1], q[2]
    v1, vy, v2 = u[0], u[1], u[2]
    hdt = 0.5 * dt
    beta = mu * N * dt
    GHH, GHT, GTT = 2.0 * inv_m, -inv_m, inv_m
    prev = False
    for p in range(n_transient + n_record):
        t0 = p * period
        rec = p >= n_transient
        x1s = x1
        gmin, gmax, vmax, impacts = math.inf, -math.inf, 0.0, 0
        for i in range(spp):
            tM = t0 + i * dt + hdt
            x1m = x1 + hdt * v1
            x2m = x2 + hdt * v2
            gap = x2m - x1m - L
            f = k * (gap - g0) + c * (v2 - v1)
            on = i < on_steps if on_steps >= 0 else math.sin(w * tM) > 0.0
            if on:
                xg = gap if gap > 0.0 else 0.0
                f += a / (xg * xg + q1 * xg + q2)
            v1f = v1 + inv_m * f * dt
            v2f = v2 - inv_m * f * dt
            # floor: the bilateral normal impulse makes v_y = 0 (y1 stays at H/2)
            vy = 0.0
            active = gap <= 0.0
            if active:
                cH = (v2f - v1f) + eps * (v2 - v1)
                lh, lt = _impact(cH, v1f, GHH, GHT, GTT, beta)
            else:
                lh, lt = 0.0, _friction_only(v1f, GTT, beta)
            v1 = v1f + inv_m * (lt - lh)
            v2 = v2f + inv_m * lh
            x1 = x1m + hdt * v1
            x2 = x2m + hdt * v2
            if rec:
                g = x2 - x1 - L
                gmin = min(gmin, g)
                gmax = max(gmax, g)
                vmax = max(vmax, abs(v2))
                if active and not prev and lh > 0.0:
                    impacts += 1
            prev = active
        if rec:
            row = p - n_transient
            values[row, 0] = (x1 - x1s) / period
            values[row, 1] = gmin
            values[row, 2] = gmax
            values[row, 3] = impacts
            values[row, 4] = vmax
    q[0], q[1], q[2] = x1, y1, x2
    u[0], u[1], u[2] = v1, vy, v2


def magnet_steps(spp: int) -> int:
    """Steps of a period (midpoints ``(i + 1/2) T / spp``) where the magnet's ``sin`` is positive:
    the first ``spp // 2`` for an even ``spp`` (checked)."""
    on = [math.sin(2.0 * math.pi * (i + 0.5) / spp) > 0.0 for i in range(spp)]
    k = sum(on)
    if on != [True] * k + [False] * (spp - k):
        raise ValueError(f"the magnet's on-steps are not the first ones of the period for spp = {spp}")
    return k


def run_tight(q, u, pars, n_transient, n_record, spp, period, dt, values):
    """:func:`run` with the square wave read off the step index: no ``sin`` (the tightest kernel)."""
    run(q, u, pars, n_transient, n_record, spp, period, dt, values, magnet_steps(spp))


def parameters(scene) -> np.ndarray:
    """The kernel's parameter vector from a WRMMA scene (``Fc = 0``, untethered)."""
    p = scene.parameters
    return np.array(
        [
            p["m"],
            p["k"],
            p["c"],
            p["g0"],
            p["L"],
            p["p"] * p["B"] ** 2,
            p["q1"],
            p["q2"],
            2.0 * math.pi * p["f"],
            p["mu"],
            p["beta"] * p["m"] * p["g"],
            p["eps"],
        ]
    )


def run_periodic(scene, steps_per_period=1000, transient_periods=30, record_periods=20):
    """Like :func:`nsdyn.periodic.run_periodic` for the unclamped WRMMA: ``(values, q, u)``."""
    q = scene.q0.copy()
    u = scene.u0.copy()
    values = np.empty((record_periods, 5))
    period = scene.period
    run(
        q,
        u,
        parameters(scene),
        transient_periods,
        record_periods,
        steps_per_period,
        period,
        period / steps_per_period,
        values,
    )
    return values, q, u


if __name__ == "__main__":  # pragma: no cover
    import sys
    from pathlib import Path

    sys.path.insert(0, str(Path(__file__).parent))
    from wrmma_scene import wrmma

    import nsdyn.compiled as compiled

    scene = wrmma(Fc=0.0, beta=10.0, B=5e-3, f_ratio=1.1)
    values, q, u = run_periodic(scene, transient_periods=30, record_periods=5)
    ref = compiled.run_periodic(scene, transient_periods=30, record_periods=5)
    print("hand-written:", values[-1])
    print("generated:   ", ref.values[-1])
