"""Work-precision: the observed order of Moreau's scheme, and the ``nsdyn bench`` command.

The orders asserted are the scheme's: first order on a run with impacts (an
impact is found at the first midpoint with a closed gap, so its time is off by
up to ``dt``), second order on a smooth run (without contacts the midpoint
scheme is the Stoermer-Verlet scheme). The slopes are fitted over a decade or
more of step sizes, and the tolerances are narrow enough that the other order
fails them.
"""

from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
from nsdyn.solvers import available, get_solver

import nsdyn
from nsdyn import reference, workprecision
from nsdyn.cli import main


def test_bouncing_ball_impact_times_converge_at_first_order():
    case = workprecision.CASES["bouncing_ball"]()
    enum = get_solver("enum")
    Ns = (100, 200, 400, 800, 1600, 3200)
    path = "compiled" if case.supports_compiled(enum) else "python"
    errors = [case.compare(case.run(N, enum, path), max(Ns)).error for N in Ns]
    T = case.time_scale()
    order = workprecision.observed_order([T / N for N in Ns], errors)
    assert 0.8 <= order <= 1.25, (order, errors)
    # and the error is within the bound of the detection: at most a few steps
    assert all(e * T <= 3 * T / N for e, N in zip(errors, Ns, strict=True)), errors


def test_smooth_oscillator_converges_at_second_order():
    scene = workprecision.stiff_chain_scene(ratio=2.0)  # both modes resolved by every step below
    K = np.array(
        [
            [scene.parameters["k_soft"] + scene.parameters["k_stiff"], -scene.parameters["k_stiff"]],
            [-scene.parameters["k_stiff"], scene.parameters["k_stiff"]],
        ]
    )
    f = np.array(
        [
            scene.parameters["k_soft"] - 0.1 * scene.parameters["k_stiff"],
            0.1 * scene.parameters["k_stiff"],
        ]
    )
    t_end = 2.0
    dts, errors = [], []
    for n in (200, 400, 800, 1600):
        traj = nsdyn.simulate(scene, dt=t_end / n, steps=n)
        exact = reference.linear_free_response(scene.mass_matrix, K, f, scene.q0, scene.u0, traj.t)[0]
        dts.append(t_end / n)
        errors.append(float(np.abs(traj.q - exact).max()))
    order = workprecision.observed_order(dts, errors)
    assert 1.85 <= order <= 2.15, (order, errors)


def test_exact_references_agree_with_their_closed_forms():
    times, zeno = reference.bouncing_ball_impacts(1.0, 0.5, 9.81, 30)
    assert times[0] == pytest.approx(math.sqrt(2 / 9.81), rel=1e-15)
    assert times[-1] < zeno and zeno - times[-1] < 1e-7  # the impact times accumulate at the Zeno time
    ts, ds = reference.sliding_stop(2.0, 0.5, 9.81)
    assert ds == pytest.approx(0.5 * 0.5 * 9.81 * ts**2, rel=1e-14)
    # a single oscillator: x = cos(w t)
    t = np.linspace(0, 3, 7)
    q, u = reference.linear_free_response([[2.0]], [[8.0]], [0.0], [1.0], [0.0], t)
    np.testing.assert_allclose(q[:, 0], np.cos(2 * t), atol=1e-14)
    np.testing.assert_allclose(u[:, 0], -2 * np.sin(2 * t), atol=1e-14)


def test_folds_merge_neighbouring_jumps():
    x = np.arange(10) * 0.5
    y = np.where(x < 2.0, 0.0, 10.0) + 0.01 * x
    assert workprecision.folds(x, y) == [(1.5, 2.0)]
    y[4] = 5.0  # the jump spread over two intervals is one fold
    assert workprecision.folds(x, y) == [(1.5, 2.5)]
    assert workprecision.folds(x, 0.01 * x) == []


def test_unknown_names_fail_before_anything_runs(tmp_path, capsys):
    out = tmp_path / "wp"
    assert main(["bench", "work-precision", "--cases", "bouncing_ball,nope", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "'nope'" in err and "bouncing_ball" in err and "wrmma_tethered" in err
    assert main(["bench", "work-precision", "--solvers", "enum,gauss", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "'gauss'" in err and "lemke" in err
    assert not out.exists()


def test_cli_quick_run_of_one_case(tmp_path, capsys):
    solvers = [s for s in ("enum", "pgs") if s in available()]
    out = tmp_path / "wp"
    argv = [
        "bench",
        "work-precision",
        "--quick",
        "--cases",
        "bouncing_ball",
        "--solvers",
        ",".join(solvers),
        "--steps",
        "100,400,1600",
        "--tols",
        "1e-3,1e-8",
        "--repeats",
        "1",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    with (out / "work_precision.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    for column in (
        "case",
        "solver",
        "dt",
        "tol",
        "error",
        "time_s",
        "path",
        "compile_s",
        "impact_time_error_s",
        "zeno_time_error_s",
    ):
        assert column in rows[0]
    step = [r for r in rows if r["case"] == "bouncing_ball" and r["axis"] == "step"]
    assert {r["solver"] for r in step} == set(solvers)
    assert all(r["status"] == "ok" and r["path"] in ("compiled", "python") for r in step)
    for s in solvers:
        errs = [float(r["error"]) for r in step if r["solver"] == s]
        assert len(errs) == 3 and errs[-1] < errs[0] / 4  # 16 times the steps: the error falls
        assert all(float(r["time_s"]) > 0 for r in step if r["solver"] == s)
    tol = [r for r in rows if r["axis"] == "tol" and r["case"] == "bouncing_ball"]
    assert {r["solver"] for r in tol} == set(solvers)
    lcp = [r for r in rows if r["case"] == "lcp_suite"]
    assert {r["solver"] for r in lcp} == set(solvers)
    assert all(math.isfinite(float(r["error"])) for r in lcp)
    assert (out / "wp_bouncing_ball.png").stat().st_size > 0
    assert (out / "wp_lcp.png").stat().st_size > 0
    assert (out / "lcp_work_precision.csv").exists()
    assert "rows" in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    ball = summary["cases"]["bouncing_ball"]
    assert set(ball["orders"]) == set(solvers)
    # the same numbers from the table alone
    assert main(["bench", "summary", str(out)]) == 0
    again = json.loads((out / "summary.json").read_text())
    assert again["cases"]["bouncing_ball"]["orders"] == ball["orders"]
