"""Bad input gets a clear error naming the parameter and the value."""

from __future__ import annotations

import gc

import numpy as np
import pytest

import nsdyn
from nsdyn.errors import ModelError, ParameterError
from nsdyn.modelfile import bundled_models, load_model


def ball(**contact):
    b = nsdyn.SceneBuilder()
    ball = b.point_mass("ball", mass=1.0, y="y")
    gap = b.gap("floor", b.fixed_point(), ball.point())
    b.unilateral("floor", gap, **contact)
    return b


@pytest.mark.parametrize(
    ("contact", "needle"),
    [
        ({"restitution": 1.5}, "`restitution` must be in [0, 1], got 1.5"),
        ({"restitution": -0.1}, "`restitution` must be in [0, 1], got -0.1"),
        ({"restitution": float("nan")}, "`restitution` must be in [0, 1], got nan"),
        ({"friction": -0.2}, "`friction` must be finite and >= 0, got -0.2"),
        ({"friction": float("inf")}, "`friction` must be finite and >= 0, got inf"),
        ({"tangent_restitution": 2.0}, "`tangent_restitution` must be in [0, 1], got 2.0"),
    ],
)
def test_contact_parameters(contact, needle):
    with pytest.raises(ModelError) as err:
        ball(**contact).build()
    assert needle in str(err.value)
    assert "floor" in str(err.value)


def test_all_problems_reported_together():
    b = nsdyn.SceneBuilder()
    b.point_mass("a", mass=-1.0, x="x")
    b.point_mass("b", mass=1.0, x="x")
    b.unilateral("c", "nowhere")
    with pytest.raises(ModelError) as err:
        b.build()
    text = str(err.value)
    assert "`mass` must be a finite number > 0, got -1.0" in text
    assert "coordinate 'x' is defined twice" in text
    assert "unknown gap 'nowhere'" in text
    assert len(err.value.problems) >= 3


@pytest.mark.parametrize(
    ("M", "needle"),
    [
        ([[1.0, 0.5], [0.0, 1.0]], "not symmetric"),
        ([[1.0, 2.0], [2.0, 1.0]], "not positive definite"),
        ([[1.0, np.nan], [np.nan, 1.0]], "non-finite"),
        ([[1.0, 0.0, 0.0]], "has shape (1, 3) but 2 coordinates"),
    ],
)
def test_mass_matrix_checked(M, needle):
    b = nsdyn.SceneBuilder()
    b.coordinates(["a", "b"], M)
    with pytest.raises(ModelError, match=None) as err:
        b.build()
    assert needle in str(err.value)


def test_coupled_mass_matrix_accepted():
    M = [[2.0, 0.5], [0.5, 1.0]]
    b = nsdyn.SceneBuilder()
    b.coordinates(["a", "b"], M)
    scene = b.build()
    assert np.allclose(scene.mass_matrix @ scene.inverse_mass, np.eye(2))


def test_unknown_coordinate_in_force_and_initial_state():
    b = nsdyn.SceneBuilder()
    b.point_mass("ball", mass=1.0, y="y")
    b.constant_force("gravity", {"z": -9.81})
    b.initial(q={"w": 1.0})
    with pytest.raises(ModelError) as err:
        b.build()
    assert "unknown coordinate 'z'" in str(err.value)
    assert "unknown coordinate 'w'" in str(err.value)


@pytest.mark.parametrize("dt", [0.0, -1e-3, float("nan"), float("inf")])
def test_bad_dt(dt):
    scene = ball().build()
    with pytest.raises(ParameterError, match="`dt` must be a finite number > 0"):
        nsdyn.simulate(scene, dt=dt, steps=10)


def test_bad_initial_state_shape():
    scene = ball().build()
    with pytest.raises(ParameterError, match=r"`q0` has shape \(3,\), expected \(1,\)"):
        nsdyn.simulate(scene, dt=1e-3, steps=1, q0=[0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="`u0` holds a non-finite value"):
        nsdyn.simulate(scene, dt=1e-3, steps=1, u0=[np.nan])


def test_unknown_model_parameter():
    model = load_model("bouncing_ball")
    with pytest.raises(ParameterError, match=r"unknown parameter\(s\) \['hh'\] for model 'bouncing_ball'"):
        model.build(hh=1.0)
    with pytest.raises(ParameterError, match="expects a finite float, got 'abc'"):
        model.convert("h0", "abc")
    with pytest.raises(ParameterError, match="model 'bouncing_ball' expects a finite float, got 'nan'"):
        model.convert("h0", "nan")


def test_unknown_solver_lists_the_registered_ones():
    scene = ball().build()
    with pytest.raises(nsdyn.SolverNotFound, match="registered solvers: .*enum"):
        nsdyn.simulate(scene, dt=1e-3, steps=1, solver="nope")


def test_unknown_solver_option():
    from nsdyn.solvers import get_solver

    with pytest.raises(ParameterError, match=r"unknown option\(s\) \['tolerance'\] for solver 'enum'"):
        get_solver("enum", tolerance=1e-3)


def test_failed_step_names_time_contacts_and_solver():
    """A contact problem the solver cannot solve raises, never passes silently."""
    from nsdyn.solvers import get_solver

    scene = ball(restitution=0.5).build().with_initial_state(q0=[-1e-3], u0=[-1.0])
    tiny = get_solver("enum", max_size=0)  # refuses every problem
    with pytest.raises(nsdyn.StepFailure) as err:
        nsdyn.simulate(scene, dt=1e-3, steps=5, solver=tiny)
    assert err.value.t == 0.0
    assert err.value.active == ("floor",)
    assert "t = 0 s" in str(err.value) and "floor" in str(err.value) and "enum" in str(err.value)
    assert "too large" in str(err.value)


def test_fallback_solver_used_and_counted():
    from nsdyn.solvers import get_solver

    scene = ball(restitution=0.5).build().with_initial_state(q0=[-1e-3], u0=[-1.0])
    run = nsdyn.simulate(scene, dt=1e-3, steps=5, solver=get_solver("enum", max_size=0), fallback="enum")
    assert run.stats.fallbacks >= 1
    assert run.stats.failures == run.stats.fallbacks
    assert run.u[1, 0] >= 0.5 - 1e-12


def floor_with_normal_force(kind, normal_force):
    b = nsdyn.SceneBuilder()
    body = b.point_mass("b", mass=1.0, x="x", y="y")
    gap = b.gap("floor", b.fixed_point(), body.point())
    getattr(b, kind)("floor", gap, friction=0.5, normal_force=normal_force)
    return b


@pytest.mark.parametrize("kind", ["unilateral", "bilateral"])
@pytest.mark.parametrize(
    ("normal_force", "needle"),
    [
        (-1.0, "got -1.0"),
        (nsdyn.Constant(-2.5), "got -2.5"),
        (nsdyn.SquareWave(-3.0, 10.0), "whose least value is -3.0"),
        (nsdyn.Constant(1.0) + nsdyn.Sine(2.0, 10.0), "whose least value is -1.0"),
    ],
)
def test_negative_given_normal_force_is_a_model_error(kind, normal_force, needle):
    """A normal force whose least value is known to be negative stops build(), naming the contact."""
    with pytest.raises(ModelError) as err:
        floor_with_normal_force(kind, normal_force).build()
    assert "contact 'floor': `normal_force` must be >= 0 [N]" in str(err.value)
    assert needle in str(err.value)


@pytest.mark.parametrize(
    "normal_force",
    [0.0, nsdyn.SquareWave(3.0, 10.0), nsdyn.Constant(1.0) + nsdyn.SquareWave(-1.0, 10.0)],
)
def test_nonnegative_given_normal_force_builds(normal_force):
    """Least values of 0 are accepted (a square wave is 0 while off)."""
    contact = floor_with_normal_force("bilateral", normal_force).build().contact("floor")
    assert contact.normal_force.bounds()[0] == 0.0


def test_normal_force_of_unknown_range_is_checked_at_the_step():
    """Two varying terms (their extremes need not coincide) or a function: the step checks the value."""
    for nf in (
        nsdyn.SquareWave(1.0, 10.0) + nsdyn.Sine(2.0, 10.0),
        nsdyn.FunctionSignal(lambda t: -1.0 - t),
    ):
        assert nf.bounds() is None
        scene = floor_with_normal_force("bilateral", nf).build()
        with pytest.raises(nsdyn.StepFailure, match="given normal force of contact 'floor' is negative"):
            nsdyn.simulate(scene, dt=1e-3, steps=100)


def test_a_point_or_a_position_that_is_not_finite_is_refused():
    """A NaN in a gap's point made the gap's constant NaN: the contact never activated and the
    ball fell through the floor, on both paths, without a word. Now build() names it."""
    b = nsdyn.SceneBuilder()
    ball = b.point_mass("ball", mass=1.0, y="y")
    b.unilateral("floor", b.gap("floor", b.fixed_point(float("nan"), 0.0), ball.point()))
    b.unilateral("lid", b.gap("lid", b.fixed_point(), ball.point(0.0, float("inf"))))
    with pytest.raises(ModelError) as info:
        b.build()
    text = str(info.value)
    assert "point `a` of gap 'floor' (on 'ground') must have finite coordinates [m], got (nan, 0.0)" in text
    assert "point `b` of gap 'lid' (on 'ball') must have finite coordinates [m], got (0.0, inf)" in text
    b = nsdyn.SceneBuilder()
    b.point_mass("ball", mass=1.0, y="y", position=(float("nan"), 0.0))
    b.rigid_body("box", mass=1.0, inertia=1.0, x="x", position=(0.0, 1.0))
    with pytest.raises(ModelError) as info:
        b.build()
    assert "point mass 'ball': `position` must be 2 finite numbers, got (nan, 0.0)" in str(info.value)
    assert "rigid body 'box': `position` must be 3 finite numbers, got (0.0, 1.0)" in str(info.value)


def test_impacts_are_counted_on_unilateral_contacts_only():
    from nsdyn.observables import ImpactCount

    b = nsdyn.SceneBuilder("slot")
    ball = b.point_mass("ball", 1.0, x="x", y="y")
    b.bilateral("rail", b.gap("rail", b.fixed_point(), ball.point()))
    b.unilateral("wall", b.gap("wall", b.fixed_point(), ball.point(), normal=(1.0, 0.0)))
    b.period = 1.0
    b.observable(ImpactCount("wall_impacts", "wall"))
    b.observable(ImpactCount("rail_impacts", "rail"))
    b.observable(ImpactCount("nowhere", "nowhere"))
    with pytest.raises(ModelError) as info:
        b.build()
    message = str(info.value)
    assert "'rail_impacts' counts the impacts of contact 'rail', which is bilateral" in message
    assert "'nowhere' names an unknown contact 'nowhere'" in message
    assert "wall_impacts" not in message


@pytest.mark.parametrize("name", bundled_models())
def test_a_built_scene_is_freed_without_the_garbage_collector(name):
    """A scene and its builder hold no reference cycles: they are freed as soon as they are
    dropped (a sweep builds one scene a value; cycles would wait for the collector's passes)."""
    model = load_model(name)  # (a model file's module, loaded, is a cycle of its own)
    gc.collect()
    enabled = gc.isenabled()
    gc.disable()
    try:
        scene = model.build()
        assert scene.n > 0
        del scene
        assert gc.collect() == 0
    finally:
        if enabled:
            gc.enable()
