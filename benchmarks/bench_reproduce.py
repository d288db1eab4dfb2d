"""Wall time of ``nsdyn reproduce all``, warm and cold, and the Python work per sweep value.

    python benchmarks/bench_reproduce.py [--repeats 3] [--cold] [--jobs 0] [--json out.json]

A plain script, not a test. It runs ``nsdyn reproduce all --out TMP`` in a
fresh process ``--repeats`` times with the caches as they are (run once more
first if they may be cold: the first run fills them) and reports the minimum
and the median of the wall and user CPU times; ``--cold`` adds one run with
empty caches (``NUMBA_CACHE_DIR`` and ``NSDYN_CACHE_DIR`` set to fresh
temporary directories). The load average before each run is printed, because
the machine may be shared: a run next to another busy process is slower.

``--overhead`` measures the Python work of one sweep value in this process:
a branch of each kind (tethered fig4b, unclamped fig6b, clamped fig8) with
10 steps per value, so the kernel's time is negligible; the minimum CPU time
over 5 repetitions per value, for a branch alone (:func:`nsdyn.sweep.run_branch`)
and per branch of a group of two directions (:func:`nsdyn.sweep.run_branch_group`,
which builds each value's scene and kernel parameters once for both).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def _load() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def run_once(jobs: int, env: dict[str, str]) -> tuple[float, float]:
    """One ``nsdyn reproduce all`` in a fresh process; returns (wall, user CPU of it and its workers) [s]."""
    with tempfile.TemporaryDirectory() as out:
        cmd = [sys.executable, "-m", "nsdyn.cli", "reproduce", "all", "--jobs", str(jobs), "--out", out]
        before = os.times()
        start = time.perf_counter()
        subprocess.run(cmd, check=True, env=env, stdout=subprocess.DEVNULL)
        wall = time.perf_counter() - start
        after = os.times()
    return wall, after.children_user - before.children_user


def overhead() -> dict[str, float]:
    """CPU time of the Python work per sweep value [ms], alone and in a group of two directions."""
    from nsdyn.reproduce import STUDIES
    from nsdyn.sweep import run_branch, run_branch_group

    out = {}
    for sid in ("fig4b", "fig6b", "fig8"):
        s = STUDIES[sid].with_numerics(transient_periods=0, record_periods=1, steps_per_period=10)
        up, down = s.branches()[:2]
        run_branch_group([up, down])  # load the kernels
        for name, run, args in (("alone", run_branch, (up,)), ("grouped", run_branch_group, ([up, down],))):
            best = float("inf")
            for _ in range(5):
                t = time.process_time()
                run(*args)
                best = min(best, time.process_time() - t)
            values = len(up.values) * (1 if name == "alone" else 2)
            out[f"{sid}_{name}_ms"] = best / values * 1e3
        print(f"{sid}: {out[f'{sid}_alone_ms']:.3f} ms per value alone, "
              f"{out[f'{sid}_grouped_ms']:.3f} ms per branch value in a group of two")  # fmt: skip
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="warm runs (default 3)")
    p.add_argument("--cold", action="store_true", help="add a run with empty caches")
    p.add_argument("--jobs", type=int, default=0, help="--jobs of nsdyn reproduce (default 0: every core)")
    p.add_argument("--overhead", action="store_true", help="measure the Python work per sweep value too")
    p.add_argument("--json", default=None, help="write the numbers here")
    args = p.parse_args(argv)
    if args.repeats < 1:
        p.error(f"--repeats must be >= 1, got {args.repeats}")
    result: dict[str, object] = {"cores": os.cpu_count()}
    walls, users = [], []
    for i in range(args.repeats):
        load = _load()
        wall, user = run_once(args.jobs, dict(os.environ))
        walls.append(wall)
        users.append(user)
        print(f"warm run {i + 1}: wall {wall:.2f} s, user {user:.2f} s (load average before: {load})")
    result.update(
        warm_wall_s=walls,
        warm_user_s=users,
        warm_wall_min_s=min(walls),
        warm_wall_median_s=statistics.median(walls),
    )
    print(f"warm: wall min {min(walls):.2f} s, median {statistics.median(walls):.2f} s; "
          f"user min {min(users):.2f} s, median {statistics.median(users):.2f} s")  # fmt: skip
    if args.cold:
        with tempfile.TemporaryDirectory() as numba_cache, tempfile.TemporaryDirectory() as nsdyn_cache:
            env = dict(os.environ, NUMBA_CACHE_DIR=numba_cache, NSDYN_CACHE_DIR=nsdyn_cache)
            load = _load()
            wall, user = run_once(args.jobs, env)
        result.update(cold_wall_s=wall, cold_user_s=user)
        print(f"cold: wall {wall:.2f} s, user {user:.2f} s (load average before: {load})")
    if args.overhead:
        result.update(overhead())
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
