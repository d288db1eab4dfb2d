"""Hard cases of the dynamics: impacts, redundant contacts, mass ratios, friction traps.

Each test states its expectation in its docstring (docs/hard-cases.md lists
them with their outcome). Tests run with every registered solver: a solver
that claims the problem's matrix class (``exact_for``) must succeed and meet
the reference; any other one must meet the reference or fail with a clear
:class:`~nsdyn.StepFailure`, never return a NaN or a wrong answer silently.
Cases whose cost forbids running every solver run only with those that claim
the class (the rest are skipped, saying so).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from nsdyn.models import (
    ball_chain,
    incline,
    newtons_cradle,
    painleve_rod,
    rocking_block,
    rolling_disk,
    stick_slip_oscillator,
)
from nsdyn.solvers import available, solver_class

import nsdyn

pytestmark = pytest.mark.hard

EPS = np.finfo(float).eps

#: Matrix classes of the LCPs a stepper builds: frictionless contacts give the Delassus
#: matrix (symmetric, positive definite for independent contacts, semidefinite for
#: redundant ones); friction gives the nonsymmetric standard form, for which only
#: methods exact for "any" LCP claim anything.
FRICTIONLESS = frozenset({"symmetric-pd", "symmetric-psd", "monotone", "P", "copositive-plus", "any"})
REDUNDANT = frozenset({"symmetric-psd", "monotone", "copositive-plus", "any"})
FRICTIONAL = frozenset({"any"})
#: A heavy body on a light one (mass ratio 1e6): the Delassus matrix is positive definite but its
#: condition number is 4e6 and the scaled impulses reach 1e6, so the rounding of w (1.5e-10) is above
#: the default tolerances (1e-10). Known limit: no solver is held to its claim; each must give the
#: right answer or a clear StepFailure (docs/hard-cases.md lists which do which).
ILL_CONDITIONED: frozenset[str] = frozenset()


def claims(name: str, classes: frozenset[str]) -> bool:
    """True if solver ``name`` declares itself exact on problems of ``classes``."""
    return bool(solver_class(name).exact_for & classes)


def run(scene, name, classes, **kwargs):
    """``nsdyn.simulate``; None for a clear StepFailure of a solver that does not claim ``classes``."""
    try:
        traj = nsdyn.simulate(scene, solver=name, **kwargs)
    except nsdyn.StepFailure:
        if claims(name, classes):
            raise
        return None
    assert np.all(np.isfinite(traj.q)) and np.all(np.isfinite(traj.u)), name
    return traj


def only_claimers(name: str, classes: frozenset[str]) -> None:
    if not claims(name, classes):
        pytest.skip(
            f"{name} does not claim {sorted(classes)} (exact for {sorted(solver_class(name).exact_for)})"
        )


def energy(scene, traj, g):
    """Kinetic plus gravitational energy [J] per recorded state (gravity along -y of every 'y*')."""
    kin = 0.5 * np.einsum("ki,ij,kj->k", traj.u, scene.mass_matrix, traj.u)
    pot = np.zeros_like(kin)
    for j, c in enumerate(scene.coordinates):
        if c.startswith("y"):
            pot += scene.mass_matrix[j, j] * g * traj.q[:, j]
    return kin + pot


# -- Zeno: the bouncing ball ---------------------------------------------------------------


def bouncing_ball(e, h0=0.05, m=1.0, g=9.81):
    from nsdyn.models import bouncing_ball as model

    return model.build(h0=h0, e=e, m=m, g=g)


@pytest.mark.parametrize("e", [0.0, 0.5, 0.9, 1.0])
@pytest.mark.parametrize("name", available())
def test_zeno_bouncing_ball(name, e):
    """Down to rest: no NaN, penetration below |v|max dt, rest near t1 (1+e)/(1-e); e = 1 keeps its energy.

    At rest, the velocity left by the last impacts decays by the factor e per
    step (Newton's law on the active contact).

    The accumulation time is met to within the bounces shorter than a step,
    whose total duration is ``dt e / (1 - e)``, plus one step per impact
    resolved at the step grid (two steps for each of the first few): bound
    ``(4 + 2 e / (1 - e)) dt``. For e = 1 the energy error is at most the
    weight times the penetration, ``m g v dt``.
    """
    h0, g, dt = 0.05, 9.81, 2e-3
    scene = bouncing_ball(e, h0=h0, g=g)
    t1 = math.sqrt(2 * h0 / g)
    v_max = g * t1
    t_end = 6 * t1 if e == 1.0 else t1 * (1 + e) / (1 - e) + 40 * dt
    traj = run(scene, name, FRICTIONLESS, dt=dt, t_end=t_end, record_impulses=True)
    assert traj is not None
    y = traj.q[:, 0]
    assert y.min() >= -v_max * dt
    if e == 1.0:
        E = energy(scene, traj, g)
        assert np.max(np.abs(E - E[0])) <= scene.mass_matrix[0, 0] * g * v_max * dt
        assert y.max() >= h0 * (1 - 1e-3)  # it keeps bouncing to its height
        return
    t_inf = t1 * (1 + e) / (1 - e)
    # rest: from the last step with the contact inactive on, it stays active
    inactive = np.nonzero(~traj.active[:, 0])[0]
    t_rest = traj.t[inactive[-1] + 1]
    assert abs(t_rest - t_inf) <= (4 + 2 * e / (1 - e)) * dt, (t_rest, t_inf)
    # at rest the contact stays active on the ball's O(dt) penetration (positions are not
    # projected), and each step's Newton law reverses and shrinks the velocity: |u| decays by e
    k = inactive[-1] + 2
    speed = np.abs(traj.u[k:, 0])
    assert np.all(speed[1:] <= e * speed[:-1] * (1 + 1e-9) + 1e-12 * v_max)


def test_zeno_at_wrmma_scales():
    """The same ball at the WRMMA's scales (1e-9 kg, um, uN) gives the same dimensionless trajectory.

    Heights in units of h0 and times in units of t1 agree to 1e-9 between
    1 m, 1 kg, 9.81 N and 1 um, 1e-9 kg, 1 uN: nothing in the step depends on
    the units (the activation tolerance is relative to the scene's length).
    """
    e, steps = 0.5, 400
    unit = bouncing_ball(e, h0=1.0, m=1.0, g=9.81)
    micro = bouncing_ball(e, h0=1e-6, m=1e-9, g=1e-6 / 1e-9)
    t1_u, t1_m = math.sqrt(2 / 9.81), math.sqrt(2e-6 / 1e3)
    a = nsdyn.simulate(unit, dt=t1_u / 100, steps=steps)
    b = nsdyn.simulate(micro, dt=t1_m / 100, steps=steps)
    np.testing.assert_allclose(b.q[:, 0] / 1e-6, a.q[:, 0], rtol=0, atol=1e-9)
    np.testing.assert_allclose(b.u[:, 0] * t1_m / 1e-6, a.u[:, 0] * t1_u, rtol=0, atol=1e-9)


def tumbling_box(length, mass):
    """A box (half sides 0.2 L, 0.1 L) thrown spinning onto a rough floor, on 5 contacts: its
    4 corners and the middle of its bottom side (redundant when it lies flat), restitution 0.3."""
    b, h, m = 0.2 * length, 0.1 * length, 2.0 * mass
    ts = math.sqrt(length)  # the time unit at g = 9.81 m/s^2
    sb = nsdyn.SceneBuilder("box")
    box = sb.rigid_body("box", m, m * (4 * b * b + 4 * h * h) / 12, x="x", y="y", angle="th")
    for i, (dx, dy) in enumerate([(-b, -h), (b, -h), (b, h), (-b, h), (0.0, -h)]):
        gap = sb.gap(f"c{i}", sb.fixed_point(), box.point(dx, dy), normal=(0.0, 1.0))
        sb.unilateral(f"c{i}", gap, restitution=0.3, friction=0.4)
    sb.constant_force("gravity", {"y": -m * 9.81})
    sb.initial(q={"y": 0.5 * length, "th": 0.4}, u={"x": 0.5 * length / ts, "th": 3.0 / ts})
    return sb.build(), ts


@pytest.mark.parametrize("length, mass", [(1e-9, 1e-20), (1e-9, 1.0), (1e-8, 1.0)])
def test_nanometre_scene_is_the_metre_scene(length, mass):
    """A tumbling box of nanometres lands and comes to rest as the same box of metres does.

    The activation tolerance is 2^-40 of the scene's length at every size: a
    floor of 1e-15 m, 1e-6 of a nanometre box, activated its corners 1e-15 m
    above the floor, so that it came to rest tilted by 2e-6 rad instead of
    1e-6 rad the other way, and lemke stopped on such a step (10 iterations,
    residual 7e-7). A chain of balls of 1e-11 m as well.
    """
    unit, ts_unit = tumbling_box(1.0, 1.0)
    small, ts = tumbling_box(length, mass)
    tol = unit.contacts[0].activation_tolerance
    assert small.contacts[0].activation_tolerance == pytest.approx(tol * length)
    a = nsdyn.simulate(unit, dt=1e-3 * ts_unit, steps=1500, solver="lemke")
    b = nsdyn.simulate(small, dt=1e-3 * ts, steps=1500, solver="lemke")
    scale = np.array([length, length, 1.0])
    np.testing.assert_allclose(b.q / scale, a.q, rtol=0, atol=1e-12)
    chain = [
        nsdyn.simulate(
            ball_chain.build(n=8, r=0.01 * s, m=m, h0=0.02 * s, delta=0.005 * s),
            dt=1e-4 * math.sqrt(s),
            steps=3000,
        )
        for s, m in ((1.0, 1.0), (length / 100, mass))
    ]
    np.testing.assert_allclose(chain[1].q / (length / 100), chain[0].q, rtol=0, atol=1e-12)


def test_restitution_with_friction_and_energy():
    """A box thrown spinning onto a rough floor: with tangent_restitution = restitution no impact
    gains energy; with tangent_restitution 0 (the default) one impact gains 8 % (docs/scenes.md)."""

    def box(e, e_t, w, vx):
        b, h, m = 0.2, 0.1, 2.0
        sb = nsdyn.SceneBuilder("box")
        body = sb.rigid_body("box", m, m * (4 * b * b + 4 * h * h) / 12, x="x", y="y", angle="th")
        for i, (dx, dy) in enumerate([(-b, -h), (b, -h), (b, h), (-b, h)]):
            gap = sb.gap(f"c{i}", sb.fixed_point(), body.point(dx, dy), normal=(0.0, 1.0))
            sb.unilateral(f"c{i}", gap, restitution=e, friction=0.6, tangent_restitution=e_t)
        sb.constant_force("gravity", {"y": -m * 9.81})
        sb.initial(q={"y": 0.5, "th": 0.4}, u={"x": vx, "th": w})
        return sb.build()

    def largest_gain(scene, dt):
        traj = nsdyn.simulate(scene, dt=dt, steps=1500, solver="lemke")
        u, y = traj.u, traj.q[:, 1]
        energy = 0.5 * np.einsum("ki,ij,kj->k", u, scene.mass_matrix, u) + 2.0 * 9.81 * y
        return np.diff(energy).max(), energy[0]

    dt = 1e-3
    for e in (0.5, 0.9, 0.99):
        for w, vx in ((-8.0, -1.0), (-3.0, -1.0), (3.0, 0.5), (8.0, 2.0)):
            gain, _ = largest_gain(box(e, e, w, vx), dt)
            assert gain <= 2.0 * (9.81 * dt) ** 2  # the midpoint's bound, m (g dt)^2
    gain, energy = largest_gain(box(0.9, 0.0, -3.0, -1.0), dt)
    assert gain > 0.05 * energy


# -- Newton's cradle ------------------------------------------------------------------------


@pytest.mark.parametrize("n", [3, 5, 10])
@pytest.mark.parametrize("r", [2.0**-7, 0.01])
@pytest.mark.parametrize("e", [1.0, 0.5])
@pytest.mark.parametrize("name", available())
def test_cradle_touching(name, e, r, n):
    """Touching balls: one simultaneous impact, u0 = ((1+e)/n - e) v0, the others (1+e) v0/n.

    Momentum exact to rounding, energy never gained (kept for e = 1); the
    answer does not depend on the radius (2^-7 is exact in binary, 0.01 is
    not: the activation tolerance closes the gaps that rounding opens).
    """
    v0, m, dt = 1.0, 0.1, 1e-4
    scene = newtons_cradle.build(n=n, r=r, m=m, e=e, v0=v0)
    traj = run(scene, name, FRICTIONLESS, dt=dt, steps=3)
    assert traj is not None
    u = traj.u[-1]
    want = np.full(n, (1 + e) * v0 / n)
    want[0] = ((1 + e) / n - e) * v0
    tol = solver_class(name).Options().tol
    np.testing.assert_allclose(u, want, rtol=0, atol=10 * tol * v0)
    assert abs(m * u.sum() - m * v0) <= 4 * n * EPS * m * v0
    E = 0.5 * m * np.sum(traj.u**2, axis=1)
    assert np.all(E <= E[0] * (1 + 1e-12))


@pytest.mark.parametrize("n", [3, 5, 10])
@pytest.mark.parametrize("name", available())
def test_cradle_with_gaps(name, n):
    """Gaps wider than v0 dt: a chain of binary impacts, a clean transfer u = (0, ..., 0, v0) for e = 1."""
    v0, m, dt = 1.0, 0.1, 1e-4
    delta = 3 * v0 * dt
    scene = newtons_cradle.build(n=n, r=0.01, m=m, e=1.0, v0=v0, delta=delta)
    steps = int(n * delta / (v0 * dt)) + 10
    traj = run(scene, name, FRICTIONLESS, dt=dt, steps=steps)
    assert traj is not None
    want = np.zeros(n)
    want[-1] = v0
    tol = solver_class(name).Options().tol
    np.testing.assert_allclose(traj.u[-1], want, rtol=0, atol=10 * tol * v0)
    assert np.all(np.abs(m * traj.u.sum(axis=1) - m * v0) <= 4 * n * EPS * m * v0)
    E = 0.5 * m * np.sum(traj.u**2, axis=1)
    assert np.all(E <= E[0] * (1 + 1e-12))


def test_cradle_compiled_path_activates_as_python():
    """The compiled kernel reads the same activation tolerance: same answer as the Python path."""
    compiled = pytest.importorskip("nsdyn.compiled")
    scene = newtons_cradle.build(n=3, r=0.01, e=1.0)
    assert compiled.supports(scene, "enum")
    a = nsdyn.simulate(scene, dt=1e-4, steps=20)
    b = compiled.simulate(scene, dt=1e-4, steps=20)
    np.testing.assert_allclose(b.u, a.u, rtol=0, atol=1e-12)
    np.testing.assert_allclose(b.u[-1], [-1 / 3, 2 / 3, 2 / 3], rtol=0, atol=1e-9)


# -- redundant contacts ----------------------------------------------------------------------


def box_on_four_contacts(drop=0.0, friction=0.0, b=0.2, h=0.1, m=2.0):
    sb = nsdyn.SceneBuilder("box4")
    box = sb.rigid_body("box", mass=m, inertia=m * (b**2 + h**2) / 3, x="x", y="y", angle="theta")
    for k, dx in enumerate((-b, -b / 3, b / 3, b)):
        gap = sb.gap(f"c{k}", sb.fixed_point(), box.point(dx, -h), normal=(0.0, 1.0))
        sb.unilateral(f"c{k}", gap, friction=friction)
    sb.constant_force("gravity", {"y": -m * 9.81})
    sb.initial(q={"x": 0.3, "y": h + drop})
    return sb.build()


@pytest.mark.parametrize("drop", [0.0, 1e-3])
@pytest.mark.parametrize("name", available())
def test_box_on_four_coplanar_contacts(name, drop):
    """A box on four coplanar contacts (Delassus of rank 2 for 4 rows): velocities unique, nothing breaks.

    Resting or dropped (e = 0), the box ends at rest, level, on the floor;
    the impulses are not unique but their sum carries the weight, m g dt.
    """
    m, dt = 2.0, 1e-3
    scene = box_on_four_contacts(drop=drop, m=m)
    steps = 40
    traj = run(scene, name, REDUNDANT, dt=dt, steps=steps, record_impulses=True)
    if traj is None:
        return
    u = traj.u[-1]
    assert np.max(np.abs(u)) <= 1e-6
    assert abs(traj.q[-1, 2]) <= 1e-9
    assert traj.q[-1, 1] >= 0.1 - math.sqrt(2 * 9.81 * drop + 1e-30) * dt - 9.81 * dt**2
    total = traj.impulse_normal[-1].sum()
    assert total == pytest.approx(m * 9.81 * dt, rel=1e-6)
    assert np.all(traj.impulse_normal >= -1e-9 * m * 9.81 * dt)


@pytest.mark.parametrize("name", available())
def test_duplicated_contacts(name):
    """A ball on two identical floor contacts moves exactly as on one (friction 0.3, e = 0.5, thrown
    sideways).
    """

    def scene(copies):
        b = nsdyn.SceneBuilder("dup")
        ball = b.point_mass("ball", 1.0, x="x", y="y")
        gap = b.gap("floor", b.fixed_point(), ball.point())
        for k in range(copies):
            b.unilateral(f"floor{k}", gap, restitution=0.5, friction=0.3)
        b.constant_force("gravity", {"y": -9.81})
        b.initial(q={"y": 0.01}, u={"x": 1.0})
        return b.build()

    one = run(scene(1), name, FRICTIONAL, dt=1e-3, steps=80)
    two = run(scene(2), name, FRICTIONAL, dt=1e-3, steps=80)
    if one is None or two is None:
        return
    tol = 10 * solver_class(name).Options().tol
    np.testing.assert_allclose(two.u, one.u, rtol=0, atol=max(tol, 1e-9))


# -- mass ratios -------------------------------------------------------------------------------


def stack(m_bottom, m_top, r=0.01, u_top=0.0, lift=0.0):
    b = nsdyn.SceneBuilder("stack")
    lo = b.point_mass("lo", m_bottom, y="y0")
    hi = b.point_mass("hi", m_top, y="y1")
    b.unilateral("floor", b.gap("floor", b.fixed_point(), lo.point(), offset=r), restitution=1.0)
    b.unilateral("between", b.gap("between", lo.point(), hi.point(), offset=2 * r), restitution=1.0)
    b.constant_force("gravity", {"y0": -m_bottom * 9.81, "y1": -m_top * 9.81})
    b.initial(q={"y0": r, "y1": 3 * r + lift}, u={"y1": u_top})
    return b.build()


@pytest.mark.parametrize("ratio", [1e-6, 1e6])
@pytest.mark.parametrize("name", available())
def test_resting_stack_with_mass_ratio(name, ratio):
    """Two balls stacked on the floor, mass ratio 1e6 either way: they stay at rest, impulses carry the
    weights.

    Or a clear StepFailure (condition number 1e6 either way)
    (:data:`ILL_CONDITIONED`).
    """
    m0, m1, dt = 1.0, ratio, 1e-3
    traj = run(
        stack(m0, m1),
        name,
        ILL_CONDITIONED,
        dt=dt,
        steps=30,
        record_impulses=True,
    )
    if traj is None:
        return
    np.testing.assert_allclose(traj.q[-1], [0.01, 0.03], rtol=0, atol=9.81 * dt**2)
    assert traj.impulse_normal[-1, 0] == pytest.approx((m0 + m1) * 9.81 * dt, rel=1e-6)
    assert traj.impulse_normal[-1, 1] == pytest.approx(m1 * 9.81 * dt, rel=1e-6)


@pytest.mark.parametrize("ratio", [1e-6, 1e6])
@pytest.mark.parametrize("name", available())
def test_impact_with_mass_ratio(name, ratio):
    """A ball of mass ratio 1e+-6 dropped on a resting one (e = 1): it rebounds, energy never gained.

    Or a clear StepFailure (:data:`ILL_CONDITIONED`).
    """
    m0, m1, dt = 1.0, ratio, 1e-4
    scene = stack(m0, m1, u_top=-1.0, lift=5e-4)
    traj = run(scene, name, ILL_CONDITIONED, dt=dt, steps=20)
    if traj is None:
        return
    E = energy(scene, traj, 9.81)
    assert np.all(E <= E[0] + 0.5 * (m0 + m1) * (9.81 * dt) ** 2 * len(E))
    # the floor is rigid: whichever ball is heavier, the top one rebounds at v0 (e = 1), then gravity
    t_end = traj.t[-1]
    assert 1.0 - 9.81 * t_end - 1e-9 <= traj.u[-1, 1] <= 1.0 + 1e-9


def test_heavy_on_light_with_a_tolerance_above_the_rounding():
    """The ill-conditioned stack is solved by enumeration once its tolerance is above cond(G) eps |z'|
    (3e-10).
    """
    solver = nsdyn.solvers.get_solver("enum", tol=1e-8)
    traj = nsdyn.simulate(stack(1.0, 1e6), dt=1e-3, steps=30, solver=solver, record_impulses=True)
    np.testing.assert_allclose(traj.q[-1], [0.01, 0.03], rtol=0, atol=9.81e-6)
    assert traj.impulse_normal[-1, 1] == pytest.approx(1e6 * 9.81e-3, rel=1e-6)


# -- friction ------------------------------------------------------------------------------------


@pytest.mark.parametrize("mu", [2.0, 10.0])
@pytest.mark.parametrize("name", available())
def test_large_friction_stops_a_sliding_block(name, mu):
    """A block thrown at v0 on a floor with mu up to 10 stops at t = v0/(mu g) and stays (never reverses)."""
    v0, g, dt = 1.0, 9.81, 1e-3
    b = nsdyn.SceneBuilder("slide")
    blk = b.point_mass("block", 1.0, x="x", y="y")
    b.unilateral("floor", b.gap("floor", b.fixed_point(), blk.point()), friction=mu)
    b.constant_force("gravity", {"y": -g})
    b.initial(u={"x": v0})
    t_stop = v0 / (mu * g)
    traj = run(b.build(), name, FRICTIONAL, dt=dt, t_end=t_stop + 20 * dt)
    if traj is None:
        return
    v = traj.u[:, 0]
    assert np.all(v >= -1e-9)
    moving = traj.t[v > 1e-9]
    assert abs(moving.max() + dt - t_stop) <= dt
    assert np.all(np.abs(traj.q[:, 1]) <= 1e-12)


#: The outcomes docs/hard-cases.md gives for the Painleve rod's tangential impact: these solvers give
#: the impact, these stop at their iteration cap in the first step (any other one: the impact or a
#: clear StepFailure).
PAINLEVE_IMPACT = frozenset(
    {"auto", "enum", "lemke", "pgs", "qp:clarabel", "qp:clarabel-native", "qp:osqp", "qp:osqp-native"}
)
PAINLEVE_CAPPED = frozenset({"newton-fb", "newton-min"})


@pytest.mark.parametrize("mu", [2.0, 10.0])
@pytest.mark.parametrize("name", available())
def test_painleve_rod_tangential_impact(name, mu):
    """Painleve's rod, mu > 4/3, sliding in the paradoxical direction: a tangential impact, or a clear
    failure, as docs/hard-cases.md says for each solver.

    At tan(theta) = 2 the sliding problem has no solution; the step's answer
    must be the sticking one: impulses that solve xi = 0 (computed here from
    the Jacobians), inside the cone, of order m v0 whatever dt (an impact,
    not a force), and the lower end stops.
    """
    for dt in (1e-3, 1e-4):
        scene = painleve_rod.build(mu=mu, v0=-1.0)
        if name in PAINLEVE_CAPPED:
            with pytest.raises(nsdyn.StepFailure, match="iteration cap reached") as err:
                nsdyn.simulate(scene, solver=name, dt=dt, steps=1)
            assert err.value.t == 0.0 and err.value.active == ("A",)
            continue
        traj = run(scene, name, FRICTIONAL, dt=dt, steps=1, record_impulses=True)
        if traj is None:
            assert name not in PAINLEVE_IMPACT, f"{name} is documented to give the impact"
            continue
        q0, u0 = scene.q0, scene.u0
        qM = q0 + 0.5 * dt * u0
        gap = scene.contacts[0].gap
        W = np.column_stack([gap.jacobian(qM), gap.tangent_jacobian(qM)])
        h = np.array([0.0, -9.81, 0.0])
        u_free = u0 + scene.inverse_mass @ h * dt
        G = W.T @ scene.inverse_mass @ W
        stick = np.linalg.solve(G, -W.T @ u_free)
        assert abs(stick[1]) < mu * stick[0]  # inside the cone: a valid sticking solution
        got = np.array([traj.impulse_normal[0, 0], traj.impulse_tangent[0, 0]])
        np.testing.assert_allclose(got, stick, rtol=1e-6)
        assert got[0] >= 0.25  # N s for m = 1 kg, v0 = 1 m/s: an impulse, not O(dt)
        assert abs(W[:, 1] @ traj.u[1]) <= 1e-6


def test_painleve_rod_newton_min_command_stops_at_t_0(tmp_path, capsys):
    """The command of docs/hard-cases.md: newton-min (compiled kernel) stops in the first step."""
    from nsdyn.cli import main

    out = tmp_path / "rod.csv"
    argv = ["simulate", "painleve_rod", "--solver", "newton-min", "--t-end", "0.01", "--dt", "1e-3"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "the step at t = 0 s was not solved (active contacts: A)" in err
    assert "solver 'newton-min': iteration cap reached" in err and "(compiled kernel)" in err
    assert len(out.read_text().splitlines()) == 2  # the header and the state at t = 0


@pytest.mark.parametrize("name", available())
def test_painleve_rod_consistent_direction_slides(name):
    """The same rod sliding the other way (no paradox) slides: normal impulse O(dt), friction at its bound."""
    dt = 1e-4
    traj = run(painleve_rod.build(mu=2.0, v0=1.0), name, FRICTIONAL, dt=dt, steps=2, record_impulses=True)
    if traj is None:
        return
    pn, pt = traj.impulse_normal[0, 0], traj.impulse_tangent[0, 0]
    assert 0 < pn <= 9.81 * dt
    assert pt == pytest.approx(-2.0 * pn, rel=1e-6)


@pytest.mark.parametrize(
    "theta, mu, mu_s",
    [
        (0.3, 0.5, None),
        (0.6, 0.5, None),
        (0.45, 0.3, 0.5),
        (0.52, 0.3, 0.5),
        (math.atan(10.0) - 0.01, 10.0, None),
    ],
)
@pytest.mark.parametrize("name", available())
def test_block_on_incline(name, theta, mu, mu_s):
    """From rest: sticks iff tan(theta) <= mu_s, else slides with g (sin(theta) - mu cos(theta)).

    ``mu_s`` given: static friction holds the block up to tan(theta) = mu_s;
    once it slides, the kinetic ``mu`` sets the acceleration. Position error
    at most one step's worth of velocity, a t dt.
    """
    g, dt, steps = 9.81, 2e-3, 100
    scene = incline.build(theta=theta, mu=mu, mu_s=mu_s, g=g)
    traj = run(scene, name, FRICTIONAL, dt=dt, steps=steps)
    if traj is None:
        return
    c, s = math.cos(theta), math.sin(theta)
    down = -(traj.q[:, 0] * c + traj.q[:, 1] * s)
    normal = -s * traj.q[:, 0] + c * traj.q[:, 1]
    sticks = math.tan(theta) <= (mu if mu_s is None else mu_s)
    a = 0.0 if sticks else g * (s - mu * c)
    t = traj.t
    np.testing.assert_allclose(down, 0.5 * a * t**2, rtol=0, atol=a * t[-1] * dt + 1e-12)
    assert np.all(np.abs(normal) <= 1e-12)


def tilted_block(x0, tolerance):
    theta = 0.3
    c, s = math.cos(theta), math.sin(theta)
    b = nsdyn.SceneBuilder("tilted")
    blk = b.point_mass("block", 1.0, x="x", y="y")
    plane = b.gap("plane", b.fixed_point(), blk.point(), normal=(-s, c))
    b.constant_force("gravity", {"y": -9.81})
    b.unilateral("plane", plane, friction=0.5, activation_tolerance=tolerance)
    b.initial(q={"x": x0, "y": x0 * s / c})
    return b.build(), c, s


def test_tilted_plane_no_creep():
    """A block at rest on a plane it sticks to neither creeps nor sinks, though rounding opens its gap.

    At x0 = 0.84359 the initial gap is +2.8e-17 m (one rounding); with the
    bare test g <= 0 the contact opens for a step and the block falls 0.9 mm
    into the plane and creeps 0.3 mm; with the default activation tolerance
    it does not move at all.
    """
    x0 = 0.8435897435897436
    scene, c, s = tilted_block(x0, None)
    assert 0 < scene.gaps["plane"].value(scene.q0) <= scene.contacts[0].activation_tolerance
    traj = nsdyn.simulate(scene, dt=1e-2, steps=200, record_impulses=True)
    assert traj.active.all()
    d = traj.q - scene.q0
    assert np.max(np.abs(d[:, 0] * c + d[:, 1] * s)) <= 1e-15
    bare, _, _ = tilted_block(x0, 0.0)
    creep = nsdyn.simulate(bare, dt=1e-2, steps=20)
    sink = -s * creep.q[:, 0] + c * creep.q[:, 1]
    assert sink.min() < -1e-4  # the trap the tolerance removes


@pytest.mark.parametrize("name", available())
def test_rolling_disk(name):
    """A disk thrown sliding rolls from t = v0/(3 mu g) on, at v = 2 v0/3 with v + omega R = 0."""
    only_claimers(name, FRICTIONAL)
    R, mu, v0, g, dt = 0.1, 0.5, 1.0, 9.81, 1e-3
    scene = rolling_disk.build(R=R, mu=mu, v0=v0, g=g)
    t_star = v0 / (3 * mu * g)
    traj = nsdyn.simulate(scene, dt=dt, t_end=t_star + 30 * dt)
    v, omega = traj.u[:, 0], traj.u[:, 2]
    slip = v + omega * R
    rolling = np.nonzero(np.abs(slip) <= 1e-9)[0]
    assert abs(traj.t[rolling[0]] - t_star) <= dt
    assert np.all(np.abs(slip[rolling[0] :]) <= 1e-9)
    np.testing.assert_allclose(v[rolling[0] :], 2 * v0 / 3, rtol=0, atol=mu * g * dt)
    np.testing.assert_allclose(traj.q[:, 1], R, rtol=0, atol=1e-12)


def roll_off_angle(k, dt, R=1.0, r=0.1, m=1.0, g=9.81, v0=0.5):
    """The angle [rad] from the top at which a disk leaves a fixed disk (last step with a normal impulse)."""
    b = nsdyn.SceneBuilder("roll_off")
    if k:
        disk = b.rigid_body("disk", m, inertia=k * m * r**2, x="x", y="y", angle="phi")
    else:
        disk = b.point_mass("disk", m, x="x", y="y")
    gap = b.disk_gap("hill", b.ground(), R, disk, r)
    b.unilateral("hill", gap, friction=10.0 if k else 0.0)
    b.constant_force("gravity", {"y": -m * g})
    b.initial(q={"y": R + r}, u={"x": v0, **({"phi": -v0 / r} if k else {})})
    traj = nsdyn.simulate(b.build(), dt=dt, t_end=1.2, record_impulses=True)
    phi = np.arctan2(traj.q[:, 0], traj.q[:, 1])
    pressing = np.nonzero(traj.impulse_normal[:, 0] > 0)[0]
    return phi[pressing[-1] + 1]


@pytest.mark.parametrize("k", [0.0, 0.5])
def test_disk_rolls_off_a_fixed_disk(k):
    """A disk (k = I/(m r^2) = 1/2, rolling) or a sliding point (k = 0) leaves a fixed disk where the
    reference says.

    From the top at speed v0: separation at
    cos(phi) = (2 + (1 + k) v0^2 / (g rho)) / (3 + k), rho = R + r (4/7 for a
    rolling cylinder from rest); the disk-disk gap's normal and tangent
    follow the line of centres. Separation is grazing (the normal impulse
    goes to zero, the contact opens and closes by a chord's sagitta per
    step), and the angle converges like sqrt(dt): the expectation is
    convergence, an error below 0.04 rad at dt = 1 ms and smaller than at 4 ms.
    """
    R, r, g, v0 = 1.0, 0.1, 9.81, 0.5
    want = math.acos((2 + (1 + k) * v0**2 / (g * (R + r))) / (3 + k))
    coarse = abs(roll_off_angle(k, 4e-3) - want)
    fine = abs(roll_off_angle(k, 1e-3) - want)
    assert fine < coarse
    assert fine <= 0.04


def test_disk_gap_kinematics():
    """The disk-disk gap's Jacobians are the derivative of the gap and the contact points' relative
    velocity."""
    b = nsdyn.SceneBuilder("gears")
    a = b.rigid_body("a", 1.0, 0.1, x="xa", y="ya", angle="pa")
    c = b.rigid_body("c", 2.0, 0.3, x="xc", y="yc", angle="pc")
    b.unilateral("mesh", b.disk_gap("mesh", a, 0.3, c, 0.5), friction=0.2)
    b.initial(q={"xa": 0.1, "ya": -0.2, "xc": 0.7, "yc": 0.4, "pa": 0.3, "pc": -1.0})
    scene = b.build()
    gap = scene.contacts[0].gap
    q = scene.q0
    fd = np.array([(gap.value(q + 1e-7 * e) - gap.value(q - 1e-7 * e)) / 2e-7 for e in np.eye(6)])
    np.testing.assert_allclose(gap.jacobian(q), fd, rtol=0, atol=1e-8)
    u = np.array([0.3, -0.1, 2.0, -0.4, 0.5, -1.5])  # xa ya pa xc yc pc
    ca, cc = q[[0, 1]], q[[3, 4]]
    n = (cc - ca) / np.linalg.norm(cc - ca)
    t = np.array([n[1], -n[0]])

    def point_velocity(v, omega, arm):
        return v + omega * np.array([-arm[1], arm[0]])

    va = point_velocity(u[[0, 1]], u[2], 0.3 * n)
    vc = point_velocity(u[[3, 4]], u[5], -0.5 * n)
    assert gap.tangent_jacobian(q) @ u == pytest.approx(t @ (vc - va), abs=1e-14)
    assert gap.jacobian(q) @ u == pytest.approx(n @ (vc - va), abs=1e-14)


# -- stick-slip ----------------------------------------------------------------------------------


def test_stick_slip_with_static_and_kinetic_friction(stick_slip_cycle):
    """mu_s > mu_k: the limit cycle x_k +- A, A = sqrt((x_s - x_k)^2 + (v_b/omega)^2), sticking 2 (x_s -
    x_k)/v_b.

    Tolerances: one step of belt travel and one step of slip motion, ``(v_b + omega A) dt``.
    """
    v_b, dt = 0.1, 2e-3
    traj = nsdyn.simulate(stick_slip_oscillator.build(v_belt=v_b), dt=dt, t_end=2.2)
    stick_slip_cycle(traj, np.abs(traj.u[:, 0] - v_b) <= 1e-9)


@pytest.mark.parametrize("name", available())
def test_chattering_stick_at_tiny_velocity(name):
    """A mass dragged by a belt at 1e-9 m/s: it sticks at the belt's speed, the contact never opens.

    The relative velocity is 1e-9 of the gravity velocity g dt: a naive
    velocity threshold would call this sliding and chatter between the two. The
    belt's speed is held to the solver's accuracy (its tolerance on g dt; exact for
    the solvers that finish with a support solve).
    """
    v_b, dt = 1e-9, 1e-3
    scene = stick_slip_oscillator.build(v_belt=v_b, mu_s=0.3, mu_k=0.3)
    traj = run(scene, name, FRICTIONAL, dt=dt, steps=100, record_impulses=True)
    if traj is None:
        return
    assert traj.active[1:].all()
    # stuck: the slip is zero to the solver's accuracy, its tolerance on the problem's velocity
    # scale g dt (chattering would slip by mu g dt, 1e8 times v_b)
    accuracy = 10 * nsdyn.solvers.get_solver(name).options.tol * 9.81 * dt
    np.testing.assert_allclose(traj.u[5:, 0], v_b, rtol=1e-6, atol=accuracy)
    assert np.all(np.abs(traj.impulse_tangent) <= 0.3 * traj.impulse_normal * (1 + 1e-9))


# -- the rocking block -------------------------------------------------------------------------------


@pytest.mark.parametrize("name", available())
def test_rocking_block_housner_ratio(name):
    """The block's angular velocity drops at the impact by Housner's ratio 1 - 1.5 sin^2(alpha).

    Bound: the change of omega by gravity within the impact step,
    ``m g R dt / I_O``, relative to omega (R the half diagonal, I_O about a corner).
    """
    only_claimers(name, FRICTIONAL)
    b, h, m, g, dt = 0.1, 0.3, 1.0, 9.81, 2e-3
    scene = rocking_block.build(b=b, h=h, m=m, theta0=0.1, mu=1.0, g=g)
    traj = nsdyn.simulate(scene, dt=dt, t_end=0.3, solver=name, record_impulses=True)
    omega = traj.u[:, 2]
    k = np.nonzero(traj.impulse_normal[:, 0] > 0)[0][0]  # the left corner's first impulse
    ratio = omega[k + 1] / omega[k]
    R = math.hypot(b, h)
    I_O = m * (b**2 + h**2) / 3 + m * R**2
    bound = m * g * R * dt / I_O / abs(omega[k])
    assert ratio == pytest.approx(rocking_block.housner_ratio(b, h), abs=bound)
    assert traj.impulse_normal[k, 1] == 0.0  # the old corner lifts


def test_new_parts_run_on_the_compiled_path():
    """Static friction, disk-line and disk-disk gaps run in the kernels (the paths compared in
    tests/test_compiled_static_friction.py)."""
    compiled = pytest.importorskip("nsdyn.compiled")
    assert compiled.explain(stick_slip_oscillator.build(), "enum") == []
    b = nsdyn.SceneBuilder("two_disks")
    a = b.point_mass("a", 1.0, x="xa", y="ya")
    c = b.point_mass("c", 1.0, x="xc", y="yc")
    b.unilateral("touch", b.disk_gap("touch", a, 0.1, c, 0.1))
    b.initial(q={"xc": 0.3})
    assert compiled.explain(b.build(), "enum") == []
    assert compiled.explain(rolling_disk.build(), "enum") == []


def test_activation_and_static_friction_are_validated():
    """A negative activation tolerance and mu_s < mu are model errors naming the parameter and the value."""
    b = nsdyn.SceneBuilder("bad")
    m = b.point_mass("m", 1.0, x="x", y="y")
    gap = b.gap("floor", b.fixed_point(), m.point())
    b.unilateral("one", gap, friction=0.5, static_friction=0.3)
    b.unilateral("two", gap, activation_tolerance=-1e-9)
    with pytest.raises(nsdyn.ModelError) as info:
        b.build()
    assert "`static_friction`" in str(info.value) and "0.3" in str(info.value)
    assert "`activation_tolerance`" in str(info.value) and "-1e-09" in str(info.value)
