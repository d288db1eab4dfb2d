"""A sweep value's kernel from a template (nsdyn.compiled.replay) is its full generation, bit for bit.

Every scene is generated both ways: through :func:`nsdyn.compiled.replay.generate` (a template's
source and recipes where one matches, else the emitters) and by
:func:`nsdyn.compiled.codegen.generate`; the sources must be equal and ``P`` and ``PC`` equal to
the bit. The scenes are every bundled model, at its defaults and along sweeps of a random
parameter through random values (zero and one among them: a frictionless contact, a spring
without stiffness, restitution 0 and 1, a unit amplitude), and the scenes of the test suite with
turning contacts, static friction, run-time active sets and a researcher's own laws and forces.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import nsdyn
import nsdyn.compiled as compiled
from nsdyn.compiled import codegen, emitters, replay, solver_spec
from nsdyn.errors import NsdynError
from nsdyn.forces import Spring
from nsdyn.modelfile import bundled_models, load_model
from nsdyn.periodic import prepare

SOLVERS = ("enum", "lemke")


def suite_module(name: str):
    """A test module of this folder, for its scene builders (the suite runs with importlib mode)."""
    spec = importlib.util.spec_from_file_location(f"replay_{name}", Path(__file__).with_name(f"{name}.py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # (its dataclasses look their module up)
    spec.loader.exec_module(module)
    return module


_FRICTION = suite_module("test_compiled_static_friction")
_TURNING = suite_module("test_compiled_turning")
belts, pushed_box, two_blocks = _FRICTION.belts, _FRICTION.pushed_box, _FRICTION.two_blocks
user_scene, wheel_on_a_hub = _TURNING.user_scene, _TURNING.wheel_on_a_hub


def same(a: codegen.Generated, b: codegen.Generated) -> bool:
    """Whether two generations are the same kernel: source, callback, and ``P`` and ``PC`` to the bit."""
    return (
        a.source == b.source
        and a.callback == b.callback
        and a.params.dtype == b.params.dtype == np.float64
        and a.params.shape == b.params.shape
        and a.params.tobytes() == b.params.tobytes()
        and a.contact_params.shape == b.contact_params.shape
        and a.contact_params.tobytes() == b.contact_params.tobytes()
    )


def difference(a: codegen.Generated, b: codegen.Generated) -> str:
    """Where two generations differ (for a failure's message)."""
    if a.source != b.source:
        la, lb = a.source.splitlines(), b.source.splitlines()
        k = next((i for i, (x, y) in enumerate(zip(la, lb, strict=False)) if x != y), min(len(la), len(lb)))
        return f"source line {k}: {la[k : k + 1]} != {lb[k : k + 1]}"
    for what in ("params", "contact_params"):
        x, y = getattr(a, what), getattr(b, what)
        if x.shape != y.shape or x.tobytes() != y.tobytes():
            bad = [i for i in range(min(x.size, y.size)) if x[i].tobytes() != y[i].tobytes()]
            return f"{what} shapes {x.shape} {y.shape}, first entries {bad[:5]}: {x[bad[:5]]} != {y[bad[:5]]}"
    return f"callback {a.callback!r} != {b.callback!r}"


def check(scenes, solver: str = "enum", kind: str = "both", fallback: str | None = None) -> int:
    """Generate each scene both ways and assert they agree; returns how many were replayed."""
    spec = solver_spec(solver)
    fb = None if fallback is None else solver_spec(fallback)
    before = replay.counters["replayed"]
    for scene in scenes:
        keys = compiled._user_keys(scene)
        try:
            full = codegen.generate(scene, spec, fb, keys, kind)
        except NsdynError:
            with pytest.raises(NsdynError):
                replay.generate(scene, spec, fb, keys, kind)
            continue
        fast = replay.generate(scene, spec, fb, keys, kind)
        where = f"scene {scene.name!r} ({solver}, {kind})"
        assert same(fast, full), f"{where}: replay differs from generation: {difference(fast, full)}"
    return replay.counters["replayed"] - before


@pytest.fixture(autouse=True)
def fresh_templates():
    replay.clear()
    yield
    replay.clear()


def numeric(model) -> list[str]:
    return sorted(k for k, v in model.defaults.items() if isinstance(v, float) and not isinstance(v, bool))


def scenes_of(model, params_list):
    out = []
    for params in params_list:
        try:
            out.append(model.build(**params))
        except NsdynError:  # (a value the model refuses)
            pass
    return out


@pytest.mark.parametrize("name", bundled_models())
@pytest.mark.parametrize("solver", SOLVERS)
def test_bundled_model_along_a_sweep_of_each_parameter(name, solver):
    """Each numeric parameter of each model swept through values that keep and change structure."""
    model = load_model(name)
    for p in numeric(model):
        d = model.defaults[p]
        values = [d, d, 1.05 * d + 0.01, 0.0, 1.0, 0.5 * d, d, 2.0 * d + 1.0]
        check(scenes_of(model, [{p: v} for v in values]), solver)


@pytest.mark.parametrize("name", bundled_models())
@given(data=st.data())
def test_bundled_model_at_random_values(name, data):
    model = load_model(name)
    names = numeric(model)
    if not names:
        pytest.skip("no numeric parameters")
    value = st.one_of(
        st.sampled_from([0.0, 1.0, -1.0, 0.5]),
        st.floats(min_value=1e-3, max_value=1e3, allow_nan=False, allow_infinity=False),
    )
    base = model.defaults
    params = data.draw(st.dictionaries(st.sampled_from(names), value, max_size=3))
    swept = data.draw(st.sampled_from(names))
    factors = data.draw(st.lists(st.sampled_from([1.0, 1.0, 0.0, 1.1, 0.9, 3.0]), min_size=2, max_size=6))
    sweep = [{**params, swept: f * float(params.get(swept, base[swept])) + (f == 3.0)} for f in factors]
    check(scenes_of(model, [params, params, *sweep]), data.draw(st.sampled_from(SOLVERS)))


def test_wrmma_frequency_sweep_is_replayed():
    """The WRMMA's values differ in the forcing frequency: after two full generations, replays."""
    model = load_model("wrmma")
    scenes = [model.build(f_ratio=float(f), Fc=0.0, beta=10.0, B=5e-3) for f in np.linspace(0.8, 1.3, 12)]
    for solver in SOLVERS:
        replay.clear()
        assert check(scenes, solver, "periodic") == len(scenes) - 2


@pytest.mark.parametrize(
    "sweep",
    [
        pytest.param(lambda v: two_blocks(period=0.5) if v else two_blocks(), id="static-friction-runtime"),
        pytest.param(lambda v: belts(9), id="arrays-static-friction"),
        pytest.param(lambda v: pushed_box(mu=0.15 * v, mu_s=0.25 * v + 0.1), id="turning-static-friction"),
        pytest.param(lambda v: pushed_mass(a=v, v=0.1), id="push-amplitude"),
        pytest.param(lambda v: pushed_mass(a=1.0, v=v), id="belt-velocity"),
        pytest.param(lambda v: wheel_on_a_hub(0.2 + 0.1 * v), id="disks-turning"),
        pytest.param(lambda v: user_scene(), id="user-laws"),
    ],
)
@pytest.mark.parametrize("solver, fallback", [("enum", None), ("lemke", None), ("pgs", "lemke")])
def test_scenes_of_the_test_suite(sweep, solver, fallback):
    values = [1.0, 1.0, 0.0, 0.5, 1.0, 2.0, -1.0, 1.5]
    check(scenes_of_sweep(sweep, values), solver, "both", fallback)
    replay.clear()
    check(scenes_of_sweep(sweep, values), solver, "trajectory", fallback)


def pushed_mass(a: float = 0.0, v: float = 0.1) -> nsdyn.Scene:
    """A mass on a belt with static friction, on a spring, pushed by a sine of amplitude ``a``
    (the suite's model file ``tests/scenes/pushed_mass.py``)."""
    return load_model(str(Path(__file__).parent / "scenes" / "pushed_mass.py")).build(a=a, v=v)


def scenes_of_sweep(sweep, values):
    out = []
    for v in values:
        try:
            out.append(sweep(v))
        except NsdynError:
            pass
    return out


def drag(q, u, t):
    out = np.zeros(q.shape[0])
    out[0] = -0.5 * u[0] * abs(u[0])
    return out


def test_a_user_force_is_generated_in_full():
    b = nsdyn.SceneBuilder("user force")
    block = b.point_mass("block", mass=1.0, x="x", y="y")
    b.unilateral("floor", b.gap("floor", b.fixed_point(), block.point()), friction=0.2)
    b.user_force("drag", drag, acts_on=["x"])
    scenes = [b.build() for _ in range(4)]
    before = replay.counters["full"]
    assert replay.fingerprint(scenes[0]) is None
    assert check(scenes, "enum", "trajectory") == 0
    assert replay.counters["full"] - before == len(scenes)


# -- an emitter that branches on a value ---------------------------------------------------------
class Kinked(Spring):
    """A spring whose emitter writes other code above a stiffness of 2 (a branch on a value)."""


def _kinked(gen, element, L) -> None:
    g = gen.gap_value(element.gap, element.name, L)
    if element.k > 2.0:  # any use of a value but arithmetic and gen.param pins it
        L("# stiff")
    L(f"spk = {gen.param(element.k * 0.5)} * ({g} - {gen.param(element.rest)})")
    gen.add_along_gap(element.gap, "spk", "-", L)


def kinked_scenes(stiffnesses):
    out = []
    for k in stiffnesses:
        b = nsdyn.SceneBuilder("kinked")
        b.point_mass("m", 1.0, x="x", y="y")
        b.unilateral("floor", b.linear_gap("floor", {"y": 1.0}), restitution=0.5)
        gx = b.linear_gap("gx", {"x": 1.0})
        b.spring("s", gx, stiffness=1.0)
        scene = b.build()
        s = scene.forces[0]
        kinked = Kinked(s.name, s.gap, k, s.rest)
        out.append(nsdyn.Scene(**{**scene.__dict__, "forces": (kinked,)}))
    return out


def test_a_branch_on_a_value_is_caught(monkeypatch):
    monkeypatch.setitem(emitters.FORCES, Kinked, emitters.Emitter(_kinked))
    scenes = kinked_scenes([1.0, 1.5, 3.0, 2.5, 1.0, 1.25, 4.0])
    assert check(scenes, "enum", "trajectory") == 0  # the comparison pinned k: nothing replayed


def test_the_check_fails_where_a_comparison_goes_unseen(monkeypatch):
    """The test above can fail: with comparisons that record nothing, a replay differs."""
    monkeypatch.setitem(emitters.FORCES, Kinked, emitters.Emitter(_kinked))
    monkeypatch.setattr(replay.Traced, "__gt__", lambda self, other: self.value > other)
    with pytest.raises(AssertionError, match="replay differs"):
        check(kinked_scenes([1.0, 1.5, 3.0]), "enum", "trajectory")


def test_prepare_replays_a_sweep_and_runs_as_generated():
    """The sweep's path (nsdyn.periodic.prepare) takes the templates, and the kernels run alike."""
    model = load_model("wrmma")
    before = replay.counters["replayed"]
    prepared = [prepare(model.build(f_ratio=f), "enum", "compiled") for f in (0.9, 1.0, 1.1, 1.2)]
    assert replay.counters["replayed"] - before == 2
    full = codegen.generate(prepared[-1].scene, solver_spec("enum"), None, {}, "periodic")
    assert prepared[-1].kernel.params.tobytes() == full.params.tobytes()
    a = prepared[-1].run(steps_per_period=50, transient_periods=1, record_periods=2)
    replay.clear()
    codegen._ASSEMBLED.clear()
    b = prepare(prepared[-1].scene, "enum", "compiled").run(steps_per_period=50, transient_periods=1,
                                                            record_periods=2)  # fmt: skip
    assert a.values.tobytes() == b.values.tobytes()
    assert math.isfinite(float(a.values[0, 0]))


def _no_explain(*args, **kwargs):
    raise AssertionError("explain ran")


def test_a_later_value_skips_explain_and_gets_the_full_kernel(monkeypatch):
    """From a template, ``prepare`` makes the kernel without explain's checks (which the template's
    scene passed), the same kernel as the full path."""
    model = load_model("wrmma")
    for f in (0.9, 1.0, 1.1):  # (the template)
        prepare(model.build(f_ratio=f, Fc=0.0), "enum", "compiled")
    scene = model.build(f_ratio=1.23, Fc=0.0)
    monkeypatch.setattr(compiled, "explain", _no_explain)
    fast = prepare(scene, "enum", "compiled")
    monkeypatch.undo()
    replay.clear()
    full = prepare(scene, "enum", "compiled")
    assert fast.kernel.key == full.kernel.key
    assert fast.kernel.params.tobytes() == full.kernel.params.tobytes()
    assert fast.kernel.contact_params.tobytes() == full.kernel.contact_params.tobytes()
    # the other backends and a theta go the usual way
    monkeypatch.setattr(compiled, "explain", _no_explain)
    assert prepare(scene, "enum", "python").kernel is None
    with pytest.raises(AssertionError, match="explain ran"):
        prepare(scene, "enum", "compiled", theta=0.5)


def _decay(g, a):
    return a / (1.0 + g * g)


@dataclasses.dataclass(frozen=True)
class Decaying(nsdyn.forces.GapLaw):
    """A researcher's gap law with its own compiled form (a replayable record of one number)."""

    a: float

    def value(self, g):
        return _decay(g, self.a)

    def compiled_form(self):
        return _decay, (self.a,)


def test_a_researchers_function_is_checked_at_every_value(monkeypatch):
    """A kernel that calls a researcher's compiled function keeps explain's checks per value."""
    scenes = []
    for a in (1.0, 2.0, 3.0, 4.0):
        b = nsdyn.SceneBuilder("law")
        b.point_mass("p", mass=1e-3, x="x")
        b.gap_force("push", b.linear_gap("anchor", {"x": 1.0}), Decaying(a))
        b.unilateral("stop", b.linear_gap("stop", {"x": 1.0}, constant=1e-3))
        b.period = 0.1
        b.observable(nsdyn.observables.MeanVelocity("v", "x"))
        scenes.append(b.build())
    for s in scenes[:3]:
        prepare(s, "enum", "compiled")
    generated = replay.replayed(scenes[3], solver_spec("enum"), None, {}, "periodic")
    assert generated is not None and generated.user_functions  # (a template exists)
    assert compiled.replayed_kernel(scenes[3], "enum") is None
    monkeypatch.setattr(compiled, "explain", _no_explain)
    with pytest.raises(AssertionError, match="explain ran"):
        prepare(scenes[3], "enum", "compiled")


def test_the_generators_settings_are_part_of_the_key(monkeypatch):
    """A template made with scalar coordinates is not taken for a kernel with arrays."""
    model = load_model("wrmma")
    scenes = [model.build(f_ratio=f) for f in (0.9, 1.0, 1.1)]
    assert check(scenes, "enum", "periodic") == 1
    monkeypatch.setattr(codegen, "ARRAY_COORDINATES", 0)
    assert check(scenes, "enum", "periodic") == 1  # (a template of its own)
    assert "qs = q.copy()" in replay.generate(scenes[0], solver_spec("enum"), None, {}, "periodic").source


@pytest.mark.parametrize("name", bundled_models())
def test_a_matcher_finds_the_key_the_walk_finds(name):
    """A key's matcher (the walk written out) accepts a scene iff the walk gives the scene that key,
    and then reads the same leaves."""
    model = load_model(name)
    scenes = [model.build()]
    for p in numeric(model):
        d = model.defaults[p]
        scenes += scenes_of(model, [{p: 1.5 * d + 0.25}, {p: 0.0}, {p: 1.0}])
    walked = [replay.fingerprint(s) for s in scenes]
    for a, wa in zip(scenes, walked, strict=True):
        match, tokens = replay._matcher(a)
        assert tokens == wa[0]
        for b, wb in zip(scenes, walked, strict=True):
            leaves = match(b)
            assert (leaves is not None) == (wb[0] == tokens)
            assert leaves is None or leaves == wb[1]


def test_a_full_generation_does_not_depend_on_the_scenes_generated_before():
    """The contact code cached for one scene is not taken for a scene whose contact has another name
    (the code's comments) or a restitution of -0.0 (its bits in PC): replays compare with it."""
    import dataclasses

    scene = load_model("sliding_block").build()
    contact = scene.contacts[0]
    renamed = dataclasses.replace(scene, contacts=(dataclasses.replace(contact, name="plane"),))
    spec = solver_spec("enum")
    assert "# active: floor" in codegen.generate(scene, spec, None, {}, "both").source
    assert "# active: plane" in codegen.generate(renamed, spec, None, {}, "both").source
    ball = load_model("bouncing_ball").build(e=0.0)
    negative = dataclasses.replace(ball, contacts=(dataclasses.replace(ball.contacts[0], restitution=-0.0),))
    a = codegen.generate(ball, spec, None, {}, "both").contact_params
    b = codegen.generate(negative, spec, None, {}, "both").contact_params
    assert np.signbit(a).sum() + 1 == np.signbit(b).sum()


def _reads_parameters(gen, element, L) -> None:
    """A spring emitter that reads the scene's model parameters (outside the key)."""
    _kinked(gen, element, L)
    L(f"# built with {sorted(gen.scene.parameters.items())}")


def test_a_generator_that_reads_outside_the_key_gets_no_template(monkeypatch):
    monkeypatch.setitem(emitters.FORCES, Kinked, emitters.Emitter(_reads_parameters))
    scenes = []
    for i, scene in enumerate(kinked_scenes([1.0, 1.0, 1.5, 1.25, 1.0])):
        scenes.append(nsdyn.Scene(**{**scene.__dict__, "parameters": {"value": i}}))
    assert check(scenes, "enum", "trajectory") == 0
    assert replay._FAILED  # the traced generation stopped where it read the parameters


#: The numbers of forces, signals and laws that :func:`vary` scales (a stiffness, an amplitude...).
VARIED = {"k", "c", "rest", "amplitude", "level", "frequency", "phase", "a", "q1", "q2"}


def vary(part, v: float):
    """``part`` with its numbers named in :data:`VARIED` scaled by ``v`` (0 and 1 among them), through
    the parts' own constructors (their checks)."""
    if isinstance(part, tuple):
        return tuple(vary(p, v) for p in part)
    if not dataclasses.is_dataclass(part) or isinstance(part, type):
        return part
    changes = {}
    for f in dataclasses.fields(part):
        value = getattr(part, f.name)
        if f.name in VARIED and type(value) is float:
            changes[f.name] = value * v
        elif dataclasses.is_dataclass(value) or isinstance(value, tuple):
            new = vary(value, v)
            if new is not value:
                changes[f.name] = new
    return dataclasses.replace(part, **changes) if changes else part


@pytest.mark.parametrize(
    "make",
    [
        pytest.param(lambda: two_blocks(period=0.5), id="static-friction-runtime"),
        pytest.param(lambda: belts(9), id="arrays-static-friction"),
        pytest.param(pushed_box, id="turning-static-friction"),
        pytest.param(lambda: pushed_mass(a=1.0), id="belt"),
        pytest.param(wheel_on_a_hub, id="disks-turning"),
        pytest.param(lambda: load_model("wrmma").build(n_hammers=2), id="two-hammers"),
    ],
)
@pytest.mark.parametrize("solver", SOLVERS)
def test_scenes_of_the_test_suite_with_their_numbers_varied(make, solver):
    scene = make()
    scenes = []
    for v in (1.0, 1.0, 1.3, 0.0, 0.7, 1.0, 2.0, 0.5):
        try:
            scenes.append(dataclasses.replace(scene, forces=vary(scene.forces, v)))
        except NsdynError:
            pass
    assert check(scenes, solver) >= 4


def test_solver_options_are_keyed_by_their_bits():
    """Two equal solver specs whose options differ in the sign of a zero give kernels with their own
    parameters (the options are in P)."""
    lemke = solver_spec("lemke")
    plus = dataclasses.replace(lemke, options=(*lemke.options[:-1], 0.0))
    minus = dataclasses.replace(lemke, options=(*lemke.options[:-1], -0.0))
    assert plus == minus and plus.bits != minus.bits
    scenes = [load_model("stick_slip").build() for _ in range(3)]
    for spec in (plus, plus, plus, minus):
        for scene in scenes:
            full = codegen.generate(scene, spec, None, {}, "both")
            assert same(replay.generate(scene, spec, None, {}, "both"), full)
    a = codegen.generate(scenes[0], plus, None, {}, "both").params
    b = codegen.generate(scenes[0], minus, None, {}, "both").params
    assert a.tobytes() != b.tobytes()
