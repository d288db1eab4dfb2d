"""The ``nsdyn simulate`` contract: CSV header, model by name or path, errors."""

from __future__ import annotations

import csv
import math
import subprocess
import sys

import numpy as np
import pytest

from nsdyn.cli import main


def read_csv(path):
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    return rows[0], np.array(rows[1:], dtype=float)


def test_bundled_model_by_name(tmp_path):
    out = tmp_path / "ball.csv"
    assert main(["simulate", "bouncing_ball", "--t-end", "0.5", "--dt", "1e-3", "--out", str(out)]) == 0
    header, data = read_csv(out)
    assert header == ["t", "y", "u_y"]
    assert data.shape == (501, 3)
    assert data[0].tolist() == [0.0, 1.0, 0.0]
    assert data[-1, 0] == pytest.approx(0.5)


def test_model_file_by_path_with_parameters(tmp_path, models_dir):
    out = tmp_path / "block.csv"
    args = ["simulate", str(models_dir / "sliding_block.py"), "--set", "v0=1.0", "--set", "mu=0.2"]
    assert main([*args, "--t-end", "0.5", "--dt", "1e-3", "--solver", "enum", "--out", str(out)]) == 0
    header, data = read_csv(out)
    assert header == ["t", "x", "y", "u_x", "u_y"]
    assert data[0, 3] == 1.0
    assert data[-1, 3] == pytest.approx(1.0 - 0.2 * 9.81 * 0.5, abs=1e-9)


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--set", "nope=1"], "unknown parameter 'nope' for model 'bouncing_ball'"),
        (["--set", "e=high"], "parameter `e` of model 'bouncing_ball' expects a finite float, got 'high'"),
        (["--dt", "-1"], "`dt` must be a finite number > 0 [s], got -1.0"),
        (["--solver", "nope"], "no solver named 'nope'"),
        (["--set", "e=1.5"], "`restitution` must be in [0, 1], got 1.5"),
        (["--record-every", "99999999999999999999"], "`record_every` must be at most 2**63 - 1"),
    ],
)
def test_errors_name_parameter_and_value(tmp_path, capsys, args, needle):
    out = tmp_path / "x.csv"
    code = main(["simulate", "bouncing_ball", "--t-end", "0.01", *args, "--out", str(out)])
    assert code == 2
    assert needle in capsys.readouterr().err


def test_a_netcdf_name_is_refused_before_the_run(tmp_path, capsys):
    # `nsdyn sweep --out x.nc` writes NetCDF; simulate would have written CSV under that name
    out = tmp_path / "ball.nc"
    assert main(["simulate", "bouncing_ball", "--t-end", "0.01", "--out", str(out)]) == 2
    assert "writes CSV, not NetCDF" in capsys.readouterr().err
    assert not out.exists()


def test_periods_need_a_period(tmp_path, capsys):
    code = main(["simulate", "bouncing_ball", "--periods", "3", "--out", str(tmp_path / "x.csv")])
    assert code == 2
    assert "declares no forcing period" in capsys.readouterr().err


def test_console_script_runs(tmp_path):
    out = tmp_path / "ball.csv"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "nsdyn.cli",
            "simulate",
            "bouncing_ball",
            "--t-end",
            "0.01",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert out.read_text().splitlines()[0] == "t,y,u_y"


def test_compiled_backend_writes_the_same_csv(tmp_path, capsys):
    python, compiled = tmp_path / "python.csv", tmp_path / "compiled.csv"
    base = ["simulate", "wrmma", "--set", "f_ratio=1.05", "--periods", "3", "--steps-per-period", "200"]
    assert main([*base, "--backend", "python", "--out", str(python)]) == 0
    assert "python path" in capsys.readouterr().out
    assert main([*base, "--backend", "compiled", "--out", str(compiled)]) == 0
    assert "compiled path" in capsys.readouterr().out
    # the same columns and times; the values agree to rounding (the contract between the paths)
    a, b = (np.genfromtxt(path, delimiter=",", names=True) for path in (python, compiled))
    assert a.dtype.names == b.dtype.names
    for name in a.dtype.names:
        scale = max(float(np.max(np.abs(a[name]))), 1e-300)
        assert float(np.max(np.abs(a[name] - b[name]))) <= 1e-9 * scale, name


def test_the_default_backend_is_auto(tmp_path, capsys):
    """Compiled where the kernel runs the scene and the solver, the reference path elsewhere."""
    base = ["simulate", "bouncing_ball", "--t-end", "0.01"]
    assert main([*base, "--out", str(tmp_path / "a.csv")]) == 0
    assert "compiled path" in capsys.readouterr().out
    assert main([*base, "--solver", "qp:osqp", "--out", str(tmp_path / "b.csv")]) == 0
    assert "python path" in capsys.readouterr().out


def test_compiled_backend_refuses_what_it_cannot_run(tmp_path, capsys):
    args = ["simulate", "bouncing_ball", "--t-end", "0.01", "--solver", "qp:osqp", "--backend", "compiled"]
    code = main([*args, "--out", str(tmp_path / "b.csv")])
    assert code == 2
    err = capsys.readouterr().err
    assert "--backend compiled" in err and "qp:osqp" in err


@pytest.mark.parametrize("backend", ["python", "compiled"])
@pytest.mark.parametrize("model", ["wrmma", "stick_slip_oscillator"])
def test_a_streamed_run_is_the_one_long_run(tmp_path, backend, model):
    """Chunks of 7 rows continue each other (the state, and the stick state of static friction):
    the file equals one chunk's to rounding, and every 5th row is what --record-every 5 writes."""
    from nsdyn.modelfile import load_model
    from nsdyn.streaming import simulate_to_csv

    scene = load_model(model).build()
    dt = scene.period / 200 if scene.period else 1e-3
    one, many, thin = (tmp_path / f"{k}.csv" for k in ("one", "many", "thin"))
    a = simulate_to_csv(scene, one, dt=dt, steps=300, solver="enum", backend=backend)
    b = simulate_to_csv(scene, many, dt=dt, steps=300, solver="enum", backend=backend, chunk_rows=7)
    c = simulate_to_csv(scene, thin, dt=dt, steps=300, solver="enum", backend=backend, chunk_rows=7,
                        record_every=5)  # fmt: skip
    assert (a.chunks, b.chunks, a.rows, b.rows, c.rows) == (1, 43, 301, 301, 61)
    assert a.settings["path"] == b.settings["path"] == ("compiled" if backend == "compiled" else "python")
    assert a.stats.steps == b.stats.steps == c.stats.steps == 300
    (ha, da), (hb, db), (hc, dc) = (read_csv(p) for p in (one, many, thin))
    assert ha == hb == hc
    scale = np.maximum(np.max(np.abs(da), axis=0), 1e-300)
    assert np.all(np.abs(da - db) <= 1e-12 * scale)
    assert np.all(np.abs(da[::5] - dc) <= 1e-12 * scale)


def test_a_failing_streamed_run_keeps_the_rows_before_it(tmp_path, capsys):
    """A step that fails (a force that turns non-finite after t = 0.05 s) ends the run with one
    clear error; the chunks written before it stay in the file."""
    import nsdyn
    from nsdyn.errors import StepFailure
    from nsdyn.streaming import simulate_to_csv

    b = nsdyn.SceneBuilder("failing")
    b.point_mass("m", mass=1.0, y="y")
    b.user_force("push", lambda q, u, t: np.array([np.nan if t > 0.05 else -9.81]), acts_on=["y"])
    scene = b.build()
    out = tmp_path / "partial.csv"
    with pytest.raises(StepFailure, match="'push' failed .* user force 'push' returned a non-finite") as info:
        simulate_to_csv(scene, out, dt=1e-3, steps=1000, backend="python", chunk_rows=10)
    assert info.value.__notes__ == [f"{str(out)!r} holds the 51 rows to t = 0.05 s"]
    header, data = read_csv(out)
    assert header == ["t", "y", "u_y"]
    assert len(data) == 51 and data[-1, 0] == pytest.approx(0.05)  # chunks of 10 steps up to t = 0.05 s
    assert np.all(np.isfinite(data))


def _late_nan(g, v, t, t_bad):
    return math.nan if t > t_bad else 0.0


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_a_step_failing_in_the_first_chunk_leaves_every_step_before_it(tmp_path, backend):
    """A failing step inside a chunk: the steps before it are in the file (on either path), not
    an earlier run's rows that were there before."""
    import nsdyn
    from nsdyn.errors import StepFailure
    from nsdyn.streaming import simulate_to_csv

    b = nsdyn.SceneBuilder("late_nan")
    ball = b.point_mass("ball", mass=1.0, y="y")
    floor = b.gap("floor", b.fixed_point(), ball.point())
    b.constant_force("gravity", {"y": -9.81})
    b.function_force("bad", floor, _late_nan, (0.05,))
    b.unilateral("floor", floor, restitution=0.5)
    b.initial(q={"y": 1.0})
    scene = b.build()
    out = tmp_path / "run.csv"
    out.write_text("t,x,u_x\n0.0,1.0,2.0\n0.5,1.0,2.0\n")  # an earlier run of another scene
    with pytest.raises(StepFailure, match="at t = 0.05 s") as info:
        simulate_to_csv(scene, out, dt=1e-3, steps=1000, backend=backend)
    assert info.value.__notes__ == [f"{str(out)!r} holds the 51 rows to t = 0.05 s"]
    header, data = read_csv(out)
    assert header == ["t", "y", "u_y"]
    assert len(data) == 51 and data[-1, 0] == pytest.approx(0.05)
    t = data[:, 0]
    assert np.allclose(data[:, 1], 1.0 - 0.5 * 9.81 * t**2, rtol=1e-12)  # the midpoint rule falls exactly


def test_auto_runs_on_the_python_path_where_the_fallback_has_no_compiled_form(tmp_path):
    pytest.importorskip("qpsolvers")
    pytest.importorskip("osqp")
    from nsdyn.errors import ParameterError
    from nsdyn.modelfile import load_model
    from nsdyn.streaming import simulate_to_csv

    scene = load_model("bouncing_ball").build()
    run = simulate_to_csv(scene, tmp_path / "a.csv", dt=1e-3, steps=100, solver="lemke", fallback="qp:osqp")
    assert run.settings["path"] == "python"
    with pytest.raises(ParameterError, match="with solver 'lemke' and fallback 'qp:osqp': .*qp:osqp"):
        simulate_to_csv(scene, tmp_path / "c.csv", dt=1e-3, steps=100, solver="lemke", fallback="qp:osqp",
                        backend="compiled")  # fmt: skip
    assert main(["simulate", "bouncing_ball", "--t-end", "0.1", "--solver", "lemke", "--fallback", "qp:osqp",
                 "--out", str(tmp_path / "cli.csv")]) == 0  # fmt: skip


def test_default_dt_is_the_step_of_a_periodic_model_too(tmp_path):
    """``DEFAULT_DT`` is used without --dt and --steps-per-period, also where the model declares
    a forcing period (which otherwise gives period / 1000)."""
    model = tmp_path / "driven.py"
    model.write_text(
        "import nsdyn\n"
        "DEFAULT_DT = 2e-4\n"
        "def build(f: float = 10.0) -> nsdyn.Scene:\n"
        "    b = nsdyn.SceneBuilder('driven')\n"
        "    b.point_mass('m', mass=1.0, x='x')\n"
        "    b.spring('k', b.linear_gap('s', {'x': 1.0}), stiffness=100.0)\n"
        "    b.period = 1.0 / f\n"
        "    return b.build()\n"
    )
    out = tmp_path / "a.csv"
    assert main(["simulate", str(model), "--t-end", "0.01", "--out", str(out)]) == 0
    _, data = read_csv(out)
    assert len(data) == 51 and np.allclose(np.diff(data[:, 0]), 2e-4, rtol=1e-9)
    assert main(["simulate", str(model), "--periods", "1", "--out", str(out)]) == 0
    _, data = read_csv(out)
    assert len(data) == 501  # 0.1 s of steps of 2e-4 s
    model.write_text(model.read_text().replace("DEFAULT_DT = 2e-4\n", ""))
    assert main(["simulate", str(model), "--periods", "1", "--out", str(out)]) == 0
    _, data = read_csv(out)
    assert len(data) == 1001  # period / 1000


def _root_law(g, v, t, k):
    return k * math.sqrt(g - 1.0)  # math domain error below g = 1


def _pole_law(g, v, t, k, g_pole):
    return k / (g - g_pole)


def _ball_with(name, law, params, y0=0.5):
    import nsdyn

    b = nsdyn.SceneBuilder("ball")
    ball = b.point_mass("ball", mass=1.0, y="y")
    floor = b.gap("floor", b.fixed_point(), ball.point())
    b.constant_force("gravity", {"y": -9.81})
    b.function_force(name, floor, law, params)
    b.unilateral("floor", floor, restitution=0.5)
    b.initial(q={"y": y0})
    return b.build()


def test_a_law_that_raises_is_named_with_its_step():
    import nsdyn
    from nsdyn.errors import StepFailure

    scene = _ball_with("root", _root_law, (1.0,))
    with pytest.raises(StepFailure, match=r"element 'root' failed in the step at t = 0 s: ValueError: math"):
        nsdyn.simulate(scene, dt=1e-3, steps=10)


def test_a_division_by_zero_in_a_law_is_the_same_failure_on_both_paths():
    """A plain function is compiled with numpy's arithmetic, as the reference path runs it:
    1/0 is inf, and the step that meets it fails as non-finite on both paths."""
    import nsdyn
    from nsdyn import compiled
    from nsdyn.errors import StepFailure

    scene = _ball_with("pole", _pole_law, (1.0, 0.5))
    times = []
    for run in (nsdyn.simulate, compiled.simulate):
        with (
            pytest.raises(StepFailure, match=r"non-finite velocity after the step at t = 0 s") as info,
            np.errstate(divide="ignore"),
        ):
            run(scene, dt=1e-3, steps=10)
        times.append(info.value.t)
    assert times == [0.0, 0.0]


def _guarded_law(g, v, t, g_min):
    if g < g_min:
        raise ValueError("the gap is below the law's range")
    return 0.0


def test_an_exception_in_a_compiled_function_is_one_error():
    """A researcher's function that raises ends the compiled run with a ModelError naming the
    scene (the reference path names the part and the step), not numba's bare exception."""
    import nsdyn
    from nsdyn import compiled
    from nsdyn.errors import ModelError, StepFailure

    scene = _ball_with("guard", _guarded_law, (0.4,))
    with pytest.raises(ModelError, match=r"scene 'ball' raised ValueError: the gap is below the law's range"):
        compiled.simulate(scene, dt=1e-3, steps=1000)
    with pytest.raises(StepFailure, match=r"element 'guard' failed in the step at t = 0.143 s"):
        nsdyn.simulate(scene, dt=1e-3, steps=1000)


def test_a_model_file_that_does_not_parse_is_one_line(tmp_path, capsys):
    model = tmp_path / "broken.py"
    model.write_text("import nsdyn\ndef build(:\n")
    out = str(tmp_path / "o.csv")
    assert main(["simulate", str(model), "--t-end", "0.1", "--dt", "1e-3", "--out", out]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "broken.py' does not parse: invalid syntax (line 2)" in err


def _full_after(monkeypatch, path, chunks: int) -> None:
    """Writes to ``path`` fail (ENOSPC, a full disk) after ``chunks`` chunks, in the middle of a row."""
    import errno

    import nsdyn.streaming as streaming

    real = streaming.write_rows
    calls = {"n": 0}

    def write_rows(fh, data):
        if str(getattr(fh, "name", "")) == str(path):
            calls["n"] += 1
            if calls["n"] > chunks:
                fh.write("0.0,1.")  # part of a row, then the disk is full
                raise OSError(errno.ENOSPC, "No space left on device")
        real(fh, data)

    monkeypatch.setattr(streaming, "write_rows", write_rows)


@pytest.fixture()
def temp_dir(tmp_path, monkeypatch):
    """The temporary directory, where rescued rows go: one of the test's own."""
    import tempfile

    directory = tmp_path / "tmp"
    directory.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(directory))
    return directory


def test_a_full_disk_stops_a_streamed_run_and_keeps_its_last_chunk_elsewhere(tmp_path, monkeypatch, temp_dir):
    """A write that fails (a full disk) stops the run with one OutputError saying what the file
    holds, the file cut back to its last whole chunk; the rows of the chunk it could not take are
    in the file the message names: together they are the run, row for row."""
    import nsdyn.streaming as streaming
    from nsdyn.errors import OutputError
    from nsdyn.modelfile import load_model

    scene = load_model("bouncing_ball").build()
    whole = tmp_path / "whole.csv"
    streaming.simulate_to_csv(scene, whole, dt=1e-3, steps=100, backend="python", chunk_rows=10)
    out = tmp_path / "ball.csv"
    _full_after(monkeypatch, out, 2)
    with pytest.raises(OutputError) as info:
        streaming.simulate_to_csv(scene, out, dt=1e-3, steps=100, backend="python", chunk_rows=10)
    rescued = info.value.rescued
    assert rescued is not None and rescued.parent == temp_dir
    assert rescued.name.startswith("nsdyn-rescued-ball-")
    assert str(info.value) == (
        f"cannot write {str(out)!r} (No space left on device); the run stopped at t = 0.03 s: "
        f"{str(out)!r} holds the 21 rows to t = 0.02 s, and the 10 rows from t = 0.021 to 0.03 s "
        f"were written to {str(rescued)!r} instead"
    )
    header, data = read_csv(out)
    assert header == ["t", "y", "u_y"] and len(data) == 21 and data[-1, 0] == pytest.approx(0.02)
    header_r, data_r = read_csv(rescued)
    _, expected = read_csv(whole)
    assert header_r == header
    np.testing.assert_array_equal(np.vstack([data, data_r]), expected[:31])
    assert not list(temp_dir.glob(".*.tmp"))


def test_a_full_disk_in_the_first_chunk_keeps_the_header_and_rows_elsewhere(tmp_path, monkeypatch, temp_dir):
    import nsdyn.streaming as streaming
    from nsdyn.errors import OutputError
    from nsdyn.modelfile import load_model

    out = tmp_path / "ball.csv"
    _full_after(monkeypatch, out, 0)
    scene = load_model("bouncing_ball").build()
    first = r"holds no rows, and the 11 rows from t = 0 to 0.01 s were written to"
    with pytest.raises(OutputError, match=first) as info:
        streaming.simulate_to_csv(scene, out, dt=1e-3, steps=100, backend="python", chunk_rows=10)
    header, data = read_csv(info.value.rescued)
    assert header == ["t", "y", "u_y"] and len(data) == 11 and data[-1, 0] == pytest.approx(0.01)


def test_simulate_on_a_full_disk_is_one_line_naming_the_rescued_rows(tmp_path, monkeypatch, capsys, temp_dir):
    import nsdyn.streaming as streaming

    out = tmp_path / "ball.csv"
    _full_after(monkeypatch, out, 1)
    defaults = {**streaming.simulate_to_csv.__kwdefaults__, "chunk_rows": 10}
    monkeypatch.setattr(streaming.simulate_to_csv, "__kwdefaults__", defaults)
    argv = ["simulate", "bouncing_ball", "--t-end", "0.1", "--dt", "1e-3", "--backend", "python"]
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("nsdyn simulate: error: cannot write"), err
    rescued = err.split("were written to '")[1].split("'")[0]
    assert rescued.startswith(str(temp_dir / "nsdyn-rescued-ball-"))
    _, kept = read_csv(out)
    _, data = read_csv(rescued)
    assert len(kept) == 11 and len(data) == 10 and data[0, 0] == pytest.approx(0.011)


def test_rows_no_place_takes_are_said_to_be_lost(tmp_path, monkeypatch, temp_dir):
    import errno

    import nsdyn.streaming as streaming
    from nsdyn.errors import OutputError
    from nsdyn.modelfile import load_model

    def nowhere(path, fill, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    out = tmp_path / "ball.csv"
    _full_after(monkeypatch, out, 1)
    monkeypatch.setattr(streaming, "atomic_write", nowhere)
    monkeypatch.chdir(tmp_path)
    scene = load_model("bouncing_ball").build()
    lost = r"the 10 rows from t = 0.011 to 0.02 s could not be written elsewhere either \(.*nsdyn-rescued"
    with pytest.raises(OutputError, match=lost) as info:
        streaming.simulate_to_csv(scene, out, dt=1e-3, steps=100, backend="python", chunk_rows=10)
    assert info.value.rescued is None


def test_a_step_failure_on_a_full_disk_names_where_its_last_rows_went(tmp_path, monkeypatch, temp_dir):
    """The steps of the failing chunk before the failing one are kept too, elsewhere if the file
    is full: the StepFailure's note says where."""
    import nsdyn
    from nsdyn.errors import StepFailure
    from nsdyn.streaming import simulate_to_csv

    b = nsdyn.SceneBuilder("failing")
    b.point_mass("m", mass=1.0, y="y")
    b.user_force("push", lambda q, u, t: np.array([np.nan if t > 0.0555 else -9.81]), acts_on=["y"])
    scene = b.build()
    out = tmp_path / "partial.csv"
    _full_after(monkeypatch, out, 5)
    with pytest.raises(StepFailure, match="'push' failed") as info:
        simulate_to_csv(scene, out, dt=1e-3, steps=1000, backend="python", chunk_rows=10)
    (note,) = info.value.__notes__
    assert f"{str(out)!r} holds the 51 rows to t = 0.05 s, and the 6 rows from t = 0.051 to 0.056 s" in note
    _, data = read_csv(note.split("were written to '")[1].split("'")[0])
    assert len(data) == 6 and data[-1, 0] == pytest.approx(0.056)


def test_running_out_of_memory_is_one_line(tmp_path, capsys, monkeypatch):
    # a scene too large for the machine (wrmma --set n_hammers=100000: a dense mass matrix of 75 GiB)
    import nsdyn.commands.simulate as command

    def run(args):
        raise MemoryError("Unable to allocate 74.5 GiB for an array with shape (100002, 100002)")

    monkeypatch.setattr(command, "run", run)
    assert main(["simulate", "wrmma", "--periods", "1", "--out", str(tmp_path / "x.csv")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("nsdyn simulate: error: out of memory: Unable to allocate 74.5 GiB")
    assert err.count("\n") == 1


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_the_summary_says_how_many_solves_the_fallback_made(tmp_path, capsys, backend):
    # newton-fb finds no solution in the painleve rod's first step (docs/hard-cases.md); enum does
    argv = ["simulate", "painleve_rod", "--t-end", "0.01", "--solver", "newton-fb", "--fallback", "enum",
            "--backend", backend, "--out", str(tmp_path / "rod.csv")]  # fmt: skip
    assert main(argv) == 0
    assert "contact solves, 1 of them by the fallback enum (newton-fb" in capsys.readouterr().out


def test_a_model_sets_its_default_solver(tmp_path, capsys):
    """``DEFAULT_SOLVER`` of a model file is the solver without ``--solver``; ``--solver`` wins."""
    model = tmp_path / "ball.py"
    model.write_text(
        "from nsdyn.models.bouncing_ball import build\n"
        "DEFAULT_SOLVER = 'pgs'\n"
        "DEFAULT_DT = 1e-3\n"
    )
    run = ["simulate", str(model), "--t-end", "0.5"]
    assert main([*run, "--out", str(tmp_path / "a.csv")]) == 0
    assert "(pgs, " in capsys.readouterr().out
    assert main([*run, "--solver", "lemke", "--out", str(tmp_path / "b.csv")]) == 0
    assert "(lemke, " in capsys.readouterr().out
    disks = ["simulate", "disks_in_a_box", "--set", "n=2", "--t-end", "0.01"]
    assert main([*disks, "--out", str(tmp_path / "c.csv")]) == 0
    assert "(lemke, " in capsys.readouterr().out


@pytest.mark.parametrize("value", ["-1e-3", "-1E-3", "-.5e-2", "-2"])
def test_a_negative_step_in_exponent_notation_reaches_the_check(value, tmp_path, capsys):
    """``--dt -1e-3`` is the value -0.001 (refused by the step's check, naming it), not a missing
    argument followed by an unknown option."""
    out = str(tmp_path / "o.csv")
    assert main(["simulate", "bouncing_ball", "--t-end", "0.01", "--dt", value, "--out", out]) == 2
    err = capsys.readouterr().err
    assert f"`dt` must be a finite number > 0 [s], got {float(value)!r}" in err, err
