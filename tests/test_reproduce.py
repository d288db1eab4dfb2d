"""The paper's studies as data, and reduced runs of `nsdyn reproduce`."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nsdyn.cli import main
from nsdyn.errors import ParameterError
from nsdyn.reproduce import STUDIES, count_distinct, reproduce, study
from nsdyn.sweep import Direction, read_csv

PNG = b"\x89PNG\r\n\x1a\n"


def test_every_study_builds_its_branches():
    for s in STUDIES.values():
        branches = s.scaled(0.05).branches()
        if s.sweep is None:
            assert branches == []
            continue
        n_grid = math.prod(len(v) for _, v in s.sweep.grid)
        assert len(branches) == 2 * n_grid
        assert {b.direction for b in branches} == {Direction.UP, Direction.DOWN}


def test_scaled_studies_are_smaller():
    s = STUDIES["fig5"]
    assert s.scaled(1.0) is s
    small = s.scaled(0.05)
    values = small.sweep.values
    assert 3 <= len(values) < len(s.sweep.values)
    assert values[0] == s.sweep.values[0] and values[-1] == s.sweep.values[-1]
    assert (small.transient_periods, small.record_periods, small.steps_per_period) == (2, 2, 200)
    with pytest.raises(ParameterError, match="scale"):
        s.scaled(0)
    with pytest.raises(ParameterError, match="unknown study 'fig99'"):
        study("fig99")


def test_count_distinct():
    assert count_distinct([1.0, 1.0 + 1e-9, 2.0, 3.0], tol=1e-6) == 3
    assert count_distinct([5.0] * 20, tol=1e-6) == 1
    assert count_distinct(np.linspace(0, 1, 20), tol=1e-6) == 20


def test_reproduce_fig5_reduced_writes_csv_and_png(tmp_path, capsys):
    out = tmp_path / "results"
    assert (
        main(
            ["reproduce", "fig5", "--scale", "0.05", "--out", str(out), "--backend", "python", "--jobs", "1"]
        )
        == 0
    )
    assert "fig5:" in capsys.readouterr().out
    data = read_csv(out / "fig5.csv")
    assert list(data) == ["direction", "f_ratio", "period", "gap_min", "gap_max", "impacts", "v_hammer_max"]
    small = STUDIES["fig5"].scaled(0.05)
    n = len(small.sweep.values)
    assert len(data["period"]) == 2 * n * small.record_periods
    assert set(data["direction"]) == {"up", "down"}
    assert set(data["period"]) == set(range(small.record_periods))
    assert (out / "fig5.png").read_bytes()[:8] == PNG
    meta = json.loads((out / "fig5.json").read_text())
    assert meta["settings"]["steps_per_period"] == 200 and meta["compute_seconds"] > 0
    assert len(meta["branches"]) == 2 and meta["branches"][0]["values"] == n


def test_reproduce_time_history_reduced(tmp_path):
    (outcome,) = reproduce(["fig7"], tmp_path, scale=0.05, backend="python")
    data = read_csv(outcome.csv)
    assert list(data)[:2] == ["t", "t_over_T"]
    assert {"u_x1", "gap", "magnet"} <= set(data)
    assert data["t_over_T"][0] == 0.0 and data["t_over_T"][-1] == pytest.approx(1.0)
    assert len(data["t"]) == outcome.study.steps_per_period + 1
    # magnet on in the first half period only
    assert data["magnet"][1:100].all() and not data["magnet"][101:].any()
    assert outcome.png.read_bytes()[:8] == PNG


def test_reproduce_cli_errors(tmp_path, capsys):
    assert main(["reproduce", "fig99", "--out", str(tmp_path)]) == 2
    assert "unknown study 'fig99'" in capsys.readouterr().err
    assert main(["reproduce", "all", "fig5", "--out", str(tmp_path)]) == 2
    assert "not both" in capsys.readouterr().err
