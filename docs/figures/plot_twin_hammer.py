"""Plot the twin-hammer actuator of docs/tutorial-actuator.md from the CSVs of its two commands.

    python docs/figures/plot_twin_hammer.py twin.csv twin_sweep.csv docs/figures/twin_hammer.png

Top: the trajectory of ``nsdyn simulate`` (both gaps [um] against t / T). Bottom: the robot
velocity of every recorded period of ``nsdyn sweep`` [mm/s] against f~, up and down sweeps.
"""

from __future__ import annotations

import sys

import numpy as np
from matplotlib.figure import Figure

from nsdyn.modelfile import load_model
from nsdyn.sweep import read_csv


def main(trajectory: str, table: str, out: str) -> None:
    scene = load_model("twin_hammer").build(f_ratio=1.2)  # the simulated set-up
    traj, sweep = read_csv(trajectory), read_csv(table)
    fig = Figure(figsize=(7.0, 6.0), layout="constrained")
    top, bottom = fig.subplots(2, 1)
    t = traj["t"] / scene.period
    for name in ("right", "left"):
        gap = scene.gaps[name]
        q = np.column_stack([traj[c] for c in scene.coordinates])
        top.plot(t, (q @ gap.w0 + gap.b0) * 1e6, lw=0.8, label=f"{name} gap")
    top.set_xlabel("$t / T$")
    top.set_ylabel("gap [um]")
    top.set_title("nsdyn simulate: f~ = 1.2, from rest", fontsize=9)
    top.legend(fontsize=7)
    for direction, marker, colour in (("up", "^", "tab:blue"), ("down", "v", "tab:red")):
        rows = sweep["direction"] == direction
        bottom.plot(sweep["f_ratio"][rows], sweep["v_robot"][rows] * 1e3, linestyle="none", marker=marker,
                    markersize=2.2, color=colour, label=f"sweep {direction}")  # fmt: skip
    bottom.set_xlabel(r"$\tilde f = f / f_n$ (right hammer)")
    bottom.set_ylabel("robot velocity [mm/s]")
    bottom.set_title("nsdyn sweep: 20 recorded periods per value", fontsize=9)
    bottom.legend(fontsize=7)
    for ax in (top, bottom):
        ax.grid(True, lw=0.3, alpha=0.5)
    fig.savefig(out, dpi=150)


if __name__ == "__main__":
    main(*sys.argv[1:4])
