"""Fuzzing scenes: the physical laws as properties over random parameters.

Hypothesis draws masses, stiffnesses, damping, restitution, friction, step
sizes and initial states; the properties are the contact laws at every step,
no energy gain in passive scenes beyond the bound the scheme allows
(docs/stepping.md: a separating contact still active at the midpoint gains at
most ``(1 - e) / (1 + e) m (g dt)^2 / 2`` per step, and friction whose sliding a
spring reverses within a step at most ``mu Lambda_N |gamma_T,A| / 2``), the
exact energy balance of the step, and finite results or a
clear error, exactly where the explicit step is unstable.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nsdyn.solvers import available, solver_class

import nsdyn
from nsdyn.errors import UnstableStep

pytestmark = pytest.mark.hard

#: Few examples: each runs a short simulation (the CI profile stays deterministic).
FUZZ = settings(max_examples=12, deadline=None)


def log_uniform(lo, hi):
    return st.floats(math.log10(lo), math.log10(hi)).map(lambda x: 10.0**x)


@st.composite
def ball_scenes(draw):
    """A point mass above a rough floor (and on a spring to an anchor, sometimes), with its parameters."""
    p = dict(
        m=draw(log_uniform(1e-6, 1e3)),
        e=draw(st.floats(0.0, 1.0)),
        mu=draw(st.sampled_from([0.0, 0.1, 1.0, 10.0])),
        y0=draw(st.floats(0.0, 0.05)),
        vx=draw(st.floats(-2.0, 2.0)),
        vy=draw(st.floats(-2.0, 2.0)),
        dt=draw(log_uniform(1e-5, 1e-2)),
        k=draw(st.sampled_from([0.0, 0.0, 1.0, 1e3, 1e6])),
    )
    b = nsdyn.SceneBuilder("fuzz_ball")
    ball = b.point_mass("ball", p["m"], x="x", y="y")
    b.constant_force("gravity", {"y": -p["m"] * 9.81})
    b.unilateral("floor", b.gap("floor", b.fixed_point(), ball.point()), restitution=p["e"], friction=p["mu"])
    if p["k"]:
        b.spring(
            "spring", b.gap("anchor", b.fixed_point(), ball.point(), normal=(1.0, 0.0)), stiffness=p["k"]
        )
    b.initial(q={"x": 0.01, "y": p["y0"]}, u={"x": p["vx"], "y": p["vy"]})
    return b.build(), p


def energy(p, traj):
    m = p["m"]
    return 0.5 * m * np.sum(traj.u**2, axis=1) + m * 9.81 * traj.q[:, 1] + 0.5 * p["k"] * traj.q[:, 0] ** 2


def assert_contact_laws(traj, p, tol):
    """Per step: Lambda_N >= 0, zero on open contacts, Coulomb's bound, Newton's law at velocity level."""
    lam_n, lam_t, act = traj.impulse_normal[:, 0], traj.impulse_tangent[:, 0], traj.active[:, 0]
    scale = p["m"] * (abs(p["vx"]) + abs(p["vy"]) + 9.81 * p["dt"] + 1e-12)
    assert np.all(lam_n >= -tol * scale)
    assert np.all(lam_n[~act] == 0) and np.all(lam_t[~act] == 0)
    assert np.all(np.abs(lam_t) <= p["mu"] * lam_n + tol * scale)
    xi = traj.u[1:, 1] + p["e"] * traj.u[:-1, 1]
    v = scale / p["m"]
    assert np.all(xi[act] >= -tol * v)
    assert np.all(np.abs(np.minimum(lam_n[act] / scale, xi[act] / v)) <= tol)


@FUZZ
@given(case=ball_scenes())
def test_fuzz_ball_laws_and_energy(case):
    """Contact laws every step; energy never above E0 plus the scheme's bound; finite or a clear error."""
    scene, p = case
    omega_dt = math.sqrt(p["k"] / p["m"]) * p["dt"]
    theta = 0.5 if p["k"] else None  # springs with theta = 1/2: their energy is kept, the bound holds
    traj = nsdyn.simulate(scene, dt=p["dt"], steps=60, record_impulses=True, theta=theta)
    assert np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.u)), omega_dt
    assert_contact_laws(traj, p, 1e-6)
    E = energy(p, traj)
    gain = 0.5 * (1 - p["e"]) / (1 + p["e"]) * p["m"] * (9.81 * p["dt"]) ** 2
    # a spring can reverse the sliding within a step; the friction impulse, opposing the end
    # velocity, then does work mu Lambda_N |gamma_T,A| / 2 on the start velocity (the midpoint
    # energy balance, E_E - E_A = Lambda^T (gamma_E + gamma_A) / 2)
    reversal = 0.5 * p["mu"] * traj.impulse_normal[:, 0] * np.abs(traj.u[:-1, 0]) if p["k"] else 0.0
    rounding = 1e-9 * (abs(E[0]) + p["m"] * (p["vx"] ** 2 + p["vy"] ** 2 + 1.0))
    assert np.all(np.diff(E) <= gain + reversal + rounding)
    # the balance itself, to rounding: the energy changes only by the contacts' impulses
    work = 0.5 * (
        traj.impulse_normal[:, 0] * (traj.u[1:, 1] + traj.u[:-1, 1])
        + traj.impulse_tangent[:, 0] * (traj.u[1:, 0] + traj.u[:-1, 0])
    )
    np.testing.assert_allclose(np.diff(E), work, rtol=0, atol=rounding + 1e-12 * np.max(np.abs(E)))


@settings(max_examples=4, deadline=None)
@given(case=ball_scenes())
@pytest.mark.parametrize("name", available())
def test_fuzz_ball_every_solver(name, case):
    """Every registered solver on the fuzzed ball: the laws hold, or a clear StepFailure where it does not
    claim the class.
    """
    scene, p = case
    theta = 0.5 if p["k"] else None
    frictional = p["mu"] > 0
    claims = bool(solver_class(name).exact_for & ({"any"} if frictional else {"symmetric-pd", "any"}))
    try:
        traj = nsdyn.simulate(scene, dt=p["dt"], steps=30, solver=name, record_impulses=True, theta=theta)
    except nsdyn.StepFailure:
        assert not claims
        return
    assert np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.u))
    assert_contact_laws(traj, p, 1e-5)


@FUZZ
@given(
    m=log_uniform(1e-9, 1e3),
    omega=log_uniform(1.0, 1e6),
    zeta=st.sampled_from([0.0, 0.01, 0.5, 2.0]),
    omega_dt=st.floats(0.1, 10.0),
)
def test_fuzz_explicit_stability_is_refused_exactly_where_it_fails(m, omega, zeta, omega_dt):
    """UnstableStep exactly when (omega dt)^2 + 2 c dt / m >= 4 (the explicit midpoint step's Jury bound).

    Derived here, independently of nsdyn.stability: the step on a mass-spring-damper
    has det = 1 - c dt/m and trace 2 - (omega dt)^2 - c dt/m; otherwise the run
    stays finite and bounded.
    """
    k, c = m * omega**2, 2 * zeta * omega * m
    dt = omega_dt / omega
    b = nsdyn.SceneBuilder("fuzz_oscillator")
    mass = b.point_mass("mass", m, x="x")
    gap = b.gap("spring", b.fixed_point(), mass.point(), normal=(1.0, 0.0))
    b.spring("spring", gap, stiffness=k)
    if c:
        b.damper("damper", gap, damping=c)
    b.initial(q={"x": 1e-3})
    scene = b.build()
    margin = omega_dt**2 + 2 * c * dt / m - 4
    if abs(margin) < 1e-6:
        return  # on the boundary: either answer is right
    try:
        traj = nsdyn.simulate(scene, dt=dt, steps=200)
    except UnstableStep as exc:
        assert margin > 0, str(exc)
        assert "omega*dt" in str(exc)
        return
    assert margin < 0
    x = traj.q[:, 0]
    assert np.all(np.isfinite(x))
    # energy of leapfrog stays within (1 - (omega dt / 2)^2)^-1 of the start (damping only lowers it)
    bound = 1e-3 / math.sqrt(max(1 - (omega_dt / 2) ** 2, 1e-12))
    assert np.max(np.abs(x)) <= bound * (1 + 1e-6) + 1e-12 or zeta >= 1.0
