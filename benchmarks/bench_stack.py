"""Cost per time step of a resting stack of boxes: redundant frictional contacts.

    python benchmarks/bench_stack.py [--n 1,2,3,4] [--solvers lemke,auto,pgs] [--repeats 3]
                                     [--python] [--markdown]

The scene, written as a user would: ``n`` rigid boxes (half width 0.1 m, half
height 0.05 m, 1 kg) stacked on the floor, each with its two bottom corners as
unilateral contacts with friction ``mu = 0.5`` (on the floor for the lowest box,
on the top face of the box below for the others), under gravity, released at
rest in contact, ``dt = 1e-4`` s. Every step has all ``2 n`` contacts closed and
sticking: each box has three coordinates and four contact rows, so the Delassus
matrix is singular and the contact problem's support block is too. The
solvers' refinement then takes the least-squares solve of the singular block
(``nsdyn.solvers.kernels.lstsq_min_norm``) every step.

Each number is the difference between a run of ``--steps`` steps and one of a
tenth of them, divided by the difference of their step counts (start-up,
compilation and the kernel's call cancel), CPU time, the minimum over
``--repeats``. ``--python`` adds the reference path (``backend="python"``).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

import nsdyn  # noqa: E402
from nsdyn import compiled  # noqa: E402
from nsdyn.stepping import simulate  # noqa: E402

DT = 1e-4  # [s]


def stack(n: int, b: float = 0.1, h: float = 0.05, m: float = 1.0, mu: float = 0.5, g: float = 9.81):
    """``n`` boxes of half width ``b`` and half height ``h`` [m], mass ``m`` [kg], resting on each
    other and on the floor (friction ``mu``, gravity ``g`` [m/s^2])."""
    sb = nsdyn.SceneBuilder(f"stack_{n}")
    boxes = []
    for k in range(n):
        box = sb.rigid_body(
            f"box{k}", mass=m, inertia=m * (b**2 + h**2) / 3.0, x=f"x{k}", y=f"y{k}", angle=f"th{k}"
        )
        for side, dx in (("l", -b), ("r", b)):
            below = sb.fixed_point(dx, 0.0) if k == 0 else boxes[-1].point(dx, h)
            gap = sb.gap(f"c{k}{side}", below, box.point(dx, -h), normal=(0.0, 1.0))
            sb.unilateral(f"c{k}{side}", gap, friction=mu)
        boxes.append(box)
        sb.constant_force(f"gravity{k}", {f"y{k}": -m * g})
        sb.initial(q={f"y{k}": h * (2 * k + 1)})
    return sb.build()


def per_step(run, steps: int, repeats: int) -> float:
    """CPU seconds per step: (t(steps) - t(steps / 10)) / (0.9 steps), the minimum over ``repeats``."""
    short = max(steps // 10, 1)
    run(short)  # compile or load
    best = float("inf")
    for _ in range(repeats):
        t0 = time.process_time()
        run(short)
        t1 = time.process_time()
        run(steps)
        t2 = time.process_time()
        best = min(best, ((t2 - t1) - (t1 - t0)) / (steps - short))
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", default="1,2,3,4", help="numbers of boxes, comma-separated")
    parser.add_argument("--solvers", default="lemke,auto,pgs")
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--python", action="store_true", help="time the reference path too")
    parser.add_argument("--markdown", action="store_true")
    args = parser.parse_args(argv)
    ns = [int(v) for v in args.n.split(",")]
    solvers = args.solvers.split(",")
    if min(ns) < 1 or args.steps < 10 or args.repeats < 1:
        parser.error(f"need n >= 1, --steps >= 10, --repeats >= 1; got {ns}, {args.steps}, {args.repeats}")
    paths = ["compiled"] + (["python"] if args.python else [])
    rows = []
    for n in ns:
        scene = stack(n)
        for solver in solvers:
            row = [str(n), str(2 * n), solver]
            for path in paths:
                if path == "compiled":

                    def run(steps, scene=scene, solver=solver):
                        compiled.simulate(scene, dt=DT, steps=steps, solver=solver)

                else:

                    def run(steps, scene=scene, solver=solver):
                        simulate(scene, dt=DT, steps=steps, solver=solver)

                steps = args.steps if path == "compiled" else max(args.steps // 10, 10)
                row.append(f"{per_step(run, steps, args.repeats) * 1e6:.1f}")
            rows.append(row)
            if not args.markdown:
                print("  ".join(row), flush=True)
    if args.markdown:
        head = ["boxes", "contacts", "solver"] + [f"{p} [us/step]" for p in paths]
        print("| " + " | ".join(head) + " |")
        print("|" + "|".join(["---:"] * 2 + ["---"] + ["---:"] * len(paths)) + "|")
        for row in rows:
            print("| " + " | ".join(row) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
