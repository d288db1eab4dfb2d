"""Hard cases of stiff springs and long runs: the stability check, the theta method, drift.

Expectations (docs/hard-cases.md): an explicit run beyond omega dt = 2 is
refused before its first step, on every path, with an error naming omega*dt
and the remedy; the theta method stays stable at any omega dt (theta = 1/2
keeps the springs' energy); bilateral constraints do not drift over 10^7
steps.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

import nsdyn
from nsdyn.errors import UnstableStep
from nsdyn.periodic import prepare, run_periodic
from nsdyn.stability import amplification, check_step

pytestmark = pytest.mark.hard


def oscillator(k=1e4, m=1.0, c=0.0, period=None, floor=False, x0=0.01):
    """A mass on a spring (and damper) to x = 0, optionally above a floor and with a forcing period."""
    b = nsdyn.SceneBuilder("oscillator")
    mass = b.point_mass("mass", m, x="x", y="y") if floor else b.point_mass("mass", m, x="x")
    spring = b.gap("spring", b.fixed_point(), mass.point(), normal=(1.0, 0.0))
    b.spring("spring", spring, stiffness=k)
    if c:
        b.damper("damper", spring, damping=c)
    if floor:
        b.constant_force("gravity", {"y": -m * 9.81})
        b.unilateral("floor", b.gap("floor", b.fixed_point(), mass.point()), restitution=0.5, friction=0.3)
        b.initial(q={"x": x0, "y": 1e-3}, u={"x": 0.0})
    else:
        b.initial(q={"x": x0})
    if period is not None:
        from nsdyn.observables import MeanVelocity

        b.period = period
        b.observable(MeanVelocity("v", "x"))
    return b.build()


def spring_energy(scene, traj, k):
    return 0.5 * scene.mass_matrix[0, 0] * traj.u[:, 0] ** 2 + 0.5 * k * traj.q[:, 0] ** 2


@pytest.mark.parametrize("omega_dt", [2.05, 5.0, 50.0])
def test_explicit_step_beyond_the_limit_is_refused_on_every_path(omega_dt):
    """omega dt > 2: UnstableStep before the first step from simulate, the stepper, periodic runs, sweeps'
    prepare.
    """
    k, m = 1e4, 1.0
    dt = omega_dt / math.sqrt(k / m)
    scene = oscillator(k=k, m=m, period=10 * dt)
    with pytest.raises(UnstableStep) as info:
        nsdyn.simulate(scene, dt=dt, steps=10)
    message = str(info.value)
    assert f"omega*dt = {omega_dt:.4g}" in message
    assert "theta = 0.5" in message and "dt <=" in message and "steps_per_period >=" in message
    with pytest.raises(UnstableStep):
        nsdyn.MoreauMidpoint(scene, dt)
    for backend in ("python", "auto"):
        with pytest.raises(UnstableStep):
            run_periodic(scene, steps_per_period=10, transient_periods=1, record_periods=1, backend=backend)
        with pytest.raises(UnstableStep):
            prepare(scene, "enum", backend).run(steps_per_period=10, transient_periods=1, record_periods=1)


def test_compiled_paths_check_the_step():
    """The compiled simulate and periodic kernels make the same check before running."""
    compiled = pytest.importorskip("nsdyn.compiled")
    k, m = 1e4, 1.0
    dt = 3.0 / math.sqrt(k / m)
    scene = oscillator(k=k, m=m, period=10 * dt)
    with pytest.raises(UnstableStep):
        compiled.simulate(scene, dt=dt, steps=10)
    with pytest.raises(UnstableStep):
        compiled.run_periodic(scene, steps_per_period=10, transient_periods=1, record_periods=1)


def test_the_stable_step_looked_up_for_equal_springs_still_refuses_a_longer_step():
    """A value whose springs and masses are those of an earlier one finds the largest stable step
    looked up; a step beyond it is refused all the same, and a stiffer spring is checked anew."""
    k, m = 1e4, 1.0
    limit = 2.0 / math.sqrt(k / m)
    for _ in range(2):  # the second time from the lookup
        assert check_step(oscillator(k=k, m=m), 0.5 * limit) is None
        with pytest.raises(UnstableStep, match="omega\\*dt = 2.1"):
            check_step(oscillator(k=k, m=m), 1.05 * limit)
    with pytest.raises(UnstableStep, match="omega\\*dt = 2.1"):
        check_step(oscillator(k=4 * k, m=m), 0.525 * limit)  # omega doubled
    assert check_step(oscillator(k=4 * k, m=m), 0.45 * limit) is None


@pytest.mark.parametrize("omega_dt", [1.0, 1.9, 1.99])
def test_explicit_step_below_the_limit_runs_bounded(omega_dt):
    """omega dt < 2: no error, and the leapfrog energy stays within its bound (1 - (omega dt / 2)^2)^-1."""
    k, m = 1e4, 1.0
    dt = omega_dt / math.sqrt(k / m)
    scene = oscillator(k=k, m=m)
    traj = nsdyn.simulate(scene, dt=dt, steps=2000)
    E = spring_energy(scene, traj, k)
    assert E.max() <= E[0] / (1 - (omega_dt / 2) ** 2) * (1 + 1e-9)


def test_damper_beyond_its_explicit_limit_is_refused():
    """A damper alone: the explicit velocity update diverges for c dt / m > 2; the error says so before
    running.
    """
    m, c = 1.0, 100.0
    b = nsdyn.SceneBuilder("dashpot")
    mass = b.point_mass("mass", m, x="x")
    b.damper("damper", b.gap("d", b.fixed_point(), mass.point(), normal=(1.0, 0.0)), damping=c)
    b.initial(u={"x": 1.0})
    scene = b.build()
    nsdyn.simulate(scene, dt=1.9 * m / c, steps=10)
    with pytest.raises(UnstableStep):
        nsdyn.simulate(scene, dt=2.1 * m / c, steps=10)


def test_constrained_stiff_mode_is_not_counted():
    """A stiff spring on a coordinate a bilateral constraint holds adds no mode: no error."""
    b = nsdyn.SceneBuilder("held")
    a = b.point_mass("a", 1.0, x="xa")
    c = b.point_mass("c", 1.0, x="xc")
    b.spring("soft", b.gap("soft", b.fixed_point(), a.point(), normal=(1.0, 0.0)), stiffness=1.0)
    stiff = b.gap("stiff", a.point(), c.point(), normal=(1.0, 0.0), offset=0.1)
    b.spring("stiff", stiff, stiffness=1e12, rest=0.0)
    b.bilateral("rod", stiff)
    b.initial(q={"xa": 0.01, "xc": 0.11})
    scene = b.build()
    traj = nsdyn.simulate(scene, dt=1e-2, steps=50)
    assert np.all(np.isfinite(traj.q)) and np.max(np.abs(traj.q[:, 0])) <= 0.02


@pytest.mark.parametrize("omega_dt", [1.0, 10.0, 1000.0])
def test_theta_half_keeps_the_spring_energy(omega_dt):
    """theta = 1/2 at any omega dt: stable, and an undamped spring keeps its energy to rounding."""
    k, m = 1e4, 1.0
    dt = omega_dt / math.sqrt(k / m)
    scene = oscillator(k=k, m=m)
    steps = 300
    traj = nsdyn.simulate(scene, dt=dt, steps=steps, theta=0.5)
    E = spring_energy(scene, traj, k)
    # rounding only: a few ulps per step, amplified by the iteration matrix's condition (omega dt)
    np.testing.assert_allclose(E, E[0], rtol=steps * np.finfo(float).eps * max(1.0, omega_dt))
    assert traj.settings["theta"] == 0.5


def test_theta_one_damps_and_theta_below_half_is_checked():
    """theta = 1 dissipates (energy never rises); theta < 1/2 is explicit enough to be checked, and
    refused."""
    k, m = 1e4, 1.0
    dt = 10.0 / math.sqrt(k / m)
    scene = oscillator(k=k, m=m)
    E = spring_energy(scene, nsdyn.simulate(scene, dt=dt, steps=100, theta=1.0), k)
    assert np.all(np.diff(E) <= 1e-12 * E[0]) and E[-1] < 0.5 * E[0]
    with pytest.raises(UnstableStep):
        nsdyn.simulate(scene, dt=dt, steps=10, theta=0.25)
    with pytest.raises(nsdyn.ParameterError):
        nsdyn.simulate(scene, dt=dt, steps=10, theta=1.5)


def test_theta_with_contacts_and_damping_gains_no_energy():
    """A stiff spring-damper mass sliding on a rough floor, theta = 1/2 at omega dt = 20: finite, never gains
    energy.
    """
    k, m, c = 1e6, 1.0, 5.0
    dt = 20.0 / math.sqrt(k / m)
    scene = oscillator(k=k, m=m, c=c, floor=True)
    traj = nsdyn.simulate(scene, dt=dt, steps=300, theta=0.5)
    E = 0.5 * np.sum(traj.u**2, axis=1) + 0.5 * k * traj.q[:, 0] ** 2 + 9.81 * traj.q[:, 1]
    assert np.all(np.isfinite(E))
    assert np.all(np.diff(E) <= 1e-12 * E[0] + 0.5 * (9.81 * dt) ** 2)


def test_theta_is_python_only_and_auto_falls_back():
    """compiled.explain names the theta method; backend='auto' runs it on the Python path, 'compiled'
    refuses.
    """
    compiled = pytest.importorskip("nsdyn.compiled")
    scene = oscillator(period=1e-2)
    assert any("theta" in r for r in compiled.explain(scene, "enum", theta=0.5))
    assert not compiled.supports(scene, "enum", theta=0.5)
    result = run_periodic(scene, steps_per_period=20, transient_periods=1, record_periods=1, theta=0.5)
    assert result.settings["backend"] == "python"
    with pytest.raises(nsdyn.ParameterError, match="theta"):
        run_periodic(
            scene, steps_per_period=20, transient_periods=1, record_periods=1, theta=0.5, backend="compiled"
        )


def test_amplification_matches_a_step():
    """The check's linear map is the stepper's step (one formula for the spring part, checked against it)."""
    scene = oscillator(k=3e3, m=2.0, c=4.0)
    dt = 1e-3
    for theta in (None, 0.5, 1.0):
        A = amplification(scene, dt, theta)
        stepper = nsdyn.MoreauMidpoint(scene, dt, theta=theta)
        q, u = stepper.step(0.0, np.array([0.01]), np.array([0.2]))
        np.testing.assert_allclose(A @ [0.01, 0.2], [q[0], u[0]], rtol=1e-12)
    assert check_step(scene, dt) is None


def test_wrmma_command_line_refuses_one_step_per_period(tmp_path, models_dir):
    """`nsdyn simulate models/wrmma.py --periods 20 --steps-per-period 1` exits 2 naming omega*dt; --theta
    0.5 runs.
    """
    out = tmp_path / "w.csv"
    cmd = [
        sys.executable,
        "-m",
        "nsdyn.cli",
        "simulate",
        str(models_dir / "wrmma.py"),
        "--periods",
        "20",
        "--steps-per-period",
        "1",
        "--out",
        str(out),
    ]
    bad = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2
    assert "omega*dt" in bad.stderr and "theta" in bad.stderr and not out.exists()
    good = subprocess.run(cmd + ["--theta", "0.5"], capture_output=True, text=True, timeout=300)
    assert good.returncode == 0, good.stderr
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.all(np.isfinite(data)) and np.max(np.abs(data[:, 1:4])) < 1e-2  # metres: micrometre motions


def test_bilateral_constraint_does_not_drift_in_ten_million_steps():
    """Two masses joined by a bilateral rod, on a spring, 10^7 steps (compiled): the rod keeps its length.

    The constraint holds at velocity level to rounding, so the gap is a random
    walk of roundings: below 1e-9 of the rod length 0.1 m, and the leapfrog
    energy stays within its bound.
    """
    compiled = pytest.importorskip("nsdyn.compiled")
    b = nsdyn.SceneBuilder("rod")
    a = b.point_mass("a", 1.0, x="xa")
    c = b.point_mass("c", 1.0, x="xc")
    b.spring("spring", b.gap("spring", b.fixed_point(), a.point(), normal=(1.0, 0.0)), stiffness=100.0)
    rod = b.gap("rod", a.point(), c.point(), normal=(1.0, 0.0), offset=0.1)
    b.bilateral("rod", rod)
    b.initial(q={"xa": 0.01, "xc": 0.11})
    scene = b.build()
    assert compiled.supports(scene, "enum")
    steps = 10_000_000
    traj = compiled.simulate(scene, dt=1e-4, steps=steps, record_every=steps // 10)
    g = traj.q[:, 1] - traj.q[:, 0] - 0.1
    assert np.max(np.abs(g)) <= 1e-10
    E = 0.5 * np.sum(traj.u**2, axis=1) + 0.5 * 100.0 * traj.q[:, 0] ** 2
    omega_dt = math.sqrt(100.0 / 2.0) * 1e-4
    assert np.all(E <= E[0] / (1 - (omega_dt / 2) ** 2) * (1 + 1e-6))


def _stiff_law(g, v, t, k):
    return -k * g


def _stiff_law_against_a_stop():
    """A point pushed at 1 m/s into a stop 1 um away, held by a force law of k = 1e9 N/m."""
    b = nsdyn.SceneBuilder("stiff law")
    b.point_mass("p", mass=1e-3, x="x")
    b.function_force("spring", b.linear_gap("anchor", {"x": 1.0}), _stiff_law, (1e9,))
    b.unilateral("stop", b.linear_gap("stop", {"x": 1.0}, constant=1e-6), restitution=0.5)
    b.initial(q={"x": 0.0}, u={"x": 1.0})
    return b.build()


def test_a_law_stiffer_than_the_step_fails_at_its_step_against_a_contact():
    """A force law the stability check cannot see (a function of the gap) blows up against a
    closed contact: the step that meets it fails with its time, the same on both paths, instead
    of the contact solver refusing its data."""
    from nsdyn import compiled
    from nsdyn.errors import StepFailure

    scene = _stiff_law_against_a_stop()
    failures = []
    for run in (nsdyn.simulate, compiled.simulate):
        with pytest.raises(StepFailure, match=r"non-finite velocity before the contact problem") as info:
            run(scene, dt=1e-5, t_end=1e-2)
        failures.append((str(info.value), info.value.t, info.value.active))
    assert failures[0] == failures[1]
    assert 0.0 < failures[0][1] < 1e-2 and failures[0][2] == ("stop",)


def test_a_step_so_long_that_the_map_overflows_is_unstable_with_a_real_remedy():
    # twin_hammer at f_ratio = 1e-300: a period of 4e296 s, so dt = T / 50 overflows the
    # amplification matrix; refused (not numpy's LinAlgError), with the stable step it has
    from nsdyn.modelfile import load_model

    scene = load_model("twin_hammer").build(f_ratio=1e-300)
    with pytest.raises(UnstableStep, match=r"dt <= 8\.0\d*e-05 s"):
        check_step(scene, scene.period / 50)


def test_a_run_blown_up_by_a_law_the_check_cannot_see_names_it():
    """A stiff force law of the gap is not refused before the run (its stiffness depends on the
    state), but the run it blows up says which forces the stability check did not see, on both
    paths, with and without a closed contact."""
    from nsdyn import compiled
    from nsdyn.errors import StepFailure
    from nsdyn.forces import FunctionLaw

    b = nsdyn.SceneBuilder("stiff law alone")
    b.point_mass("m", mass=1e-3, x="x")
    b.gap_force("spring", b.linear_gap("g", {"x": 1.0}), FunctionLaw(_stiff_law_of_the_gap, (1e6,)))
    b.initial(q={"x": 1e-3})
    scene = b.build()
    check_step(scene, 1e-3)  # nothing for it to see: a linear spring this stiff is refused
    hint = (
        "(the stable step is checked for linear springs and dampers only, not for GapForce 'spring' "
        "(FunctionLaw): a stiff force law blows up the explicit step as a stiff spring does; try a "
        "smaller dt)"
    )
    for run in (nsdyn.simulate, compiled.simulate):
        with pytest.raises(StepFailure, match=r"non-finite velocity after the step at t = ") as info:
            run(scene, dt=1e-3, steps=2000)
        assert str(info.value).endswith(hint), str(info.value)
    # against a closed contact
    scene = _stiff_law_against_a_stop()
    for run in (nsdyn.simulate, compiled.simulate):
        with pytest.raises(StepFailure, match=r"not for FunctionForce 'spring': a stiff force law"):
            run(scene, dt=1e-5, t_end=1e-2)
    # a scene of linear springs only gets no hint (its check refuses it before the run)
    assert nsdyn.stability.unchecked_forces(oscillator()) == ""


def _stiff_law_of_the_gap(g, k):
    return -k * g
