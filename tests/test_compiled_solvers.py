"""The kernels' contact solves against the Python path, on whole random scenes.

The compiled contact step is one set of functions (nsdyn.contact_step,
nsdyn.solvers.kernels) that the Python stepper and the generated kernels both
call, so only what a kernel writes out for itself can differ: the scene's
sums (free velocities, gaps), the closed-form contact and the unrolled
enumeration of small supports. These tests run random scenes on both paths
and hold them to the contract of docs/performance.md: the same active sets,
statuses and counts, and states equal to a relative 1e-9 (agreement to
rounding, whatever the BLAS and the CPU).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from nsdyn.solvers import available, get_solver
from nsdyn.solvers.enumeration import Enumeration

import nsdyn
import nsdyn.compiled as compiled

#: The registered solvers that declare a compiled form.
SOLVERS = [name for name in available() if get_solver(name).compiled_form() is not None]


def _settles_friction(name: str) -> bool:
    """Whether a solver's answer on a frictional contact problem is fixed by the problem alone.

    The standard form of a frictional contact problem is no P-matrix LCP. A
    method exact beyond P-matrices (enumeration, Lemke's pivoting) or one that
    works in contact form (the prox fixed point of ``pgs``) returns the same
    answer for data that differ by rounding; a semismooth Newton method
    (exact for P-matrices only) may converge to another of several solutions,
    or stall, when the data differ in the last bits, so its whole
    trajectories agree to rounding on frictionless scenes only (P-matrix LCPs).
    """
    cls = type(get_solver(name))
    return bool(cls.exact_for - {"P", "symmetric-pd"}) or getattr(cls, "contact_form", False)


FRICTION_SOLVERS = [name for name in SOLVERS if _settles_friction(name)]
RTOL = 1e-9


def assert_agree(fast, ref) -> None:
    """The contract: the same active sets and counts, states and impulses within RTOL of their
    magnitude (the impulses' magnitude is the largest normal or tangential impulse, so that a
    tangential impulse at the level of round-off is measured against the impulses around it;
    the velocities' at least gravity's velocity change in one step).
    Solver iterations are not compared: where a warm start's support, or whether ``q >= 0``
    needs no pivot, is decided by a quantity at the level of round-off, the count differs."""
    assert fast.settings["path"] == "compiled"
    np.testing.assert_array_equal(fast.t, ref.t)
    np.testing.assert_array_equal(fast.active, ref.active)
    impulses = max(float(np.max(np.abs(ref.impulse_normal))), float(np.max(np.abs(ref.impulse_tangent))))
    # a mass at rest has velocities at the level of round-off: they are measured against the
    # velocity that gravity gives in one step (the scenes here are under gravity)
    velocity = max(float(np.max(np.abs(ref.u))), 9.81 * ref.settings["dt"])
    for field in ("q", "u", "impulse_normal", "impulse_tangent"):
        a, b = getattr(fast, field), getattr(ref, field)
        scale = {"q": float(np.max(np.abs(b))), "u": velocity}.get(field, impulses)
        assert float(np.max(np.abs(a - b))) <= RTOL * max(scale, 1e-300), field
    for field in ("steps", "contact_solves", "failures", "fallbacks"):
        assert getattr(fast.stats, field) == getattr(ref.stats, field), field


def test_the_compiled_solvers_are_declared_by_their_classes():
    assert {"enum", "lemke", "pgs", "auto", "newton-fb", "newton-min"} <= set(SOLVERS)

    class Noisy(Enumeration):
        """A subclass that changes the method without declaring a compiled form of its own."""

        def _solve(self, M, q, z0):  # pragma: no cover - never called here
            raise AssertionError

    assert Noisy().kernel() is not None
    assert Noisy().compiled_form() is None


@st.composite
def point_mass_scenes(draw, friction=True):
    """A point mass under gravity in a corner: a floor and a wall, both with friction.

    Random mass, friction and initial state (at the corner, on the floor, at
    the wall, in the air): impacts, sliding, sticking and resting contacts,
    one or both active, the contact problems that the kernels unroll
    (``enum``) or solve through the shared step solver (the others).
    ``friction=False``: both contacts frictionless (a P-matrix LCP).
    """
    b = nsdyn.SceneBuilder("point mass in a corner")
    floor_pt = b.fixed_point()
    wall_pt = b.fixed_point(x=-1.0)
    m = draw(st.floats(0.1, 5.0))
    body = b.point_mass("m", mass=m, x="x", y="y")
    for name, pt, normal, eps, mu in (
        ("floor", floor_pt, (0.0, 1.0), 0.5, draw(st.sampled_from([0.5, 1.3])) if friction else 0.0),
        ("wall", wall_pt, (1.0, 0.0), 0.3, 1.2 if friction else 0.0),
    ):
        b.unilateral(name, b.gap(name, pt, body.point(), normal=normal), restitution=eps, friction=mu)
    b.constant_force("gravity", {"y": -m * 9.81})
    b.initial(
        q={"x": draw(st.sampled_from([-1.0, -0.999, -0.9])), "y": draw(st.sampled_from([0.0, 0.001, 0.05]))},
        u={"x": draw(st.floats(-3.0, 3.0)), "y": draw(st.floats(-3.0, 1.0))},
    )
    return b.build()


@pytest.mark.parametrize("name", FRICTION_SOLVERS)
@settings(max_examples=15, deadline=None)
@given(scene=point_mass_scenes())
def test_compiled_simulation_agrees_with_python_on_random_scenes(name, scene):
    """Whole trajectories (300 steps of 1 ms) of the compiled and the Python path."""
    _agree_on(name, scene)


@pytest.mark.parametrize("name", [name for name in SOLVERS if name not in FRICTION_SOLVERS])
@settings(max_examples=8, deadline=None)
@given(scene=point_mass_scenes(friction=False))
def test_compiled_simulation_agrees_with_python_on_frictionless_scenes(name, scene):
    """The same on frictionless scenes, for the compiled solvers the frictional test leaves out
    (each solver compiles a kernel of its own for each scene structure: a minute on a busy machine)."""
    _agree_on(name, scene)


def _agree_on(name, scene):
    kw = dict(dt=1e-3, steps=300, solver=name, record_impulses=True)
    try:
        ref = nsdyn.simulate(scene, **kw)
    except nsdyn.StepFailure as failure:
        with pytest.raises(nsdyn.StepFailure) as fast_failure:
            compiled.simulate(scene, **kw)
        assert fast_failure.value.t == failure.t
        return
    assert_agree(compiled.simulate(scene, **kw), ref)
