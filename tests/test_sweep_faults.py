"""Sweeps under bad surroundings: killed parents, shared checkpoint directories, bad outputs,
damaged checkpoints, Ctrl-C -- and on a real Dask cluster."""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pytest

from nsdyn import checkpoints
from nsdyn import sweep as sweep_module
from nsdyn.checkpoints import BranchState, CheckpointWarning, Claim
from nsdyn.cli import main
from nsdyn.errors import OutputError, ParameterError
from nsdyn.sweep import Deferred, SweepSettings, make_branches, read_csv, run_branch, sweep

QUICK = dict(steps_per_period=200, transient_periods=1, record_periods=2, backend="python")
TETHERED = {"tethered": True}
NSDYN = [sys.executable, "-m", "nsdyn.cli"]
ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False
linux_only = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc (Linux)")


def quick_branch(values=(0.9, 1.0, 1.1), direction="up"):
    return make_branches("wrmma", "f_ratio", values, direction=direction, fixed=TETHERED,
                         settings=SweepSettings(1, 2, 200, backend="python"))  # fmt: skip


def sweep_argv(out, values="0.9:1.1:0.05", *extra):
    return ["sweep", "wrmma", "--sweep", f"f_ratio={values}", "--direction", "both", "--set", "tethered=true",
            "--transient-periods", "1", "--record-periods", "2", "--steps-per-period", "200",
            "--backend", "python", "--out", str(out), *extra]  # fmt: skip


def session_processes(sid: int) -> list[int]:
    """Live processes of session ``sid`` (zombies excluded)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        state, _ppid, _pgrp, session = stat.rsplit(")", 1)[1].split()[:4]
        if int(session) == sid and state not in ("Z", "X"):
            found.append(int(entry))
    return found


def wait_until(condition, timeout: float, step: float = 0.02) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if condition():
            return True
        time.sleep(step)
    return condition()


def done_values(directory: Path) -> int:
    """Values held by the (sound) checkpoints of a directory."""
    total = 0
    for path in directory.glob("*.npz"):
        with np.load(path) as data:
            total += int(data["done"])
    return total


# -- a real Dask cluster -------------------------------------------------------------------------


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("distributed")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        local = distributed.LocalCluster(
            n_workers=1, threads_per_worker=2, processes=False, protocol="tcp://", host="127.0.0.1",
            dashboard_address=None,
        )  # fmt: skip
    with local, distributed.Client(local) as client:
        yield local, client


def test_a_sweep_on_a_local_cluster_equals_the_local_run(cluster, tmp_path, capsys):
    local, client = cluster
    kwargs = dict(direction="both", grid={"B": [2e-3, 5e-3]}, fixed=TETHERED, **QUICK)
    serial = sweep("wrmma", "f_ratio", [0.95, 1.05], **kwargs)
    remote = sweep("wrmma", "f_ratio", [0.95, 1.05], executor=client, **kwargs)
    assert [r.branch for r in remote.branches] == [r.branch for r in serial.branches]
    for name in serial.columns:
        np.testing.assert_array_equal(remote[name], serial[name])
    # and from the command line, row for row
    assert main(sweep_argv(tmp_path / "local.csv")) == 0
    assert (
        main(sweep_argv(tmp_path / "dask.csv", "0.9:1.1:0.05", "--scheduler", local.scheduler_address)) == 0
    )
    assert (tmp_path / "dask.csv").read_bytes() == (tmp_path / "local.csv").read_bytes()
    capsys.readouterr()


def test_reproduce_on_a_local_cluster_equals_the_local_run(cluster, tmp_path, capsys):
    local, _ = cluster
    common = ["reproduce", "fig5", "--scale", "0.02", "--backend", "python"]
    assert main([*common, "--out", str(tmp_path / "local"), "--jobs", "1"]) == 0
    assert main([*common, "--out", str(tmp_path / "dask"), "--scheduler", local.scheduler_address]) == 0
    assert (tmp_path / "dask" / "fig5.csv").read_bytes() == (tmp_path / "local" / "fig5.csv").read_bytes()
    capsys.readouterr()


def test_scheduler_without_distributed_names_the_extra(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)  # import distributed -> ImportError
    assert main(sweep_argv(tmp_path / "x.csv", "0.9:1.0:0.1", "--scheduler", "tcp://127.0.0.1:1")) == 2
    err = capsys.readouterr().err
    assert "nsdyn[dask]" in err and err.count("\n") == 1


def test_jobs_and_scheduler_together_are_refused(tmp_path, capsys):
    argv = sweep_argv(tmp_path / "x.csv", "0.9:1.0:0.1", "--jobs", "2", "--scheduler", "tcp://127.0.0.1:1")
    assert main(argv) == 2
    assert "not both" in capsys.readouterr().err


@pytest.mark.parametrize("jobs", ["1", "2"])
def test_a_step_failure_in_a_branch_is_one_line_naming_the_branch_and_value(tmp_path, capsys, jobs):
    # a StepFailure crosses from a worker process to the parent (it pickles with its t and active)
    argv = ["sweep", "twin_hammer", "--sweep", "f_ratio=0.9:1.0:0.1", "--grid", "B=5e-3,1e154",
            "--transient-periods", "1", "--record-periods", "1", "--steps-per-period", "100",
            "--backend", "python", "--jobs", jobs, "--out", str(tmp_path / "x.csv")]  # fmt: skip
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "non-finite" in err  # numpy's overflow warnings do not precede it
    assert "branch 'twin_hammer f_ratio up B=1e+154' at f_ratio = 0.9" in err
    # the branch that finished is kept, and the line says where (with two workers, only if it finished
    # before the failure stopped the pool)
    note = f"the 2 values done, of 1 branch(es), are written to {str(tmp_path / 'x.partial.csv')!r}"
    assert (note in err) == (tmp_path / "x.partial.csv").exists()
    assert note in err or jobs == "2"
    if note in err:
        kept = read_csv(tmp_path / "x.partial.csv")
        assert list(kept["B"]) == [5e-3, 5e-3] and list(kept["f_ratio"]) == [0.9, 1.0]
    assert not (tmp_path / "x.csv").exists()


BREAKS_ABOVE = '''
import math

import nsdyn
from nsdyn.observables import MeanVelocity


def law(g, v, t, k, p):
    return math.nan if p > 1.05 else -k * g  # a force law that breaks above p = 1.05


def build(p: float = 1.0):
    b = nsdyn.SceneBuilder("breaks")
    m = b.point_mass("m", 1.0, x="x")
    b.function_force("spring", b.gap("s", b.fixed_point(), m.point(), normal=(1.0, 0.0)), law, (40.0, p))
    b.initial(q={"x": 0.01})
    b.period = 1.0
    b.observable(MeanVelocity("v", "x"))
    return b.build()
'''


@pytest.mark.parametrize("backend", ["python", "compiled"])
def test_the_values_done_before_a_failure_are_kept_in_a_fresh_process(tmp_path, backend):
    # in a process of its own (nothing imported before the failure that the test run imports), the
    # values of the failing branch done before its failure are written, and the error is one line
    model = tmp_path / "breaks.py"
    model.write_text(BREAKS_ABOVE)
    out = tmp_path / "run.csv"
    argv = ["sweep", str(model), "--sweep", "p=1.0:1.1:0.02", "--transient-periods", "1", "--record-periods",
            "1", "--steps-per-period", "50", "--backend", backend, "--out", str(out)]  # fmt: skip
    proc = subprocess.run([*NSDYN, *argv], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nsdyn sweep: error: "), proc.stderr
    assert "at p = 1.06" in lines[0] and "the 3 values done, of 1 branch(es), are written to" in lines[0]
    kept = read_csv(tmp_path / "run.partial.csv")
    assert list(kept["p"]) == [1.0, 1.02, 1.04] and np.all(np.isfinite(kept["v"]))
    assert not out.exists()


def test_a_step_failure_pickles_with_its_time_and_contacts():
    import pickle

    from nsdyn.errors import StepFailure

    failure = StepFailure("no solution", 0.5, ("floor",), result={"status": "cap"})
    failure.add_note("branch x")
    again = pickle.loads(pickle.dumps(failure))
    assert (str(again), again.t, again.active) == ("no solution", 0.5, ("floor",))
    assert again.result == {"status": "cap"}
    assert again.__notes__ == ["branch x"]


def test_a_value_the_model_refuses_is_named_with_the_swept_parameter(tmp_path, capsys):
    argv = ["sweep", "twin_hammer", "--sweep", "f_ratio=1,1e308", "--out", str(tmp_path / "x.csv")]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "(at f_ratio = 1e+308)" in err


# -- killed parents -------------------------------------------------------------------------------


KILLED = "0.8:1.2:0.04"  # 11 values, 2 branches


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("reference") / "reference.csv"
    assert main(sweep_argv(out, KILLED)) == 0
    return out.read_bytes()


@linux_only
@pytest.mark.parametrize("target", ["parent", "group"])
def test_a_killed_sweep_leaves_no_process_and_resumes_to_the_same_bytes(tmp_path, target, uninterrupted):
    ckpt, out = tmp_path / "ckpt", tmp_path / "out.csv"
    argv = sweep_argv(out, KILLED, "--jobs", "2", "--checkpoint-dir", str(ckpt))
    proc = subprocess.Popen([*NSDYN, *argv], start_new_session=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    try:
        # kill it once both branches have saved some values (and before the end)
        assert wait_until(lambda: len(list(ckpt.glob("*.npz"))) == 2, timeout=120), proc.communicate()
        if target == "parent":
            os.kill(proc.pid, signal.SIGKILL)  # the workers are left to notice
        else:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
        assert wait_until(lambda: not session_processes(proc.pid), timeout=10), session_processes(proc.pid)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.communicate()
    assert not out.exists()
    saved = done_values(ckpt)
    assert 0 < saved < 2 * 11
    resumed = subprocess.run([*NSDYN, *argv], capture_output=True, text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr
    assert f"{saved} of 22 values restored from checkpoints" in resumed.stdout
    assert out.read_bytes() == uninterrupted


@linux_only
def test_ctrl_c_stops_with_one_line_and_keeps_the_checkpoints(tmp_path):
    ckpt, out = tmp_path / "ckpt", tmp_path / "out.csv"
    argv = sweep_argv(out, "0.8:1.2:0.02", "--jobs", "2", "--checkpoint-dir", str(ckpt))
    # SIGINT as a terminal delivers it, even where this test runs with SIGINT ignored (a background
    # job of a non-interactive shell), which the child would inherit and Python then respect
    proc = subprocess.Popen([*NSDYN, *argv], start_new_session=True, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))  # fmt: skip
    try:
        assert wait_until(lambda: len(list(ckpt.glob("*.npz"))) == 2, timeout=120)
        os.killpg(proc.pid, signal.SIGINT)  # as a terminal sends it: to the whole group
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 130
    lines = stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("nsdyn sweep: interrupted;"), stderr
    assert str(ckpt) in lines[0]
    assert wait_until(lambda: not session_processes(proc.pid), timeout=10)
    assert not out.exists() and done_values(ckpt) > 0


# -- shared checkpoint directories ------------------------------------------------------------------


def test_two_processes_on_one_checkpoint_directory_split_the_work(tmp_path):
    ckpt = tmp_path / "ckpt"
    runs = []
    for name in ("a", "b"):
        argv = sweep_argv(tmp_path / f"{name}.csv", "0.9:1.1:0.02", "--grid", "B=2e-3,5e-3",
                          "--checkpoint-dir", str(ckpt))  # fmt: skip
        runs.append(
            subprocess.Popen([*NSDYN, *argv], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        )
    outputs = [p.communicate(timeout=300) for p in runs]
    for p, (_, stderr) in zip(runs, outputs, strict=True):
        assert p.returncode == 0, stderr
        assert stderr == ""
    assert (tmp_path / "a.csv").read_bytes() == (tmp_path / "b.csv").read_bytes()
    # no value was computed twice: the values each process ran add up to one sweep's
    restored = [int(o[0].split(" of 44 values restored")[0].rsplit(", ", 1)[1]) for o in outputs]
    assert sum(44 - r for r in restored) == 44, [o[0] for o in outputs]


def test_a_claimed_branch_is_deferred_then_loaded(tmp_path):
    (branch,) = quick_branch()
    claim = Claim(branch.checkpoint_path(tmp_path))
    assert claim.take(block=False)
    try:
        deferred = run_branch(branch, tmp_path, claimed="defer")
        assert isinstance(deferred, Deferred)
        assert not branch.checkpoint_path(tmp_path).exists()  # nothing computed
    finally:
        claim.release()
    first = run_branch(branch, tmp_path)  # the claim is free: computed here
    assert first.resumed == 0
    again = deferred.complete(deferred.retry.fn(*deferred.retry.args))
    assert again.resumed == 3 and again.stats.steps == 0
    np.testing.assert_array_equal(again.values, first.values)


@linux_only
def test_the_claim_of_a_killed_process_is_taken_over(tmp_path):
    (branch,) = quick_branch()
    path = branch.checkpoint_path(tmp_path)
    holder = subprocess.Popen(
        [sys.executable, "-c", "import time; from pathlib import Path; from nsdyn.checkpoints import Claim;"
         f"c = Claim(Path({str(path)!r})); assert c.take(False); print('held', flush=True); time.sleep(120)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "held"
        assert isinstance(run_branch(branch, tmp_path, claimed="defer"), Deferred)
        assert str(holder.pid) in Claim(path).holder()
    finally:
        holder.kill()
        holder.wait()
    result = run_branch(branch, tmp_path, claimed="defer")
    assert not isinstance(result, Deferred) and result.values.shape[0] == 3


# -- damaged checkpoints --------------------------------------------------------------------------


def _garbage(path: Path) -> None:
    path.write_bytes(b"not a checkpoint at all")


def _truncated(path: Path) -> None:
    path.write_bytes(path.read_bytes()[: path.stat().st_size // 2])


def _tampered(path: Path) -> None:
    with np.load(path) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["values"] = arrays["values"] * 1.5  # the old checksum stays
    np.savez(path, **arrays)


def _inconsistent_count(path: Path) -> None:
    # a checksum that matches, but a count that disagrees with the data it labels
    (branch,) = quick_branch()
    with np.load(path) as data:
        state = BranchState(3, tuple(data["names"]), tuple(data["units"]), list(data["values"][:2]),
                            list(data["elapsed"][:2]), data["q"], data["u"], data["active"])  # fmt: skip
    state.save(path, branch.identity())


@pytest.mark.parametrize("damage", [_garbage, _truncated, _tampered, _inconsistent_count])
def test_a_bad_checkpoint_is_set_aside_and_the_branch_computed_again(tmp_path, damage):
    (branch,) = quick_branch()
    whole = run_branch(branch)
    path = branch.checkpoint_path(tmp_path)
    run_branch(branch, tmp_path)
    damage(path)
    with pytest.warns(CheckpointWarning, match="set aside") as record:
        again = run_branch(branch, tmp_path)
    assert len(record) == 1 and str(path) in str(record[0].message)
    assert again.resumed == 0
    np.testing.assert_array_equal(again.values, whole.values)
    assert len(list(tmp_path.glob(f"{path.name}.bad-*"))) == 1
    assert run_branch(branch, tmp_path).resumed == 3  # the new checkpoint is sound


def test_a_bad_checkpoint_gives_one_line_on_the_command_line(tmp_path, capsys):
    ckpt = tmp_path / "ckpt"
    argv = sweep_argv(tmp_path / "a.csv", "0.9:1.0:0.1", "--checkpoint-dir", str(ckpt))
    assert main(argv) == 0
    for path in ckpt.glob("*.npz"):
        _garbage(path)
    capsys.readouterr()
    assert main(argv) == 0
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 2 and all(line.startswith("nsdyn sweep: warning: checkpoint") for line in lines)
    assert "0 of 4 values restored" in captured.out


@linux_only
def test_a_checkpoint_that_cannot_be_saved_does_not_stop_the_branch(tmp_path, monkeypatch):
    (branch,) = quick_branch()
    whole = run_branch(branch)
    full_disk(monkeypatch, tmp_path)
    with pytest.warns(CheckpointWarning, match="could not be saved") as record:
        result = run_branch(branch, tmp_path)
    assert len(record) == 1
    np.testing.assert_array_equal(result.values, whole.values)
    assert not list(tmp_path.glob("*.npz")) and not list(tmp_path.glob(".*.tmp"))


# -- outputs ------------------------------------------------------------------------------------------


class _FullDisk:
    """A file whose writes fail as on a full disk."""

    def __init__(self, fh):
        self._fh = fh

    def write(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __getattr__(self, name):
        return getattr(self._fh, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()


def full_disk(monkeypatch, directory: Path) -> None:
    """Writes to new files in ``directory`` fail with ENOSPC, as on a full disk."""
    real = os.fdopen

    def fdopen(fd, *args, **kwargs):
        fh = real(fd, *args, **kwargs)
        if Path(os.readlink(f"/proc/self/fd/{fd}")).parent == Path(directory).resolve():
            return _FullDisk(fh)
        return fh

    monkeypatch.setattr(checkpoints.os, "fdopen", fdopen)


def read_only(monkeypatch, directory: Path) -> None:
    """Make ``directory`` read-only (and, for root, whom permissions do not stop, refuse its files)."""
    directory.mkdir(parents=True, exist_ok=True)
    directory.chmod(0o555)
    if ROOT:
        import tempfile

        real = tempfile.mkstemp

        def mkstemp(*args, dir=None, **kwargs):
            if dir is not None and Path(dir).resolve() == directory.resolve():
                raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(dir))
            return real(*args, dir=dir, **kwargs)

        monkeypatch.setattr(tempfile, "mkstemp", mkstemp)


@pytest.fixture()
def no_run(monkeypatch):
    """Fail the test if a sweep starts running."""

    def refuse(*args, **kwargs):
        raise AssertionError("the run started")

    monkeypatch.setattr(sweep_module, "run_branches", refuse)


@pytest.fixture()
def model_file(tmp_path):
    path = tmp_path / "tethered.py"
    path.write_text("from nsdyn.models.wrmma import build  # noqa: F401\n")
    return path


@linux_only
@pytest.mark.parametrize("case", ["read-only", "directory", "model file", "device", "python name"])
def test_a_bad_output_is_refused_before_the_run(tmp_path, capsys, monkeypatch, no_run, model_file, case):
    if case == "read-only":
        read_only(monkeypatch, tmp_path / "ro")
        out, message = tmp_path / "ro" / "x.csv", "cannot be written"
    elif case == "directory":
        out, message = tmp_path, "is a directory"
    elif case == "model file":
        out, message = model_file, "is an input"
    elif case == "device":
        out, message = Path("/dev/full"), "not a regular file"
    else:
        out, message = tmp_path / "results.py", "looks like a model"
    before = model_file.read_bytes()
    argv = sweep_argv(out, "0.9:1.0:0.1")
    argv[1] = str(model_file)
    try:
        assert main(argv) == 2
    finally:
        (tmp_path / "ro").exists() and (tmp_path / "ro").chmod(0o755)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err and str(out) in err, err
    assert model_file.read_bytes() == before


@linux_only
def test_a_full_disk_keeps_the_results_where_the_message_says(tmp_path, capsys, monkeypatch):
    out = tmp_path / "full" / "out.csv"
    out.parent.mkdir()
    out.write_text("the previous results\n")
    full_disk(monkeypatch, out.parent)
    assert main(sweep_argv(out, "0.9:1.0:0.1")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "No space left on device" in err, err
    rescued = Path(err.split("were written to '")[1].split("'")[0])
    try:
        assert out.read_text() == "the previous results\n"  # not half-replaced
        assert not list(out.parent.glob(".*.tmp"))
        expected = sweep("wrmma", "f_ratio", [0.9, 1.0], direction="both", fixed=TETHERED, **QUICK)
        data = read_csv(rescued)
        for name in expected.columns:
            np.testing.assert_array_equal(data[name], expected[name])
    finally:
        rescued.unlink()


def test_save_result_says_when_no_place_takes_the_results(tmp_path, monkeypatch):
    result = sweep("wrmma", "f_ratio", [1.0], fixed=TETHERED, **QUICK)

    def failing(path):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(type(result), "write", lambda self, path: failing(path))
    with pytest.raises(OutputError, match="cannot write .*No space left on device.*nor"):
        sweep_module.save_result(result, tmp_path / "x.csv")


def test_a_read_only_checkpoint_directory_is_refused_before_the_run(tmp_path, capsys, monkeypatch, no_run):
    read_only(monkeypatch, tmp_path / "ro")
    try:
        argv = sweep_argv(tmp_path / "x.csv", "0.9:1.0:0.1", "--checkpoint-dir", str(tmp_path / "ro"))
        assert main(argv) == 2
    finally:
        (tmp_path / "ro").chmod(0o755)
    err = capsys.readouterr().err
    assert "--checkpoint-dir" in err and "cannot be written" in err and err.count("\n") == 1


def test_reproduce_refuses_an_output_directory_that_is_a_file(tmp_path, capsys):
    (tmp_path / "file").write_text("")
    assert main(["reproduce", "fig5", "--scale", "0.02", "--out", str(tmp_path / "file")]) == 2
    assert "is not a directory" in capsys.readouterr().err


# -- labeled arrays --------------------------------------------------------------------------------


def test_netcdf_output_holds_the_csv_values(tmp_path, capsys):
    xr = pytest.importorskip("xarray")
    assert main(sweep_argv(tmp_path / "a.csv", "0.9:1.0:0.1", "--grid", "B=2e-3,5e-3")) == 0
    assert main(sweep_argv(tmp_path / "a.nc", "0.9:1.0:0.1", "--grid", "B=2e-3,5e-3")) == 0
    capsys.readouterr()
    table = read_csv(tmp_path / "a.csv")
    with xr.open_dataset(tmp_path / "a.nc") as ds:
        assert ds["v_hammer_max"].dims == ("direction", "B", "f_ratio", "period")
        assert ds["v_hammer_max"].attrs["units"] == "m/s" and ds["elapsed"].attrs["units"] == "s"
        for i in range(len(table["period"])):
            cell = ds.sel(direction=table["direction"][i], B=table["B"][i], f_ratio=table["f_ratio"][i],
                          period=table["period"][i])  # fmt: skip
            for name in ("gap_min", "gap_max", "impacts", "v_hammer_max"):
                assert float(cell[name]) == table[name][i]


def test_to_xarray_without_xarray_names_the_extra(tmp_path, monkeypatch, no_run, capsys):
    monkeypatch.setitem(sys.modules, "xarray", None)
    result = sweep_module.SweepResult.from_branches([run_branch(quick_branch()[0])])
    with pytest.raises(ParameterError, match=r"nsdyn\[xarray\]"):
        result.to_xarray()
    assert main(sweep_argv(tmp_path / "a.nc", "0.9:1.0:0.1")) == 2  # before the run
    assert "nsdyn[xarray]" in capsys.readouterr().err


def test_an_edited_model_file_is_not_resumed_from_its_old_checkpoints(tmp_path):
    """A checkpoint belongs to the model's source: after an edit of the model file (here its
    default field B) the branch is computed again, with the edited model."""
    import shutil

    import nsdyn.models

    model = tmp_path / "my_wrmma.py"
    shutil.copy(Path(nsdyn.models.__file__).parent / "wrmma.py", model)
    settings = SweepSettings(1, 2, 200, backend="python")

    def branch():
        (b,) = make_branches(str(model), "f_ratio", (0.9, 1.0), fixed=TETHERED, settings=settings)
        return b

    first = run_branch(branch(), tmp_path / "ck")
    assert run_branch(branch(), tmp_path / "ck").resumed == 2  # unchanged: resumed
    text = model.read_text()
    assert text.count("    B: float = 5e-3,") == 1
    model.write_text(text.replace("    B: float = 5e-3,", "    B: float = 2e-3,"))
    edited = run_branch(branch(), tmp_path / "ck")
    assert edited.resumed == 0
    np.testing.assert_array_equal(edited.values, run_branch(branch()).values)
    assert not np.array_equal(edited.values, first.values)


def test_a_lock_file_that_cannot_be_made_does_not_stop_the_branch(tmp_path, monkeypatch):
    """A full disk can refuse the claim's lock file: one warning, and the branch runs (unclaimed)."""
    real = open

    def full_disk_open(path, *args, **kwargs):
        if str(path).endswith(".lock"):
            raise OSError(errno.ENOSPC, "No space left on device")
        return real(path, *args, **kwargs)

    monkeypatch.setattr(checkpoints, "open", full_disk_open, raising=False)
    monkeypatch.setattr(checkpoints, "_UNLOCKED", set())
    (branch,) = quick_branch()
    with pytest.warns(CheckpointWarning, match=r"lock file .* cannot be made \(No space left on device\)"):
        result = run_branch(branch, tmp_path)
    np.testing.assert_array_equal(result.values, run_branch(branch).values)


def test_a_lost_cluster_is_one_line_that_says_what_the_checkpoints_keep(tmp_path, capsys, monkeypatch):
    import argparse

    import distributed

    from nsdyn.commands import running

    class FutureCancelledError(Exception):  # as distributed raises it when the scheduler is gone
        __module__ = "distributed.client"

    class Client:
        def __init__(self, address, timeout):
            pass

        def close(self):
            pass

    monkeypatch.setattr(distributed, "Client", Client)
    args = argparse.Namespace(jobs=None, scheduler="tcp://head:8786", checkpoint_dir="ckpt")
    with pytest.raises(Exception, match="the cluster failed .*checkpoints in 'ckpt' keep the values") as info:
        with running.executor(args):
            raise FutureCancelledError("run_branch-1 cancelled for reason: scheduler-connection-lost.")
    assert type(info.value).__name__ == "NsdynError"
    with pytest.raises(ParameterError, match="a task's own error"), running.executor(args):
        raise ParameterError("a task's own error")  # passes on as itself


def _killed_worker(on_progress=None):
    os.kill(os.getpid(), signal.SIGKILL)  # as the out-of-memory killer ends a worker


@linux_only
def test_a_killed_worker_is_one_error_not_a_broken_pool_traceback():
    from nsdyn.errors import NsdynError
    from nsdyn.sweep import Task, execute

    with pytest.raises(NsdynError, match="a worker process died abruptly"):
        execute([Task(_killed_worker, ()), Task(_killed_worker, ())], executor=2)


def test_an_interrupt_with_checkpoints_also_names_the_values_written(capsys):
    # Ctrl-C of a serial sweep with --checkpoint-dir writes STEM.partial.SUFFIX too: the line says so
    from nsdyn.commands.running import interrupted

    note = "the 3 values done, of 1 branch(es), are written to 'x.partial.csv'"
    assert interrupted("sweep", "ckpt", [note]) == 130
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the checkpoints in 'ckpt'" in err and err.rstrip().endswith(note)
