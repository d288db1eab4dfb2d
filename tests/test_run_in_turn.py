"""Prepared scenes run in turn (:func:`nsdyn.periodic.run_in_turn`): a sweep's values with their runs'
set-up shared are the chain of single runs, each from the end state of the one before, to the bit."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import nsdyn
import nsdyn.compiled
from nsdyn.errors import ParameterError, StepFailure, UnstableStep
from nsdyn.modelfile import load_model
from nsdyn.observables import MeanVelocity
from nsdyn.periodic import prepare, run_in_turn

SETTINGS = dict(steps_per_period=100, transient_periods=2, record_periods=3)
PUSHED_MASS = Path(__file__).parent / "scenes" / "pushed_mass.py"


def chained(readies, **start):
    """The single runs of ``readies``, each from the end state of the one before."""
    out = []
    for ready in readies:
        result = ready.run(**SETTINGS, **start)
        start = dict(q0=result.q, u0=result.u, active0=result.active, stuck0=result.stuck)
        out.append(result)
    return out


def assert_same(single, in_turn):
    assert len(in_turn) == len(single)
    for a, (b, seconds) in zip(single, in_turn, strict=True):
        assert (a.names, a.units, a.settings, a.stats) == (b.names, b.units, b.settings, b.stats)
        for field in ("values", "q", "u", "active"):
            np.testing.assert_array_equal(getattr(a, field), getattr(b, field), err_msg=field)
        assert (a.stuck is None) == (b.stuck is None)
        if a.stuck is not None:
            np.testing.assert_array_equal(a.stuck, b.stuck)
        assert np.isfinite(seconds) and seconds >= 0.0


def wrmma_values(**fixed):
    model = load_model("wrmma")
    return [prepare(model.build(f_ratio=f, **fixed), "enum", "compiled") for f in (0.9, 1.0, 1.1, 1.2)]


@pytest.mark.parametrize(
    "fixed",
    [dict(Fc=0.0, beta=10.0), dict(), dict(n_hammers=2, phase_step=0.5, per_hammer_observables=False)],
    ids=["untethered", "clamped", "two hammers (aggregates)"],
)
def test_values_of_one_structure_are_the_chain_of_runs(fixed):
    readies = wrmma_values(**fixed)
    assert len({r.kernel.module for r in readies}) == 1  # (one structure: the shared set-up)
    assert_same(chained(readies), list(run_in_turn(readies, **SETTINGS)))


def test_the_start_state_is_the_first_runs():
    readies = wrmma_values(Fc=0.0)
    first = readies[0].run(**SETTINGS)
    start = dict(q0=first.q, u0=first.u, active0=first.active)
    assert_same(chained(readies, **start), list(run_in_turn(readies, **SETTINGS, **start)))


def test_static_friction_carries_the_stick_state():
    model = load_model(str(PUSHED_MASS))
    readies = [prepare(model.build(v=v), backend="compiled") for v in (0.05, 0.06, 0.07)]
    assert readies[0].scene.has_static_friction
    single = chained(readies)
    assert single[-1].stuck is not None
    assert_same(single, list(run_in_turn(readies, **SETTINGS)))


def test_python_and_compiled_values_mixed():
    """Scenes on the Python path and of other structures run one by one, in their place."""
    model = load_model("wrmma")
    readies = [
        prepare(model.build(f_ratio=0.9, Fc=0.0), "enum", "compiled"),
        prepare(model.build(f_ratio=1.0, Fc=0.0), "enum", "python"),
        prepare(model.build(f_ratio=1.1, Fc=0.0), "enum", "compiled"),
        prepare(model.build(f_ratio=1.2), "enum", "compiled"),  # clamped: another structure
        prepare(model.build(f_ratio=1.3), "enum", "compiled"),
    ]
    assert [r.backend for r in readies] == ["compiled", "python", "compiled", "compiled", "compiled"]
    assert_same(chained(readies), list(run_in_turn(readies, **SETTINGS)))


def _law(g, v, t, k):
    return -k * g


def pushed_mass(k: float, law: bool) -> nsdyn.Scene:
    """A mass on a spring of stiffness ``k`` [N/m] against a stop, pushed by a sine of period
    0.1 s: a compiled force law (``law``, which the stable-step check does not see) or a linear
    :class:`~nsdyn.forces.Spring`."""
    b = nsdyn.SceneBuilder("pushed mass")
    b.point_mass("p", mass=1e-3, x="x")
    anchor = b.linear_gap("anchor", {"x": 1.0}, constant=-1e-3)
    if law:
        b.function_force("spring", anchor, _law, (k,))
    else:
        b.spring("spring", anchor, stiffness=k)
    b.unilateral("stop", b.linear_gap("stop", {"x": 1.0}, constant=1e-3), restitution=0.5)
    b.signal_force("push", {"x": 1e-3}, nsdyn.signals.Sine(1.0, 10.0))
    b.period = 0.1
    b.observable(MeanVelocity("v", "x"))
    return b.build()


def test_a_failing_value_ends_the_runs_after_the_ones_before_it():
    """A value whose run blows up is raised as its single run raises it, after the values before it."""
    readies = [prepare(pushed_mass(k, law=True), backend="compiled") for k in (1.0, 2.0, 1e200, 3.0)]
    assert len({r.kernel.module for r in readies}) == 1  # (one structure)
    single = chained(readies[:2])
    start = dict(q0=single[-1].q, u0=single[-1].u, active0=single[-1].active)
    with pytest.raises(StepFailure) as expected:
        readies[2].run(**SETTINGS, **start)
    got = []
    with pytest.raises(StepFailure) as raised:
        for item in run_in_turn(readies, **SETTINGS):
            got.append(item)
    assert str(raised.value) == str(expected.value) and raised.value.t == expected.value.t
    assert_same(single, got)


def test_an_unstable_value_ends_the_runs_after_the_ones_before_it():
    # dt = 1 ms: k = 1e6 N/m is beyond the stable step
    readies = [prepare(pushed_mass(k, law=False), backend="compiled") for k in (1.0, 2.0, 1e6, 3.0)]
    assert len({r.kernel.module for r in readies}) == 1
    with pytest.raises(UnstableStep) as expected:
        readies[2].run(**SETTINGS)
    got = []
    with pytest.raises(UnstableStep) as raised:
        for item in run_in_turn(readies, **SETTINGS):
            got.append(item)
    assert str(raised.value) == str(expected.value)
    assert_same(chained(readies[:2]), got)


def test_kernels_of_two_structures_are_refused():
    model = load_model("wrmma")
    a = prepare(model.build(Fc=0.0), "enum", "compiled").kernel
    b = prepare(model.build(), "enum", "compiled").kernel
    assert a.module is not b.module
    with pytest.raises(ParameterError, match="share one module"):
        list(nsdyn.compiled.run_periodic_values([a, b], **SETTINGS))


def test_bad_periods_are_refused_before_any_run():
    readies = wrmma_values(Fc=0.0)
    with pytest.raises(ParameterError, match="steps_per_period"):
        next(run_in_turn(readies, steps_per_period=0, transient_periods=1, record_periods=1))
