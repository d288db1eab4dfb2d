"""Static friction (``static_friction``, mu_s) in the compiled kernels.

A contact that stuck in a step (its tangential impulse strictly inside its
bound, nsdyn.contact_step.sticking, the one test both paths call) has the
coefficient mu_s in the next step's bound; the stick state is carried from
step to step and, through ``stuck0`` / ``Trajectory.stuck_end``, from run to
run. The contract of docs/performance.md: the same active sets and stick
states in every step, the same counts, and states and impulses equal to a
relative 1e-9; and the physics of the exact solutions (the stick-slip limit
cycle, the block on an incline) on the compiled path.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
from nsdyn.models import incline, stick_slip_oscillator
from nsdyn.solvers import available, get_solver

import nsdyn
import nsdyn.compiled as compiled
from nsdyn.compiled.codegen import ARRAY_COORDINATES
from nsdyn.modelfile import load_model
from nsdyn.observables import MeanVelocity
from nsdyn.periodic import run_periodic
from nsdyn.signals import Sine

#: The registered solvers that declare a compiled form.
SOLVERS = [name for name in available() if get_solver(name).compiled_form() is not None]
RTOL = 1e-9
G = 9.81


def assert_agree(scene, solver: str, dt: float, steps: int, **kw):
    """Both paths over ``steps`` steps, the contract; returns ``(compiled, python)`` trajectories."""
    assert compiled.supports(scene, solver), compiled.explain(scene, solver)
    fast = compiled.simulate(scene, dt=dt, steps=steps, solver=solver, record_impulses=True, **kw)
    ref = nsdyn.simulate(scene, dt=dt, steps=steps, solver=solver, record_impulses=True, **kw)
    assert fast.settings["path"] == "compiled" and ref.settings["path"] == "python"
    np.testing.assert_array_equal(fast.active, ref.active)
    assert ref.stuck is not None and ref.stuck.shape == ref.active.shape
    np.testing.assert_array_equal(fast.stuck, ref.stuck)
    np.testing.assert_array_equal(fast.stuck_end, ref.stuck_end)
    impulses = max(float(np.max(np.abs(ref.impulse_normal))), float(np.max(np.abs(ref.impulse_tangent))))
    # at rest, positions and velocities are round-off: measured against gravity's work in one step
    scales = {
        "q": max(float(np.max(np.abs(ref.q))), G * dt**2),
        "u": max(float(np.max(np.abs(ref.u))), G * dt),
    }
    for field in ("q", "u", "impulse_normal", "impulse_tangent"):
        a, b = getattr(fast, field), getattr(ref, field)
        assert float(np.max(np.abs(a - b))) <= RTOL * max(scales.get(field, impulses), 1e-300), field
    for field in ("steps", "contact_solves", "failures", "fallbacks"):
        assert getattr(fast.stats, field) == getattr(ref.stats, field), field
    return fast, ref


def contact_step(scene, solver: str) -> str:
    """How the scene's kernel solves its contacts: "unrolled", "run-time" or "turning"."""
    source = compiled.build(scene, solver, kind="trajectory").source
    if "active_contacts(" in source:
        return "run-time"
    return "turning" if "step_views(" in source else "unrolled"


def test_every_bundled_model_compiles(models_dir):
    """``compiled.supports`` for every bundled model (defaults), and the incline with mu_s."""
    names = sorted(p.stem for p in models_dir.glob("*.py") if p.stem != "__init__")
    assert {"stick_slip_oscillator", "incline", "wrmma"} <= set(names)
    for name in names:
        scene = load_model(name).build()
        assert compiled.supports(scene, "enum"), (name, compiled.explain(scene, "enum"))
    with_static = incline.build(mu=0.3, mu_s=0.5)
    assert with_static.has_static_friction and compiled.explain(with_static, "enum") == []


# -- the stick-slip oscillator -------------------------------------------------------------------------


@pytest.mark.parametrize("solver", SOLVERS)
def test_stick_slip_oscillator_limit_cycle(solver, stick_slip_cycle):
    """Both paths agree, and the compiled run has the exact limit cycle of the model's docstring.

    x_k +- A, A = sqrt((x_s - x_k)^2 + (v_b/omega)^2), stuck for 2 (x_s - x_k) / v_b; tolerances
    one step of belt travel and slip motion, (v_b + omega A) dt, and 3 steps.
    """
    v_b, mu_s, mu_k, k, m, dt = 0.1, 0.4, 0.3, 100.0, 1.0, 2e-3
    scene = stick_slip_oscillator.build(v_belt=v_b, mu_s=mu_s, mu_k=mu_k, k=k, m=m, g=G)
    fast, ref = assert_agree(scene, solver, dt, 1100)
    # enum: a block per coefficient (mu_k, mu_s) unrolled; the others: the run-time active set
    assert contact_step(scene, solver) == ("unrolled" if solver == "enum" else "run-time")
    # the stick phases: the stick state (after each step) and the belt's velocity say the same
    stuck = np.concatenate([[False], fast.stuck[:, 0]])
    v = fast.u[:, 0]
    np.testing.assert_array_equal(stuck[6:], np.abs(v[6:] - v_b) <= 1e3 * get_solver(solver).options.tol)
    stick_slip_cycle(fast, stuck)


def test_one_coefficient_against_two():
    """mu_s matters on the compiled path: the limit cycle's amplitude is v_b / omega with one
    coefficient (Delta = 0), sqrt(Delta^2 + (v_b / omega)^2) with two."""
    v_b, omega, dt = 0.1, 10.0, 2e-3
    tol = 2 * (v_b + omega * 0.02) * dt
    one = compiled.simulate(stick_slip_oscillator.build(mu_s=0.3, mu_k=0.3), dt=dt, steps=1100)
    two = compiled.simulate(stick_slip_oscillator.build(mu_s=0.4, mu_k=0.3), dt=dt, steps=1100)
    late = one.t > 1.0
    assert np.ptp(one.q[late, 0]) == pytest.approx(2 * v_b / omega, abs=tol)
    assert np.ptp(two.q[late, 0]) == pytest.approx(2 * math.hypot(0.1 * G / 100.0, v_b / omega), abs=tol)


# -- the block on an incline --------------------------------------------------------------------------


@pytest.mark.parametrize(
    "theta, v0",
    [
        (0.45, 0.0),  # tan = 0.48 <= mu_s: held at rest
        (0.52, 0.0),  # tan = 0.57 > mu_s: slides from rest with the kinetic mu
        (0.45, 0.5),  # mu < tan <= mu_s, sliding: mu_s does not hold a sliding block
        (0.20, 0.5),  # tan < mu: slows down, stops, and stays
    ],
)
def test_incline(theta, v0):
    """Sticks from rest iff tan(theta) <= mu_s, else s'' = g (sin - mu cos) until the block stops.

    Position error at most a step's worth of velocity, (v0 + |a| t) dt.
    """
    mu, mu_s, dt, steps = 0.3, 0.5, 2e-3, 300
    scene = incline.build(theta=theta, mu=mu, mu_s=mu_s, v0=v0, g=G)
    fast, _ = assert_agree(scene, "enum", dt, steps)
    c, s = math.cos(theta), math.sin(theta)
    down = -(fast.q[:, 0] * c + fast.q[:, 1] * s)
    t = fast.t
    a = g_slope = G * (s - mu * c)
    if v0 == 0.0 and math.tan(theta) <= mu_s:
        a = 0.0
    t_stop = v0 / -a if a < 0 else math.inf
    tc = np.minimum(t, t_stop)
    want = v0 * tc + 0.5 * a * tc**2
    np.testing.assert_allclose(down, want, rtol=0, atol=(v0 + abs(g_slope) * t[-1]) * dt + 1e-12)
    assert np.all(np.abs(-s * fast.q[:, 0] + c * fast.q[:, 1]) <= 1e-12)  # on the plane
    held = fast.stuck[:, 0]
    if a == 0.0:
        assert held.all()
    elif a > 0:
        assert not held.any()
    else:  # stuck from the step in which it stops on
        first = int(np.argmax(held))
        assert held[first:].all() and not held[:first].any()
        assert abs(t[first + 1] - t_stop) <= 2 * dt


# -- scenes a researcher writes -----------------------------------------------------------------------


def two_blocks(period: float | None = None):
    """Two blocks joined by a spring: one on a belt, one on the floor with a given normal force (its
    bound mu N dt), a third mass on a frictional rail (bilateral, the bound mu |Lambda_N|) pushed
    across it by a sine, and a push on the second block."""
    b = nsdyn.SceneBuilder("two blocks")
    a = b.point_mass("a", 1.0, x="xa", y="ya")
    c = b.point_mass("c", 2.0, x="xc", y="yc")
    r = b.point_mass("r", 0.5, x="xr", y="yr")
    belt = b.gap("belt", b.fixed_point(), a.point())
    b.unilateral("belt", belt, friction=0.3, static_friction=0.5, surface_velocity=0.2)
    b.unilateral("floor", b.gap("floor", b.fixed_point(), c.point()), friction=0.2, static_friction=0.35,
                 normal_force=2.0 * G)  # fmt: skip
    b.bilateral("rail", b.gap("rail", b.fixed_point(), r.point()), friction=0.4)
    b.spring("ac", b.gap("ac", a.point(), c.point(), normal=(1.0, 0.0)), stiffness=40.0, rest=0.3)
    b.spring("wall", b.gap("wall", b.fixed_point(), a.point(), normal=(1.0, 0.0)), stiffness=20.0)
    b.constant_force("gravity", {"ya": -G, "yc": -2.0 * G})
    b.signal_force("push", {"xc": 1.0}, Sine(6.0, 2.0))  # (periodic with the scene's period 0.5 s)
    b.signal_force("across", {"yr": 1.0}, Sine(8.0, 4.0))
    b.constant_force("along", {"xr": 1.0})
    b.initial(q={"xc": 0.3})
    if period is not None:
        b.period = period
        b.observable(MeanVelocity("va", "xa"))
        b.observable(MeanVelocity("vc", "xc"))
    return b.build()


@pytest.mark.parametrize("solver", SOLVERS)
def test_two_blocks(solver):
    """Several contacts with static friction, a belt, a given normal force and bilateral friction."""
    scene = two_blocks()
    fast, ref = assert_agree(scene, solver, 1e-3, 1500)
    assert contact_step(scene, solver) == "run-time"
    assert fast.stuck[:, :2].any(axis=0).all() and not fast.stuck[:, :2].all(axis=0).any()  # stick and slip


def belts(n: int):
    """``n`` masses (2 n coordinates) in a row on belts, with static friction, joined by springs."""
    b = nsdyn.SceneBuilder(f"{n} belts")
    masses = [b.point_mass(f"m{i}", 1.0 + 0.1 * i, x=f"x{i}", y=f"y{i}") for i in range(n)]
    for i, mass in enumerate(masses):
        gap = b.gap(f"belt{i}", b.fixed_point(), mass.point())
        b.unilateral(f"belt{i}", gap, friction=0.3, static_friction=0.45, surface_velocity=0.1 * (i % 3))
        b.constant_force(f"gravity{i}", {f"y{i}": -(1.0 + 0.1 * i) * G})
    b.spring("anchor", b.gap("anchor", b.fixed_point(), masses[0].point(), normal=(1.0, 0.0)), stiffness=50.0)
    for i in range(n - 1):
        gap = b.gap(f"s{i}", masses[i].point(), masses[i + 1].point(), normal=(1.0, 0.0))
        b.spring(f"s{i}", gap, stiffness=30.0, rest=0.1)
    b.initial(q={f"x{i}": 0.1 * i for i in range(n)})
    return b.build()


def test_array_coordinates():
    """A kernel that holds its coordinates in arrays (more than ARRAY_COORDINATES of them)."""
    scene = belts(ARRAY_COORDINATES // 2 + 1)
    assert scene.n > ARRAY_COORDINATES
    fast, _ = assert_agree(scene, "lemke", 1e-3, 1200)  # (27 LCP unknowns: too many to enumerate)
    assert fast.stuck.any() and not fast.stuck.all()


def pushed_box(mu: float = 0.15, mu_s: float = 0.25):
    """A rigid box on its two bottom corners (turning contacts), pushed to and fro along the floor by a
    sine beyond the static limit (its moment does not tip it: F h < m g b)."""
    bx, h, m = 0.2, 0.1, 1.0
    sb = nsdyn.SceneBuilder("pushed box")
    box = sb.rigid_body("box", mass=m, inertia=m * (bx**2 + h**2) / 3.0, x="x", y="y", angle="theta")
    for name, dx in (("left", -bx), ("right", bx)):
        gap = sb.gap(name, sb.fixed_point(), box.point(dx, -h), normal=(0.0, 1.0))
        sb.unilateral(name, gap, friction=mu, static_friction=mu_s)
    sb.constant_force("gravity", {"y": -m * G})
    sb.signal_force("push", {"x": 1.0}, Sine(0.35 * m * G, 2.0))
    sb.initial(q={"y": h})
    return sb.build()


def test_turning_contacts():
    """The corners of a turning body: their rows are formed in each step (the callback's solve)."""
    scene = pushed_box()
    assert not scene.is_linear
    fast, _ = assert_agree(scene, "enum", 1e-3, 800)
    assert contact_step(scene, "enum") == "turning"
    stuck = fast.stuck
    assert stuck[0].any()  # at rest: mu_s from the first step (the load on either corner is degenerate)
    held = stuck.any(axis=1)
    assert held.any() and not held.all()  # held, and sliding


# -- continued runs -------------------------------------------------------------------------------------


@pytest.mark.parametrize("path", ["compiled", "python"])
def test_continued_run_equals_one_run(path):
    """A run continued from another's end state and stick state (``stuck0``) is the one long run."""
    scene = stick_slip_oscillator.build()
    run = compiled.simulate if path == "compiled" else nsdyn.simulate
    dt, steps = 2e-3, 1100
    whole = run(scene, dt=dt, steps=steps, record_impulses=True)
    held = np.nonzero(whole.stuck[:, 0] & (whole.t[1:] > 1.0))[0]
    n1 = int(held[held.size // 2]) + 1  # the break inside a stick phase
    n2 = steps - n1
    first = run(scene, dt=dt, steps=n1, record_impulses=True)
    assert first.stuck[-1, 0]
    t, q, u = first.final_state
    second = run(scene, dt=dt, steps=n2, t0=t, q0=q, u0=u, stuck0=first.stuck_end, record_impulses=True)
    np.testing.assert_array_equal(np.vstack([first.stuck, second.stuck]), whole.stuck)
    np.testing.assert_array_equal(np.vstack([first.active, second.active]), whole.active)
    for field in ("q", "u"):
        joined = np.vstack([getattr(first, field), getattr(second, field)[1:]])
        np.testing.assert_allclose(joined, getattr(whole, field), rtol=0, atol=RTOL * 0.5)
    np.testing.assert_array_equal(second.stuck_end, whole.stuck_end)


def test_continued_periodic_runs_equal_one_run():
    """Whole periods on both backends, continued with ``active0`` and ``stuck0``, are the one run."""
    scene = two_blocks(period=0.5)
    results = {}
    for backend in ("compiled", "python"):
        kw = dict(steps_per_period=200, backend=backend)
        whole = run_periodic(scene, transient_periods=2, record_periods=3, **kw)
        head = run_periodic(scene, transient_periods=2, record_periods=1, **kw)
        tail = run_periodic(
            scene, transient_periods=0, record_periods=2, q0=head.q, u0=head.u, active0=head.active,
            stuck0=head.stuck, **kw,
        )  # fmt: skip
        assert whole.settings["backend"] == backend
        np.testing.assert_allclose(np.vstack([head.values, tail.values]), whole.values, rtol=RTOL, atol=1e-12)
        np.testing.assert_array_equal(tail.stuck, whole.stuck)
        results[backend] = whole
    np.testing.assert_allclose(results["compiled"].values, results["python"].values, rtol=RTOL, atol=1e-12)
    np.testing.assert_array_equal(results["compiled"].stuck, results["python"].stuck)


def test_stuck0_is_checked():
    """A stick state of the wrong shape or type is an error naming ``stuck0``."""
    scene = stick_slip_oscillator.build()
    for run in (compiled.simulate, nsdyn.simulate):
        with pytest.raises(nsdyn.ParameterError, match="stuck0"):
            run(scene, dt=1e-3, steps=2, stuck0=np.zeros(2, dtype=bool))
        with pytest.raises(nsdyn.ParameterError, match="stuck0"):
            run(scene, dt=1e-3, steps=2, stuck0=[1.0])


#: A model file of the suite: a mass on a belt with static friction, on a spring, pushed by a sine.
PUSHED_MASS = Path(__file__).parent / "scenes" / "pushed_mass.py"



def test_sweep_carries_the_stick_state(tmp_path):
    """A continuation sweep hands each value's stick state to the next (and keeps it in its
    checkpoints): the values of both backends equal the chain of runs with ``stuck0``."""
    from nsdyn.checkpoints import BranchState
    from nsdyn.sweep import sweep

    path = PUSHED_MASS
    values = [0.05, 0.06, 0.07]  # belt velocities [m/s]
    settings = dict(steps_per_period=100, transient_periods=1, record_periods=2)
    model = load_model(str(path))

    def chain(carry: bool):
        q = u = active = stuck = None
        out = []
        for v in values:
            scene = model.build(v=v)
            start = stuck if carry else None
            r = run_periodic(scene, q0=q, u0=u, active0=active, stuck0=start, backend="python", **settings)
            q, u, active, stuck = r.q, r.u, r.active, r.stuck
            out.append(r.values)
        return np.array(out), stuck

    expected, stuck = chain(True)
    assert stuck is not None
    # the state matters: a mass stuck to the old belt slides on the new one, with mu_s in its first step
    assert np.max(np.abs(chain(False)[0] - expected)) > 1e-3
    for backend in ("compiled", "python"):
        where = tmp_path / backend
        result = sweep(str(path), "v", values, backend=backend, checkpoint_dir=where, **settings)
        got = result.branch("up")
        assert got.backend == backend
        np.testing.assert_allclose(got.values, expected, rtol=RTOL, atol=1e-12)
        (saved,) = where.glob("*.npz")
        state = BranchState.load(saved, got.branch.identity(), settings["record_periods"], len(values))
        np.testing.assert_array_equal(state.stuck, stuck)


def test_bilateral_contact_with_static_friction():
    """Static friction on a bilateral contact (the bound mu_s |Lambda_N|, the sign retry): made with
    ``dataclasses.replace`` (the builder offers ``static_friction`` on unilateral contacts only); the
    mass on the lifted rail slows down, stops and is held."""
    import dataclasses

    from nsdyn.models import rail

    scene = rail.build(lift=20.0, push=3.0, v0=0.5)
    sticky = dataclasses.replace(scene.contacts[0], static_friction=0.6)
    scene = dataclasses.replace(scene, contacts=(sticky,))
    assert scene.has_static_friction
    fast, ref = assert_agree(scene, "enum", 1e-3, 800)
    assert ref.stats.failures > 0  # the sign retry happened
    held = fast.stuck[:, 0]
    first = int(np.argmax(held))
    assert 0 < first and held[first:].all()
