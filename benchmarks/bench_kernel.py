"""Nanoseconds per step of the compiled kernels on the WRMMA (a plain script, not a test).

    python benchmarks/bench_kernel.py [--repeats 7] [--periods 2000] [--json out.json]

For each WRMMA variant (tethered; untethered unclamped, beta = 10, B = 5 mT;
clamped, phi = pi) the script first runs 30 periods from rest to reach the
steady state, then times ``nsdyn.compiled.run_periodic`` from that state with
a long and a short number of periods (1000 steps per period, 20 recorded
periods in both) and reports the difference divided by the difference in
steps, so start-up, dispatch and compilation cancel. The minimum over
``--repeats`` repetitions is reported (the machine may be shared; the minimum
is the least disturbed run). ``--clock cpu`` (the default) times the process's
CPU time (``time.process_time``), which other processes on a shared machine
disturb far less than the wall clock; ``--clock wall`` times the wall clock.
The same is done for the Python path (shorter
runs) and for the hand-written kernel of the unclamped scene
(``handwritten_wrmma.py``), the reference for the generated code.

Targets: generated <= 1.5x hand-written; tethered <= 0.6x clamped.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

import handwritten_wrmma  # noqa: E402
from wrmma_scene import wrmma  # noqa: E402

import nsdyn.compiled as compiled  # noqa: E402
from nsdyn.periodic import run_periodic  # noqa: E402

VARIANTS = {
    "tethered": dict(tethered=True, B=5e-3, f_ratio=1.0),
    "unclamped": dict(Fc=0.0, beta=10.0, B=5e-3, f_ratio=1.1),
    "clamped": dict(Fc=1e-4, beta=10.0, B=5e-3, phi=np.pi, f_ratio=1.1),
}
SPP = 1000


CLOCK = {"cpu": time.process_time, "wall": time.perf_counter}
clock = time.process_time


def per_step(run, short: int, long: int, repeats: int) -> float:
    """min over repeats of (time(long) - time(short)) / ((long - short) * SPP) [ns]."""
    run(short)  # warm: compile or load
    best = np.inf
    for _ in range(repeats):
        t = clock()
        run(short)
        a = clock() - t
        t = clock()
        run(long)
        b = clock() - t
        best = min(best, (b - a) / ((long - short) * SPP) * 1e9)
    return best


def steady_state(scene):
    r = compiled.run_periodic(scene, steps_per_period=SPP, transient_periods=30, record_periods=0)
    return r.q, r.u, r.active


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="ns per step of the compiled WRMMA kernels")
    p.add_argument("--repeats", type=int, default=7)
    p.add_argument("--periods", type=int, default=2000, help="long run of the compiled kernels [periods]")
    p.add_argument("--python-periods", type=int, default=4, help="long run of the Python path [periods]")
    p.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    p.add_argument("--clock", choices=sorted(CLOCK), default="cpu", help="process CPU time or wall time")
    args = p.parse_args(argv)
    global clock
    clock = CLOCK[args.clock]
    out = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "python": platform.python_version(),
        "repeats": args.repeats,
        "ns_per_step": {},
    }
    out["clock"] = args.clock
    print(f"# {out['machine']}; {args.clock} time, min over {args.repeats} repeats of (long - short) / steps")
    res = out["ns_per_step"]
    for name, params in VARIANTS.items():
        scene = wrmma(**params)
        q0, u0, a0 = steady_state(scene)

        def fast(P, scene=scene, q0=q0, u0=u0, a0=a0):
            compiled.run_periodic(
                scene, steps_per_period=SPP, transient_periods=P, record_periods=20, q0=q0, u0=u0, active0=a0
            )

        def slow(P, scene=scene, q0=q0, u0=u0, a0=a0):
            run_periodic(
                scene,
                steps_per_period=SPP,
                transient_periods=P,
                record_periods=1,
                q0=q0,
                u0=u0,
                active0=a0,
                backend="python",
            )

        t_fast = per_step(fast, 10, 10 + args.periods, args.repeats)
        t_slow = per_step(slow, 0, args.python_periods, max(1, args.repeats // 3))
        res[name] = {"compiled": t_fast, "python": t_slow, "speedup": t_slow / t_fast}
        print(
            f"{name:10s} compiled {t_fast:8.1f} ns/step   python {t_slow / 1e3:8.1f} us/step   "
            f"speed-up {t_slow / t_fast:8.0f}x"
        )
    scene = wrmma(**VARIANTS["unclamped"])
    q0, u0, a0 = steady_state(scene)
    pars = handwritten_wrmma.parameters(scene)

    def hand(P):
        q, u = q0.copy(), u0.copy()
        values = np.empty((20, 5))
        handwritten_wrmma.run(q, u, pars, P, 20, SPP, scene.period, scene.period / SPP, values)

    t_hand = per_step(hand, 10, 10 + args.periods, args.repeats)
    gen = res["unclamped"]["compiled"]
    out["handwritten_unclamped"] = t_hand
    out["generated_over_handwritten"] = gen / t_hand
    out["tethered_over_clamped"] = res["tethered"]["compiled"] / res["clamped"]["compiled"]
    print(
        f"hand-written unclamped kernel {t_hand:.1f} ns/step; generated / hand-written = "
        f"{gen / t_hand:.2f} (target <= 1.5)"
    )
    print(f"tethered / clamped = {out['tethered_over_clamped']:.2f} (target <= 0.6)")
    # compilation of one kernel into an empty kernel cache (numba's cache of the shared
    # runtime functions stays warm) and the per-call overhead of a sweep value
    with tempfile.TemporaryDirectory() as tmp:
        old = os.environ.get("NSDYN_CACHE_DIR")
        os.environ["NSDYN_CACHE_DIR"] = tmp
        try:
            s = wrmma(**VARIANTS["clamped"])
            t = time.perf_counter()
            compiled.run_periodic(s, steps_per_period=SPP, transient_periods=0, record_periods=1)
            out["cold_kernel_compile_s"] = time.perf_counter() - t
        finally:
            if old is None:
                del os.environ["NSDYN_CACHE_DIR"]
            else:
                os.environ["NSDYN_CACHE_DIR"] = old
    t = time.perf_counter()
    n = 50
    for i in range(n):
        s = wrmma(**dict(VARIANTS["clamped"], f_ratio=1.0 + 0.002 * i))
        compiled.run_periodic(s, steps_per_period=SPP, transient_periods=0, record_periods=0)
    out["per_value_overhead_ms"] = (time.perf_counter() - t) / n * 1e3
    print(
        f"compiling the clamped kernel into an empty cache: {out['cold_kernel_compile_s']:.1f} s; "
        f"overhead per sweep value (build scene, generate, dispatch): {out['per_value_overhead_ms']:.2f} ms"
    )
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
