"""Cost per time step of the rocking block on the compiled kernel and on the reference path.

    python benchmarks/bench_rocking.py [--solver enum] [--repeats 5] [--clock cpu|wall]

The scene: ``models/rocking_block.py`` with restitution ``e = 0.5`` and the default
friction (the corners stick), released at ``theta0 = 0.15`` rad, ``dt = 1e-4`` s. Two
phases, each from its own start:

- rocking: the first 0.3 s from the release (3000 steps): on one corner, then the impacts
  on the other (one or two contacts active in almost every step);
- at rest: from the state at t = 5 s, the block standing on both corners (both contacts
  active and sticking in every step, a degenerate contact problem).

The Delassus block of the active set is formed at the step's midpoint configuration and
solved by ``nsdyn.contact_step.solve_step`` on both paths. Each number is the difference
between a run of the phase's steps and one of a tenth of them, divided by the difference
of their step counts (start-up and the kernel's call cancel), the minimum over
``--repeats``. The two paths are measured one after the other in one process: compare
the ratio, not single numbers, on a shared machine.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from nsdyn.models import rocking_block  # noqa: E402

from nsdyn import compiled  # noqa: E402
from nsdyn.stepping import simulate  # noqa: E402

DT = 1e-4


def per_step(run, steps: int, repeats: int, clock) -> float:
    """Seconds per step: (t(steps) - t(steps / 10)) / (0.9 steps), the minimum over ``repeats``."""
    short = max(steps // 10, 1)
    best = float("inf")
    for _ in range(repeats):
        t0 = clock()
        run(short)
        t1 = clock()
        run(steps)
        t2 = clock()
        best = min(best, ((t2 - t1) - (t1 - t0)) / (steps - short))
    return best


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--solver", default="enum")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--clock", choices=("cpu", "wall"), default="cpu")
    args = parser.parse_args(argv)
    clock = time.process_time if args.clock == "cpu" else time.perf_counter
    scene = rocking_block.build(theta0=0.15, e=0.5)
    if not compiled.supports(scene, args.solver):
        print("not compiled:", "; ".join(compiled.explain(scene, args.solver)))
        return 1
    rest = compiled.simulate(scene, dt=DT, t_end=5.0, solver=args.solver)  # compiles or loads the kernel
    starts = {"rocking": (scene.q0, scene.u0), "at rest": (rest.q[-1], rest.u[-1])}
    print(f"rocking block (e = 0.5, mu = 1), solver {args.solver!r}, dt = {DT:g} s, {args.clock} time")
    print(f"{'phase':10s} {'compiled':>14s} {'reference':>14s} {'ratio':>7s}")
    for phase, (q0, u0) in starts.items():
        def fast(k, q0=q0, u0=u0):
            compiled.simulate(scene, dt=DT, steps=k, solver=args.solver, q0=q0, u0=u0)

        def ref(k, q0=q0, u0=u0):
            simulate(scene, dt=DT, steps=k, solver=args.solver, q0=q0, u0=u0)

        a = per_step(fast, 3000, args.repeats, clock)
        b = per_step(ref, 3000, max(1, args.repeats // 2), clock)
        print(f"{phase:10s} {a * 1e9:8.0f} ns/step {b * 1e9:8.0f} ns/step {b / a:7.0f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
