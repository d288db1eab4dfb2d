"""The compiled kernels (nsdyn.compiled) against the Python path (MoreauMidpoint).

The contract (docs/performance.md): on non-chaotic runs the same active sets,
impact counts, statuses and statistics, and states, impulses and observables
equal to a relative 1e-9 over the tested horizon. Both paths call the same
compiled contact step; what differs is the order of the scene's own sums.
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import nsdyn
import nsdyn.compiled as compiled
from nsdyn.errors import ParameterError
from nsdyn.modelfile import load_model
from nsdyn.periodic import run_periodic

RTOL = 1e-9
L, H = 150e-6, 50e-6


def max_rel(a, b) -> float:
    """Largest difference between two arrays relative to their magnitude (0 where both are 0).

    The magnitude of a vector is its largest entry; of an array of records (rows) the largest
    entry of each column. A quantity at rest, whose value is the round-off of its neighbours
    (a velocity of 1e-19 m/s beside one of 0.05 m/s), is measured against its neighbours.
    """
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    assert a.shape == b.shape
    mag = np.maximum(np.abs(a), np.abs(b))
    scale = mag.max() if mag.ndim <= 1 else mag.max(axis=tuple(range(mag.ndim - 1)), keepdims=True)
    scale = np.broadcast_to(scale, a.shape)
    diff = np.abs(a - b)
    with np.errstate(invalid="ignore", divide="ignore"):
        rel = np.where(scale > 0, diff / scale, 0.0)
    return float(rel.max()) if rel.size else 0.0


@pytest.fixture(scope="module")
def wrmma(models_dir):
    return load_model(models_dir / "wrmma.py")


WRMMA_CASES = {
    "tethered": (dict(tethered=True, f_ratio=1.0), {"x2": L + 2e-6}, {"x2": -1.0}),
    "unclamped": (
        dict(Fc=0.0, beta=10.0, B=5e-3, f_ratio=1.1),
        {"x1": 0.0, "y1": H / 2, "x2": L + 2e-6},
        {"x2": -1.0},
    ),
    "clamped": (dict(phi=np.pi, B=5e-3, f_ratio=1.1), {"x1": 0.0, "y1": H / 2, "x2": L + 2e-6}, {"x2": -1.0}),
}


@pytest.mark.parametrize("case", sorted(WRMMA_CASES))
def test_wrmma_periodic_equals_python(wrmma, case):
    params, q0, u0 = WRMMA_CASES[case]
    scene = wrmma.build(**params)
    # the untethered impacts happen in the first period; the tethered hammer keeps hitting
    transient = 1 if case == "tethered" else 0
    kw = dict(steps_per_period=500, transient_periods=transient, record_periods=3, q0=q0, u0=u0)
    fast = run_periodic(scene, backend="compiled", **kw)
    ref = run_periodic(scene, backend="python", **kw)
    assert fast.settings["backend"] == "compiled"
    assert ref.settings["backend"] == "python"
    assert fast.names == ref.names
    assert ref.values[:, ref.names.index("impacts")].sum() > 0  # the impact code ran
    assert max_rel(fast.values, ref.values) <= RTOL
    assert max_rel(fast.q, ref.q) <= RTOL
    assert max_rel(fast.u, ref.u) <= RTOL
    assert np.array_equal(fast.active, ref.active)
    assert_same_stats(fast.stats, ref.stats)


def assert_same_stats(a, b) -> None:
    """Equal counts of steps, solves, failures and fallbacks; iterations within a few; the largest
    residual (a rounding-level number) within the solver's scale."""
    for field in ("steps", "contact_solves", "failures", "fallbacks"):
        assert getattr(a, field) == getattr(b, field), field
    # a warm start's support decided at the level of round-off can cost one try more or less
    assert abs(a.solver_iterations - b.solver_iterations) <= 2 + 0.01 * b.solver_iterations
    assert abs(a.max_residual - b.max_residual) <= 1e-12


def test_auto_backend_uses_the_kernel(wrmma):
    scene = wrmma.build(tethered=True)
    result = run_periodic(scene, steps_per_period=100, transient_periods=0, record_periods=1)
    assert result.settings["backend"] == "compiled"


def _compare_trajectories(scene, solver, dt, steps, **kw):
    fast = compiled.simulate(scene, dt=dt, steps=steps, solver=solver, record_impulses=True, **kw)
    ref = nsdyn.simulate(scene, dt=dt, steps=steps, solver=solver, record_impulses=True, **kw)
    assert fast.settings["path"] == "compiled"
    assert max_rel(fast.t, ref.t) == 0.0
    for name in ("q", "u", "impulse_normal", "impulse_tangent"):
        assert max_rel(getattr(fast, name), getattr(ref, name)) <= RTOL, name
    assert np.array_equal(fast.active, ref.active)
    assert_same_stats(fast.stats, ref.stats)
    return fast, ref


SIMULATE_CASES = {
    # impacts, then the Zeno accumulation and rest on the floor
    "bouncing_ball": ("bouncing_ball", {}, 1e-3, 2500),
    # a frictional unilateral contact: sliding, then stuck
    "sliding_block": ("sliding_block", {}, 1e-3, 600),
    # bilateral friction bounded by the normal impulse, whose sign changes (sign retry)
    "rail_lifted": ("rail", {"lift": 20.0, "push": 3.0}, 1e-3, 400),
    # friction against a moving surface and a spring
    "stick_slip": ("stick_slip", {}, 1e-3, 1500),
}


@pytest.mark.parametrize("case", sorted(SIMULATE_CASES))
def test_simulate_equals_python_enum(case):
    model, params, dt, steps = SIMULATE_CASES[case]
    scene = load_model(model).build(**params)
    fast, ref = _compare_trajectories(scene, "enum", dt, steps)
    if case == "rail_lifted":
        assert ref.stats.failures > 0  # the sign retry happened


@pytest.mark.parametrize("solver", ["lemke", "pgs"])
def test_simulate_equals_python_iterative_and_pivoting(solver):
    # (whole WRMMA sweeps with these solvers: benchmarks/validate_sweep.py --solver NAME)
    fast, ref = _compare_trajectories(load_model("rail").build(lift=20.0, push=3.0), solver, 1e-3, 300)
    assert ref.stats.failures > 0


#: The solvers that run in the kernels (from the registry).
COMPILED_SOLVERS = [
    name for name in nsdyn.solvers.available() if nsdyn.solvers.get_solver(name).compiled_form() is not None
]
#: A chain of balls dropped onto the floor: every contact closes within 600 steps of 0.1 ms
#: (impacts up and down the column), with contact problems of up to n rows.
CHAIN = dict(h0=0.001, delta=0.0002, e=0.5)


@pytest.mark.parametrize("run", [nsdyn.simulate, compiled.simulate])
def test_a_problem_too_large_for_enum_says_its_size_on_both_paths(run):
    """17 balls closing at once: 17 rows, beyond enum's max_size of 16. Both paths' StepFailure
    gives the size, the limit and the other solvers (the kernel's said only "too large")."""
    scene = load_model("ball_chain").build(n=17, **CHAIN)
    with pytest.raises(nsdyn.StepFailure) as info:
        run(scene, dt=1e-4, steps=600, solver="enum")
    assert "too large for this solver (n = 17 > max_size = 16" in str(info.value)
    assert "'auto' picks by size" in str(info.value)


def test_supports_names_an_unknown_solver_as_the_run_would():
    """A query with a solver name that is not registered raises what the run would raise (before,
    ``supports`` answered False and hid the typo); a solver without a compiled form is False."""
    scene = load_model("bouncing_ball").build()
    with pytest.raises(nsdyn.solvers.SolverNotFound, match="no solver named 'lemkee'"):
        compiled.supports(scene, "lemkee")
    assert not compiled.supports(scene, "qp:osqp") and compiled.supports(scene, "lemke")


@pytest.mark.parametrize("solver", COMPILED_SOLVERS)
def test_a_chain_of_20_balls_compiles_and_agrees(solver):
    scene = load_model("ball_chain").build(n=20, **CHAIN)
    assert compiled.supports(scene, solver) and compiled.explain(scene, solver) == []
    if solver == "enum":  # 2**20 supports: enumeration refuses the closed column (max_size)
        scene = load_model("ball_chain").build(n=8, **CHAIN)
    fast, ref = _compare_trajectories(scene, solver, 1e-4, 600)
    assert ref.active.any(axis=0).all() and ref.active.sum(axis=1).max() == scene.n  # all closed at once
    # impacts counted alike: contacts that close with a positive impulse
    opened = ~ref.active[:-1] & ref.active[1:] & (ref.impulse_normal[1:] > 0)
    assert opened.sum() >= scene.n and np.array_equal(
        ~fast.active[:-1] & fast.active[1:] & (fast.impulse_normal[1:] > 0), opened
    )


def test_run_time_kernels_grow_as_loops():
    """Many contacts: no block per active set, the generated source grows with n, not 2**n."""
    sizes = {}
    for n in (8, 64):
        scene = load_model("ball_chain").build(n=n)
        source = compiled.build(scene, "lemke").source
        assert "aset ==" not in source and "for j_rt in range" in source
        sizes[n] = len(source.splitlines())
    assert sizes[64] < 10 * sizes[8]


def test_run_time_kernel_periodic_with_observables_agrees(wrmma):
    # eight hammers: more unilateral contacts than are enumerated; the impact counts and gap
    # extrema read the run-time active set's arrays
    scene = wrmma.build(n_hammers=8, Fc=0.0, beta=10.0, B=5e-3, f_ratio=1.1)
    assert "aset ==" not in compiled.build(scene, "enum").source
    u0 = np.zeros(scene.n)
    for i in range(8):
        u0[scene.index(f"x{i + 2}")] = -1.0  # every hammer thrown at the body
    run = dict(steps_per_period=200, transient_periods=0, record_periods=3, u0=u0)
    for solver in ("enum", "lemke"):
        fast = run_periodic(scene, solver=solver, backend="compiled", **run)
        ref = run_periodic(scene, solver=solver, backend="python", **run)
        assert fast.settings["backend"] == "compiled" and fast.names == ref.names
        impacts = [k for k, name in enumerate(ref.names) if name.startswith("impacts_")]
        assert ref.values[:, impacts].sum() >= 8  # each hammer hit the body
        np.testing.assert_array_equal(fast.values[:, impacts], ref.values[:, impacts])
        assert max_rel(fast.values, ref.values) <= RTOL
        assert max_rel(fast.q, ref.q) <= RTOL and max_rel(fast.u, ref.u) <= RTOL
        assert np.array_equal(fast.active, ref.active)
        assert_same_stats(fast.stats, ref.stats)


def test_run_time_kernel_failure_names_the_active_contacts():
    scene = load_model("ball_chain").build(n=8, **CHAIN)
    solver = nsdyn.solvers.get_solver("pgs", max_iter=1)
    with pytest.raises(nsdyn.StepFailure) as ref:
        nsdyn.simulate(scene, dt=1e-4, steps=600, solver=solver)
    with pytest.raises(nsdyn.StepFailure) as fast:
        compiled.simulate(scene, dt=1e-4, steps=600, solver=solver)
    assert fast.value.active == ref.value.active and fast.value.t == ref.value.t
    assert "compiled kernel" in str(fast.value)


def test_sweep_values_share_one_kernel(wrmma):
    a = compiled.build(wrmma.build(Fc=0.0, f_ratio=1.0, B=5e-3))
    b = compiled.build(wrmma.build(Fc=0.0, f_ratio=1.3, B=3e-3, beta=100.0))
    assert a.key == b.key
    assert not np.array_equal(a.params, b.params)


@pytest.mark.parametrize(
    "swept", [{"phi": 0.0}, {"phi": 2.0}, {"phi": math.pi}], ids=["phi=0", "phi=2", "phi=pi"]
)
def test_a_phase_sweep_through_zero_keeps_one_kernel(wrmma, swept):
    """A phase equal to 0, or to another signal's phase, is a value, not structure: the clamping
    and magnet square waves share their sine at run time where their arguments are equal."""
    ref = compiled.build(wrmma.build(Fc=1e-4, phi=1.0))
    kernel = compiled.build(wrmma.build(Fc=1e-4, **swept))
    assert kernel.key == ref.key
    two = compiled.build(wrmma.build(Fc=0.0, n_hammers=2, side=(1, -1), phase_step=0.0))
    assert two.key == compiled.build(wrmma.build(Fc=0.0, n_hammers=2, side=(1, -1), phase_step=1.0)).key


def test_only_the_effects_present_are_generated(wrmma):
    unclamped = compiled.build(wrmma.build(Fc=0.0)).source
    clamped = compiled.build(wrmma.build(Fc=1e-4)).source
    tethered = compiled.build(wrmma.build(tethered=True)).source
    assert "clamping" not in unclamped and "clamping" in clamped
    assert "floor" not in tethered and "solve_step" not in tethered
    # one unilateral frictionless contact: the closed form, no LCP
    assert "(-c0) / " in tethered and "tola" not in tethered
    ball = compiled.build(load_model("bouncing_ball").build()).source
    assert "friction" not in ball


def _drag_scene(func):
    b = nsdyn.SceneBuilder("dragged block")
    block = b.point_mass("block", mass=1.0, x="x", y="y")
    floor = b.gap("floor", b.fixed_point(), block.point())
    b.constant_force("gravity", {"y": -9.81})
    b.unilateral("floor", floor, friction=0.2)
    b.user_force("drag", func, acts_on=["x"])
    b.initial(u={"x": 2.0})
    return b.build()


def drag(q, u, t):
    out = np.zeros(q.shape[0])
    out[0] = -0.5 * u[0] * abs(u[0]) + 0.1 * np.sin(3.0 * t)
    return out


class _Holder:
    k = 0.5


_holder = _Holder()


def opaque_drag(q, u, t):
    return np.array([-_holder.k * u[0], 0.0])


def test_user_force_compiled_equals_python():
    scene = _drag_scene(drag)
    assert compiled.supports(scene, "enum")
    _compare_trajectories(scene, "enum", 1e-3, 500)
    import numba

    jitted = _drag_scene(numba.njit(drag))
    _compare_trajectories(jitted, "enum", 1e-3, 200)


def test_user_force_numba_cannot_compile():
    scene = _drag_scene(opaque_drag)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a query warns nothing
        assert not compiled.supports(scene, "enum")
    reasons = compiled.explain(scene, "enum")
    assert len(reasons) == 1 and "user force 'drag'" in reasons[0] and "opaque_drag" in reasons[0]
    with pytest.raises(compiled.Unsupported, match="user force 'drag'"):
        compiled.simulate(scene, dt=1e-3, steps=10)
    # the periodic runner falls back to the Python path (auto) or says why not (compiled)
    b = nsdyn.SceneBuilder("periodic drag")
    b.point_mass("m", mass=1.0, x="x")
    b.user_force("drag", lambda q, u, t: np.array([-_holder.k * u[0]]), acts_on=["x"])
    b.period = 0.1
    b.observable(nsdyn.observables.MeanVelocity("v", "x"))
    b.initial(u={"x": 1.0})
    periodic_scene = b.build()
    runs = dict(steps_per_period=10, transient_periods=0, record_periods=1)
    with pytest.warns(compiled.CompiledFallbackWarning, match="on the Python path: user force 'drag'") as rec:
        result = run_periodic(periodic_scene, **runs)
    assert result.settings["backend"] == "python"
    assert len(fallback_warnings(rec)) == 1  # the run warns once
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the Python path asked for, or the kernels insisted on: no warning
        run_periodic(periodic_scene, **runs, backend="python")
        with pytest.raises(ParameterError, match="user force 'drag'"):
            run_periodic(periodic_scene, **runs, backend="compiled")


def fallback_warnings(record) -> list:
    """The CompiledFallbackWarnings of a ``pytest.warns`` record."""
    return [w for w in record if issubclass(w.category, compiled.CompiledFallbackWarning)]


def test_a_plain_run_that_falls_back_warns_once(tmp_path):
    """simulate_to_csv (``nsdyn simulate``) with backend="auto": one warning naming the force."""
    from nsdyn.streaming import simulate_to_csv

    scene = _drag_scene(opaque_drag)
    with pytest.warns(compiled.CompiledFallbackWarning, match="user force 'drag'") as rec:
        run = simulate_to_csv(scene, tmp_path / "drag.csv", dt=1e-3, steps=30, chunk_rows=10)
    assert run.settings["path"] == "python"
    assert len(fallback_warnings(rec)) == 1


def test_user_force_wrong_shape_is_reported():
    b = nsdyn.SceneBuilder("wrong shape")
    b.point_mass("m", mass=1.0, x="x", y="y")
    b.user_force("drag", lambda q, u, t: np.zeros(3), acts_on=["x"])
    scene = b.build()
    with pytest.raises(nsdyn.StepFailure, match="user force 'drag' returned shape"):
        nsdyn.simulate(scene, dt=1e-3, steps=2)
    with pytest.raises(nsdyn.StepFailure, match="user force 'drag' returned shape"):
        compiled.simulate(scene, dt=1e-3, steps=2)


def test_unsupported_solver_is_explained(wrmma):
    """A solver without a compiled form (here a subclass that changes the method) is named."""
    from nsdyn.solvers.newton import NewtonFB

    class Damped(NewtonFB):
        name = "damped-newton"

        def _direction(self, M, z, w, phi, H):  # pragma: no cover - never called here
            return None

    scene = wrmma.build(tethered=True)
    assert compiled.supports(scene, "enum")
    assert compiled.supports(scene, "newton-fb")
    assert not compiled.supports(scene, Damped())
    reason = compiled.explain(scene, Damped())[0]
    assert "'damped-newton'" in reason and "Python path only" in reason and "newton-fb" in reason


def test_kernel_cache_is_reused(tmp_path, monkeypatch):
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(tmp_path))
    scene = load_model("bouncing_ball").build(h0=0.3)
    written = compiled.counters["written"]
    first = compiled.build(scene)
    assert compiled.counters["written"] == written + 1
    assert first.path.parent.parent == tmp_path
    mtime = first.path.stat().st_mtime_ns
    compiled.simulate(scene, dt=1e-3, steps=50)
    again = compiled.build(load_model("bouncing_ball").build(h0=0.7))
    assert again.module is first.module and compiled.counters["written"] == written + 1
    # a new process finds the source and numba's machine code on disk
    code = (
        "import nsdyn.compiled as c; from nsdyn.modelfile import load_model\n"
        "s = load_model('bouncing_ball').build(h0=0.5); c.simulate(s, dt=1e-3, steps=50)\n"
        "k = c.build(s); hits = sum(k.module.trajectory.stats.cache_hits.values())\n"
        "print(c.counters['written'], hits)\n"
    )
    env = dict(os.environ, NSDYN_CACHE_DIR=str(tmp_path))
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    written_there, hits = map(int, out.stdout.split())
    assert written_there == 0 and hits == 1
    assert first.path.stat().st_mtime_ns == mtime


def test_failures_raise_like_the_python_path():
    b = nsdyn.SceneBuilder("blow-up")
    b.point_mass("m", mass=1.0, x="x")
    b.user_force("spring", lambda q, u, t: np.array([1e300 * q[0] + 1e300]), acts_on=["x"])
    scene = b.build()
    failed = []
    for run in (nsdyn.simulate, compiled.simulate):
        with pytest.raises(nsdyn.StepFailure, match="element 'spring' failed in the step at t = ") as info:
            run(scene, dt=1.0, steps=5)
        failed.append(info.value.t)
    assert failed[0] == failed[1]


def test_kernel_source_does_not_depend_on_what_was_generated_before(wrmma):
    """The contact code cached in a process gives the same source as a fresh generation.

    Workers of a sweep generate scenes in different orders; a source that
    depended on it would compile the same kernel more than once.
    """
    from nsdyn.compiled import codegen

    unclamped = wrmma.build(Fc=0.0, beta=10.0, B=5e-3, f_ratio=1.1)
    clamped = wrmma.build(beta=10.0, B=5e-3, f_ratio=1.1)
    spec = compiled.solver_spec("enum")
    codegen._CONTACT_CODE.clear()
    first = [codegen.generate(s, spec).source for s in (unclamped, clamped)]
    codegen._CONTACT_CODE.clear()
    second = [codegen.generate(s, spec).source for s in (clamped, unclamped)][::-1]
    assert first == second


def test_module_text_made_once_is_the_text_made_afresh(wrmma):
    """The module text that ``codegen`` keeps (made once for scenes that differ only in their
    parameters) is, for every scene, the text of a generation from empty caches, in any order."""
    from nsdyn.compiled import codegen
    from nsdyn.modelfile import load_model

    scenes = [wrmma.build(Fc=0.0, beta=10.0, B=5e-3, f_ratio=f) for f in (0.9, 1.1)]
    scenes += [wrmma.build(beta=10.0, B=5e-3, f_ratio=1.1), wrmma.build(tethered=True)]
    scenes += [wrmma.build(n_hammers=2, side=(1, -1), phase_step=0.3)]
    scenes += [load_model(name).build() for name in ("stick_slip_oscillator", "woodpecker", "rocking_block")]
    spec = compiled.solver_spec("enum")

    def fresh(scene):
        codegen._CONTACT_CODE.clear()
        codegen._ASSEMBLED.clear()
        g = codegen.generate(scene, spec, kind="both")
        return g.source, g.params.tolist(), g.contact_params.tolist()

    alone = [fresh(s) for s in scenes]
    for order in (scenes, scenes[::-1]):
        codegen._CONTACT_CODE.clear()
        codegen._ASSEMBLED.clear()
        made = {id(s): codegen.generate(s, spec, kind="both") for s in order}
        got = [made[id(s)] for s in scenes]
        got = [(g.source, g.params.tolist(), g.contact_params.tolist()) for g in got]
        assert got == alone
    assert len({a[0] for a in alone}) == len(scenes) - 1  # the two unclamped values: one text


@pytest.mark.parametrize("zero", ["B", "c", "eps", "beta"])
def test_a_parameter_swept_through_zero_keeps_the_kernel(wrmma, zero):
    """A force or restitution coefficient of 0 (the magnet off, no damping, a plastic impact, no
    load) is a parameter like any other value: the kernel's text is that of the nonzero value, so
    a sweep through 0 compiles one kernel; the parameter vector holds the 0, and the run agrees
    with the Python path."""
    from nsdyn.compiled import codegen

    spec = compiled.solver_spec("enum")
    base = dict(Fc=0.0, beta=10.0, B=5e-3, f_ratio=1.1)
    on, off = wrmma.build(**base), wrmma.build(**dict(base, **{zero: 0.0}))
    g_on, g_off = codegen.generate(on, spec), codegen.generate(off, spec)
    assert g_off.source == g_on.source
    assert g_off.params.tolist() != g_on.params.tolist() or (
        g_off.contact_params.tolist() != g_on.contact_params.tolist()
    )
    kw = dict(steps_per_period=100, transient_periods=2, record_periods=2, solver="enum")
    ref = run_periodic(off, backend="python", **kw)
    got = run_periodic(off, backend="compiled", **kw)
    assert max_rel(got.values, ref.values) <= RTOL
    np.testing.assert_array_equal(got.active, ref.active)


def test_a_force_given_as_zero_on_a_coordinate_keeps_its_parameter():
    """A constant or signal force given on a coordinate keeps that entry as a parameter when it is
    0 (``acts_on``): the loads 0 and 2 N give one kernel text; a coordinate not named stays out."""
    from nsdyn.compiled import codegen
    from nsdyn.observables import GapExtremum

    def scene(load):
        b = nsdyn.SceneBuilder("loaded")
        mass = b.point_mass("m", mass=1.0, x="x", y="y")
        b.gap("floor", b.fixed_point(), mass.point(), normal=(0.0, 1.0))
        b.unilateral("floor", "floor", restitution=0.5)
        b.constant_force("load", {"y": -load})
        b.signal_force("push", {"y": -load}, nsdyn.SquareWave(2.0, 2.0))
        b.initial(q={"y": 0.1})
        b.period = 0.5
        b.observable(GapExtremum("gap_min", "floor"))
        return b.build()

    spec = compiled.solver_spec("enum")
    zero, two = codegen.generate(scene(0.0), spec), codegen.generate(scene(2.0), spec)
    assert zero.source == two.source
    assert scene(0.0).forces[0].coordinates_acted_on.tolist() == [False, True]
    assert "h0 = 0.0" in two.source  # x: no force given on it


def two_rails(lift: float, mu: float = 0.4, m: float = 1.0, g: float = 9.81) -> nsdyn.Scene:
    """Two point masses on frictional rails, pushed along them; mass ``a`` is lifted by ``lift`` [N].

    With ``lift > m g`` the rail must pull ``a`` down: the normal impulse of
    its bilateral contact changes sign, and so does the friction bound's
    expected sign, while mass ``b``'s stays. Only ``a``'s row may be flipped.
    """
    b = nsdyn.SceneBuilder("two rails")
    b.parameters = dict(lift=lift, mu=mu, m=m, g=g)
    for name, up in (("a", lift), ("b", 0.0)):
        mass = b.point_mass(name, mass=m, x=f"x_{name}", y=f"y_{name}")
        rail = b.gap(f"rail {name}", b.fixed_point(), mass.point(), normal=(0.0, 1.0))
        b.constant_force(f"loads {name}", {f"x_{name}": 1.0, f"y_{name}": up - m * g})
        b.bilateral(f"rail {name}", rail, friction=mu)
    b.initial(u={"x_a": 3.0, "x_b": 2.0})
    return b.build()


@pytest.mark.parametrize("lift", [0.0, 5.0, 9.81, 12.0, 20.0, 40.0])
def test_two_rails_give_the_same_answer_on_every_path(lift):
    """A bilateral normal impulse that changes sign beside one that does not, over the lift force."""
    scene = two_rails(lift)
    assert compiled.supports(scene, "enum") and compiled.explain(scene, "enum") == []
    kw = dict(dt=1e-3, steps=400, record_impulses=True)
    ref = nsdyn.simulate(scene, **kw)
    fast = compiled.simulate(scene, **kw)
    assert fast.settings["path"] == "compiled"
    for name in ("q", "u", "impulse_normal", "impulse_tangent"):
        assert max_rel(getattr(fast, name), getattr(ref, name)) <= RTOL, name
    assert_same_stats(fast.stats, ref.stats)
    normal = ref.impulse_normal[:, 0]
    assert (normal < 0).all() if lift > 9.81 else (normal >= 0).all()
    # exact: the normal force is m g - lift; sliding decelerates at mu |N| / m - push / m
    mu, m, g = 0.4, 1.0, 9.81
    decel = mu * abs(m * g - lift) / m - 1.0 / m
    if decel > 0 and 3.0 / decel > 0.2:
        np.testing.assert_allclose(ref.u[200, 0], 3.0 - decel * 0.2, rtol=1e-9)


@settings(max_examples=300, deadline=None)
@given(x=st.floats(min_value=0.0, allow_nan=False, allow_infinity=True))
def test_the_kernels_scalar_helpers_follow_the_shared_rules(x):
    """pow2_bits/pow2_pair read the rule of nsdyn.solvers.kernels.pow2 off the bits; sin_positive is
    the sign of sin."""
    from nsdyn.solvers.kernels import pow2

    from nsdyn.compiled.runtime import pow2_bits, pow2_pair, sin_positive

    assert pow2_bits(x) == pow2(x)
    if 0.0 < x < math.inf:
        p, ip = pow2_pair(x)
        assert p == pow2(x) and ip == 1.0 / pow2(x)
    if x < 1e15:
        assert sin_positive(x) == (math.sin(x) > 0.0)
        assert sin_positive(-x) == (math.sin(-x) > 0.0)



@settings(max_examples=200, deadline=None)
@given(
    f=st.floats(1e-2, 1e6),
    phase=st.floats(-10.0, 10.0),
    periods=st.integers(0, 10**5),
    spp=st.integers(4, 4000),
    at=st.floats(0.0, 1.0, exclude_max=True),
)
def test_a_square_wave_keeps_its_sign_for_the_steps_counted(f, phase, periods, spp, at):
    """``sin_positive_steps`` counts only steps whose argument, computed afresh from the step's
    time as a kernel computes it, gets the same ``sin_positive`` as this step's: a kernel that
    evaluates a square wave only where the count runs out gives every step's bit."""
    from nsdyn.compiled.runtime import sin_positive, sin_positive_steps

    w, period = 2.0 * math.pi * f, 1.0 / f
    dt = period / spp
    t0 = periods * period

    def arg(i):
        return w * (t0 + i * dt + 0.5 * dt) + phase

    i = int(at * spp)
    x = arg(i)
    count = sin_positive_steps(x, phase, w * dt, t0)
    assert 0 <= count < spp
    if count:
        assert 1e-7 < x - math.floor(x / math.pi) * math.pi < math.pi - 1e-7  # the certain zone
    sign = sin_positive(x)
    assert all(sin_positive(arg(i + j)) == sign for j in range(1, count + 1))


def test_a_square_wave_is_evaluated_every_step_where_its_sign_is_not_certain():
    from nsdyn.compiled.runtime import sin_positive_steps

    step = 1e-3
    for x in (0.0, 1e-7, math.pi - 1e-9, math.pi, 3 * math.pi + 5e-8):  # at a zero crossing
        assert sin_positive_steps(x, 0.0, step, 0.0) == 0
    assert sin_positive_steps(1.0, 0.0, step, 0.0) > 2000  # (pi - 1 - 1e-7) / 1e-3 steps
    for x, phase, t0 in ((2e5, 0.0, 0.0), (1.0, 2e5, 0.0), (1.0, 0.0, -1.0), (1.0, 0.0, math.nan)):
        assert sin_positive_steps(x, phase, step, t0) == 0  # outside the bounds of the count
    assert sin_positive_steps(1.0, 0.0, 0.0, 0.0) == 0
    assert sin_positive_steps(1.0, 0.0, 1e-300, 0.0) == 10**18 - 1  # (an int64 whatever the step)


def test_the_refinement_callback_is_the_shared_refinement():
    """The unrolled enumeration polishes a degenerate row through ``runtime.refine_c``: on the
    block of ``runtime.refine_views`` it does what ``kernels.refine_scaled`` does (the same
    function, called through the C address), in place."""
    import ctypes

    from nsdyn.solvers import kernels

    from nsdyn.compiled import runtime

    # an LCP of order one whose start point is not on its solution's support
    M = np.array([[2.0, 1.0, 0.0], [1.0, 2.0, 1.0], [0.0, 1.0, 2.0]])
    q = np.array([-1.0, 0.5, -1.0])
    z = np.array([0.2, 0.0, 0.7])
    n = q.size
    block = np.concatenate([M.ravel(), q, z])
    call = ctypes.CFUNCTYPE(ctypes.c_int64, ctypes.POINTER(ctypes.c_double), ctypes.c_int64)(
        runtime.refine_c().address
    )
    improved = call(block.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), n)
    zr = z.copy()
    expected = kernels.refine_scaled(M.copy(), q.copy(), zr)
    assert expected and improved == 1  # a support solve replaced the start point
    np.testing.assert_array_equal(block[-n:], zr)
    w = M @ zr + q
    assert np.max(np.abs(np.minimum(zr, w))) <= 1e-12  # the refined point solves the LCP
