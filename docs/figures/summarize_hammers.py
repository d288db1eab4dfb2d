"""Read the tables of the studies beyond the paper and print the numbers quoted in docs/wrmma.md.

    python docs/figures/summarize_hammers.py [DIR]       (default DIR: docs/figures)

``hammers`` (robot velocity against f~ for 1, 2 and 4 hammers): per number of hammers and
direction, the largest and smallest mean velocity over the recorded periods (mm/s) and where,
the f~ range over which the mean exceeds 1 mm/s in magnitude, and the impacts per period there.
``hammers_phase`` (two opposite hammers against the phase of hammer 2's drive): per f~ and
direction, the extreme mean velocities and their phases, and how far the table is from the
mirror symmetry v(2 pi - psi) = -v(psi) of the device.
A study whose CSV is missing is skipped.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from nsdyn.sweep import read_csv

MM = 1e3


def _means(rows: dict[str, np.ndarray], x_name: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Values of ``x_name`` (ascending), the mean velocity over the recorded periods [mm/s],
    and the mean impacts per period at each."""
    x = np.unique(rows[x_name])
    v = np.array([rows["v_robot"][rows[x_name] == xi].mean() for xi in x]) * MM
    imp = np.array([rows["impacts"][rows[x_name] == xi].mean() for xi in x])
    return x, v, imp


def _select(data: dict[str, np.ndarray], **equal) -> dict[str, np.ndarray]:
    mask = np.ones(len(data["period"]), dtype=bool)
    for k, value in equal.items():
        col = data[k]
        mask &= col == value if col.dtype.kind == "U" else np.isclose(col, float(value))
    return {k: v[mask] for k, v in data.items()}


def hammers(data: dict[str, np.ndarray]) -> None:
    print("hammers: mean robot velocity [mm/s] over the 20 recorded periods, against f~")
    for n in np.unique(data["n_hammers"]):
        for d in ("up", "down"):
            x, v, imp = _means(_select(data, n_hammers=n, direction=d), "f_ratio")
            i, j = int(np.argmax(v)), int(np.argmin(v))
            fast = np.abs(v) > 1.0
            band = f"{x[fast].min():.2f}-{x[fast].max():.2f} ({fast.sum()} values)" if fast.any() else "none"
            print(
                f"  n = {int(n)} {d:4s}: max {v[i]:7.3f} at f~ = {x[i]:.2f} ({imp[i]:.2f} impacts/period), "
                f"min {v[j]:7.3f} at {x[j]:.2f}; |v| > 1 mm/s over {band}; "
                f"mean |v| over the sweep {np.abs(v).mean():.3f}"
            )


def hammers_phase(data: dict[str, np.ndarray]) -> None:
    print("hammers_phase: mean robot velocity [mm/s] against the phase psi of hammer 2's drive")
    for f in np.unique(data["f_ratio"]):
        for d in ("up", "down"):
            x, v, imp = _means(_select(data, f_ratio=f, direction=d), "phase_step")
            i, j = int(np.argmax(v)), int(np.argmin(v))
            # psi and 2 pi - psi are mirror images of one device (up to a time shift)
            mirror = np.abs(v + v[::-1]).max()
            print(
                f"  f~ = {f:g} {d:4s}: max {v[i]:7.3f} at psi = {x[i] / np.pi:.3f} pi "
                f"({imp[i]:.2f} impacts/period), min {v[j]:7.3f} at {x[j] / np.pi:.3f} pi; "
                f"at psi = 0: {v[0]:.2e}, at pi: {v[np.argmin(np.abs(x - np.pi))]:.3f}; "
                f"max |v(psi) + v(2 pi - psi)| = {mirror:.3f}"
            )


def main(argv: list[str]) -> int:
    folder = Path(argv[0]) if argv else Path("docs/figures")
    for study, summary in (("hammers", hammers), ("hammers_phase", hammers_phase)):
        path = folder / f"{study}.csv"
        if path.is_file():
            summary(read_csv(path))
        else:
            print(f"{study}: no {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
