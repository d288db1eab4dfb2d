"""Static friction in the kernels: cold compile time and cost per step (a plain script, not a test).

    python benchmarks/bench_static_friction.py [--markdown]

Scenes: the stick-slip oscillator (``models/stick_slip_oscillator.py``) with
``mu_s = 0.4 > mu_k = 0.3`` (the unrolled enumeration, a block per
coefficient of the frictional row, chosen by the stick state), the same
forced onto the run-time active set (``codegen.MAX_ENUMERATED = 0``), and the
same scene with one coefficient, ``mu_s = mu_k = 0.3`` (no static friction:
one block); the incline with ``mu_s``; the box of
``tests/test_compiled_static_friction.py`` pushed on its two turning corners.
For each, a fresh Python process with an **empty kernel cache** (its own
``NSDYN_CACHE_DIR``; numba's cache of nsdyn's shared functions warm, as after
nsdyn's first use) times the kernel's generation and compilation (the first
``compiled.simulate`` call: ``compile`` wall time and the process's CPU time
for it), then the kernel's ns per step (CPU time, the difference of a
200 000-step and a 20 000-step run over their difference of steps, the least
of three) and the Python path's us per step (2 000 steps). The machine is
shared: compare the rows of one run, made side by side.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))

CHILD = r"""
import json, sys, time
sys.path.insert(0, sys.argv[2])
sys.path.insert(0, sys.argv[3])
import nsdyn
import nsdyn.compiled as compiled
from bench_static_friction import scene_for
from nsdyn.compiled import codegen
if sys.argv[1].endswith("(run-time)"):
    codegen.MAX_ENUMERATED = 0  # no set unrolled: the run-time active set
scene, dt = scene_for(sys.argv[1].removesuffix(" (run-time)"))
t0, c0 = time.perf_counter(), time.process_time()
compiled.simulate(scene, dt=dt, steps=1)
compile_wall, compile_cpu = time.perf_counter() - t0, time.process_time() - c0
kernel = compiled.build(scene, kind="trajectory")
best = float("inf")
for _ in range(3):
    c0 = time.process_time(); compiled.simulate(scene, dt=dt, steps=20_000); short = time.process_time() - c0
    c0 = time.process_time(); compiled.simulate(scene, dt=dt, steps=200_000); long = time.process_time() - c0
    best = min(best, (long - short) / 180_000 * 1e9)
nsdyn.simulate(scene, dt=dt, steps=10)  # the Python path's shared functions, loaded
c0 = time.process_time()
nsdyn.simulate(scene, dt=dt, steps=2000)
py = (time.process_time() - c0) / 2000 * 1e6
src = kernel.source
how = "run-time active set" if "active_contacts" in src else "turning" if "step_views" in src else "unrolled"
print(json.dumps(dict(scene=sys.argv[1], how=how, lines=src.count(chr(10)), compile=compile_wall,
                      compile_cpu=compile_cpu, ns_step=best, python_us_step=py)))
"""

SCENES = (
    "stick_slip mu_s=0.4",
    "stick_slip mu_s=0.4 (run-time)",
    "stick_slip mu_s=mu_k",
    "incline mu_s=0.5",
    "pushed box",
)


def scene_for(name: str):
    """``(scene, dt)`` of a benchmark scene by name (see the module docstring)."""
    sys.path.insert(0, os.path.join(HERE, "..", "tests"))
    from nsdyn.models import incline, stick_slip_oscillator

    if name == "stick_slip mu_s=0.4":
        return stick_slip_oscillator.build(mu_s=0.4, mu_k=0.3), 2e-3
    if name == "stick_slip mu_s=mu_k":
        return stick_slip_oscillator.build(mu_s=0.3, mu_k=0.3), 2e-3
    if name == "incline mu_s=0.5":
        return incline.build(theta=0.45, mu=0.3, mu_s=0.5), 2e-3
    from test_compiled_static_friction import pushed_box

    return pushed_box(), 1e-3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args()
    print(f"load average before: {os.getloadavg()}", file=sys.stderr)
    rows = []
    for name in SCENES:
        with tempfile.TemporaryDirectory() as cache:
            env = dict(os.environ, NSDYN_CACHE_DIR=cache)
            out = subprocess.run(
                [sys.executable, "-c", CHILD, name, HERE, os.path.join(HERE, "..")],
                env=env, capture_output=True, text=True, check=True,
            )  # fmt: skip
            rows.append(json.loads(out.stdout.strip().splitlines()[-1]))
    print(f"load average after: {os.getloadavg()}", file=sys.stderr)
    if args.markdown:
        print("| scene | contact step | lines | compile [s] | compile CPU [s] | ns/step | Python us/step |")
        print("|---|---|---|---|---|---|---|")
        for r in rows:
            print(
                f"| {r['scene']} | {r['how']} | {r['lines']} | {r['compile']:.1f} | {r['compile_cpu']:.1f} | "
                f"{r['ns_step']:.0f} | {r['python_us_step']:.0f} |"
            )
    else:
        for r in rows:
            print(json.dumps(r))


if __name__ == "__main__":
    main()
