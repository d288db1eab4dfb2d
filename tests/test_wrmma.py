"""The WRMMA model file: mass matrix, forces at rest, signs, clamping, the tethered variant."""

from __future__ import annotations

import inspect
import math

import numpy as np
import pytest

from nsdyn.errors import ParameterError
from nsdyn.modelfile import load_model
from nsdyn.scene import ContactKind
from nsdyn.signals import SignalSum, SquareWave
from nsdyn.stepping import simulate

M_BLOCK = 8.6775e-9  # kg
K, G0, L, H = 2.0, 15e-6, 150e-6, 50e-6


@pytest.fixture(scope="module")
def model():
    return load_model("wrmma")


def magnet_formula(x, B=5e-3, p=5e-11, q1=43.1e-6, q2=201e-12):
    return p * B**2 / (x**2 + q1 * x + q2)


def test_coordinates_mass_matrix_and_resting_state(model):
    scene = model.build()
    assert scene.coordinates == ("x1", "y1", "x2")
    np.testing.assert_array_equal(scene.mass_matrix, M_BLOCK * np.eye(3))
    np.testing.assert_allclose(scene.q0, [0.0, H / 2, L + G0])
    np.testing.assert_array_equal(scene.u0, 0.0)
    assert scene.gaps["hammer"].value(scene.q0) == pytest.approx(G0, abs=1e-18)
    assert scene.gaps["floor"].value(scene.q0) == 0.0
    floor, hammer = scene.contact("floor"), scene.contact("hammer")
    assert floor.kind is ContactKind.BILATERAL and floor.friction == 0.5
    assert hammer.kind is ContactKind.UNILATERAL and hammer.restitution == 0.5 and hammer.friction == 0
    np.testing.assert_array_equal(scene.gaps["hammer"].w0, [-1.0, 0.0, 1.0])
    np.testing.assert_array_equal(scene.gaps["floor"].tangent_w0, [1.0, 0.0, 0.0])


def test_natural_frequency_and_period(model):
    f_n = math.sqrt(K / M_BLOCK) / (2 * math.pi)
    assert f_n == pytest.approx(2416.2, abs=0.05)
    assert 1 / model.build().period == pytest.approx(f_n, rel=1e-12)
    assert 1 / model.build(f_ratio=1.2).period == pytest.approx(1.2 * f_n, rel=1e-12)


def test_h_at_rest_with_every_signal_off(model):
    scene = model.build(beta=10.0)
    T = scene.period
    # t = 0.75 T: the magnet is off (sin < 0) and, with phi = 0, so is the clamping
    h = scene.h(scene.q0, scene.u0, 0.75 * T)
    np.testing.assert_allclose(h, [0.0, -10.0 * M_BLOCK * 9.81, 0.0], atol=1e-18)


def test_magnetic_force_at_the_rest_gap_matches_the_fit(model):
    scene = model.build(B=5e-3, Fc=0.0, beta=0.0)
    h = scene.h(scene.q0, scene.u0, 0.25 * scene.period)  # magnet on
    fm = magnet_formula(G0)
    assert fm == pytest.approx(1.1655e-6, rel=1e-4)  # 1.17 uN at 5 mT and 15 um
    np.testing.assert_allclose(h, [fm, 0.0, -fm], rtol=1e-12, atol=1e-18)
    # evaluated at max(gap, 0): a penetrated gap gives the contact value p B^2 / q2
    q = scene.q0.copy()
    q[2] = L - 1e-6
    h = scene.h(q, scene.u0, 0.25 * scene.period)
    # h_x2 = -k (g - g0) - fm with g = -1 um
    assert K * (G0 + 1e-6) - h[2] == pytest.approx(magnet_formula(0.0), rel=1e-9)


def test_the_spring_restores(model):
    scene = model.build(B=0.0, beta=0.0, Fc=0.0)
    for d in (+2e-6, -2e-6):
        q = scene.q0.copy()
        q[2] += d  # gap g0 + d
        h = scene.h(q, scene.u0, 0.0)
        np.testing.assert_allclose(h, [K * d, 0.0, -K * d], rtol=1e-9)
        # stretched (d > 0): the hammer is pulled back towards the body, and vice versa
        assert np.sign(h[2]) == -np.sign(d)


def test_the_damper_opposes_the_relative_velocity(model):
    scene = model.build(B=0.0, beta=0.0, Fc=0.0, c=1e-6)
    u = np.array([0.0, 0.0, 0.1])
    h = scene.h(scene.q0, u, 0.0)
    np.testing.assert_allclose(h, [1e-7, 0.0, -1e-7], rtol=1e-9)


def test_unclamped_scene_simulates_no_clamping(model):
    scene = model.build(Fc=0.0)
    assert "clamping" not in {f.name for f in scene.forces}
    nf = scene.contact("floor").normal_force
    assert not any(isinstance(t, SquareWave) for t in nf.terms())
    assert nf.value(0.3 * scene.period) == pytest.approx(10 * M_BLOCK * 9.81)
    clamped = model.build(Fc=1e-4, phi=1.0)
    assert "clamping" in {f.name for f in clamped.forces}
    nf = clamped.contact("floor").normal_force
    assert isinstance(nf, SignalSum)
    t_on = (math.pi / 2 - 1.0) / (2 * math.pi) * clamped.period  # sin(2 pi f t + phi) = 1
    assert nf.value(t_on) == pytest.approx(10 * M_BLOCK * 9.81 + 1e-4)


def test_clamped_body_does_not_move_while_clamping_is_on(model):
    scene = model.build(B=5e-3, beta=10.0, Fc=1e-4, phi=math.pi, f_ratio=1.1)
    n = 200
    traj = simulate(scene, dt=scene.period / n, steps=10 * n)
    clamping = next(f for f in scene.forces if f.name == "clamping").signal
    t_mid = traj.t[:-1] + 0.5 * scene.period / n
    on = np.array([clamping.value(t) > 0 for t in t_mid])
    # allow a few steps after the clamping switches on to stop the body (impulse mu N dt per step)
    settled = on.copy()
    for lag in range(1, 6):
        settled[lag:] &= on[:-lag]
    settled[:5] = False
    v1 = traj.velocity("x1")[1:]
    assert settled.sum() > 0.4 * on.sum()
    assert np.max(np.abs(v1[settled])) < 1e-15  # m/s: zero up to rounding
    # ... and it does move while the clamping is off
    assert np.max(np.abs(v1[~on])) > 1e-4


def test_tethered_scene_has_one_coordinate(model):
    scene = model.build(tethered=True)
    assert scene.coordinates == ("x2",)
    assert [c.name for c in scene.contacts] == ["hammer"]
    assert {f.name for f in scene.forces} == {"spring", "damper", "magnet"}
    assert scene.q0 == pytest.approx([L + G0])
    assert scene.gaps["hammer"].value(scene.q0) == pytest.approx(G0, abs=1e-18)
    assert [o.name for o in scene.observables] == ["gap_min", "gap_max", "impacts", "v_hammer_max"]
    h = scene.h(scene.q0, scene.u0, 0.25 * scene.period)
    assert h == pytest.approx([-magnet_formula(G0)], rel=1e-9)


def test_observables(model):
    names = [o.name for o in model.build().observables]
    assert names == ["v_robot", "gap_min", "gap_max", "impacts", "v_hammer_max"]


@pytest.mark.parametrize(
    "name, value",
    [("B", -1e-3), ("beta", -1.0), ("Fc", -1e-5), ("f_ratio", 0.0), ("eps", 1.5), ("mu", -0.1),
     ("k", 0.0), ("m", -1.0), ("q2", 0.0), ("c", float("nan"))],
)  # fmt: skip
def test_invalid_parameters_are_named(model, name, value):
    with pytest.raises(ParameterError, match=f"`{name}`.*{value}"):
        model.module.build(**{name: value})


def test_invalid_parameters_are_all_reported_at_once(model):
    with pytest.raises(ParameterError) as err:
        model.build(B=-1.0, f_ratio=-2.0)
    assert "`B`" in str(err.value) and "`f_ratio`" in str(err.value)
    with pytest.raises(ParameterError, match="tethered"):
        model.build(tethered="yes")


def _documented_parameters(doc: str) -> dict[str, str]:
    """The entries of a model docstring's ``Parameters (SI units)`` section: name -> description."""
    lines = doc.split("Parameters (SI units)\n---------------------\n", 1)[1].splitlines()
    entries: dict[str, str] = {}
    for k, line in enumerate(lines):
        if k + 1 < len(lines) and set(lines[k + 1]) == {"-"}:  # the next section's title
            break
        if line and not line.startswith(" "):
            name = line.split(" : ")[0].strip()
            entries[name] = ""
        elif line.strip():
            entries[name] += line.strip() + " "
    return entries


@pytest.mark.parametrize("name", ["wrmma", "woodpecker"])
def test_every_parameter_is_documented_with_its_unit(name):
    loaded = load_model(name)
    entries = _documented_parameters(inspect.getdoc(loaded.module))
    signature = inspect.signature(loaded.module.build).parameters
    assert set(entries) == set(signature)
    for parameter, spec in signature.items():
        if isinstance(spec.default, float) or spec.default is None:  # a quantity: its unit in brackets
            assert "[" in entries[parameter] and "]" in entries[parameter], parameter
