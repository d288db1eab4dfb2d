"""Kernels for scenes whose contact directions turn, and for a researcher's own laws.

The contract of docs/performance.md: on non-chaotic runs the same active sets,
statuses and counts, and states and impulses equal to a relative 1e-9. The
gaps of a turning body (a point on it against a line, two disks) are evaluated
by the same functions on both paths (nsdyn.kinematics); the kernel forms the
Delassus block of each step's active set and solves it with the shared
nsdyn.contact_step.solve_step, as the Python path does.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import warnings

import numpy as np
import pytest
from nsdyn.models import disks_in_a_box, rocking_block
from nsdyn.solvers import available, get_solver

import nsdyn
import nsdyn.compiled as compiled
from nsdyn.backends import compiled_backend

#: The registered solvers that declare a compiled form.
SOLVERS = [name for name in available() if get_solver(name).compiled_form() is not None]
RTOL = 1e-9
G = 9.81


def impacts(traj) -> int:
    """Impacts: a contact that closes with a positive impulse."""
    return int((traj.active[1:] & ~traj.active[:-1] & (traj.impulse_normal[1:] > 0)).sum())


def assert_agree(scene, solver: str, dt: float, steps: int, unique_impulses: bool = True):
    """Both paths over ``steps`` steps: the contract; returns the compiled trajectory.

    ``unique_impulses=False``: redundant contacts, whose impulses are not unique (the solver's
    vertex follows the rounding of its data, so each BLAS picks its own); their sum over the
    contacts is compared instead (the motion, which is unique, is compared as always)."""
    assert compiled.supports(scene, solver), compiled.explain(scene, solver)
    fast = compiled.simulate(scene, dt=dt, steps=steps, solver=solver, record_impulses=True)
    ref = nsdyn.simulate(scene, dt=dt, steps=steps, solver=solver, record_impulses=True)
    assert fast.settings["path"] == "compiled" and ref.settings["path"] == "python"
    np.testing.assert_array_equal(fast.active, ref.active)
    impulses = max(float(np.max(np.abs(ref.impulse_normal))), float(np.max(np.abs(ref.impulse_tangent))))
    # at rest, velocities are round-off: measured against gravity's change in one step
    scales = {"q": float(np.max(np.abs(ref.q))), "u": max(float(np.max(np.abs(ref.u))), G * dt)}
    for field in ("q", "u", "impulse_normal", "impulse_tangent"):
        a, b = getattr(fast, field), getattr(ref, field)
        if not unique_impulses and field.startswith("impulse"):
            a, b = a.sum(axis=1), b.sum(axis=1)
        assert float(np.max(np.abs(a - b))) <= RTOL * max(scales.get(field, impulses), 1e-300), field
    for field in ("steps", "contact_solves", "failures", "fallbacks"):
        assert getattr(fast.stats, field) == getattr(ref.stats, field), field
    if unique_impulses:  # (which of redundant contacts takes an impulse as it closes is not unique)
        assert impacts(fast) == impacts(ref)
    return fast


def energy(scene, traj, m: float) -> np.ndarray:
    """Kinetic plus gravitational energy [J] of each recorded state (``y`` the height of the centre)."""
    kinetic = 0.5 * np.einsum("ij,jk,ik->i", traj.u, scene.mass_matrix, traj.u)
    return kinetic + m * G * traj.q[:, scene.index("y")]


# -- the rocking block ---------------------------------------------------------------------------------
def test_rocking_block_rocks_on_the_kernel_as_on_the_reference_path():
    """Housner's block (restitution 0, sticking corners): the impacts move it from corner to corner."""
    scene = rocking_block.build(theta0=0.1)
    fast = assert_agree(scene, "enum", 1e-3, 700)
    assert impacts(fast) >= 2  # it rocked onto the left corner and back
    theta = fast.q[:, 2]
    assert theta.min() == pytest.approx(-0.1) and theta.max() > 0.0


@pytest.mark.parametrize("solver", SOLVERS)
def test_rocking_block_with_restitution_and_sliding_agrees(solver):
    """Restitution 0.5 and friction 0.3: the corners bounce and slip (tangential impulses on the bound)."""
    scene = rocking_block.build(theta0=0.2, e=0.5, mu=0.3)
    fast = assert_agree(scene, solver, 1e-3, 500)
    assert impacts(fast) >= 2
    assert np.ptp(fast.q[:, 0]) > 1e-3  # the block moved sideways: it slid


def test_rocking_block_released_past_its_critical_angle_falls():
    """Released at rest, the block rocks back below atan(b/h) and falls over beyond it (statics)."""
    b, h = 0.1, 0.3
    alpha = rocking_block.critical_angle(b, h)
    below = compiled.simulate(rocking_block.build(b=b, h=h, theta0=alpha - 0.02), dt=1e-3, t_end=1.5)
    above = compiled.simulate(rocking_block.build(b=b, h=h, theta0=alpha + 0.02), dt=1e-3, t_end=1.5)
    assert below.q[:, 2].max() > 0.0  # rocked back through upright
    assert above.q[:, 2].max() <= -(alpha + 0.02) + 1e-12  # never came back
    assert above.q[-1, 2] < -math.pi / 2  # lies on its side (the corners are its only contacts)


def test_rocking_block_energy_does_not_grow():
    """Mechanical energy does not increase for restitution <= 1.

    Frictionless, every impact conserves (e = 1) or dissipates (e < 1) energy
    and the step adds none: the energy stays within the rounding of the
    steps. With friction and e < 1, the step's drift along the pivot (first
    order in dt) is the only excess: it halves with the step.
    """
    eps = np.finfo(float).eps
    for e in (0.5, 1.0):
        scene = rocking_block.build(theta0=0.15, e=e, mu=0.0)
        traj = nsdyn.simulate(scene, dt=1e-3, t_end=0.8)
        E = energy(scene, traj, 1.0)
        assert np.max(E - E[0]) <= 10 * len(E) * eps * E[0]
        if e < 1.0:
            assert E[-1] < E[0] * (1 - 1e-3)  # the impacts dissipated
    scene = rocking_block.build(theta0=0.15, e=0.5, mu=1.0)
    excess = []
    for dt in (2e-4, 1e-4):
        E = energy(scene, compiled.simulate(scene, dt=dt, t_end=0.8), 1.0)
        excess.append(np.max(E - E[0]) / E[0])
        assert E[-1] < E[0]
    assert 0.0 <= excess[1] <= 0.75 * excess[0]


def test_turning_gaps_are_explained_as_compiled():
    """The rocking block and the rolling disk need nothing of the Python path."""
    from nsdyn.models import rolling_disk

    assert compiled.explain(rocking_block.build(), "enum") == []
    assert compiled.explain(rolling_disk.build(), "enum") == []


# -- two disks, springs on turning bodies -------------------------------------------------------------
def wheel_on_a_hub(centres_apart: float = 0.25) -> nsdyn.Scene:
    """A wheel (disk, x y theta) hung from a spring and damper at a point of its rim, falling on a
    fixed hub (a disk-disk contact with friction and restitution)."""
    b = nsdyn.SceneBuilder("wheel on a hub")
    wheel = b.rigid_body("wheel", mass=0.5, inertia=0.5 * 0.5 * 0.1**2, x="x", y="y", angle="theta")
    hub = b.ground()
    b.unilateral("hub", b.disk_gap("hub", hub, 0.1, wheel, 0.1), restitution=0.4, friction=0.5)
    b.gap("hang", b.fixed_point(0.05, 0.6), wheel.point(0.1, 0.0), normal=(0.0, -1.0))
    b.spring("spring", "hang", stiffness=200.0, rest=0.3)
    b.damper("damper", "hang", damping=0.5)
    b.constant_force("gravity", {"y": -0.5 * G})
    b.initial(q={"x": 0.03, "y": centres_apart}, u={"theta": 2.0})
    return b.build()


def test_disks_and_springs_on_turning_points_agree():
    scene = wheel_on_a_hub()
    fast = assert_agree(scene, "enum", 5e-4, 800)
    assert impacts(fast) >= 1 and np.any(fast.impulse_tangent != 0.0)


def test_coincident_disk_centres_fail_on_both_paths():
    b = nsdyn.SceneBuilder("coincident")
    disk = b.point_mass("disk", 1.0, x="x", y="y")
    b.unilateral("touch", b.disk_gap("touch", b.ground(), 0.1, disk, 0.1))
    b.initial(q={"y": 0.0})
    scene = b.build()
    for run in (nsdyn.simulate, compiled.simulate):
        with pytest.raises(nsdyn.ParameterError, match="coincide"):
            run(scene, dt=1e-3, steps=2)


# -- a researcher's own laws ----------------------------------------------------------------------------
def cubic(g, k, g0):
    """A hardening spring law [N]: ``-k (g - g0)^3``."""
    return -k * (g - g0) ** 3


def hunt_crossley(g, v, t, k, c):
    """A compliant contact [N]: ``k d^1.5 (1 - c v)`` for the penetration ``d = -g > 0``."""
    if g >= 0.0:
        return 0.0
    return k * (-g) ** 1.5 * (1.0 - c * v)


def pulse(t, a, f):
    """A drive [-]: ``a sin^2(2 pi f t)``."""
    return a * math.sin(2.0 * math.pi * f * t) ** 2


def soft_wall(g, k):
    return -k * g if g < 0.0 else 0.0


@dataclasses.dataclass(frozen=True)
class SoftWall(nsdyn.GapLaw):
    """A law class of a model file that brings its compiled function."""

    k: float

    def value(self, g):
        return soft_wall(g, self.k)

    def compiled_form(self):
        return soft_wall, (self.k,)


@dataclasses.dataclass(frozen=True)
class PythonOnly(nsdyn.GapLaw):
    """A law class without a compiled form."""

    k: float

    def value(self, g):
        return -self.k * g


def user_scene(law: nsdyn.GapLaw | None = None) -> nsdyn.Scene:
    b = nsdyn.SceneBuilder("own laws")
    m = b.point_mass("m", 1.0, x="x", y="y")
    gx = b.linear_gap("gx", {"x": 1.0})
    gy = b.gap("gy", b.fixed_point(), m.point())
    drive = nsdyn.FunctionSignal(pulse, (1.0, 2.0)) + 0.5
    b.gap_force("cubic", gx, nsdyn.FunctionLaw(cubic, (50.0, 0.1)), drive)
    b.gap_force("wall", gx, law or SoftWall(1e3))
    b.function_force("ground", gy, hunt_crossley, (1e5, 0.5))
    b.constant_force("gravity", {"y": -G})
    b.initial(q={"x": 0.3, "y": 0.2}, u={"x": -1.0})
    return b.build()


def test_a_researchers_laws_compile_and_agree():
    scene = user_scene()
    assert compiled.explain(scene, "enum") == []
    fast = compiled.simulate(scene, dt=1e-4, steps=6000)
    ref = nsdyn.simulate(scene, dt=1e-4, steps=6000)
    assert fast.settings["path"] == "compiled"
    for field in ("q", "u"):
        a, b = getattr(fast, field), getattr(ref, field)
        assert float(np.max(np.abs(a - b))) <= RTOL * float(np.max(np.abs(b))), field
    assert ref.q[:, 0].min() < 0.0 and ref.q[:, 1].min() < 0.0  # the wall and the ground acted
    # the laws' parameters are values of the kernel, not its structure: a sweep reuses it
    other = compiled.build(user_scene(SoftWall(2e3)), kind="trajectory")
    assert other.key == compiled.build(scene, kind="trajectory").key


def test_a_law_without_compiled_form_falls_back_with_its_name():
    scene = user_scene(PythonOnly(1e3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a query warns nothing
        assert not compiled.supports(scene, "enum")
    with pytest.warns(compiled.CompiledFallbackWarning, match="PythonOnly") as rec:
        assert compiled_backend(scene, "enum", "auto") is None  # the run's choice warns
    assert len(rec) == 1
    reasons = compiled.explain(scene, "enum")
    assert len(reasons) == 1 and "'wall'" in reasons[0] and "PythonOnly" in reasons[0]
    with pytest.raises(compiled.Unsupported, match="PythonOnly"):
        compiled.simulate(scene, dt=1e-3, steps=2)
    nsdyn.simulate(scene, dt=1e-3, steps=2)  # the reference path runs it


class _Table:
    k = 2.0


_table = _Table()


def opaque(t):
    return _table.k * t  # an attribute of a Python object: numba cannot compile it


def test_a_function_numba_cannot_compile_is_named():
    b = nsdyn.SceneBuilder("opaque")
    b.point_mass("m", 1.0, x="x")
    b.signal_force("push", {"x": 1.0}, nsdyn.FunctionSignal(opaque))
    scene = b.build()
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a query warns nothing
        assert not compiled.supports(scene, "enum")
    assert any("opaque" in r for r in compiled.explain(scene, "enum"))


def test_function_parameters_are_checked():
    with pytest.raises(nsdyn.ParameterError, match=r"params\[0\]"):
        nsdyn.FunctionLaw(cubic, (float("nan"), 0.1))
    with pytest.raises(nsdyn.ParameterError, match="callable"):
        nsdyn.FunctionSignal(3.0)
    b = nsdyn.SceneBuilder("bad")
    b.point_mass("m", 1.0, x="x")
    b.linear_gap("g", {"x": 1.0})
    b.function_force("f", "g", hunt_crossley, ("stiff", 0.5))
    with pytest.raises(nsdyn.ModelError, match="function force 'f'"):
        b.build()


def test_a_function_force_numba_cannot_compile_is_named_by_its_force():
    b = nsdyn.SceneBuilder("opaque force")
    m = b.point_mass("m", 1.0, x="x")
    b.function_force("drag", b.gap("g", b.fixed_point(), m.point(), normal=(1.0, 0.0)),
                     lambda g, v, t: _table.k * v)  # fmt: skip
    reasons = compiled.explain(b.build(), "enum")
    assert len(reasons) == 1 and reasons[0].startswith("function force 'drag'")


def test_a_shaken_block_per_period_agrees():
    """A periodic run: the block under a horizontal sine force, observables on a turning gap."""
    from nsdyn.observables import Extremum, GapExtremum, ImpactCount, VelocityExtremum
    from nsdyn.periodic import run_periodic

    b, h, m = 0.1, 0.3, 1.0
    sb = nsdyn.SceneBuilder("shaken block")
    block = sb.rigid_body("block", mass=m, inertia=m * (b**2 + h**2) / 3.0, x="x", y="y", angle="theta")
    for name, dx in (("left", -b), ("right", b)):
        gap = sb.gap(name, sb.fixed_point(), block.point(dx, -h))
        sb.unilateral(name, gap, restitution=0.2, friction=1.0)
    sb.constant_force("gravity", {"y": -m * G})
    sb.signal_force("shake", {"x": 1.0}, nsdyn.Sine(0.6 * m * G, 2.0))
    sb.period = 0.5
    sb.observable(GapExtremum("lift", "left", Extremum.MAX))
    sb.observable(ImpactCount("hits", "left"))
    sb.observable(VelocityExtremum("spin", "theta", Extremum.MAX_ABS))
    sb.initial(q={"y": h})
    scene = sb.build()
    kw = dict(steps_per_period=1000, transient_periods=0, record_periods=2)
    fast = run_periodic(scene, backend="compiled", **kw)
    ref = run_periodic(scene, backend="python", **kw)
    assert fast.settings["backend"] == "compiled"
    np.testing.assert_array_equal(fast.values[:, 1], ref.values[:, 1])
    assert ref.values[:, 1].sum() > 0 and ref.values[:, 0].max() > 1e-4  # it rocked and hit
    scale = np.max(np.abs(ref.values), axis=0)
    assert np.all(np.abs(fast.values - ref.values) <= RTOL * scale)


def test_two_turning_bodies_in_contact_agree():
    """Two pivoted rods whose tips meet: the gap has a rotation term for each body."""
    b = nsdyn.SceneBuilder("two rods")
    a = b.rigid_body("a", mass=1.0, inertia=0.1, angle="ta", position=(0.0, 0.0, 0.0))
    c = b.rigid_body("c", mass=1.0, inertia=0.1, angle="tc", position=(1.0, 0.0, 0.0))
    tips = b.gap("tips", a.point(0.55, 0.0), c.point(-0.55, 0.0), normal=(1.0, 0.0))
    b.unilateral("tips", tips, restitution=0.8, friction=0.3)
    b.constant_force("torques", {"ta": -0.5, "tc": 0.5})
    b.initial(q={"ta": 0.8, "tc": -0.8}, u={"ta": -2.0, "tc": 1.5})
    scene = b.build()
    assert scene.contact("tips").gap.rot_index.size == 2
    fast = assert_agree(scene, "enum", 1e-3, 800)
    assert impacts(fast) >= 1 and np.any(fast.impulse_tangent != 0.0)  # the tips met, with friction


def test_a_box_on_65_points_compiles_and_agrees():
    """A box lying on 65 points of its bottom side (frictionless, redundant contacts) runs on the
    kernel as on the reference path: the kernel of turning contacts wrote the active set as a bit
    mask of the unilateral contacts, whose 65th bit (2**64) numba cannot type ("Int value is too
    large"), so such a scene did not compile; it reports the active set of a failed step in
    ``act`` now, as the run-time active set does."""
    n = 65
    b = nsdyn.SceneBuilder("comb")
    box = b.rigid_body("box", 1.0, 0.01, x="x", y="y", angle="th")
    for i in range(n):
        gap = b.gap(f"c{i}", b.fixed_point(), box.point(-0.2 + 0.4 * i / (n - 1), -0.05))
        b.unilateral(f"c{i}", gap, restitution=0.5)
    b.constant_force("gravity", {"y": -G})
    b.initial(q={"y": 0.06, "th": 0.05}, u={"th": -1.0})
    assert_agree(b.build(), "lemke", 1e-3, 200, unique_impulses=False)


def test_a_turning_kernel_names_the_active_contacts_of_a_failed_step():
    """The failed step's active set comes from ``act``: the rocking block on its right corner,
    with pgs stopped after 3 iterations, fails at t = 0 naming that corner, on both paths."""
    scene = rocking_block.build(e=0.5)
    solver = get_solver("pgs", max_iter=3)
    messages = []
    for run in (compiled.simulate, nsdyn.simulate):
        with pytest.raises(nsdyn.StepFailure) as info:
            run(scene, dt=1e-4, steps=100, solver=solver)
        assert info.value.active == ("right",)
        messages.append(str(info.value))
    assert "(active contacts: right)" in messages[0]


def test_numba_compiles_a_kernel_with_a_raised_recursion_limit(monkeypatch):
    """numba's SSA pass recurses along a function's blocks: the kernel of a box on 40 points of its
    bottom side with friction (22 s, 1 GB to compile) went beyond Python's default recursion limit
    and the run ended in a bare RecursionError, on ``backend="auto"`` too. The compilation runs
    with the limit raised; past it, a ModelError says to run the scene on the reference path."""
    import nsdyn.compiled as package

    class Dispatcher:
        def __init__(self, fails):
            self.fails, self.limit = fails, None

        def compile(self, signature):
            self.limit = sys.getrecursionlimit()
            if self.fails:
                raise RecursionError("maximum recursion depth exceeded")

    before = sys.getrecursionlimit()
    works = Dispatcher(False)
    package._first_call("recursion-test-a", works, (1.0,))
    assert works.limit >= package.COMPILE_RECURSION_LIMIT and sys.getrecursionlimit() == before
    with pytest.raises(nsdyn.ModelError, match="backend='python'"):
        package._first_call("recursion-test-b", Dispatcher(True), (1.0,))
    assert sys.getrecursionlimit() == before

    # two threads compiling at once: the one that finishes first leaves the limit raised
    import threading

    class Waiting(Dispatcher):
        def __init__(self):
            super().__init__(False)
            self.inside, self.go = threading.Event(), threading.Event()

        def compile(self, signature):
            self.inside.set()
            assert self.go.wait(10)
            self.limit = sys.getrecursionlimit()

    first, second = Waiting(), Waiting()
    threads = [
        threading.Thread(target=package._first_call, args=(f"recursion-test-{k}", d, (1.0,)))
        for k, d in (("c", first), ("d", second))
    ]
    threads[0].start()
    assert first.inside.wait(10)
    threads[1].start()
    assert second.inside.wait(10)
    first.go.set()
    threads[0].join()
    second.go.set()
    threads[1].join()
    assert second.limit >= package.COMPILE_RECURSION_LIMIT and sys.getrecursionlimit() == before


def box_on_points(n: int, static: float | None = 0.6) -> nsdyn.Scene:
    """A box tilted and turning, landing on ``n`` points of its bottom side (redundant contacts once
    it lies flat) with Coulomb friction 0.4 and, by default, a static coefficient 0.6."""
    b = nsdyn.SceneBuilder(f"box on {n} points")
    box = b.rigid_body("box", 1.0, 0.4**2 / 12, x="x", y="y", angle="th")
    for i in range(n):
        gap = b.gap(f"c{i}", b.fixed_point(), box.point(-0.2 + 0.4 * i / (n - 1), -0.05))
        b.unilateral(f"c{i}", gap, restitution=0.3, friction=0.4, static_friction=static)
    b.constant_force("gravity", {"y": -G})
    b.initial(q={"y": 0.06, "th": 0.05}, u={"x": 0.2, "th": -1.0})
    return b.build()


@pytest.mark.parametrize("solver", ["lemke", "pgs"])
def test_disks_in_a_box_agree(solver):
    """Four spinning disks in a box (18 turning contacts: floor, walls and every pair, with friction):
    they hit the walls and each other, roll and come to rest on both paths alike."""
    scene = disks_in_a_box.build(n=4, width=0.5)
    assert len(scene.contacts) == 18
    fast = assert_agree(scene, solver, 1e-3, 600)
    touched = fast.active.any(axis=0)
    names = [c.name for c in scene.contacts]
    assert all(touched[names.index(f"floor{i}")] for i in range(4))
    assert any(touched[i] for i, n in enumerate(names) if n.startswith("d"))  # two disks met
    assert np.any(fast.impulse_tangent != 0.0)


def test_a_box_on_points_with_static_friction_agrees():
    """A box on 12 points of its bottom side with static friction: it lands, slides, sticks; the
    contacts are redundant once it lies flat (so the impulses' sum is compared, and not which
    contacts stick: the split of a redundant impulse is not unique)."""
    scene = box_on_points(12)
    fast = assert_agree(scene, "lemke", 1e-3, 500, unique_impulses=False)
    assert fast.stuck[-1].any() and abs(fast.u[-1, 0]) < 1e-9  # at rest at the end, stuck


def test_the_source_of_a_turning_kernel_does_not_grow_with_its_contacts():
    """The turning contacts are data and their step loops over it: the kernel of a box on 40 points
    has the lines of a box on 4 (whose compile took 22 s and 1 GB at 40 points when each contact
    had its own lines; benchmarks/bench_compile.py --scene comb), and its parameters are the
    contacts' data."""
    small, large = (compiled.build(box_on_points(n), "lemke", kind="trajectory") for n in (4, 40))
    assert len(small.source.splitlines()) == len(large.source.splitlines())
    assert large.contact_params.size > 5 * small.contact_params.size


def test_disks_in_a_box_end_on_the_floor_rolling():
    """Three disks dropped spinning into the box bounce, meet and end on the floor: each carries its
    weight (a floor impulse of m g dt a step), has no vertical velocity and rolls without
    slipping (v + r omega = 0), the only contacts closed those with the floor."""
    n, r, m, g, dt = 3, 0.05, 0.1, 9.81, 1e-3
    scene = disks_in_a_box.build(n=n, r=r, m=m, g=g)
    fast = compiled.simulate(scene, dt=dt, steps=4000, solver="lemke", record_impulses=True)
    names = [c.name for c in scene.contacts]
    floors = [names.index(f"floor{i}") for i in range(n)]
    assert sorted(np.nonzero(fast.active[-1])[0]) == floors
    np.testing.assert_allclose(fast.impulse_normal[-1, floors], m * g * dt, rtol=1e-9)
    q, u = fast.q[-1], fast.u[-1]
    assert np.all(np.abs(q[1::3] - r) < 1e-5) and np.all(np.abs(u[1::3]) < 1e-12)
    assert np.all(np.abs(u[0::3] + r * u[2::3]) < 1e-9)
    assert any(fast.active[:, names.index(p)].any() for p in ("d0d1", "d1d2", "d0d2"))  # they met
