"""Read the tables written by ``nsdyn reproduce`` and print the numbers quoted in docs/wrmma.md.

    python docs/figures/summarize.py [DIR] [--json]       (default DIR: docs/figures)

For every branch of a sweep study: where the response jumps (folds), which
values show more than one distinct recorded value (period-k, chaos), where
the robot is stuck (every recorded velocity below 1e-9 mm/s, i.e. rounding) and where the mean
velocity changes sign. Values are in the plotted units (mm/s, um); distinct values are counted with
a tolerance of 1e-3 times the largest magnitude of the observable in the study.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from nsdyn.reproduce import STUDIES, count_distinct
from nsdyn.sweep import read_csv

CHAOS = 10  # distinct values among the recorded periods that we call a chaotic band


def _runs(mask: np.ndarray, x: np.ndarray) -> list[tuple[float, float, int]]:
    """Contiguous runs of True in ``mask`` as (x_first, x_last, count)."""
    out, start = [], None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        if (not m or i == len(mask) - 1) and start is not None:
            end = i if m else i - 1
            out.append((float(x[start]), float(x[end]), end - start + 1))
            start = None
    return out


def branch_summary(x: np.ndarray, samples: np.ndarray, tol: float, velocity: bool) -> dict:
    """Per-branch numbers; ``samples`` has shape (n_values, record_periods), ``x`` ascending."""
    mean = samples.mean(axis=1)
    distinct = np.array([count_distinct(s, tol) for s in samples])
    steps = np.abs(np.diff(mean))
    typical = np.median(steps) if steps.size else 0.0
    jumps = [
        (float(x[i]), float(x[i + 1]), float(mean[i]), float(mean[i + 1]))
        for i in np.nonzero(steps > max(10 * typical, 0.25 * np.ptp(mean)))[0]
    ]
    out = {
        "jumps": jumps,
        "period_k": [
            (float(x[i]), int(distinct[i])) for i in np.nonzero((distinct > 1) & (distinct < CHAOS))[0]
        ],
        "chaotic_bands": _runs(distinct >= CHAOS, x),
        "max_distinct": int(distinct.max()),
    }
    if velocity:
        stuck = np.all(np.abs(samples) < 1e-9, axis=1)  # below 1e-9 mm/s: rounding of a stuck body
        out["stuck"] = _runs(stuck, x)
        signs = np.sign(np.where(np.abs(mean) < 1e-6, 0.0, mean))  # below 1 nm/s counts as 0
        nz = np.nonzero(signs)[0]
        out["reversals"] = [
            (float(x[a]), float(x[b])) for a, b in zip(nz[:-1], nz[1:], strict=True) if signs[a] != signs[b]
        ]
        out["mean_range"] = (float(mean.min()), float(mean.max()))
    return out


def summarize(directory: Path) -> dict:
    report = {}
    for sid, study in STUDIES.items():
        path = directory / f"{sid}.csv"
        if not path.is_file() or study.sweep is None:
            continue
        data = read_csv(path)
        meta = json.loads((directory / f"{sid}.json").read_text())
        panel = study.plot.panels[0]
        column, unit = panel.column, panel.label.rsplit("[", 1)[-1].rstrip("]")
        values = data[column] * panel.scale  # in the plotted unit
        param = study.sweep.param
        tol = 1e-3 * float(np.max(np.abs(values)))
        grid_names = [g for g, _ in study.sweep.grid]
        combos = sorted({tuple(row) for row in zip(*(data[g] for g in grid_names), strict=True)}) or [()]
        rec = int(data["period"].max()) + 1
        entry = {
            "column": f"{column} [{unit}]",
            "compute_seconds": meta["compute_seconds"],
            "settings": meta["settings"],
            "scale": meta["scale"],
        }
        for combo in combos:
            means = {}
            for direction in ("up", "down"):
                mask = data["direction"] == direction
                for g, v in zip(grid_names, combo, strict=True):
                    mask &= data[g] == v
                x = data[param][mask].reshape(-1, rec)[:, 0]
                samples = values[mask].reshape(-1, rec)
                order = np.argsort(x)
                label = " ".join([direction, *(f"{g}={v:g}" for g, v in zip(grid_names, combo, strict=True))])
                entry[label] = branch_summary(x[order], samples[order], tol, column.startswith("v_robot"))
                means[direction] = (x[order], samples[order].mean(axis=1))
            (xu, mu), (xd, md) = means["up"], means["down"]
            if np.array_equal(xu, xd):
                # hysteresis: where the two branches differ by more than 5 % of the largest mean
                apart = np.abs(mu - md) > 0.05 * max(np.max(np.abs(mu)), np.max(np.abs(md)))
                grid_label = " ".join(f"{g}={v:g}" for g, v in zip(grid_names, combo, strict=True))
                entry[f"hysteresis {grid_label}".strip()] = _runs(apart, xu)
        report[sid] = entry
    return report


def _fmt_runs(runs) -> str:
    return ", ".join(f"{a:g}-{b:g} ({n} values)" if n > 1 else f"{a:g}" for a, b, n in runs) or "none"


def format_report(report: dict) -> str:
    lines = []
    for sid, entry in report.items():
        s = entry["settings"]
        lines.append(
            f"== {sid} ({entry['column']}; scale {entry['scale']}, {s['steps_per_period']} steps/period, "
            f"{s['transient_periods']}+{s['record_periods']} periods, {s['solver']}; "
            f"{entry['compute_seconds']:.0f} s compute)"
        )
        for label, b in entry.items():
            if label.startswith("hysteresis"):
                lines.append(f"  {label}: up and down differ at {_fmt_runs(b)}")
                continue
            if not isinstance(b, dict) or "jumps" not in b:
                continue
            lines.append(f"  {label}: max distinct {b['max_distinct']}")
            for x0, x1, m0, m1 in b["jumps"]:
                lines.append(f"    jump between {x0:g} and {x1:g}: mean {m0:.4g} -> {m1:.4g}")
            ks: dict[int, list[float]] = {}
            for x, k in b["period_k"]:
                ks.setdefault(k, []).append(x)
            for k, xs in sorted(ks.items()):
                lines.append(f"    {k} distinct at: {', '.join(f'{x:g}' for x in xs)}")
            lines.append(f"    chaotic bands (>= {CHAOS} distinct): {_fmt_runs(b['chaotic_bands'])}")
            if "stuck" in b:
                lines.append(f"    stuck (|v| < 1e-9 mm/s in every period): {_fmt_runs(b['stuck'])}")
                rev = ", ".join(f"{a:g}..{c:g}" for a, c in b["reversals"]) or "none"
                lines.append(f"    sign changes of the mean velocity: {rev}")
                lo, hi = b["mean_range"]
                lines.append(f"    mean over the recorded periods from {lo:.3g} to {hi:.3g}")
    return "\n".join(lines)


if __name__ == "__main__":
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    directory = Path(args[0] if args else Path(__file__).parent)
    report = summarize(directory)
    if "--json" in sys.argv:
        print(json.dumps(report, indent=1))
    else:
        print(format_report(report))
