"""Cold compile time of nsdyn's shared compiled functions (a plain script, not a test).

    python benchmarks/bench_shared_compile.py [--callbacks refine,contact_step,solve_step]
                                              [--repeats 1] [--markdown]

The kernels call three C callbacks (:func:`nsdyn.compiled.runtime.callback`):
``refine`` (the polish of the unrolled enumeration: the shared refinement and
its least-squares solve), ``contact_step`` (the run-time active set: the
contact step and every solver with a compiled form) and ``solve_step`` (the
turning contacts' step). numba compiles each, with every compiled function it
calls, the first time nsdyn runs on a machine, and caches the machine code on
disk. For each callback a fresh Python process with an **empty numba cache**
(its own ``NUMBA_CACHE_DIR``) makes it and reports the process's CPU time for
that (``compile CPU`` [s]), and how many machine codes numba made for nsdyn's
compiled functions (``specializations``: one per function and argument types;
more than the number of functions means a function was compiled twice).

Run it in two trees (each with its own venv) one after the other to compare them;
the machine is shared, so compare runs made at the same load (printed).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, sys, time
from numba.core.registry import CPUDispatcher
from nsdyn.compiled import runtime
t = time.process_time()
runtime.callback(sys.argv[1])
cpu = time.process_time() - t
functions = specializations = 0
for name, mod in list(sys.modules.items()):
    if not name.startswith("nsdyn"):
        continue
    for v in vars(mod).values():
        if isinstance(v, CPUDispatcher) and v.py_func.__module__ == name and v.signatures:
            functions += 1
            specializations += len(v.signatures)
print(json.dumps(dict(callback=sys.argv[1], cpu=cpu, functions=functions, specializations=specializations)))
"""


def run_one(callback: str) -> dict:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        out = subprocess.run([sys.executable, "-c", CHILD, callback], env=env, capture_output=True, text=True)
    if out.returncode != 0:
        raise SystemExit(f"compiling callback {callback!r} failed:\n{out.stderr}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--callbacks", default="refine,contact_step,solve_step")
    ap.add_argument("--repeats", type=int, default=1)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args(argv)
    names = [c for c in args.callbacks.split(",") if c]
    known = ("refine", "contact_step", "solve_step")
    bad = [c for c in names if c not in known]
    if bad or args.repeats < 1:
        ap.error(
            f"--callbacks takes {', '.join(known)} and --repeats >= 1, got {args.callbacks!r}, {args.repeats}"
        )
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    if args.markdown:
        print("| callback | compile CPU [s] | functions | specializations |")
        print("|---|---:|---:|---:|")
    for name in names:
        rows = [run_one(name) for _ in range(args.repeats)]
        cpu = ", ".join(f"{r['cpu']:.1f}" for r in rows)
        r = rows[0]
        if args.markdown:
            print(f"| `{name}` | {cpu} | {r['functions']} | {r['specializations']} |")
        else:
            counts = f"{r['functions']} functions, {r['specializations']} specializations"
            print(f"{name:14s} compile CPU {cpu} s, {counts}")
    print(f"load average after: {os.getloadavg()[0]:.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
