"""The sweep fast path: prepared scenes, branch groups, results as they arrive, the CSV writer.

These check that the shortcuts give what the plain path gives (the same
numbers, the same bytes); how much time they save is measured in
benchmarks/bench_reproduce.py, not here.
"""

from __future__ import annotations

import concurrent.futures
import csv
import itertools

import numpy as np
import pytest

import nsdyn.compiled as compiled
from nsdyn.errors import ParameterError
from nsdyn.modelfile import load_model
from nsdyn.periodic import PreparedScene, prepare, run_periodic
from nsdyn.reproduce import STUDIES
from nsdyn.sweep import (
    SweepResult,
    SweepSettings,
    Task,
    _cell,
    execute,
    make_branches,
    run_branch,
    run_branch_group,
)

RUN = dict(steps_per_period=200, transient_periods=2, record_periods=3)


def _same_periodic(a, b) -> None:
    np.testing.assert_array_equal(a.values, b.values)
    np.testing.assert_array_equal(a.q, b.q)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.active, b.active)
    assert a.stats == b.stats
    assert a.names == b.names and a.units == b.units


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_a_prepared_scene_runs_as_run_periodic(backend):
    scene = load_model("wrmma").build(phi=np.pi, f_ratio=1.1)
    ready = prepare(scene, "enum", backend)
    assert isinstance(ready, PreparedScene) and ready.backend == backend
    first = ready.run(**RUN)
    _same_periodic(first, run_periodic(scene, backend=backend, **RUN))
    # running again from the end state equals a fresh run from it (nothing kept between runs)
    again = ready.run(q0=first.q, u0=first.u, active0=first.active, **RUN)
    fresh = run_periodic(scene, q0=first.q, u0=first.u, active0=first.active, backend=backend, **RUN)
    _same_periodic(again, fresh)


def test_prepare_refuses_what_run_periodic_refuses():
    scene = load_model("wrmma").build(tethered=True)
    with pytest.raises(ParameterError, match="`backend` must be"):
        prepare(scene, "enum", "fast")
    with pytest.raises(ParameterError, match=r"compiled backend \(--backend compiled\) does not support"):
        prepare(scene, "qp:osqp", "compiled")
    assert prepare(scene, "qp:osqp", "auto").backend == "python"
    with pytest.raises(ParameterError, match="`record_periods` must be an integer >= 0, got -1"):
        prepare(scene).run(record_periods=-1)


def test_a_kernel_runs_its_scene_as_compiled_run_periodic():
    scene = load_model("wrmma").build(Fc=0.0, f_ratio=1.05)
    kernel = compiled.build(scene)
    _same_periodic(kernel.run_periodic(**RUN), compiled.run_periodic(scene, **RUN))
    # the kernel of a scene with the same structure is the same module, with other parameters
    other = compiled.periodic_kernel(load_model("wrmma").build(Fc=0.0, f_ratio=1.25))
    assert other.key == kernel.key and other.module is kernel.module
    assert not np.array_equal(other.params, kernel.params)
    with pytest.raises(ParameterError, match="`steps_per_period` must be an integer >= 1, got 0"):
        kernel.run_periodic(steps_per_period=0)


@pytest.mark.parametrize("backend", ["auto", "python"])
def test_a_branch_group_gives_what_its_branches_give_alone(backend):
    branches = make_branches(
        "wrmma", "f_ratio", [0.95, 1.0, 1.05], direction="both", grid={"B": [2e-3, 5e-3]},
        fixed={"tethered": True}, settings=SweepSettings(2, 2, 200, backend=backend),
    )  # fmt: skip
    grouped = run_branch_group(branches)
    assert [r.branch for r in grouped] == branches
    for alone, together in zip((run_branch(b) for b in branches), grouped, strict=True):
        np.testing.assert_array_equal(together.values, alone.values)
        np.testing.assert_array_equal(together.q, alone.q)
        np.testing.assert_array_equal(together.u, alone.u)
        assert together.stats == alone.stats and together.backend == alone.backend


def test_a_branch_group_keeps_each_branch_checkpoint(tmp_path):
    up, down = make_branches("wrmma", "f_ratio", [0.9, 1.0, 1.1], direction="both", fixed={"tethered": True},
                             settings=SweepSettings(1, 2, 200, backend="python"))  # fmt: skip
    first = run_branch_group([up, down], checkpoint_dir=tmp_path)
    assert up.checkpoint_path(tmp_path).is_file() and down.checkpoint_path(tmp_path).is_file()
    second = run_branch_group([up, down], checkpoint_dir=tmp_path)
    assert [r.resumed for r in second] == [3, 3]
    for a, b in zip(first, second, strict=True):
        np.testing.assert_array_equal(a.values, b.values)


def _square(x, on_progress=None):
    if on_progress is not None:
        on_progress(1)
    return x * x


@pytest.mark.parametrize("executor", [None, 2])
def test_execute_hands_over_each_result_as_it_arrives(executor):
    tasks = [Task(_square, (i,), weight=1, cost=float(i % 3)) for i in range(7)]
    seen = {}
    out = execute(tasks, executor=executor, on_result=lambda i, r: seen.setdefault(i, r))
    assert out == [i * i for i in range(7)]
    assert seen == {i: i * i for i in range(7)}


def test_a_failing_result_handler_stops_the_run():
    def fail(i, r):
        raise RuntimeError(f"handler failed at task {i}")

    with concurrent.futures.ProcessPoolExecutor(max_workers=1) as pool:
        with pytest.raises(RuntimeError, match="handler failed"):
            execute([Task(_square, (3,))], executor=pool, on_result=fail)


def test_tasks_are_ordered_by_cost_then_weight():
    assert Task(_square, (1,), weight=5).priority == 5.0
    assert Task(_square, (1,), weight=5, cost=0.25).priority == 0.25


def _csv_writer_text(columns, path):
    with path.open("w", newline="") as fh:
        writer = csv.writer(fh)
        writer.writerow(list(columns))
        for row in zip(*columns.values(), strict=True):
            writer.writerow([_cell(v) for v in row])
    return path.read_bytes()


@pytest.mark.parametrize("label", ["up", "u,p", 'say "up"', "up\ndown"])
def test_the_csv_has_the_bytes_of_a_row_by_row_csv_writer(tmp_path, label):
    n = 200
    rng = np.random.default_rng(1)
    columns = {
        "direction": np.array([label, "down"] * (n // 2)),
        "x": np.repeat(np.r_[0.0, -0.0, np.nan, np.inf, 1e-300, 0.1, 1 / 3, 2.5e16], n // 8),
        "flag": np.array([True, False] * (n // 2)),
        "period": np.tile(np.arange(20), n // 20),
        "y": rng.standard_normal(n) * 1e-7,
        "few": np.tile([1e-3, -2.0, 0.0], n // 3 + 1)[:n],
    }
    result = SweepResult("x", (), ("y",), {"y": "m"}, columns, ())
    written = result.to_csv(tmp_path / "fast.csv").read_bytes()
    assert written == _csv_writer_text(columns, tmp_path / "slow.csv")


def test_unchecked_branches_still_check_the_first_value():
    # eps must be in [0, 1]: 1.5 is refused when every value is built, not otherwise
    branches = make_branches("wrmma", "eps", [0.5, 1.5], fixed={"tethered": True}, check_values=False)
    assert len(branches) == 1
    with pytest.raises(ParameterError, match="eps"):
        make_branches("wrmma", "eps", [0.5, 1.5], fixed={"tethered": True})
    with pytest.raises(ParameterError, match="eps"):
        make_branches("wrmma", "eps", [-0.5, 0.5], fixed={"tethered": True}, check_values=False)


def test_every_study_builds_at_every_value():
    # reproduce makes its branches with check_values=False: the values are checked here
    model = load_model("wrmma")
    for s in STUDIES.values():
        if s.sweep is None:
            assert model.build(**dict(s.params)).period is not None
            continue
        names = [k for k, _ in s.sweep.grid]
        for combo in itertools.product(*(v for _, v in s.sweep.grid)):
            for value in s.sweep.values:
                params = {**dict(s.params), **dict(zip(names, combo, strict=True)), s.sweep.param: value}
                assert model.build(**params).observables


def test_execute_submits_in_the_order_given_and_refuses_a_bad_one():
    tasks = [Task(_square, (i,)) for i in range(4)]
    with concurrent.futures.ProcessPoolExecutor(max_workers=1) as pool:
        assert execute(tasks, executor=pool, order=[3, 1, 0, 2]) == [0, 1, 4, 9]
        with pytest.raises(ParameterError, match="`order` must hold each task index 0..3 once"):
            execute(tasks, executor=pool, order=[0, 1, 1, 2])


def test_the_studies_are_submitted_costliest_first_with_the_tethered_ones_early():
    import nsdyn.reproduce as reproduce

    tasks, shapes, ids = [], [], []
    for s in STUDIES.values():
        if s.sweep is None:
            tasks.append(Task(_square, (0,), cost=reproduce._time_history_cost(s)))
            shapes.append(reproduce._shape(dict(s.params)))
            ids.append(s.id)
            continue
        for _, group in itertools.groupby(s.branches(check_values=False), lambda b: b.grid):
            group = tuple(group)
            n = sum(len(b.values) for b in group)
            tasks.append(Task(_square, (0,), weight=n, cost=reproduce._branch_cost(n, s, len(group))))
            first = group[0]
            shapes.append(reproduce._shape({**dict(first.fixed), first.param: first.values[0]}))
            ids.append(s.id)
    order = reproduce._submission_order(tasks, shapes)
    assert sorted(order) == list(range(len(tasks)))
    assert tasks[order[0]].priority == max(t.priority for t in tasks)
    named = [ids[i] for i in order]
    assert named[1:7] == ["fig4b"] * 5 + ["fig5"]  # the tethered tasks, while the first compiles
    assert named[7] == "fig6b"  # the first task's structure first
    assert min(tasks[i].priority for i in order[-3:]) <= min(t.priority for t in tasks) + 1e-12


def test_a_kernel_is_made_ready_once_per_process(tmp_path, monkeypatch):
    monkeypatch.setenv("NSDYN_CACHE_DIR", str(tmp_path))
    scene = load_model("wrmma").build(tethered=True, f_ratio=1.02)
    kernel = compiled.build(scene)
    kernel.run_periodic(**RUN)
    assert (tmp_path / "kernels" / f".{kernel.key}.lock").is_file()
    assert (kernel.key, id(kernel.module.periodic)) in compiled._CALLED
    assert len(kernel.module.periodic.signatures) == 1  # the signature compiled is the one called
