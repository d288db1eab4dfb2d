"""Cold compile time and peak memory of the kernel of a chain of n balls (a plain script, not a test).

    python benchmarks/bench_compile.py [--n 1-64] [--scene chain] [--solver enum] [--mode auto]
                                       [--per-step] [--markdown] [--json FILE]

The scene (``--scene``) is ``chain``, ``models/ball_chain.py`` with ``n`` balls
(``n`` unilateral contacts with restitution: the floor and each pair of
neighbours), ``springs``, ``n`` masses in a column joined by springs above
one unilateral floor contact (the contacts enumerated: a step of tens of ns,
where the kernel's own code is most of the cost), or ``wrmma``, the WRMMA with
``n`` hammers on alternate sides (``B = 5 mT``, ``beta = 10``, unclamped, 1000
steps per period: the kernel of ``nsdyn reproduce hammers_phase`` for n = 2). For each
``n`` a fresh Python process with an **empty kernel cache** (its own
``NSDYN_CACHE_DIR``) builds the scene, generates the kernel's source and
compiles it (``compiled.simulate`` of one step); numba's cache of nsdyn's
**shared compiled functions** (the solvers, the contact step, the kernels'
callback) is **warm**: one process is run first, untimed, to fill it, as on
any machine after nsdyn's first use. The loading of those shared functions is
timed on its own (``shared``) and is not part of ``compile``.

Columns: ``n``; the generated source's lines; ``generate`` (source and
parameter vector) [s]; ``compile`` (numba, first call of the kernel) [s], wall
time, and ``compile CPU``, the process's CPU time for it (less disturbed by the
other processes of a shared machine);
``shared`` [s]; ``peak RSS`` of the process [MB] (``ru_maxrss``: the whole
process, Python, numpy and numba included) and ``compile RSS`` [MB], what
the generation and the compilation added to it. Targets: compile <= 10 s and
peak RSS <= 500 MB for every n. With ``--per-step``, also ``ns/step``: the CPU
time per step of the compiled kernel, the difference of a long and a short run
divided by the difference of their steps, the least of three (the chain
started as a resting column, every contact closed; the springs from rest).

``--mode`` chooses how the kernel holds the coordinates
(:data:`nsdyn.compiled.codegen.ARRAY_COORDINATES`): ``auto`` as nsdyn does (arrays
above that many coordinates), ``scalar`` a scalar per coordinate whatever the size,
``arrays`` arrays whatever the size; the last two compare the two modes at the same
n (how the threshold was chosen). The load average of the machine is printed before
and after the run: compare runs made at the same load.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

CHILD = r"""
import json, resource, sys, time
n, name, solver, threshold, steps = int(sys.argv[1]), sys.argv[2], sys.argv[3], sys.argv[4], sys.argv[5]
sys.path.insert(0, sys.argv[6])
import nsdyn.compiled as compiled
from nsdyn.compiled import codegen, runtime
from bench_compile import per_step, scene_for
if threshold != "auto":
    codegen.ARRAY_COORDINATES = int(threshold)

def rss():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # kB on Linux

scene, q0, dt = scene_for(name, n)
t = time.perf_counter()
runtime.contact_step_c()
compiled._touch(0.0)
shared = time.perf_counter() - t
before = rss()
t = time.perf_counter()
kernel = compiled.build(scene, solver, kind="trajectory")
generate = time.perf_counter() - t
t, c = time.perf_counter(), time.process_time()
compiled.simulate(scene, dt=dt, steps=1, solver=solver)
compile_s, compile_cpu = time.perf_counter() - t, time.process_time() - c
row = dict(n=n, lines=len(kernel.source.splitlines()), generate=generate, compile=compile_s,
           compile_cpu=compile_cpu, shared=shared, peak_rss=rss(), compile_rss=rss() - before)
if steps == "1":
    row["ns_per_step"] = per_step(scene, q0, solver, dt)
print(json.dumps(row))
"""

DT = 1e-4  # [s]


def scene_for(name: str, n: int):
    """``(scene, q0, dt)``: the scene ``name`` of size ``n``, the state its steps are timed from
    and the time step [s]."""
    import nsdyn
    from nsdyn.modelfile import load_model

    if name == "chain":
        scene = load_model("ball_chain").build(n=n)
        r = scene.parameters["r"]
        return scene, [r + 2 * r * i for i in range(n)], DT  # the resting column
    if name == "wrmma":
        # n hammers on alternate sides, the load of `nsdyn reproduce hammers_phase` (B = 5 mT,
        # beta = 10, unclamped), at the paper's 1000 steps per period
        sides = tuple(1 if i % 2 == 0 else -1 for i in range(n))
        scene = load_model("wrmma").build(B=5e-3, beta=10.0, Fc=0.0, n_hammers=n, side=sides)
        return scene, scene.q0, scene.period / 1000
    if name == "disks":
        return disks_in_a_box(n)
    if name == "comb":
        return box_on_points(n)
    if name != "springs":
        raise SystemExit(f"--scene must be chain, springs, wrmma, disks or comb, got {name!r}")
    r, m = 0.01, 0.01  # [m], [kg]
    b = nsdyn.SceneBuilder(f"springs of {n}")
    masses = [b.point_mass(f"m{i}", mass=m, y=f"y{i}") for i in range(n)]
    b.constant_force("gravity", {f"y{i}": -m * 9.81 for i in range(n)})
    b.unilateral("floor", b.gap("floor", b.fixed_point(), masses[0].point(), offset=r), restitution=0.5)
    for i in range(n - 1):
        gap = b.gap(f"c{i}", masses[i].point(), masses[i + 1].point(), offset=2 * r)
        b.spring(f"k{i}", gap, stiffness=40.0, rest=0.002)  # [N/m], [m]
    b.initial(q={f"y{i}": r + 0.003 + i * (2 * r + 0.002) for i in range(n)})
    scene = b.build()
    return scene, scene.q0, DT


def disks_in_a_box(n: int):
    """``models/disks_in_a_box.py`` with ``n`` disks (``3 n + n (n - 1) / 2`` turning contacts with
    friction and restitution), from its initial state, the first disk not thrown."""
    from nsdyn.modelfile import load_model

    scene = load_model("disks_in_a_box").build(n=n, v0=0.0)
    return scene, scene.q0, DT


def box_on_points(n: int, half_width: float = 0.2, half_height: float = 0.05):
    """A rigid box (1 kg) lying on ``n`` points of its bottom side, with Coulomb friction 0.4 and a
    static coefficient 0.6, released tilted and turning (``n`` turning contacts, redundant once it
    rests)."""
    import nsdyn

    b = nsdyn.SceneBuilder(f"box on {n} points")
    box = b.rigid_body("box", 1.0, (2 * half_width) ** 2 / 12, x="x", y="y", angle="th")
    for i in range(n):
        s = -half_width + 2 * half_width * i / max(n - 1, 1)
        gap = b.gap(f"c{i}", b.fixed_point(), box.point(s, -half_height))
        b.unilateral(f"c{i}", gap, restitution=0.3, friction=0.4, static_friction=0.6)
    b.constant_force("gravity", {"y": -9.81})
    b.initial(q={"y": half_height + 0.01, "th": 0.05}, u={"x": 0.2, "th": -1.0})
    scene = b.build()
    return scene, scene.q0, DT


def per_step(scene, q0, solver: str, dt: float = DT, short: int = 50) -> float:
    """CPU ns per step of the compiled kernel from ``q0``: (long - short run) / the steps between."""
    import time

    from nsdyn import compiled

    def run(steps: int) -> float:
        t = time.process_time()
        compiled.simulate(scene, dt=dt, steps=steps, solver=solver, q0=q0, record_every=steps)
        return time.process_time() - t

    # the steps between grow (doubling) until they take 0.3 s: a run's first steps (a free fall)
    # may cost a thousandth of its later ones (a box resting on many contacts), so the length is
    # found on the steps measured, never extrapolated from the first ones
    extra = 200
    while extra < 200_000 and run(short + extra) - run(short) < 0.3:
        extra *= 2
    extra = min(extra, 200_000)
    return min((run(short + extra) - run(short)) / extra for _ in range(3)) * 1e9


def parse_range(text: str) -> list[int]:
    """``1-64`` or ``1,2,4,8``."""
    out: list[int] = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b) + 1) if b else [int(a)])
    return out


#: ``--mode`` -> the child's :data:`nsdyn.compiled.codegen.ARRAY_COORDINATES` ("auto": nsdyn's own).
MODES = {"auto": "auto", "scalar": str(2**62), "arrays": "0"}


def measure(n: int, solver: str, mode: str = "auto", scene: str = "chain", steps: bool = False) -> dict:
    """One fresh process with an empty kernel cache."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, NSDYN_CACHE_DIR=tmp)
        here = os.path.dirname(os.path.abspath(__file__))
        argv = [sys.executable, "-c", CHILD, str(n), scene, solver, MODES[mode], str(int(steps)), here]
        out = subprocess.run(argv, env=env, capture_output=True, text=True)
        if out.returncode != 0:
            raise SystemExit(f"n = {n}: the child process failed:\n{out.stderr[-2000:]}")
        return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description="cold compile time and memory of the ball chain's kernel")
    p.add_argument("--n", default="1-64", help="numbers of balls: 1-64 or 1,2,4 (default 1-64)")
    p.add_argument("--scene", choices=["chain", "springs", "wrmma", "disks", "comb"], default="chain")
    p.add_argument("--solver", default="enum")
    p.add_argument("--per-step", action="store_true", help="also the kernel's CPU ns per step")
    p.add_argument(
        "--mode", choices=sorted(MODES), default="auto",
        help="coordinates as arrays above nsdyn's threshold (auto), never (scalar) or always (arrays)",
    )  # fmt: skip
    p.add_argument("--markdown", action="store_true", help="print a Markdown table")
    p.add_argument("--json", metavar="FILE", help="also write the rows as JSON")
    args = p.parse_args(argv)
    measure(8, args.solver, scene=args.scene)  # untimed: fills numba's cache of the shared functions
    print(f"load average before: {' '.join(f'{v:.2f}' for v in os.getloadavg())} (mode {args.mode})\n")
    rows = []
    head = (
        "n", "lines", "generate [s]", "compile [s]", "compile CPU [s]", "shared [s]", "peak RSS [MB]",
        "compile RSS [MB]",
    )  # fmt: skip
    if args.per_step:
        head += ("ns/step",)
    if args.markdown:
        print("| " + " | ".join(head) + " |")
        print("|" + "---:|" * len(head))
    else:
        print(" ".join(f"{h:>16s}" for h in head))
    for n in parse_range(args.n):
        r = measure(n, args.solver, args.mode, args.scene, args.per_step)
        rows.append(r)
        cells = (
            str(r["n"]), str(r["lines"]), f"{r['generate']:.3f}", f"{r['compile']:.2f}",
            f"{r['compile_cpu']:.2f}", f"{r['shared']:.2f}", f"{r['peak_rss']:.0f}",
            f"{r['compile_rss']:.0f}",
        )  # fmt: skip
        if args.per_step:
            cells += (f"{r['ns_per_step']:,.0f}",)
        print("| " + " | ".join(cells) + " |" if args.markdown else " ".join(f"{c:>16s}" for c in cells))
        sys.stdout.flush()
    worst_t = max(r["compile"] for r in rows)
    worst_m = max(r["peak_rss"] for r in rows)
    print(
        f"\nworst compile {worst_t:.2f} s (target <= 10 s), "
        f"worst peak RSS {worst_m:.0f} MB (target <= 500 MB); "
        f"load average after: {' '.join(f'{v:.2f}' for v in os.getloadavg())}"
    )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(dict(scene=args.scene, solver=args.solver, mode=args.mode, rows=rows), fh, indent=2)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
