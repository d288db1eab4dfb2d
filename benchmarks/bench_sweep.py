"""``nsdyn sweep`` end to end against the tightest hand-written kernel, per step.

The scene is the untethered, unclamped WRMMA (``Fc = 0``, ``beta = 10``,
``B = 5 mT``) at the paper's numerics (1000 steps per period, 30 transient and
20 recorded periods per value), swept upwards in ``f~``. Three numbers, each
the difference of a long and a short run divided by the difference of their
steps, so that start-up, imports, compilation and file opening cancel, measured
two ways:

- *more values*: the long sweep has more values (``--long`` against
  ``--short``), each of 30 + 20 periods, so the per-value work (the model's
  build, the kernel's parameters, the run's set-up) is in the number, at its
  weight for 50,000 steps a value;
- *longer values*: the same ``--short`` values, the long sweep with
  ``--extra-periods`` (4000) more transient periods per value, so the per-value work
  cancels and the number is the cost of a step inside a sweep.

For each:

- ``nsdyn sweep`` as a user runs it (a subprocess with ``--jobs 1``; the CPU
  time of the child process, everything per value included: the model's
  build, the kernel's parameters, the kernel, the continuation, the CSV);
- the generated kernel alone (``nsdyn.periodic.prepare(...).run`` in a loop,
  the per-value work outside it not timed);
- the tightest hand-written kernel for this scene
  (:func:`handwritten_wrmma.run_tight`: scalars, the square wave read off the
  step index, no ``sin``, the contact problems in closed form), values swept
  in one process like the sweep does.

Usage::

    python benchmarks/bench_sweep.py [--short 11] [--long 1601] [--extra-periods 4000] [--repeats 3]
                                     [--python OTHER_VENV/bin/python ...]

``--python`` times another version's ``nsdyn sweep`` (its own venv) in the same rounds, beside
this one's: a ratio of two versions measured minutes apart is the shared machine's as much as theirs.

A process's start (imports, loading the kernels) varies by some 25 ms from
one run to the next on a shared machine; the long sweep's 1601 values make
that at most 16 us a value (it was 64 us with 401 values, a tenth of the
per-value work measured).

Each round of the repeats runs the three, short and long, in turn; each one's
minimum over the rounds is taken (the machine is shared: the minimum is the
least disturbed run), and the difference made of the minima.
"""

from __future__ import annotations

import argparse
import functools
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))

from handwritten_wrmma import parameters, run_tight  # noqa: E402

SCENE = {"Fc": 0.0, "beta": 10.0, "B": 5e-3}
SPP, TRANSIENT, RECORD = 1000, 30, 20
START, STOP = 0.8, 1.3


def _values(n: int) -> np.ndarray:
    return np.linspace(START, STOP, n)


def _steps(n: int, transient: int = TRANSIENT) -> int:
    return n * (transient + RECORD) * SPP


def cli_sweep_cpu(n: int, transient: int = TRANSIENT, python: str | None = None) -> float:
    """CPU seconds of ``nsdyn sweep`` over ``n`` values of ``f~`` (one worker), in a child process
    of ``python`` (default: this interpreter), run in an empty directory so that it imports the
    nsdyn installed for it, with kernel caches of its own where it is another interpreter."""
    step = (STOP - START) / (n - 1)
    sets = [a for k, v in SCENE.items() for a in ("--set", f"{k}={v!r}")]
    env = dict(os.environ)
    if python is not None:  # (two versions' kernels in one cache directory would evict each other)
        env["NSDYN_CACHE_DIR"] = os.path.join(tempfile.gettempdir(), "nsdyn-bench-" + _slug(python))
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            python or sys.executable,
            "-m",
            "nsdyn.cli",
            "sweep",
            "wrmma",
            "--sweep",
            f"f_ratio={START!r}:{STOP!r}:{step!r}",
            "--direction",
            "up",
            "--jobs",
            "1",
            "--steps-per-period",
            str(SPP),
            "--transient-periods",
            str(transient),
            "--record-periods",
            str(RECORD),
            "--out",
            os.path.join(tmp, "sweep.csv"),
            *sets,
        ]
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, cwd=tmp, env=env)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def _slug(path: str) -> str:
    return "".join(c if c.isalnum() else "_" for c in os.path.abspath(path))[-80:]


def generated_cpu(n: int, transient: int = TRANSIENT) -> float:
    """CPU seconds of the generated kernel's runs over ``n`` values, continued from value to value."""
    from nsdyn.modelfile import load_model
    from nsdyn.periodic import prepare

    model = load_model("wrmma")
    ready = [prepare(model.build(f_ratio=float(f), **SCENE), "enum", "compiled") for f in _values(n)]
    q = u = act = None
    total = 0.0
    for r in ready:
        t = time.process_time()
        res = r.run(
            steps_per_period=SPP, transient_periods=transient, record_periods=RECORD, q0=q, u0=u, active0=act
        )
        total += time.process_time() - t
        q, u, act = res.q, res.u, res.active
    return total


def handwritten_cpu(n: int, transient: int = TRANSIENT) -> float:
    """CPU seconds of :func:`run_tight` over ``n`` values (its parameters made outside the clock)."""
    from nsdyn.modelfile import load_model

    model = load_model("wrmma")
    scenes = [model.build(f_ratio=float(f), **SCENE) for f in _values(n)]
    pars = [parameters(s) for s in scenes]
    q, u = scenes[0].q0.copy(), scenes[0].u0.copy()
    values = np.empty((RECORD, 5))
    total = 0.0
    for s, p in zip(scenes, pars, strict=True):
        t = time.process_time()
        run_tight(q, u, p, transient, RECORD, SPP, s.period, s.period / SPP, values)
        total += time.process_time() - t
    return total


def per_step(measures: dict, short: tuple[int, int], long: tuple[int, int], repeats: int) -> dict[str, float]:
    """``(min cost(long) - min cost(short)) / (steps(long) - steps(short))`` [ns] of each of
    ``measures`` (name: function), the minima over ``repeats`` rounds; ``short`` and ``long``
    are (values, transient periods).

    Each round runs every measure, short and long, in turn, so that the machine's other work
    slows them alike (a ratio of two measures taken minutes apart is the machine's as much as
    theirs); the minimum of each is its least disturbed run (the minimum of the differences
    would take a short run slowed by the machine's other work as a fast long one).
    """
    for measure in measures.values():
        measure(*short)  # compile and warm the caches
    best = {(name, size): np.inf for name in measures for size in ("short", "long")}
    for _ in range(repeats):
        for name, measure in measures.items():
            for size, run in (("short", short), ("long", long)):
                best[name, size] = min(best[name, size], measure(*run))
    steps = _steps(*long) - _steps(*short)
    return {name: (best[name, "long"] - best[name, "short"]) / steps * 1e9 for name in measures}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--short", type=int, default=11, help="values of the short sweep")
    ap.add_argument("--long", type=int, default=1601, help="values of the long sweep (more values)")
    ap.add_argument(
        "--extra-periods", type=int, default=4000, help="transient periods added per value (longer values)"
    )
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument(
        "--python",
        action="append",
        default=[],
        metavar="PATH",
        help="also time `nsdyn sweep` of this interpreter's nsdyn (another version's venv), same rounds",
    )
    args = ap.parse_args(argv)
    if not 2 <= args.short < args.long:
        ap.error(f"need 2 <= --short < --long, got {args.short}, {args.long}")
    if args.extra_periods < 1:
        ap.error(f"need --extra-periods >= 1, got {args.extra_periods}")
    load = os.getloadavg()[0]
    print(
        f"load average {load:.2f}; {SPP} steps per period; more values: {args.short} and {args.long} "
        f"values; longer values: {args.short} values, {args.extra_periods} more periods each"
    )
    ways = {
        "more values": ((args.short, TRANSIENT), (args.long, TRANSIENT)),
        "longer values": ((args.short, TRANSIENT), (args.short, TRANSIENT + args.extra_periods)),
    }
    measures = {"hand": handwritten_cpu, "generated": generated_cpu, "cli": cli_sweep_cpu}
    for python in args.python:
        measures[python] = functools.partial(cli_sweep_cpu, python=python)
    for way, (short, long) in ways.items():
        ns = per_step(measures, short, long, args.repeats)
        hand, gen, cli = ns["hand"], ns["generated"], ns["cli"]
        print(f"{way}:")
        print(f"  hand-written (tightest)     {hand:7.1f} ns/step")
        print(f"  generated kernel alone      {gen:7.1f} ns/step   {gen / hand:5.2f} x hand-written")
        print(f"  nsdyn sweep, end to end     {cli:7.1f} ns/step   {cli / hand:5.2f} x hand-written")
        for python in args.python:
            other = ns[python]
            print(f"    the same, {python}: {other:7.1f} ns/step   {other / hand:5.2f} x hand-written")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
