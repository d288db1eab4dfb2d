"""Exact-solution tests of the bundled elementary models."""

from __future__ import annotations

import numpy as np
import pytest

import nsdyn
from nsdyn.modelfile import load_model


def _apexes(t: np.ndarray, y: np.ndarray, v: np.ndarray) -> list[tuple[float, float]]:
    """(time, height) where the velocity changes sign from + to - (the apexes)."""
    idx = np.nonzero((v[:-1] > 0) & (v[1:] <= 0))[0]
    return [(float(t[i]), float(max(y[i], y[i + 1]))) for i in idx]


class TestBouncingBall:
    h0, e, g = 1.0, 0.5, 9.81
    dt = 1e-4

    @pytest.fixture(scope="class")
    @classmethod
    def run(cls):
        scene = load_model("bouncing_ball").build(h0=cls.h0, e=cls.e, g=cls.g)
        return nsdyn.simulate(scene, dt=cls.dt, t_end=2.0, record_impulses=True)

    def test_apex_heights(self, run):
        apexes = _apexes(run.t, run.coordinate("y"), run.velocity("y"))
        assert len(apexes) >= 4
        v_max = np.sqrt(2 * self.g * self.h0)
        for n, (_, height) in enumerate(apexes[:4], start=1):
            exact = self.h0 * self.e ** (2 * n)
            # the impact happens within one step of its exact time: O(v dt) in height
            assert height == pytest.approx(exact, abs=3 * v_max * self.dt), n

    def test_zeno_accumulation_and_rest(self, run):
        t1 = np.sqrt(2 * self.h0 / self.g)
        t_inf = t1 * (1 + self.e) / (1 - self.e)
        y, v = run.coordinate("y"), run.velocity("y")
        impulses = run.impulse_normal[:, 0]
        # impacts with a visible bounce (an impulse above the weight impulse) end near t_inf
        bounce = np.nonzero(impulses > 5 * self.g * self.dt)[0]
        t_last = run.t[bounce[-1] + 1]
        assert t_last == pytest.approx(t_inf, abs=0.02)
        assert t_last < t_inf + 0.02
        # at rest afterwards: zero velocity, on the floor within the weight's drift g dt^2
        after = run.t > t_inf + 0.05
        assert np.all(np.abs(v[after]) <= self.g * self.dt * (1 + 1e-9))
        assert np.all(np.abs(y[after]) <= self.g * self.dt**2 * (1 + 1e-9))
        # in lasting contact the impulse carries the weight
        assert impulses[-1] == pytest.approx(self.g * self.dt, rel=1e-9)

    def test_penetration_bounded_by_velocity_times_dt(self, run):
        y, v = run.coordinate("y"), run.velocity("y")
        assert y.min() < 0  # the scheme does penetrate a little ...
        assert -y.min() <= np.abs(v).max() * self.dt  # ... by at most |v| dt

    def test_energy_never_grows_beyond_the_scheme_bound(self, run):
        """Energy per unit mass never grows by more than (1-e)/(1+e) (g dt)^2 / 2 per step.

        With constant forces the scheme's energy balance is exact:
        dE = Lambda (gamma_E + gamma_A) / 2 = Lambda (1 - e) gamma_A / 2, which is <= 0
        on approach. A contact that separates (gamma_A > 0) but is still active at the
        midpoint takes an impulse only while (1 + e) gamma_A < g dt; that bounds the gain.
        """
        y, v = run.coordinate("y"), run.velocity("y")
        energy = 0.5 * v**2 + self.g * y
        bound = 0.5 * (1 - self.e) / (1 + self.e) * (self.g * self.dt) ** 2
        assert np.all(np.diff(energy) <= bound + 1e-12 * self.g * self.h0)


class TestSlidingBlock:
    v0, mu, g, dt = 2.0, 0.5, 9.81, 1e-3

    @pytest.fixture(scope="class")
    @classmethod
    def run(cls):
        scene = load_model("sliding_block").build(v0=cls.v0, mu=cls.mu, g=cls.g)
        return nsdyn.simulate(scene, dt=cls.dt, t_end=1.0, record_impulses=True)

    def test_stopping_distance_and_time(self, run):
        t_stop = self.v0 / (self.mu * self.g)
        d_stop = self.v0**2 / (2 * self.mu * self.g)
        x, v = run.coordinate("x"), run.velocity("x")
        # velocity decreases by exactly mu g dt per step: exact at the step ends
        sliding = run.t < t_stop - self.dt
        assert np.allclose(v[sliding], self.v0 - self.mu * self.g * run.t[sliding], atol=1e-12)
        stopped = np.nonzero(v == 0.0)[0][0]
        assert run.t[stopped] == pytest.approx(t_stop, abs=self.dt)
        # trapezoidal positions: exact up to the stopping step, error <= v dt / 2 there
        assert x[-1] == pytest.approx(d_stop, abs=self.mu * self.g * self.dt**2)

    def test_stays_stuck_and_on_the_floor(self, run):
        t_stop = self.v0 / (self.mu * self.g)
        after = run.t > t_stop + self.dt
        assert np.all(run.velocity("x")[after] == 0.0)
        assert np.ptp(run.coordinate("x")[after]) == 0.0
        y = run.coordinate("y")
        assert np.all(y <= 1e-15)  # never leaves the floor (round-off aside) ...
        assert np.all(y >= -self.g * self.dt**2 * (1 + 1e-12))  # ... sinks at most g dt^2

    def test_friction_at_its_bound_while_sliding(self, run):
        t_stop = self.v0 / (self.mu * self.g)
        sliding = run.t[1:] < t_stop - self.dt
        pn, pt = run.impulse_normal[sliding, 0], run.impulse_tangent[sliding, 0]
        assert np.allclose(pt, -self.mu * pn, rtol=1e-12)


@pytest.mark.parametrize("lift", [0.0, 20.0], ids=["pressed", "pulled"])
def test_rail_bilateral_friction(lift):
    """The rail's normal impulse bounds the friction, with either sign."""
    m, g, mu, push, v0, dt = 1.0, 9.81, 0.4, 1.0, 3.0, 1e-3
    scene = load_model("rail").build(v0=v0, mu=mu, push=push, lift=lift, m=m, g=g)
    run = nsdyn.simulate(scene, dt=dt, t_end=3.0, record_impulses=True)
    normal = m * g - lift
    decel = (mu * abs(normal) - push) / m
    assert decel > 0
    t_stop = v0 / decel
    v = run.velocity("x")
    sliding = run.t < t_stop - dt
    assert np.allclose(v[sliding], v0 - decel * run.t[sliding], atol=1e-10)
    assert np.all(v[run.t > t_stop + dt] == pytest.approx(0.0, abs=1e-12))
    # the constraint holds the mass on the rail, the normal impulse has the sign of N
    assert np.all(np.abs(run.coordinate("y")) < 1e-15)
    assert np.allclose(run.impulse_normal[:, 0], normal * dt, rtol=1e-10)
    # stuck: |push| <= mu |N|, the friction impulse balances the push exactly
    assert run.impulse_tangent[-1, 0] == pytest.approx(-push * dt, rel=1e-10)


class TestStickSlip:
    vb, mu, k, m, g, dt = 0.1, 0.3, 100.0, 1.0, 9.81, 1e-4

    @pytest.fixture(scope="class")
    @classmethod
    def run(cls):
        scene = load_model("stick_slip").build(v_belt=cls.vb, mu=cls.mu, k=cls.k, m=cls.m, g=cls.g)
        return nsdyn.simulate(scene, dt=cls.dt, t_end=1.0, record_impulses=True)

    def phases(self):
        w = np.sqrt(self.k / self.m)
        xs = self.mu * self.m * self.g / self.k
        assert w * xs > self.vb  # the set-up sticks
        t1 = np.arcsin(self.vb / (w * xs)) / w
        x1 = xs * (1 - np.cos(w * t1))
        t2 = t1 + (xs - x1) / self.vb
        return w, xs, t1, x1, t2

    def test_analytic_phases(self, run):
        w, xs, t1, x1, t2 = self.phases()
        t = run.t
        exact = np.where(
            t < t1,
            xs * (1 - np.cos(w * t)),
            np.where(t < t2, x1 + self.vb * (t - t1), xs + self.vb / w * np.sin(w * (t - t2))),
        )
        # first-order accurate at the phase switches: error O(vb dt)
        assert np.max(np.abs(run.coordinate("x") - exact)) < 5 * self.vb * self.dt

    def test_sticks_to_the_belt_in_the_stick_phase(self, run):
        _, _, t1, _, t2 = self.phases()
        stick = (run.t > t1 + 2 * self.dt) & (run.t < t2 - 2 * self.dt)
        assert stick.sum() > 100
        assert np.allclose(run.velocity("x")[stick], self.vb, atol=1e-12)
        # friction below its bound while sticking
        inner = stick[1:]
        pn, pt = run.impulse_normal[inner, 0], run.impulse_tangent[inner, 0]
        assert np.all(np.abs(pt) < self.mu * pn)


@pytest.mark.parametrize("solver", ["enum", "lemke"])
def test_ball_chain_resting_column_carries_its_weight(solver):
    """A resting column of n balls: contact i (0 = the floor) carries the n - i balls above it,
    an impulse of (n - i) m g dt per step, and nothing moves."""
    n, dt = 5, 1e-4
    scene = load_model("ball_chain").build(n=n)
    r, m, g = (scene.parameters[k] for k in ("r", "m", "g"))
    q0 = np.array([r + 2 * r * i for i in range(n)])
    traj = nsdyn.simulate(scene, dt=dt, steps=20, solver=solver, q0=q0, u0=np.zeros(n), record_impulses=True)
    expected = (n - np.arange(n)) * m * g * dt
    np.testing.assert_allclose(traj.impulse_normal, np.tile(expected, (20, 1)), rtol=1e-12)
    assert traj.active.all()
    np.testing.assert_allclose(traj.q[-1], q0, rtol=0, atol=1e-15)
    assert np.abs(traj.u).max() < 1e-15
