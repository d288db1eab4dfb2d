"""Cost against size: ns per step of the compiled kernels for a chain of n balls and the WRMMA
with n hammers, per compiled solver (a plain script, not a test).

    python benchmarks/bench_size.py [--n 1,2,4,8,16,32,64] [--enum-max 8] [--repeats 3]
                                    [--max-enumerated K] [--json out.json]
                                    [--plot docs/figures/cost_vs_size.png]

Scenes:

- ``chain``: ``models/ball_chain.py`` with ``n`` balls, started as a resting column (every
  ball on the one below, the lowest on the floor, at rest): every step solves the contact
  problem of all ``n`` contacts (the worst case of the chain);
- ``hammers``: ``models/wrmma.py`` with ``n_hammers = n``, the scene of
  ``benchmarks/bench_hammers.py`` (hammers on alternate sides, an n-phase drive, unclamped,
  every hammer starting 0.5 um from the body towards it), ``dt = T / 1000``.

For each solver of the registry with a compiled form (``enum`` only up to ``--enum-max``
contacts: the resting column's answer is the support of every contact, which enumeration
by size reaches last, after all the ``2**n - 1`` smaller ones), ``compiled.simulate`` is
run once (compiling the kernel unless it is cached), then for ``S`` and ``S + D`` steps from
the same state; the cost per step is the difference of the two run times divided by ``D``
(the call's own cost cancels), the minimum over ``--repeats``. ``D`` is chosen so that the
difference takes about 0.3 s. ``--max-enumerated K`` sets ``codegen.MAX_ENUMERATED`` for the
run (``1``: the two-hammer WRMMA and the chain of two balls take the run-time active set
instead of the unrolled enumeration, to compare the two kernels of one scene). CPU time of
the process (``time.process_time``) on a shared machine: compare the numbers side by side,
not with another machine's.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

from bench_hammers import scene_for  # noqa: E402
from nsdyn.solvers import available, get_solver  # noqa: E402

from nsdyn import compiled  # noqa: E402
from nsdyn.errors import NsdynError  # noqa: E402
from nsdyn.modelfile import load_model  # noqa: E402

SHORT = 50


def chain(n: int):
    """The resting column of n balls: ``(scene, dt, q0, u0)``."""
    scene = load_model("ball_chain").build(n=n)
    r = scene.parameters["r"]
    q0 = np.array([r + 2 * r * i for i in range(n)])
    return scene, 1e-4, q0, np.zeros(n)


def hammers(n: int):
    """The WRMMA with n hammers of bench_hammers.py: ``(scene, dt, q0, u0)``."""
    scene, u0 = scene_for(n)
    return scene, scene.period / 1000, scene.q0, u0


SCENES = {"chain": chain, "hammers": hammers}


def per_step(scene, dt, q0, u0, solver, repeats: int) -> float:
    """ns per step: (long - short) / D, the minimum over ``repeats``."""

    def run(steps: int) -> float:
        t = time.process_time()
        compiled.simulate(scene, dt=dt, steps=steps, solver=solver, q0=q0, u0=u0, record_every=steps)
        return time.process_time() - t

    run(SHORT)  # compile (or load) the kernel
    probe = max(run(SHORT + 200) - run(SHORT), 1e-6) / 200
    D = int(min(max(0.3 / probe, 200), 200_000))
    best = np.inf
    for _ in range(repeats):
        best = min(best, (run(SHORT + D) - run(SHORT)) / D)
    return best * 1e9


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="ns per step against the number of contacts")
    p.add_argument("--n", default="1,2,4,8,16,32,64", help="comma-separated sizes")
    p.add_argument("--scenes", default="chain,hammers")
    p.add_argument("--solvers", default=None, help="default: every registered solver with a compiled form")
    p.add_argument("--enum-max", type=int, default=8, help="largest n run with enum")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument(
        "--max-enumerated", type=int, default=None, metavar="K",
        help="codegen.MAX_ENUMERATED for this run (default: the library's)",
    )  # fmt: skip
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--plot", metavar="FILE.png")
    args = p.parse_args(argv)
    if args.max_enumerated is not None:
        from nsdyn.compiled import codegen

        codegen.MAX_ENUMERATED = args.max_enumerated
    sizes = [int(v) for v in args.n.split(",")]
    solvers = (
        args.solvers.split(",")
        if args.solvers
        else [s for s in available() if get_solver(s).compiled_form() is not None]
    )
    results: dict = {}
    print("| scene | n | " + " | ".join(f"`{s}` [ns/step]" for s in solvers) + " |")
    print("|---|---:|" + "---:|" * len(solvers))
    for name in args.scenes.split(","):
        results[name] = {}
        for n in sizes:
            scene, dt, q0, u0 = SCENES[name](n)
            row = {}
            for solver in solvers:
                if solver == "enum" and n > args.enum_max:
                    row[solver] = None
                    continue
                try:
                    row[solver] = per_step(scene, dt, q0, u0, solver, args.repeats)
                except NsdynError as exc:
                    row[solver] = None
                    print(f"# {name} n={n} {solver}: {str(exc).splitlines()[0][:120]}", file=sys.stderr)
            results[name][n] = row
            cells = [f"{row[s]:,.0f}" if row[s] is not None else "-" for s in solvers]
            print(f"| {name} | {n} | " + " | ".join(cells) + " |")
            sys.stdout.flush()
    if args.json:
        Path(args.json).write_text(json.dumps(dict(solvers=solvers, results=results), indent=2))
    if args.plot:
        plot(results, solvers, args.plot)
    return 0


def plot(results: dict, solvers: list[str], path: str) -> None:
    """ns per step against n, one panel per scene, one line per solver (log-log)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(results), figsize=(5.2 * len(results), 4.0), squeeze=False)
    titles = {"chain": "chain of n balls (resting column)", "hammers": "WRMMA with n hammers"}
    for ax, (name, rows) in zip(axes[0], results.items(), strict=True):
        for solver in solvers:
            pts = [(int(n), v[solver]) for n, v in rows.items() if v.get(solver) is not None]
            if pts:
                ax.loglog(*zip(*pts, strict=True), "o-", label=solver)
        ax.set_xlabel("n (contacts: n for the chain, n + 1 for the WRMMA)")
        ax.set_ylabel("ns per step (compiled kernel)")
        ax.set_title(titles.get(name, name))
        ax.grid(True, which="both", alpha=0.3)
        ax.legend()
    fig.tight_layout()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


if __name__ == "__main__":
    raise SystemExit(main())
