"""Kernels that hold the coordinates in arrays (scenes with many coordinates) against the reference path.

A scene with more than ``codegen.ARRAY_COORDINATES`` coordinates gets a kernel whose
per-coordinate steps (the midpoint, the constant forces, the free velocity, the
update, the recording) are loops over arrays, and whose force elements, gaps and
observables index those arrays (``qm[3]``); a smaller scene keeps its scalar code.
The contract is that of docs/performance.md: the same active sets, impact counts,
statuses and counts, and states and impulses equal to a relative 1e-9 on a
non-chaotic horizon. Small scenes are also run with the threshold lowered to zero,
so that every kind of part (closed-form and unrolled contacts, bilateral
friction, turning bodies, a user force) is generated in array mode too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import nsdyn
import nsdyn.compiled as compiled
from nsdyn.compiled import codegen
from nsdyn.modelfile import load_model
from nsdyn.observables import Extremum, GapExtremum, ImpactCount, MeanVelocity, VelocityExtremum
from nsdyn.periodic import run_periodic

RTOL = 1e-9
G = 9.81


def closing_impacts(traj) -> np.ndarray:
    """Per step and contact: the contact closes with a positive impulse (an impact)."""
    return traj.active[1:] & ~traj.active[:-1] & (traj.impulse_normal[1:] > 0)


def column_error(a, b, floor: float = 0.0) -> float:
    """Largest difference of two arrays of records (rows) relative to each column's largest
    magnitude in ``b`` (at least ``floor``; 0 where both are 0)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    if a.ndim == 1:
        a, b = a[:, None], b[:, None]
    scale = np.maximum(np.abs(b).max(axis=0, initial=0.0), floor)
    diff = np.abs(a - b).max(axis=0, initial=0.0)
    return float(np.max(np.where(scale > 0, diff / np.where(scale > 0, scale, 1.0), diff), initial=0.0))


def assert_agree(scene, solver: str, dt: float, steps: int):
    """Both paths over ``steps`` steps, the contract, column by column; returns ``(compiled, reference)``."""
    assert compiled.supports(scene, solver), compiled.explain(scene, solver)
    fast, ref = (
        run(scene, dt=dt, steps=steps, solver=solver, record_impulses=True)
        for run in (compiled.simulate, nsdyn.simulate)
    )
    assert (fast.settings["path"], ref.settings["path"]) == ("compiled", "python")
    np.testing.assert_array_equal(fast.active, ref.active)
    np.testing.assert_array_equal(closing_impacts(fast), closing_impacts(ref))
    assert [getattr(fast.stats, f) for f in ("steps", "contact_solves", "failures", "fallbacks")] == [
        getattr(ref.stats, f) for f in ("steps", "contact_solves", "failures", "fallbacks")
    ]
    # at rest, a velocity is round-off: measured against gravity's change in one step
    assert column_error(fast.u, ref.u, floor=G * dt) <= RTOL
    for field in ("q", "impulse_normal", "impulse_tangent"):
        assert column_error(getattr(fast, field), getattr(ref, field)) <= RTOL, field
    return fast, ref


def is_array_kernel(source: str) -> bool:
    return "qm[j_a] = qs[j_a] + hdt * us[j_a]" in source and "qm0 = " not in source


@pytest.fixture
def arrays_everywhere(monkeypatch):
    """Every kernel generated in the test holds its coordinates in arrays."""
    monkeypatch.setattr(codegen, "ARRAY_COORDINATES", 0)


# -- the mode and the size of the source -----------------------------------------------------------
def _chain_source(n: int, kind: str, solver: str = "enum") -> str:
    scene = load_model("ball_chain").build(n=n)
    return codegen.generate(scene, compiled.solver_spec(solver), None, {}, kind=kind).source


@pytest.mark.parametrize("kind", ["trajectory", "both"])
def test_the_array_kernel_of_a_chain_does_not_grow_with_the_chain(kind):
    sizes = (codegen.ARRAY_COORDINATES + 1, 2 * codegen.ARRAY_COORDINATES + 3, 64, 200)
    lines = {}
    for n in sizes:
        source = _chain_source(n, kind)
        assert is_array_kernel(source), n
        lines[n] = len(source.splitlines())
    assert max(lines.values()) <= min(lines.values()) + 2, lines


def test_small_scenes_keep_their_scalar_code(models_dir):
    chain = _chain_source(codegen.ARRAY_COORDINATES, "trajectory")
    assert "qm0 = q0 + hdt * u0" in chain and not is_array_kernel(chain)
    wrmma = load_model(models_dir / "wrmma.py").build()
    assert wrmma.n <= codegen.ARRAY_COORDINATES
    source = codegen.generate(wrmma, compiled.solver_spec("enum")).source
    assert "qm0 = q0 + hdt * u0" in source and "qs" not in source and "pb0" not in source


# -- a large scene with every kind of force ---------------------------------------------------------
def stiffening(g, v, t, k, c):
    """A spring-damper law [N] that stiffens as the gap closes: ``-k g (1 + g^2 / 1e-4) - c v``."""
    return -k * g * (1.0 + g * g / 1e-4) - c * v


def pull(g, a):
    """An attraction [N] that fades with the gap: ``-a / (1 + (g / 0.01)^2)``."""
    return -a / (1.0 + (g / 0.01) ** 2)


def drag(q, u, t):
    """A user force [N]: quadratic air drag on the two coupled coordinates (the last two)."""
    out = np.zeros(q.shape[0])
    n = q.shape[0]
    out[n - 2] = -0.3 * u[n - 2] * abs(u[n - 2])
    out[n - 1] = -0.3 * u[n - 1] * abs(u[n - 1])
    return out


def burst(q, u, t):
    """A user force [N] that is infinite on coordinate 3."""
    out = np.zeros(q.shape[0])
    out[3] = math.inf
    return out


def block_drag(q, u, t):
    """A user force [N] on a block (x, y): quadratic drag and a small periodic push along x."""
    out = np.zeros(q.shape[0])
    out[0] = -0.5 * u[0] * abs(u[0]) + 0.1 * np.sin(3.0 * t)
    return out


def mixed_chain(n: int = 20) -> nsdyn.Scene:
    """A column of ``n`` balls on springs over a floor, with a damper, drives, laws of one's own, a
    user force, two coordinates with a coupled mass matrix, and observables (period 0.05 s)."""
    r, m, delta = 0.01, 0.01, 0.002
    b = nsdyn.SceneBuilder("mixed chain")
    balls = [b.point_mass(f"ball{i}", mass=m, y=f"y{i}") for i in range(n)]
    b.coordinates(["a", "b"], [[0.02, 0.005], [0.005, 0.01]])  # kg; M^-1 is not diagonal
    b.constant_force("gravity", {f"y{i}": -m * G for i in range(n)} | {"a": -0.02 * G})
    floor = b.gap("floor", b.fixed_point(), balls[0].point(), offset=r)
    b.unilateral("floor", floor, restitution=0.5)
    for i in range(n - 1):
        gap = b.gap(f"c{i}", balls[i].point(), balls[i + 1].point(), offset=2 * r)
        b.unilateral(f"c{i}", gap, restitution=0.5)
        b.spring(f"k{i}", gap, stiffness=40.0, rest=delta)
    b.damper("damper", "c0", damping=0.05)
    b.function_force("cushion", "floor", stiffening, (5.0, 0.01))
    b.gap_force("pull", f"c{n // 2}", nsdyn.FunctionLaw(pull, (0.02,)), nsdyn.Sine(1.0, 20.0))
    b.signal_force("drive", {f"y{n - 1}": 0.05}, nsdyn.Sine(1.0, 20.0, phase=0.3))
    b.signal_force("shake", {f"y{i}": 0.01 for i in range(n)}, nsdyn.SquareWave(1.0, 20.0))
    tie = b.linear_gap("tie", {"a": 1.0, f"y{n - 1}": -1.0}, constant=0.05)
    b.spring("tie", tie, stiffness=8.0)
    b.linear_gap("b_gap", {"b": 1.0, "a": -0.5})
    b.spring("b_spring", "b_gap", stiffness=3.0)
    b.user_force("drag", drag, acts_on=["a", "b"])
    b.period = 0.05
    b.observable(MeanVelocity("v_top", f"y{n - 1}"))
    b.observable(GapExtremum("closest", "c0", Extremum.MIN))
    b.observable(VelocityExtremum("fastest", "y0", Extremum.MAX_ABS))
    b.observable(ImpactCount("floor_hits", "floor"))
    y0 = {f"y{i}": r + 0.003 + i * (2 * r + delta) for i in range(n)}
    b.initial(q=y0 | {"a": y0[f"y{n - 1}"] - 0.05, "b": 0.0}, u={"b": 0.2})
    return b.build()


@pytest.mark.parametrize("solver", ["lemke", "pgs"])
def test_a_large_scene_with_every_force_kind_agrees(solver):
    scene = mixed_chain()
    assert scene.n > codegen.ARRAY_COORDINATES and compiled.explain(scene, solver) == []
    assert is_array_kernel(compiled.build(scene, solver, kind="trajectory").source)
    fast, ref = assert_agree(scene, solver, 1e-4, 800)
    assert closing_impacts(ref).sum() >= 3  # the floor and neighbours met
    assert np.ptp(ref.q[:, scene.index("b")]) > 1e-3  # the coupled coordinates moved


def test_a_large_scene_per_period_agrees():
    scene = mixed_chain()
    kw = dict(steps_per_period=250, transient_periods=0, record_periods=2)
    fast = run_periodic(scene, solver="lemke", backend="compiled", **kw)
    ref = run_periodic(scene, solver="lemke", backend="python", **kw)
    assert fast.settings["backend"] == "compiled" and fast.names == ref.names
    hits = ref.names.index("floor_hits")
    np.testing.assert_array_equal(fast.values[:, hits], ref.values[:, hits])
    assert ref.values[:, hits].sum() >= 1
    assert column_error(fast.values, ref.values) <= RTOL
    assert column_error(fast.q, ref.q) <= RTOL and column_error(fast.u, ref.u) <= RTOL
    np.testing.assert_array_equal(fast.active, ref.active)


def test_a_user_force_failure_names_the_force_in_array_mode():
    b = nsdyn.SceneBuilder("blow-up")
    for i in range(codegen.ARRAY_COORDINATES + 2):
        b.point_mass(f"m{i}", mass=1.0, x=f"x{i}")
    b.user_force("burst", burst, acts_on=["x3"])
    scene = b.build()
    with pytest.raises(nsdyn.StepFailure, match="user force 'burst' returned a non-finite value"):
        compiled.simulate(scene, dt=1e-3, steps=5)


# -- every kind of part in array mode ---------------------------------------------------------------
ARRAY_CASES = {
    # one frictionless contact: the closed form; impacts then rest
    "bouncing_ball": ("bouncing_ball", {}, "enum", 1e-3, 1500),
    # bilateral friction bounded by the normal impulse, whose sign changes (unrolled enumeration)
    "rail_lifted": ("rail", {"lift": 20.0, "push": 3.0}, "enum", 1e-3, 300),
    # friction against a moving surface and a spring
    "stick_slip": ("stick_slip", {}, "lemke", 1e-3, 800),
    # a turning body: gaps and directions evaluated in the step
    "rocking_block": ("rocking_block", {}, "enum", 1e-3, 800),
}


@pytest.mark.parametrize("case", sorted(ARRAY_CASES))
def test_small_scenes_in_array_mode_agree(arrays_everywhere, case):
    model, params, solver, dt, steps = ARRAY_CASES[case]
    scene = load_model(model).build(**params)
    assert is_array_kernel(compiled.build(scene, solver, kind="trajectory").source)
    fast, ref = assert_agree(scene, solver, dt, steps)
    if case == "rail_lifted":
        assert ref.stats.failures > 0  # the sign retry happened


def test_a_user_force_in_array_mode_agrees(arrays_everywhere):
    b = nsdyn.SceneBuilder("dragged block")
    block = b.point_mass("block", mass=1.0, x="x", y="y")
    floor = b.gap("floor", b.fixed_point(), block.point())
    b.constant_force("gravity", {"y": -G})
    b.unilateral("floor", floor, friction=0.2)
    b.user_force("drag", block_drag, acts_on=["x"])
    b.initial(u={"x": 2.0})
    scene = b.build()
    assert is_array_kernel(compiled.build(scene, "enum", kind="trajectory").source)
    assert_agree(scene, "enum", 1e-3, 400)
