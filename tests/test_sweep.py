"""Continuation sweeps: values, branches, continuation, checkpoints, executors, the CLI."""

from __future__ import annotations

import concurrent.futures
import gc
import re
import textwrap

import numpy as np
import pytest

from nsdyn.cli import main
from nsdyn.errors import ParameterError
from nsdyn.modelfile import load_model
from nsdyn.periodic import run_periodic
from nsdyn.sweep import (
    Direction,
    SweepResult,
    SweepSettings,
    heap_frozen,
    make_branches,
    parse_values,
    read_csv,
    run_branch,
    sweep,
)

QUICK = dict(steps_per_period=200, transient_periods=2, record_periods=2, backend="python")
TETHERED = {"tethered": True}

OSCILLATOR = textwrap.dedent(
    '''
    """A forced mass on a spring against a stop (1 DOF), for testing that sweeps are generic.

    Parameters: w [rad/s] natural angular frequency, a [N] forcing amplitude,
    ratio [-] forcing over natural frequency.
    """
    import math

    import nsdyn
    from nsdyn.observables import Extremum, GapExtremum, ImpactCount

    def build(w: float = 10.0, a: float = 2.0, ratio: float = 1.0):
        b = nsdyn.SceneBuilder("oscillator")
        b.point_mass("mass", mass=1.0, x="x")
        gap = b.linear_gap("stop", {"x": 1.0}, constant=0.1)
        b.spring("spring", gap, stiffness=w * w, rest=0.1)
        b.signal_force("drive", {"x": a}, nsdyn.Sine(1.0, ratio * w / (2 * math.pi)))
        b.unilateral("stop", gap, restitution=0.8)
        b.period = 2 * math.pi / (ratio * w)
        b.observable(GapExtremum("gap_max", "stop", Extremum.MAX))
        b.observable(ImpactCount("impacts", "stop"))
        return b.build()
    '''
)


@pytest.fixture()
def oscillator(tmp_path):
    path = tmp_path / "oscillator.py"
    path.write_text(OSCILLATOR)
    return str(path)


# -- values ------------------------------------------------------------------------------------


def test_ranges_include_stop_despite_float_steps():
    values = parse_values("f_ratio", "0.8:1.3:0.01")
    assert len(values) == 51 and values[0] == 0.8 and values[-1] == 1.3
    assert values[10] == 0.9  # decimal arithmetic: no 0.9000000000000001
    assert parse_values("phi", "0:1:0.3") == [0.0, 0.3, 0.6, 0.9]  # STOP not reached: not exceeded
    assert parse_values("x", "1.3:0.8:-0.1") == [0.8, 0.9, 1.0, 1.1, 1.2, 1.3]
    assert parse_values("x", "2:2:0.5") == [2.0]


def test_ranges_and_values_join_without_duplicates():
    values = parse_values("f", "0.8:1:0.1,0.9:0.95:0.025,2")
    assert values == [0.8, 0.9, 0.925, 0.95, 1.0, 2.0]


@pytest.mark.parametrize(
    "text, message",
    [
        ("0.8:1.3:-0.01", "wrong sign"),
        ("1.3:0.8:0.01", "wrong sign"),
        ("0.8:1.3:0", "must not be 0"),
        ("0.8:1.3", "START:STOP:STEP"),
        ("0.8:abc:0.1", "must be numbers"),
        ("abc", "not a number"),
        ("1,,2", "empty item"),
        ("0:1:1e-9", "more than"),
    ],
)
def test_bad_ranges_name_the_parameter(text, message):
    with pytest.raises(ParameterError, match=f"f_ratio.*{message}"):
        parse_values("f_ratio", text)


# -- branches --------------------------------------------------------------------------------


def test_branches_of_a_grid_and_both_directions():
    branches = make_branches(
        "wrmma", "f_ratio", [1.1, 0.9, 1.0], direction="both", grid={"B": [2e-3, 5e-3]}, fixed=TETHERED
    )
    assert [(b.direction, dict(b.grid)["B"]) for b in branches] == [
        (Direction.UP, 2e-3),
        (Direction.DOWN, 2e-3),
        (Direction.UP, 5e-3),
        (Direction.DOWN, 5e-3),
    ]
    assert branches[0].values == (0.9, 1.0, 1.1) and branches[1].values == (1.1, 1.0, 0.9)
    assert branches[0].parameters(1.0) == {"B": 2e-3, "tethered": True, "f_ratio": 1.0}
    assert len({b.key for b in branches}) == 4
    # frozen and hashable, so a branch is a plain value that pickles to a worker
    assert hash(branches[0]) == hash(make_branches("wrmma", "f_ratio", [0.9, 1.0, 1.1], grid={"B": [2e-3]},
                                                   fixed=TETHERED)[0])  # fmt: skip


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(param="nope"), "unknown swept parameter 'nope'"),
        (dict(param="tethered"), "must be numeric"),
        (dict(values=[1.0, 1.0]), "hold 1.0 twice"),
        (dict(values=[]), "empty"),
        (dict(values=[1.0, float("inf")]), "finite"),
        (dict(grid={"nope": [1]}), "unknown grid parameter 'nope'"),
        (dict(grid={"f_ratio": [1.0]}), "cannot also be a grid"),
        (dict(grid={"tethered": [True]}), "also given as fixed"),
        (dict(fixed={"f_ratio": 1.0, "tethered": True}), "also given as fixed"),
        (dict(fixed={"nope": 1.0}), "unknown fixed parameter 'nope'"),
        (dict(values=[0.9, -1.0]), "`f_ratio` must be > 0, got -1.0"),
        (dict(grid={"B": [1e-3, -1e-3]}), "`B` must be >= 0, got -0.001"),
        (dict(direction="sideways"), "'sideways'"),
        (dict(param="n_hammers", values=[1, 1.5]), "'n_hammers' of model 'wrmma' takes integers .*got 1.5"),
        (dict(param="n_hammers", values=[1, 2], fixed={"per_hammer_observables": False}),
         r"coordinates \[.*'x2'\] at n_hammers = 1 but \[.*'x3'\] at n_hammers = 2: a continuation"),
        # the tethered scene has no body velocity: one table cannot hold both
        (dict(fixed={}, grid={"tethered": [True, False]}), "tethered=True records .* tethered=False records"),
    ],
)
def test_bad_sweeps_are_refused_before_running(kwargs, message):
    args = dict(param="f_ratio", values=[0.9, 1.0], fixed=TETHERED)
    args.update(kwargs)
    with pytest.raises(ParameterError, match=message):
        make_branches("wrmma", args.pop("param"), args.pop("values"), **args)


def test_bad_settings_are_refused():
    with pytest.raises(ParameterError, match="record_periods"):
        SweepSettings(record_periods=0)
    # more than a kernel's 64-bit integers hold: refused, not numba's "Int value is too large"
    with pytest.raises(ParameterError, match=r"`steps_per_period` must be at most 2\*\*63 - 1"):
        SweepSettings(steps_per_period=10**22)
    with pytest.raises(ParameterError, match="backend"):
        SweepSettings(backend="gpu")
    with pytest.raises(Exception, match="no solver named 'nope'"):
        SweepSettings(solver="nope")


def test_a_model_without_a_period_cannot_be_swept():
    with pytest.raises(ParameterError, match="no forcing period"):
        make_branches("bouncing_ball", "h0", [1.0, 2.0])


# -- continuation ------------------------------------------------------------------------------


def test_each_value_continues_from_the_previous_end_state_at_t_0():
    values = [0.95, 1.0, 1.05]
    result = sweep("wrmma", "f_ratio", values, direction="both", fixed=TETHERED, **QUICK)
    model = load_model("wrmma")
    settings = dict(steps_per_period=200, transient_periods=2, record_periods=2, backend="python")
    for direction, order in (("up", values), ("down", values[::-1])):
        q = u = active = None  # each direction starts from the resting state
        expected = []
        for f in order:
            r = run_periodic(model.build(tethered=True, f_ratio=f), q0=q, u0=u, active0=active, **settings)
            q, u, active = r.q, r.u, r.active
            expected.append(r.values)
        got = result.branch(direction)
        np.testing.assert_array_equal(got.values, np.array(expected))
        np.testing.assert_array_equal(got.q, q)
        rows = result.select(direction)
        np.testing.assert_array_equal(rows["f_ratio"], np.repeat(order, 2))
        np.testing.assert_array_equal(rows["period"], [0, 1] * 3)
        np.testing.assert_array_equal(rows["gap_max"], np.array(expected)[:, :, 1].reshape(-1))


def test_result_columns_and_csv_round_trip(tmp_path):
    result = sweep("wrmma", "f_ratio", [0.9, 1.1], direction="both", grid={"B": [2e-3, 5e-3]},
                   fixed=TETHERED, **QUICK)  # fmt: skip
    assert result.header == ["direction", "f_ratio", "B", "period", "gap_min", "gap_max", "impacts",
                             "v_hammer_max"]  # fmt: skip
    assert len(result) == 2 * 2 * 2 * 2
    assert result.units["gap_max"] == "m"
    sel = result.select("down", B=5e-3)
    assert set(sel["direction"]) == {"down"} and np.all(sel["B"] == 5e-3) and len(sel["period"]) == 4
    assert result.branch("up", B=2e-3).branch.values == (0.9, 1.1)
    with pytest.raises(ParameterError, match="0 branches"):
        result.branch("up", B=3e-3)
    with pytest.raises(ParameterError, match="not a grid parameter"):
        result.select(beta=1.0)
    with pytest.raises(ParameterError, match=r"'B' has no value 0.003; its values are \[0.002, 0.005\]"):
        result.select("up", B=3e-3)  # off the grid: an error, not an empty table
    back = read_csv(result.to_csv(tmp_path / "s.csv"))
    assert list(back) == result.header
    for name, col in result.columns.items():
        np.testing.assert_array_equal(back[name], col)
    assert result.elapsed > 0


def test_generic_model_file(oscillator):
    result = sweep(oscillator, "ratio", [0.9, 1.0], grid={"a": [1.0, 5.0]}, **QUICK)
    assert result.header == ["direction", "ratio", "a", "period", "gap_max", "impacts"]
    assert result.branches[0].branch.model == oscillator


# -- checkpoints --------------------------------------------------------------------------------


class Crash(Exception):
    pass


def test_a_crashed_branch_resumes_from_its_checkpoint(tmp_path):
    (branch,) = make_branches("wrmma", "f_ratio", [0.9, 1.0, 1.1, 1.2], fixed=TETHERED,
                              settings=SweepSettings(2, 2, 200, backend="python"))  # fmt: skip
    whole = run_branch(branch)

    done = []

    def crash_after_two(n):
        done.append(n)
        if len(done) == 2:
            raise Crash

    with pytest.raises(Crash):
        run_branch(branch, checkpoint_dir=tmp_path, on_progress=crash_after_two)
    path = branch.checkpoint_path(tmp_path)
    assert path.is_file()
    with np.load(path) as data:
        assert int(data["done"]) == 2
    resumed = run_branch(branch, checkpoint_dir=tmp_path)
    assert resumed.resumed == 2 and resumed.stats.steps == 2 * 4 * 200
    np.testing.assert_array_equal(resumed.values, whole.values)
    np.testing.assert_array_equal(resumed.q, whole.q)
    assert resumed.elapsed.shape == (4,)
    again = run_branch(branch, checkpoint_dir=tmp_path)  # everything restored, nothing run
    assert again.resumed == 4 and again.stats.steps == 0 and again.backend == "checkpoint"
    np.testing.assert_array_equal(again.values, whole.values)


@pytest.mark.parametrize("interval, saves", [(0.0, 4), (3600.0, 2)])
def test_checkpoints_are_saved_at_most_once_an_interval(tmp_path, monkeypatch, interval, saves):
    """The first and the last value are saved, the others only once the interval has passed."""
    import nsdyn.sweep as sweep_module
    from nsdyn.checkpoints import BranchState

    (branch,) = make_branches("wrmma", "f_ratio", [0.9, 1.0, 1.1, 1.2], fixed=TETHERED,
                              settings=SweepSettings(2, 2, 200, backend="python"))  # fmt: skip
    done = []
    real_save = BranchState.save

    def counted(self, path, spec):
        done.append(self.done)
        real_save(self, path, spec)

    monkeypatch.setattr(BranchState, "save", counted)
    monkeypatch.setattr(sweep_module, "CHECKPOINT_INTERVAL", interval)
    result = run_branch(branch, checkpoint_dir=tmp_path)
    assert len(done) == saves and done[0] == 1 and done[-1] == 4
    again = run_branch(branch, checkpoint_dir=tmp_path)
    assert again.resumed == 4 and again.stats.steps == 0
    np.testing.assert_array_equal(again.values, result.values)


def test_a_checkpoint_of_another_branch_is_refused(tmp_path):
    a, b = make_branches("wrmma", "f_ratio", [0.9, 1.0], direction="both", fixed=TETHERED,
                         settings=SweepSettings(1, 1, 200, backend="python"))  # fmt: skip
    run_branch(a, checkpoint_dir=tmp_path)
    a.checkpoint_path(tmp_path).rename(b.checkpoint_path(tmp_path))
    with pytest.raises(ParameterError, match="another branch"):
        run_branch(b, checkpoint_dir=tmp_path)


def test_sweep_with_checkpoints_resumes(tmp_path):
    kwargs = dict(direction="both", fixed=TETHERED, checkpoint_dir=tmp_path, **QUICK)
    first = sweep("wrmma", "f_ratio", [0.9, 1.0], **kwargs)
    second = sweep("wrmma", "f_ratio", [0.9, 1.0], **kwargs)
    assert [r.resumed for r in second.branches] == [2, 2]
    for name in first.columns:
        np.testing.assert_array_equal(first[name], second[name])


# -- executors ------------------------------------------------------------------------------------


class InlineFuture:
    """Not a concurrent.futures.Future: like a dask future, it only has result()."""

    def __init__(self, value):
        self._value = value

    def result(self):
        return self._value


class InlineClient:
    """The part of dask.distributed.Client that sweeps use: submit(fn, *args) -> future."""

    def __init__(self):
        self.submitted = 0

    def submit(self, fn, *args):
        self.submitted += 1
        return InlineFuture(fn(*args))


def test_executors_give_the_serial_result(oscillator):
    kwargs = dict(direction="both", grid={"a": [1.0, 5.0]}, **QUICK)
    serial = sweep(oscillator, "ratio", [0.9, 1.0, 1.1], **kwargs)
    client = InlineClient()
    inline = sweep(oscillator, "ratio", [0.9, 1.0, 1.1], executor=client, **kwargs)
    assert client.submitted == 4
    with concurrent.futures.ProcessPoolExecutor(max_workers=2) as pool:
        pooled = sweep(oscillator, "ratio", [0.9, 1.0, 1.1], executor=pool, **kwargs)
    by_count = sweep(oscillator, "ratio", [0.9, 1.0, 1.1], executor=2, **kwargs)
    for other in (inline, pooled, by_count):
        for name in serial.columns:
            np.testing.assert_array_equal(other[name], serial[name])


def test_bad_executor_is_named():
    with pytest.raises(ParameterError, match="executor"):
        sweep("wrmma", "f_ratio", [1.0], fixed=TETHERED, executor=object(), **QUICK)


# -- the command line ------------------------------------------------------------------------------


def test_sweep_cli_round_trip(tmp_path, capsys):
    out = tmp_path / "sweep.csv"
    argv = ["sweep", "wrmma", "--sweep", "f_ratio=0.95:1.05:0.05", "--direction", "both",
            "--grid", "B=2e-3,5e-3", "--set", "tethered=true", "--transient-periods", "2",
            "--record-periods", "2", "--steps-per-period", "200", "--backend", "python",
            "--out", str(out)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "rows written" in printed and "steps (python)" in printed  # the backend asked for ran
    data = read_csv(out)
    assert list(data) == ["direction", "f_ratio", "B", "period", "gap_min", "gap_max", "impacts",
                          "v_hammer_max"]  # fmt: skip
    assert len(data["period"]) == 2 * 3 * 2 * 2
    up = data["direction"] == "up"
    np.testing.assert_array_equal(np.unique(data["f_ratio"][up]), [0.95, 1.0, 1.05])
    api = sweep("wrmma", "f_ratio", [0.95, 1.0, 1.05], direction="both", grid={"B": [2e-3, 5e-3]},
                fixed=TETHERED, **QUICK)  # fmt: skip
    for name in api.columns:
        np.testing.assert_array_equal(data[name], api[name])


def test_sweep_cli_documents_backend_as_simulate_does(capsys):
    """``--backend`` is in ``nsdyn sweep --help``, with the help of ``nsdyn simulate --backend``."""
    helps = {}
    for command in ("sweep", "simulate"):
        with pytest.raises(SystemExit):
            main([command, "--help"])
        text = " ".join(capsys.readouterr().out.split())
        assert "--backend {auto,python,compiled}" in text, command
        helps[command] = text.split("--backend {auto,python,compiled} ", 1)[1].split(" --", 1)[0]
    assert helps["sweep"] == helps["simulate"]
    assert "auto (default)" in helps["sweep"] and "python: the reference stepper" in helps["sweep"]


def test_sweep_cli_backend_compiled_refuses_what_it_cannot_run(tmp_path, capsys):
    argv = ["sweep", "wrmma", "--sweep", "f_ratio=0.95:1.0:0.05", "--set", "tethered=true",
            "--solver", "qp:osqp", "--backend", "compiled", "--out", str(tmp_path / "x.csv")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--backend compiled" in err and "qp:osqp" in err


@pytest.mark.parametrize(
    "args, message",
    [
        (["--sweep", "nope=0:1:0.5"], "unknown parameter 'nope'"),
        (["--sweep", "f_ratio=1.0:0.9:0.05"], "wrong sign"),
        (["--sweep", "f_ratio=0.9:1.0:0.05", "--grid", "B=1e-3,x"], "`B`.*'x'"),
        (["--sweep", "f_ratio=0.9:1.0:0.05", "--grid", "nope=1,2"], "unknown parameter 'nope'"),
        (["--sweep", "f_ratio=0.9:1.0:0.05", "--set", "B=-1"], "`B` must be >= 0, got -1.0"),
        (["--sweep", "f_ratio"], "NAME=VALUES"),
    ],
)
def test_sweep_cli_errors_name_the_parameter(tmp_path, capsys, args, message):
    argv = ["sweep", "wrmma", *args, "--set", "tethered=1", "--out", str(tmp_path / "x.csv")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "nsdyn sweep: error:" in err
    assert re.search(message, err), err
    assert not (tmp_path / "x.csv").exists()


def test_sweep_result_needs_branches():
    with pytest.raises(ParameterError):
        SweepResult.from_branches([])


def test_a_checkpoint_resumes_on_another_backend(tmp_path):
    def branch(backend):
        settings = SweepSettings(1, 1, 200, backend=backend)
        return make_branches("wrmma", "f_ratio", [0.9, 1.0], fixed=TETHERED, settings=settings)[0]

    first = run_branch(branch("python"), checkpoint_dir=tmp_path)
    assert branch("auto").checkpoint_path(tmp_path) == branch("python").checkpoint_path(tmp_path)
    again = run_branch(branch("auto"), checkpoint_dir=tmp_path)
    assert again.resumed == 2
    np.testing.assert_array_equal(again.values, first.values)


def test_a_directory_named_like_a_bundled_model_does_not_hide_it(tmp_path, monkeypatch):
    # `mkdir wrmma` for the results, then `nsdyn sweep wrmma --out wrmma/sweep.csv`
    monkeypatch.chdir(tmp_path)
    (tmp_path / "wrmma").mkdir()
    (branch,) = make_branches("wrmma", "f_ratio", [1.0], fixed=TETHERED, settings=SweepSettings(1, 1, 100))
    assert branch.model == "wrmma"
    assert load_model("wrmma").name == "wrmma"
    (tmp_path / "d.py").mkdir()
    with pytest.raises(Exception, match="'d.py' is a directory"):
        load_model("d.py")


def test_a_model_module_is_swept_by_its_name():
    import nsdyn.models.wrmma as module

    (branch,) = make_branches(module, "f_ratio", [1.0], fixed=TETHERED, settings=SweepSettings(1, 1, 100))
    assert branch.model == "wrmma"  # a name a worker process can load
    assert len(sweep(module, "f_ratio", [1.0], fixed=TETHERED, **QUICK)) == QUICK["record_periods"]


def test_a_sweep_takes_the_theta_method_of_simulate():
    # four steps per period are unstable for the explicit step: refused before anything runs
    from nsdyn.errors import UnstableStep

    coarse = dict(steps_per_period=4, transient_periods=1, record_periods=2)
    with pytest.raises(UnstableStep, match="theta = 0.5") as caught:
        sweep("wrmma", "f_ratio", [0.9, 1.0], **coarse)
    assert caught.value.__notes__ == ["at f_ratio = 0.9"]
    result = sweep("wrmma", "f_ratio", [0.9, 1.0], theta=0.5, **coarse)
    q = u = active = None
    model = load_model("wrmma")
    for f, got in zip([0.9, 1.0], result.branch("up").values, strict=True):
        r = run_periodic(model.build(f_ratio=f), q0=q, u0=u, active0=active, theta=0.5, **coarse)
        q, u, active = r.q, r.u, r.active
        np.testing.assert_array_equal(got, r.values)
    assert result.branch("up").backend == "python"  # the theta method runs on the reference path


def test_theta_is_part_of_a_branch_only_where_given():
    # the identities (and checkpoint names) of explicit sweeps are those they had before theta
    assert "theta" not in SweepSettings().to_dict()
    assert SweepSettings(theta=0.5).to_dict()["theta"] == 0.5
    with pytest.raises(ParameterError, match="theta"):
        SweepSettings(theta=1.5)


def test_sweep_cli_theta(tmp_path, capsys):
    argv = ["sweep", "wrmma", "--sweep", "f_ratio=0.9,1.0", "--transient-periods", "1",
            "--record-periods", "1", "--steps-per-period", "4", "--out", str(tmp_path / "x.csv")]  # fmt: skip
    assert main(argv) == 2
    assert "unstable" in capsys.readouterr().err
    assert main([*argv, "--theta", "0.5"]) == 0
    assert "(python)" in capsys.readouterr().out
    assert len(read_csv(tmp_path / "x.csv")["f_ratio"]) == 2


def test_a_checkpoint_name_fits_a_file_name_with_many_grid_parameters(tmp_path):
    # eleven grid parameters of 16 digits made a name beyond 255 bytes: OSError 'File name too long'
    grid = {name: [v * (1 + 1e-14), v * (1 + 2e-14)] for name, v in
            [("B", 1.2e-3), ("beta", 10.0), ("Fc", 1e-4), ("mu", 0.5), ("eps", 0.5), ("p", 5e-11),
             ("c", 1e-6), ("g0", 1.5e-5), ("L", 1.5e-4), ("H", 5e-5), ("q1", 4.31e-5)]}  # fmt: skip
    branches = make_branches("wrmma", "f_ratio", [1.0], fixed=TETHERED, grid=grid, check_values=False,
                             settings=SweepSettings(0, 1, 20))  # fmt: skip
    names = {b.checkpoint_path(tmp_path).name for b in branches}
    assert len(names) == len(branches) == 2**11
    assert max(len(n) for n in names) + len(".lock") + len(".bad-20261224T000000-9999999") < 255
    result = run_branch(branches[-1], tmp_path)
    assert run_branch(branches[-1], tmp_path).resumed == len(result.branch.values)


def test_heap_frozen_nests_and_keeps_a_heap_the_process_froze():
    """Inside :func:`heap_frozen` the objects made before it are out of the collector's passes
    (frozen); nested contexts share one freeze, undone when the outermost exits, also on an
    error; a heap the process froze itself stays frozen, with what the context added."""
    assert gc.get_freeze_count() == 0
    with heap_frozen():
        frozen = gc.get_freeze_count()
        assert frozen > 0
        with heap_frozen():
            assert gc.get_freeze_count() == frozen
        assert gc.get_freeze_count() == frozen
    assert gc.get_freeze_count() == 0
    with pytest.raises(RuntimeError), heap_frozen():
        raise RuntimeError("inside")
    assert gc.get_freeze_count() == 0
    gc.freeze()
    try:
        mine = gc.get_freeze_count()
        kept = [[i] for i in range(1000)]  # (objects made after the process's freeze)
        with heap_frozen():
            assert gc.get_freeze_count() >= mine + len(kept)
        assert gc.get_freeze_count() >= mine + len(kept)
    finally:
        gc.unfreeze()


def test_a_sweep_leaves_the_heap_unfrozen(oscillator):
    sweep(oscillator, "ratio", [0.9, 1.0], transient_periods=1, record_periods=1, steps_per_period=20)
    assert gc.get_freeze_count() == 0
