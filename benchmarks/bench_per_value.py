"""The Python work per value of a sweep: the model's build, ``prepare`` (the kernel's source and
parameters, the kernel looked up), a run's set-up, and the text of its rows in the CSV.

From the third value of a structure on, ``prepare`` takes the source and the parameters' recipes
of a template (:mod:`nsdyn.compiled.replay`) instead of generating them: the warm-up value and
the first round's first value are generated in full, every other value is replayed.

The scene is the untethered, unclamped WRMMA (``Fc = 0``, ``beta = 10``,
``B = 5 mT``) at ``--values`` values of ``f~``. Each round builds every value's
scene, prepares each, and runs each for 10 steps (so the run is almost all
set-up): alone (``ready.run`` value by value), and in turn as a sweep runs them
(:func:`nsdyn.periodic.run_in_turn`, one call of the kernel for the values);
then the sweep's table of those values (20 recorded periods each, as ``nsdyn sweep``
records them at the paper's numerics: 8 columns, 5 of them observables) is written with
:meth:`nsdyn.sweep.SweepResult.to_csv`. The minimum over ``--rounds`` rounds is reported, in
microseconds per value.

Usage::

    python benchmarks/bench_per_value.py [--values 200] [--rounds 5]

On a shared machine pin it to one core (``taskset -c 1 python ...``).
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np

from nsdyn.modelfile import load_model
from nsdyn.periodic import prepare, run_in_turn
from nsdyn.sweep import SweepResult

SCENE = {"Fc": 0.0, "beta": 10.0, "B": 5e-3}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--values", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=5)
    args = ap.parse_args(argv)
    if args.values < 1 or args.rounds < 1:
        ap.error(f"need --values >= 1 and --rounds >= 1, got {args.values}, {args.rounds}")
    model = load_model("wrmma")
    first = prepare(model.build(f_ratio=1.0, **SCENE), "enum", "compiled")
    first.run(steps_per_period=10, transient_periods=0, record_periods=1)  # compile or load
    values = np.linspace(0.8, 1.3, args.values)
    best = [np.inf] * 5
    table = _table(first, values)
    path = os.path.join(tempfile.mkdtemp(), "sweep.csv")
    for _ in range(args.rounds):
        t = time.perf_counter()
        scenes = [model.build(f_ratio=float(f), **SCENE) for f in values]
        t_build = time.perf_counter() - t
        t = time.perf_counter()
        ready = [prepare(s, "enum", "compiled") for s in scenes]
        t_prepare = time.perf_counter() - t
        t = time.perf_counter()
        for r in ready:
            r.run(steps_per_period=10, transient_periods=0, record_periods=1)
        t_run = time.perf_counter() - t
        t = time.perf_counter()
        for _ in run_in_turn(ready, steps_per_period=10, transient_periods=0, record_periods=1):
            pass
        t_turn = time.perf_counter() - t
        t = time.perf_counter()
        table.to_csv(path)
        t_csv = time.perf_counter() - t
        times = (t_build, t_prepare, t_run, t_turn, t_csv)
        best = [min(b, x / len(values) * 1e6) for b, x in zip(best, times, strict=True)]
    os.remove(path)
    b, p, r, rt, c = best
    print(
        f"build {b:.0f} us, prepare {p:.0f} us, run of 10 steps {r:.0f} us alone, {rt:.0f} us in turn, "
        f"CSV rows {c:.0f} us (per value)"
    )
    return 0


def _table(ready, values, record: int = 20) -> SweepResult:
    """A sweep's table of ``values``, ``record`` rows each, with the observables of ``ready``'s scene
    (their values made up: random doubles of the observables' magnitudes, as many digits as runs give)."""
    names = [o.name for o in ready.scene.observables]
    rows = len(values) * record
    rng = np.random.default_rng(0)
    columns = {
        "direction": np.array(["up"] * rows),
        "f_ratio": np.repeat(values, record),
        "period": np.tile(np.arange(record), len(values)),
    }
    for name in names:
        columns[name] = rng.random(rows) * 1e-5
    return SweepResult(
        param="f_ratio", grid_names=(), names=tuple(names), units={n: "" for n in names}, columns=columns,
        branches=(),
    )


if __name__ == "__main__":
    raise SystemExit(main())
