"""Multi-hammer WRMMA: one hammer is the paper's device, per-hammer parameters, aggregates,
the symmetries of several hammers, the twin-hammer tutorial model and the studies beyond the paper."""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

import nsdyn
from nsdyn.cli import main
from nsdyn.errors import ModelError, ParameterError
from nsdyn.forces import RationalAttraction
from nsdyn.modelfile import load_model, parse_assignments
from nsdyn.observables import (
    Aggregate,
    Aggregation,
    Extremum,
    GapExtremum,
    ImpactCount,
    MeanVelocity,
    VelocityExtremum,
)
from nsdyn.periodic import run_periodic
from nsdyn.reproduce import BEYOND, IN_ALL, STUDIES, reproduce, study
from nsdyn.signals import Constant, SquareWave
from nsdyn.stepping import simulate
from nsdyn.sweep import read_csv, sweep

RUN = dict(steps_per_period=200, transient_periods=2, record_periods=3)


@pytest.fixture(scope="module")
def wrmma():
    return load_model("wrmma")


def paper_device(B=5e-3, beta=10.0, Fc=1e-4, phi=0.0, mu=0.5, eps=0.5, p=5e-11, k=2.0, c=1e-6,
                 m=8.6775e-9, g0=15e-6, L=150e-6, H=50e-6, q1=43.1e-6, q2=201e-12, g=9.81,
                 tethered=False, f_ratio=1.0):  # fmt: skip
    """The single-hammer scene as models/wrmma.py built it before it took n_hammers (frozen copy)."""
    f_n = math.sqrt(k / m) / (2.0 * math.pi)
    f = f_ratio * f_n
    b = nsdyn.SceneBuilder("wrmma-tethered" if tethered else "wrmma")
    b.parameters = dict(B=B, beta=beta, Fc=Fc, phi=phi, mu=mu, eps=eps, p=p, k=k, c=c, m=m, g0=g0, L=L)
    b.parameters.update(H=H, q1=q1, q2=q2, g=g, f_ratio=f_ratio, tethered=tethered, f_n=f_n, f=f)
    b.period = 1.0 / f
    if tethered:
        b.point_mass("hammer", mass=m, x="x2")
        hammer = b.linear_gap("hammer", {"x2": 1.0}, constant=-L)
    else:
        b.point_mass("body", mass=m, x="x1", y="y1")
        b.point_mass("hammer", mass=m, x="x2")
        floor = b.linear_gap("floor", {"y1": 1.0}, constant=-H / 2, tangent={"x1": 1.0})
        hammer = b.linear_gap("hammer", {"x2": 1.0, "x1": -1.0}, constant=-L)
        normal_force = Constant(beta * m * g)
        if Fc > 0:
            normal_force = normal_force + SquareWave(Fc, f, phi)
        b.bilateral("floor", floor, friction=mu, normal_force=normal_force)
        b.constant_force("weight", {"y1": -beta * m * g})
        if Fc > 0:
            b.signal_force("clamping", {"y1": -Fc}, SquareWave(1.0, f, phi))
    b.unilateral("hammer", hammer, restitution=eps)
    b.spring("spring", hammer, stiffness=k, rest=g0)
    b.damper("damper", hammer, damping=c)
    b.gap_force("magnet", hammer, RationalAttraction(p * B * B, q1, q2), SquareWave(1.0, f, 0.0))
    b.initial(q={"x2": L + g0} if tethered else {"x1": 0.0, "y1": H / 2, "x2": L + g0})
    if not tethered:
        b.observable(MeanVelocity("v_robot", "x1", description="mean body velocity over the period"))
    b.observable(GapExtremum("gap_min", "hammer", Extremum.MIN, description="smallest hammer gap"))
    b.observable(GapExtremum("gap_max", "hammer", Extremum.MAX, description="largest hammer gap"))
    b.observable(ImpactCount("impacts", "hammer", description="hammer-body impacts"))
    b.observable(VelocityExtremum("v_hammer_max", "x2", Extremum.MAX_ABS, description="largest hammer speed"))
    return b.build()


def assert_same_scene(a, b):
    for field in dataclasses.fields(a):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if field.name == "parameters":
            # the provenance also records the new parameters (n_hammers, side, ...)
            assert {k: y[k] for k in x} == x
        elif isinstance(x, np.ndarray):
            np.testing.assert_array_equal(x, y)
        elif field.name in ("gaps", "forces", "contacts", "bodies"):
            assert repr(x) == repr(y), field.name
        else:
            assert x == y, field.name


SET_UPS = [{}, {"tethered": True}, {"Fc": 0.0, "beta": 100.0}, {"phi": math.pi, "B": 2.5e-3, "f_ratio": 1.1}]


@pytest.mark.parametrize("kw", SET_UPS)
def test_one_hammer_is_the_paper_device(wrmma, kw):
    reference = paper_device(**kw)
    assert_same_scene(reference, wrmma.build(**kw))
    assert_same_scene(reference, wrmma.build(n_hammers=1, side=1, phase=0.0, phase_step=2.0, **kw))
    assert_same_scene(reference, wrmma.build(n_hammers=1, k=[2.0], m_hammer=8.6775e-9, **kw))


def test_one_hammer_gives_the_paper_device_trajectory_exactly(wrmma):
    # the same scene on the same path: the same arithmetic, so the same bits
    for kw in ({"f_ratio": 1.06, "Fc": 0.0}, {"tethered": True, "f_ratio": 1.05}):
        a = simulate(paper_device(**kw), dt=paper_device(**kw).period / 100, steps=300, solver="enum")
        scene = wrmma.build(n_hammers=1, **kw)
        b = simulate(scene, dt=scene.period / 100, steps=300, solver="enum")
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.u, b.u)


def test_per_hammer_parameters_shared_or_one_each(wrmma):
    shared = wrmma.build(n_hammers=3, k=1.5, eps=0.3)
    listed = wrmma.build(n_hammers=3, k=(1.5, 1.5, 1.5), eps=[0.3, 0.3, 0.3])
    assert_same_scene(shared, listed)
    scene = wrmma.build(n_hammers=3, k=(2.0, 1.0, 3.0), side=(1, -1, 1), m_hammer=(1e-8, 2e-8, 3e-8),
                        g0=(10e-6, 15e-6, 20e-6), eps=(0.1, 0.2, 0.3))  # fmt: skip
    assert scene.coordinates == ("x1", "y1", "x2", "x3", "x4")
    np.testing.assert_array_equal(np.diag(scene.mass_matrix), [8.6775e-9, 8.6775e-9, 1e-8, 2e-8, 3e-8])
    assert [c.name for c in scene.contacts] == ["floor", "hammer_1", "hammer_2", "hammer_3"]
    assert [c.restitution for c in scene.contacts[1:]] == [0.1, 0.2, 0.3]
    for i, (side, g0) in enumerate(((1, 10e-6), (-1, 15e-6), (1, 20e-6)), start=1):
        gap = scene.gaps[f"hammer_{i}"]
        assert gap.value(scene.q0) == pytest.approx(g0, rel=1e-9)
        np.testing.assert_array_equal(gap.w0[[0, 1 + i]], [-side, side])
    springs = {e.name: e.k for e in scene.forces if e.name.startswith("spring")}
    assert springs == {"spring_1": 2.0, "spring_2": 1.0, "spring_3": 3.0}
    # f~ is relative to hammer 1
    assert 1 / scene.period == pytest.approx(math.sqrt(2.0 / 1e-8) / (2 * math.pi), rel=1e-12)


@pytest.mark.parametrize(
    "kw, match",
    [
        (
            dict(n_hammers=2, k=(1.0, 2.0, 3.0)),
            r"`k` must be one value or 2 values .*got 3: \(1.0, 2.0, 3.0\)",
        ),
        (dict(n_hammers=3, side=(1, 0, -1)), r"`side` must be \+1 or -1, got 0 \(hammer 2 of \(1, 0, -1\)\)"),
        (dict(n_hammers=2, eps=(0.5, 1.5)), r"`eps` must be in \[0, 1\], got 1.5"),
        (dict(n_hammers=2, m_hammer=(1e-8, -1e-8)), r"`m_hammer` must be > 0"),
        (dict(n_hammers=0), r"`n_hammers` must be an integer >= 1, got 0"),
        (dict(n_hammers=2.0), r"`n_hammers` must be an integer"),
        (dict(n_hammers=2, phase=(0.0, math.nan)), r"`phase`"),
        (dict(phase_step=math.inf), r"`phase_step`"),
    ],
)
def test_bad_per_hammer_values_name_the_parameter_and_value(wrmma, kw, match):
    with pytest.raises(ParameterError, match=match):
        wrmma.build(**kw)


def test_set_takes_comma_separated_lists(wrmma):
    got = parse_assignments(wrmma, ["n_hammers=2", "k=2,1.5", "side=1,-1", "m_hammer=1e-8", "tethered=yes"])
    assert got == {"n_hammers": 2, "k": (2.0, 1.5), "side": (1, -1), "m_hammer": 1e-8, "tethered": True}
    assert parse_assignments(wrmma, ["m_hammer=1e-8,2e-8", "m_hammer=none"]) == {"m_hammer": None}
    assert parse_assignments(wrmma, ["m_hammer=1e-8, 2e-8"]) == {"m_hammer": (1e-8, 2e-8)}
    with pytest.raises(ParameterError, match=r"`side` of model 'wrmma' expects an integer, got '1.5'"):
        parse_assignments(wrmma, ["side=1,1.5"])
    with pytest.raises(ParameterError, match=r"parameter `k`: empty item in the list '2,'"):
        parse_assignments(wrmma, ["k=2,"])
    with pytest.raises(ParameterError, match=r"parameter `k` of model 'wrmma' is \(2.0, inf\)"):
        wrmma.build(k=(2.0, math.inf), n_hammers=2)


def test_set_lists_for_tuple_string_and_bool_defaults(tmp_path):
    path = tmp_path / "toy.py"
    path.write_text(
        "import nsdyn\n"
        "def build(w=(1.0, 2.0), label='a,b', flags=True, n=(1,)):\n"
        "    b = nsdyn.SceneBuilder(label)\n"
        "    b.point_mass('p', mass=1.0, x='x')\n"
        "    return b.build()\n"
    )
    toy = load_model(path)
    got = parse_assignments(toy, ["w=3", "label=x,y", "flags=1,off", "n=4,5"])
    assert got == {"w": (3.0,), "label": "x,y", "flags": (True, False), "n": (4, 5)}


def test_cli_simulate_takes_per_hammer_lists(tmp_path, capsys):
    out = tmp_path / "h.csv"
    args = ["simulate", "wrmma", "--set", "n_hammers=2", "--set", "side=1,-1", "--set", "k=2,1.5"]
    assert main([*args, "--periods", "2", "--steps-per-period", "100", "--out", str(out)]) == 0
    header = out.read_text().splitlines()[0].split(",")
    assert header == ["t", "x1", "y1", "x2", "x3", "u_x1", "u_y1", "u_x2", "u_x3"]
    assert main([*args[:-1], "k=2,1.5,1", "--periods", "1", "--out", str(out)]) == 2
    assert (
        "`k` must be one value or 2 values (one per hammer), got 3: (2.0, 1.5, 1.0)"
        in capsys.readouterr().err
    )


def test_aggregates_combine_the_hammers_on_either_path(wrmma):
    scene = wrmma.build(n_hammers=2, tethered=True, k=(2.0, 1.6), f_ratio=0.95)
    assert [a.name for a in scene.aggregates] == ["gap_min", "gap_max", "impacts", "v_hammer_max"]
    results = [run_periodic(scene, **RUN, backend=b) for b in ("python", "compiled")]
    for r in results:
        v = {n: r.values[:, i] for i, n in enumerate(r.names)}
        np.testing.assert_array_equal(v["gap_min"], np.minimum(v["gap_min_1"], v["gap_min_2"]))
        np.testing.assert_array_equal(v["gap_max"], np.maximum(v["gap_max_1"], v["gap_max_2"]))
        np.testing.assert_array_equal(v["impacts"], v["impacts_1"] + v["impacts_2"])
        np.testing.assert_array_equal(v["v_hammer_max"], np.maximum(v["v_hammer_max_1"], v["v_hammer_max_2"]))
        assert dict(zip(r.names, r.units, strict=True))["impacts"] == "1"
    assert results[0].names == results[1].names
    np.testing.assert_allclose(results[0].values, results[1].values, rtol=1e-9, atol=1e-15)
    # Aggregate.evaluate on a period record is the same combination
    assert scene.aggregates[2].how is Aggregation.SUM


def test_a_sweep_over_the_number_of_hammers_gives_one_table():
    # with the totals only, every n records the columns of the one-hammer device
    result = sweep("wrmma", "f_ratio", [1.0, 1.2], grid={"n_hammers": [1, 3]}, backend="python",
                   fixed={"per_hammer_observables": False, "tethered": True}, steps_per_period=50,
                   transient_periods=0, record_periods=2)  # fmt: skip
    assert result.names == ("gap_min", "gap_max", "impacts", "v_hammer_max")
    three = result.branch("up", n_hammers=3)
    scene = load_model("wrmma").build(n_hammers=3, tethered=True, f_ratio=1.0)
    each = run_periodic(scene, steps_per_period=50, transient_periods=0, record_periods=2, backend="python")
    np.testing.assert_array_equal(
        three.values[0], each.values[:, [each.names.index(n) for n in result.names]]
    )
    with pytest.raises(ParameterError, match="grid combinations record different observables"):
        sweep("wrmma", "f_ratio", [1.0], grid={"n_hammers": [1, 2]}, fixed={"tethered": True},
              backend="python", steps_per_period=20, transient_periods=0, record_periods=1)  # fmt: skip


def test_aggregate_parts_are_checked():
    b = nsdyn.SceneBuilder("x")
    b.point_mass("p", mass=1.0, x="x")
    b.period = 1.0
    b.observable(MeanVelocity("v", "x"))
    b.observable(Aggregate("a", ("v", "w"), Aggregation.MAX, unit="m/s"))
    b.observable(Aggregate("b", ("v",), Aggregation.MAX, unit="m"))
    with pytest.raises(ModelError) as info:
        b.build()
    assert "aggregate 'a' combines ['v', 'w']" in str(info.value) and "unknown ['w']" in str(info.value)
    assert "aggregate 'b' has unit 'm' but its parts have units ['m/s']" in str(info.value)


def test_identical_hammers_in_phase_are_one_hammer_of_their_sum(wrmma):
    # two equal hammers side by side move as one: as the paper's hammer with twice the mass,
    # stiffness, damping and magnetic force (the contact impulses shared equally); both
    # start towards the body at 0.1 m/s, so that they hit it
    run = dict(steps_per_period=100, transient_periods=0, record_periods=3, backend="python")
    m = 8.6775e-9
    two = run_periodic(wrmma.build(n_hammers=2, Fc=0.0, f_ratio=1.4), u0=[0, 0, -0.6, -0.6], **run)
    one = wrmma.build(Fc=0.0, m_hammer=2 * m, k=4.0, c=2e-6, p=1e-10, f_ratio=1.4)
    ref = run_periodic(one, u0=[0, 0, -0.6], **run)
    assert ref.stats.steps and np.sum(ref.values[:, ref.names.index("impacts")]) >= 1
    np.testing.assert_allclose(two.q[2], two.q[3], rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(two.q[[0, 1, 2]], ref.q, rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(two.u[[0, 1, 2]], ref.u, rtol=1e-7, atol=1e-12)
    v2 = {n: two.values[:, i] for i, n in enumerate(two.names)}
    v1 = {n: ref.values[:, i] for i, n in enumerate(ref.names)}
    np.testing.assert_allclose(v2["v_robot"], v1["v_robot"], rtol=1e-7, atol=1e-12)
    np.testing.assert_allclose(v2["gap_min"], v1["gap_min"], rtol=1e-7, atol=1e-15)
    np.testing.assert_array_equal(v2["impacts"], 2 * v1["impacts"])  # each hammer hits


def test_mirrored_hammer_drives_the_robot_backwards(wrmma):
    run = dict(steps_per_period=100, transient_periods=0, record_periods=3, backend="python")
    right = run_periodic(wrmma.build(Fc=0.0, f_ratio=1.4), u0=[0, 0, -0.3], **run)
    left = run_periodic(wrmma.build(Fc=0.0, f_ratio=1.4, side=-1), u0=[0, 0, 0.3], **run)
    v = right.names.index("v_robot")
    assert np.max(np.abs(right.values[:, v])) > 1e-5
    assert np.sum(right.values[:, right.names.index("impacts")]) >= 1
    np.testing.assert_allclose(left.values[:, v], -right.values[:, v], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(left.values[:, 1:], right.values[:, 1:], rtol=1e-9, atol=1e-15)


def test_opposite_hammers_in_phase_leave_the_body_still(wrmma):
    scene = wrmma.build(n_hammers=2, side=(1, -1), Fc=0.0, f_ratio=1.0)
    r = run_periodic(scene, steps_per_period=100, transient_periods=3, record_periods=2, backend="python")
    assert np.max(np.abs(r.values[:, r.names.index("v_robot")])) < 1e-12
    np.testing.assert_allclose(r.q[2] - r.q[0], -(r.q[3] - r.q[0]), rtol=1e-9)


# -- the twin-hammer model of the tutorial -----------------------------------------------------


def test_twin_hammer_model_file(models_dir):
    twin = load_model(models_dir / "twin_hammer.py")
    scene = twin.build()
    assert scene.coordinates == ("x_body", "y_body", "x_right", "x_left")
    assert [c.name for c in scene.contacts] == ["floor", "right", "left"]
    assert scene.gaps["right"].value(scene.q0) == pytest.approx(15e-6, rel=1e-9)
    assert scene.gaps["left"].value(scene.q0) == pytest.approx(15e-6, rel=1e-9)
    assert [a.name for a in scene.aggregates] == ["gap_min", "impacts"]
    with pytest.raises(ParameterError, match=r"`k_left` must be a finite number > 0, got -1.0"):
        twin.build(k_left=-1.0)
    # equal springs, drives in phase: a symmetric device, the body stays where it is
    sym = run_periodic(twin.build(k_left=2.0, phase=0.0), steps_per_period=100, transient_periods=2,
                       record_periods=2, backend="python")  # fmt: skip
    assert np.max(np.abs(sym.values[:, sym.names.index("v_robot")])) < 1e-12


def test_tutorial_commands_on_a_tiny_setting(tmp_path, models_dir):
    model = str(models_dir / "twin_hammer.py")
    traj = tmp_path / "twin.csv"
    assert main(["simulate", model, "--set", "f_ratio=1.2", "--periods", "2", "--steps-per-period", "100",
                 "--out", str(traj)]) == 0  # fmt: skip
    header = traj.read_text().splitlines()[0].split(",")
    assert header[:5] == ["t", "x_body", "y_body", "x_right", "x_left"]
    table = tmp_path / "sweep.csv"
    args = ["sweep", model, "--sweep", "f_ratio=1.0:1.2:0.1", "--direction", "both", "--set", "phase=1.5708"]
    args += ["--transient-periods", "1", "--record-periods", "2", "--steps-per-period", "100"]
    assert main([*args, "--backend", "python", "--out", str(table)]) == 0
    data = read_csv(table)
    assert list(data)[:3] == ["direction", "f_ratio", "period"]
    assert {"v_robot", "gap_min", "impacts", "impacts_left"} <= set(data)
    assert len(data["period"]) == 2 * 3 * 2
    np.testing.assert_array_equal(data["impacts"], data["impacts_right"] + data["impacts_left"])


# -- the studies beyond the paper --------------------------------------------------------------


def test_studies_beyond_the_paper_are_defined_and_build(wrmma):
    assert set(BEYOND) == {"hammers", "hammers_phase"}
    assert IN_ALL == (*STUDIES, "hammers_phase")
    h = study("hammers")
    assert dict(h.params) == {"B": 5e-3, "beta": 10.0, "Fc": 0.0, "per_hammer_observables": False}
    assert dict(h.sweep.grid)["n_hammers"] == (1, 2, 4)
    ph = study("hammers_phase")
    assert dict(ph.params)["side"] == (1, -1) and dict(ph.params)["n_hammers"] == 2
    assert ph.sweep.values[0] == 0.0 and ph.sweep.values[-1] == pytest.approx(2 * math.pi)
    for s in (h, ph):
        assert (s.transient_periods, s.record_periods, s.steps_per_period) == (30, 20, 1000)
        names = [k for k, _ in s.sweep.grid]
        for combo in itertools.product(*(v for _, v in s.sweep.grid)):
            for value in s.sweep.values[:: max(1, len(s.sweep.values) // 5)]:
                params = {**dict(s.params), **dict(zip(names, combo, strict=True)), s.sweep.param: value}
                assert wrmma.build(**params).observables


def test_reproduce_the_phase_study_reduced(tmp_path):
    (outcome,) = reproduce(
        ["hammers_phase"], tmp_path, scale=0.05, transient_periods=0, steps_per_period=50, backend="python"
    )
    data = read_csv(outcome.csv)
    assert list(data)[:4] == ["direction", "phase_step", "f_ratio", "period"]
    assert {"v_robot", "impacts", "impacts_1", "impacts_2"} <= set(data)
    assert outcome.png.read_bytes()[:4] == b"\x89PNG"
