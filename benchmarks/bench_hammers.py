"""Cost per time step of the WRMMA with n hammers, for every registered solver, on each path.

    python benchmarks/bench_hammers.py [--hammers 1,2,4,8,16,32,64] [--steps 200]
                                       [--compiled-steps 20000] [--seconds 2] [--compiled-max 2]
                                       [--doc docs/performance.md]

The scene: ``models/wrmma.py`` with ``n_hammers = n``, the hammers on alternate sides of the
body (+1, -1, +1, ...), driven in an n-phase sequence (``phase_step = 2 pi / n``), at
f~ = 1, B = 5 mT, beta = 10, unclamped. Each run starts with every hammer 0.5 um from
its end of the body, moving towards it at 0.6 m/s, so that every contact closes within the
first steps and the hammers then bounce and swing; ``dt = T / 1000`` (the paper's step).
For each solver of ``nsdyn.solvers.available()``:

- Python path (:func:`nsdyn.stepping.simulate`): ``--steps`` steps, fewer if they take
  longer than ``--seconds`` (then in chunks of 20, at least 20);
- compiled path (:func:`nsdyn.compiled.simulate`) where the kernels run the scene and the
  solver and ``n <= --compiled-max``: the first call (which generates and compiles the
  kernel unless it is cached) is timed apart, then ``--compiled-steps`` steps in one call
  (a call's own cost, about 2 ms, would dominate a few hundred steps of 100 ns).

A solver that refuses the problem (``enum`` above its ``max_size``) or fails a step is
recorded with the reason. Per (n, solver, path): ns per step, the largest number of
active contacts in a step (the floor, always, plus the closed hammer contacts) and
the winner per n. With ``--doc`` the table replaces the one between the ``hammers``
markers of that page. Timings are wall times on a shared machine: compare ratios
measured side by side, not single numbers.
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from nsdyn.solvers import available  # noqa: E402

from nsdyn import compiled  # noqa: E402
from nsdyn.errors import NsdynError  # noqa: E402
from nsdyn.modelfile import load_model  # noqa: E402
from nsdyn.stepping import simulate  # noqa: E402

START, END = "<!-- hammers:start -->", "<!-- hammers:end -->"
CHUNK = 20


def scene_for(n: int):
    """The benchmark scene with ``n`` hammers and its initial velocities."""
    sides = [1 if i % 2 == 0 else -1 for i in range(n)]
    scene = load_model("wrmma").build(
        n_hammers=n, side=sides, phase_step=2 * math.pi / n, Fc=0.0, f_ratio=1.0
    )
    q0, u0 = scene.q0.copy(), np.zeros(scene.n)
    for i, s in enumerate(sides):
        j = scene.index(f"x{i + 2}")
        q0[j] = s * (scene.parameters["L"] + 0.5e-6)
        u0[j] = -0.6 * s
    return scene.with_initial_state(q0, u0), u0


def timed(run, steps: int, seconds: float, chunk: int) -> tuple[float, int, int]:
    """(seconds per step, steps taken, most active contacts) of ``run(k, q, u, t)``, in chunks
    of ``chunk`` steps until ``steps`` or ``seconds`` are reached."""
    taken, elapsed, most = 0, 0.0, 0
    q = u = None
    t = 0.0
    while taken < steps and (taken == 0 or elapsed < seconds):
        k = min(chunk, steps - taken)
        start = time.perf_counter()
        traj = run(k, q, u, t)
        elapsed += time.perf_counter() - start
        taken += k
        q, u, t = traj.q[-1], traj.u[-1], float(traj.t[-1])
        most = max(most, int(traj.active.sum(axis=1).max()))
    return elapsed / taken, taken, most


def measure(n: int, solver: str, path: str, steps: int, seconds: float) -> dict:
    """One cell of the table: ``steps`` steps of the ``n``-hammer scene with ``solver`` on ``path``."""
    scene, _ = scene_for(n)
    dt = scene.period / 1000
    row = dict(n=n, contacts=len(scene.contacts), solver=solver, path=path)
    step = simulate if path == "python" else compiled.simulate

    def run(k, q, u, t):
        return step(scene, dt=dt, steps=k, solver=solver, t0=t, q0=q, u0=u, record_impulses=True)

    try:
        # the first call: imports, a solver's jitted kernel, or the scene's compiled kernel
        start = time.perf_counter()
        run(1, None, None, 0.0)
        if path == "compiled":
            row["first_call"] = time.perf_counter() - start
        per_step, taken, most = timed(run, steps, seconds, CHUNK if path == "python" else steps)
    except NsdynError as exc:
        # a failed step names the time and every active contact; the solver's reason is what counts
        message = str(exc).splitlines()[0]
        at = message.find(": solver ")
        row["note"] = ("step failed: " + message[at + 2 :]) if at >= 0 else message[:200]
        return row
    row.update(ns=per_step * 1e9, steps=taken, active=most)
    return row


def table(rows: list[dict]) -> str:
    lines = [
        "| n | contacts | solver | path | ns/step | steps timed | most active | first call [s] | note |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        ns = f"{r['ns']:,.0f}" if "ns" in r else "-"
        first = f"{r['first_call']:.1f}" if "first_call" in r else ""
        lines.append(
            f"| {r['n']} | {r['contacts']} | `{r['solver']}` | {r['path']} | {ns} | {r.get('steps', '')} "
            f"| {r.get('active', '')} | {first} | {r.get('note', '')} |"
        )
    lines += ["", "| n | fastest (path) | ns/step | next | ns/step |", "|---|---|---|---|---|"]
    for n in dict.fromkeys(r["n"] for r in rows):
        ok = sorted((r for r in rows if r["n"] == n and "ns" in r), key=lambda r: r["ns"])
        if not ok:
            continue
        best = ok[0]
        nxt = ok[1] if len(ok) > 1 else None
        lines.append(
            f"| {n} | `{best['solver']}` ({best['path']}) | {best['ns']:,.0f} | "
            + (f"`{nxt['solver']}` ({nxt['path']}) | {nxt['ns']:,.0f} |" if nxt else "- | - |")
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--hammers", default="1,2,4,8,16,32,64", help="comma-separated numbers of hammers")
    p.add_argument("--steps", type=int, default=200, help="steps timed per Python cell (at most)")
    p.add_argument("--compiled-steps", type=int, default=20000, help="steps timed per compiled cell")
    p.add_argument("--seconds", type=float, default=2.0, help="time budget per cell [s]")
    p.add_argument("--compiled-max", type=int, default=2, help="largest n run on the compiled path")
    p.add_argument("--solvers", default=None, help="comma-separated solvers (default: every registered)")
    p.add_argument("--doc", default=None, help="write the table between the hammers markers of this page")
    args = p.parse_args(argv)
    hammers = [int(v) for v in args.hammers.split(",")]
    solvers = args.solvers.split(",") if args.solvers else available()
    rows = []
    for n in hammers:
        scene, _ = scene_for(n)
        for solver in solvers:
            rows.append(measure(n, solver, "python", args.steps, args.seconds))
            print(rows[-1], flush=True)
            if n <= args.compiled_max and not compiled.explain(scene, solver):
                rows.append(measure(n, solver, "compiled", args.compiled_steps, math.inf))
                print(rows[-1], flush=True)
    text = table(rows)
    print(text)
    print(f"({platform.processor() or platform.machine()}, Python {platform.python_version()})")
    if args.doc:
        doc = Path(args.doc)
        page = doc.read_text()
        if START not in page or END not in page:
            print(f"{doc}: no {START} ... {END} markers", file=sys.stderr)
            return 2
        head, rest = page.split(START, 1)
        _, tail = rest.split(END, 1)
        doc.write_text(f"{head}{START}\n{text}\n{END}{tail}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
