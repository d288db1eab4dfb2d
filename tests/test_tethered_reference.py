"""Cross-check: the tethered WRMMA against an event-driven reference integration.

With the body fixed, the hammer is a single impact oscillator in the gap
``g = x2 - L``:

.. math::

    m \\ddot g = -k (g - g_0) - c \\dot g - F_m(g)\\, s(t), \\qquad
    g \\ge 0, \\quad \\dot g^+ = -\\varepsilon \\dot g^- \\text{ when } g = 0,

with :math:`s(t) = [\\sin 2\\pi f t > 0]`. The reference
(:func:`nsdyn.reference.tethered_wrmma`, shared with the work-precision benchmark)
integrates the smooth pieces with
:func:`scipy.integrate.solve_ivp` (tight tolerances), breaks the integration at
every switching time ``t = n T / 2`` of the square wave, stops at each impact
(an event on ``g = 0``, falling) and applies Newton's impact map.
At ``g = 0`` the spring (``k g0 = 30 uN``) beats the magnet
(``p B^2 / q2 = 6.2 uN`` at 5 mT), so impacts do not accumulate: no sticking
phase is needed in the reference.

Tolerance: Moreau's midpoint scheme is first-order accurate on a run with
impacts -- an impact is detected at the first midpoint with ``g <= 0``, so its
time is off by up to ``dt`` and the state by ``O(|v^-| dt)``. With ``dt = T / N``
the deviation of displacements is bounded by a few ``v_max dt`` and that of
velocities by a few ``a_max dt`` (``a_max`` the largest acceleration), and it
must shrink like ``1 / N``; both are checked.
"""

from __future__ import annotations

import numpy as np
import pytest

from nsdyn.modelfile import load_model
from nsdyn.periodic import run_periodic
from nsdyn.reference import tethered_wrmma
from nsdyn.stepping import MoreauMidpoint

B = 5e-3
F_RATIO = 1.0  # impacts start in period 13 from rest and then occur once per period
PERIODS = 20


@pytest.fixture(scope="module")
def model():
    return load_model("wrmma")


def moreau(model, steps_per_period: int, periods: int):
    scene = model.build(tethered=True, B=B, f_ratio=F_RATIO)
    result = run_periodic(scene, steps_per_period=steps_per_period, transient_periods=0,
                          record_periods=periods, backend="python")  # fmt: skip
    # the state at the end of each period: the same run, one period at a time
    stepper = MoreauMidpoint(scene, scene.period / steps_per_period)
    traj = stepper.run(steps_per_period * periods, 0.0, record_every=steps_per_period)
    L = scene.parameters["L"]
    gap_end = traj.coordinate("x2")[1:] - L
    col = {n: result.values[:, i] for i, n in enumerate(result.names)}
    return scene, np.column_stack([gap_end, col["gap_max"], col["v_hammer_max"], col["impacts"]])


@pytest.fixture(scope="module")
def runs(model):
    scene = model.build(tethered=True, B=B, f_ratio=F_RATIO)
    r = tethered_wrmma(scene.parameters, PERIODS)
    ref = np.column_stack([r.gap_end, r.gap_max, r.v_max, r.impacts])
    return scene, ref, {n: moreau(model, n, PERIODS)[1] for n in (1000, 4000)}


def test_the_case_has_impacts(runs):
    _, ref, got = runs
    assert ref[:, 3].sum() >= 5
    # once the response has built up, one impact per period, in both integrations
    np.testing.assert_array_equal(ref[-5:, 3], 1)
    np.testing.assert_array_equal(got[1000][-5:, 3], 1)


def test_moreau_agrees_with_the_event_driven_reference_to_O_dt(runs):
    scene, ref, got = runs
    p = scene.parameters
    T = scene.period
    v_max = ref[:, 2].max()
    # a bound on the acceleration: the largest spring deflection plus the magnet at contact
    deflection = max(ref[:, 1].max() - p["g0"], p["g0"])
    a_max = (p["k"] * deflection + p["p"] * p["B"] ** 2 / p["q2"]) / p["m"]
    for n in (1000, 4000):
        dt = T / n
        err = np.abs(got[n] - ref)
        assert err[:, 0].max() <= 3 * v_max * dt, n  # gap at the end of each period [m]
        assert err[:, 1].max() <= 3 * v_max * dt, n  # gap max [m]
        assert err[:, 2].max() <= 3 * a_max * dt, n  # speed max [m/s]
    # first order: four times the steps, about a quarter of the deviation
    for j in (0, 1, 2):
        coarse = np.abs(got[1000][:, j] - ref[:, j]).max()
        fine = np.abs(got[4000][:, j] - ref[:, j]).max()
        assert fine <= coarse / 2.5, (j, coarse, fine)
