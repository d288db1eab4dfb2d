"""Force elements and signals against closed forms."""

from __future__ import annotations

import math

import numpy as np
import pytest

import nsdyn
from nsdyn.forces import RationalAttraction
from nsdyn.signals import Constant, Sine, SquareWave


def oscillator(k=4.0, m=1.0, c=0.0, user=False):
    b = nsdyn.SceneBuilder("oscillator")
    mass = b.point_mass("mass", mass=m, x="x")
    gap = b.gap("anchor", b.fixed_point(), mass.point(), normal=(1.0, 0.0))
    if user:
        b.user_force("spring", lambda q, u, t: np.array([-k * q[0]]), acts_on=["x"])
    else:
        b.spring("spring", gap, stiffness=k)
    if c:
        b.damper("damper", gap, damping=c)
    b.initial(q={"x": 1.0})
    return b.build()


def test_spring_period_and_energy_second_order():
    k, m = 4.0, 1.0
    omega = math.sqrt(k / m)
    errors = []
    period = 2 * math.pi / omega
    for steps in (200, 400):
        dt = period / steps
        run = nsdyn.simulate(oscillator(k, m), dt=dt, steps=steps)
        # the phase error shows first order in the velocity at the end of the period
        errors.append(abs(run.velocity("x")[-1]))
        energy = 0.5 * m * run.velocity("x") ** 2 + 0.5 * k * run.coordinate("x") ** 2
        assert np.ptp(energy) < 2 * (omega * dt) ** 2 * energy[0]  # no drift, O(dt^2) wobble
    assert errors[0] / errors[1] == pytest.approx(4.0, rel=0.1)  # second order


def test_user_force_equals_the_spring_element():
    a = nsdyn.simulate(oscillator(), dt=1e-3, steps=500)
    b = nsdyn.simulate(oscillator(user=True), dt=1e-3, steps=500)
    assert np.array_equal(a.q, b.q)


def test_damper_decay_rate():
    k, m, c = 4.0, 1.0, 0.4
    run = nsdyn.simulate(oscillator(k, m, c), dt=1e-4, t_end=5.0)
    zeta = c / (2 * math.sqrt(k * m))
    wd = math.sqrt(k / m) * math.sqrt(1 - zeta**2)
    t = run.t
    exact = np.exp(-zeta * 2 * t) * (np.cos(wd * t) + zeta * 2 / wd * np.sin(wd * t))
    assert np.max(np.abs(run.coordinate("x") - exact)) < 1e-3


def test_bad_user_force_is_reported():
    b = nsdyn.SceneBuilder()
    b.point_mass("mass", mass=1.0, x="x")
    b.user_force("bad", lambda q, u, t: np.array([np.nan]), acts_on=["x"])
    with pytest.raises(nsdyn.StepFailure, match="user force 'bad' returned a non-finite value"):
        nsdyn.simulate(b.build(), dt=1e-3, steps=1)


def test_signals():
    sq = SquareWave(2.0, frequency=10.0, phase=math.pi)
    assert sq(0.01) == 0.0 and sq(0.06) == 2.0
    s = Constant(1.0) + SquareWave(3.0, 10.0) + Sine(0.5, 10.0)
    assert s(0.025) == pytest.approx(1.0 + 3.0 + 0.5)
    assert not s.is_constant and Constant(2.0).is_constant
    with pytest.raises(nsdyn.ParameterError, match="`frequency` of SquareWave must be > 0, got 0"):
        SquareWave(1.0, 0.0)


def test_rational_attraction_clamps_negative_gaps():
    law = RationalAttraction(a=2.0, q1=1.0, q2=4.0)
    assert law.value(1.0) == pytest.approx(-2.0 / 6.0)
    assert law.value(-5.0) == law.value(0.0) == pytest.approx(-0.5)


def test_signal_force_on_a_free_mass():
    """A square-wave force: exact impulse per period (midpoint samples of a piecewise constant)."""
    b = nsdyn.SceneBuilder()
    b.point_mass("mass", mass=2.0, x="x")
    b.signal_force("push", {"x": 3.0}, SquareWave(1.0, frequency=1.0))
    run = nsdyn.simulate(b.build(), dt=1e-3, t_end=1.0)
    assert run.velocity("x")[-1] == pytest.approx(3.0 * 0.5 / 2.0, rel=1e-12)
