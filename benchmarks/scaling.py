"""Scaling benchmark: the whole solve by phase, and its peak memory, as the scene grows.

Generated disc clutter (``mdmp_drake.generate.clutter_scene(n)``, default n = 35, 100, 300, 1000,
3000) and the paper's L-shaped robot scenes (``ias_lshape_short``, ``ias_lshape_heavy``, and
``ias_lshape_short`` on bounding discs). Each scene is solved in its own Python process, so that
its peak memory is its own: "extra MiB" is the peak resident size of that process minus its
resident size after the scene was loaded (imports and Drake itself excluded); "cpu" is the
solve's CPU time in that process, steadier than wall time on a loaded machine. Prints a table
and writes JSON (default benchmarks/out/scaling.json).

    python benchmarks/scaling.py
    python benchmarks/scaling.py --clutter 35 1000 --bundled ias
"""

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

from bench_scenes import load

#: The L-shaped robot scenes of the paper (the last one on bounding discs).
LSHAPE = ["ias_lshape_short", "ias_lshape_heavy", "ias_lshape_short:discs"]


def _rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")



def run_one(name: str, seed: int) -> dict:
    """Solve one scene in this process; the row of the table as a dict."""
    from mdmp_drake import solve

    scene = load(name)
    base = _rss_mib()
    t0, c0 = time.perf_counter(), time.process_time()
    r = solve(scene, seed=seed)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux
    t = r.timings
    return {"scene": name, "obstacles": len(scene.obstacles), "status": r.status,
            "feasible": r.feasible, "sum_y": r.sum_y, "sum_d": r.sum_d, "moved": r.moved,
            "planning_s": t.planning_s, "refinement_s": t.refinement_s, "polish_s": t.polish_s,
            "joint_s": t.joint_s, "verify_s": t.verify_s, "total_s": t.total_s, "wall_s": wall,
            "cpu_s": cpu,
            "rss_base_mib": base, "rss_peak_mib": peak, "extra_mib": peak - base}


def _child(name: str, seed: int, timeout: float) -> dict:
    cmd = [sys.executable, __file__, "--one", name, "--seed", str(seed)]
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    except subprocess.TimeoutExpired:
        return {"scene": name, "status": f"timeout after {timeout:g} s"}
    lines = [ln for ln in out.stdout.splitlines() if ln.startswith("{")]
    if out.returncode != 0 or not lines:
        tail = (out.stderr.strip().splitlines() or ["no output"])[-1]
        return {"scene": name, "status": f"error: {tail}"}
    return json.loads(lines[-1])


HEADER = (f"{'scene':<24}{'n':>6}{'status':>10}{'sum d':>8}{'plan':>7}{'ref':>7}{'pol':>7}"
          f"{'joint':>7}{'ver':>7}{'total':>8}{'cpu':>8}{'extra MiB':>10}")


def _fmt(row: dict) -> str:
    if "total_s" not in row:
        return f"{row['scene']:<24}{'':>6}{row['status']:>10}"
    return (f"{row['scene']:<24}{row['obstacles']:>6}{row['status']:>10}{row['sum_d']:>8.3f}"
            f"{row['planning_s']:>7.2f}{row['refinement_s']:>7.2f}{row['polish_s']:>7.2f}"
            f"{row['joint_s']:>7.2f}{row['verify_s']:>7.2f}{row['total_s']:>8.2f}"
            f"{row['cpu_s']:>8.2f}{row['extra_mib']:>10.0f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clutter", nargs="*", type=int, default=[35, 100, 300, 1000, 3000],
                    help="generated clutter sizes")
    ap.add_argument("--bundled", nargs="*", default=LSHAPE,
                    help="bundled scenes (NAME or NAME:discs for its bounding-disc cover)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per scene")
    ap.add_argument("--out", default="benchmarks/out/scaling.json")
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.one:
        print(json.dumps(run_one(args.one, args.seed)))
        return
    names = [f"clutter{n}" for n in args.clutter] + list(args.bundled)
    print(HEADER)
    print("-" * len(HEADER))
    rows = []
    for name in names:
        row = _child(name, args.seed, args.timeout)
        rows.append(row)
        print(_fmt(row), flush=True)
    by = {r["scene"]: r for r in rows if "total_s" in r}
    ratio = None
    if "clutter35" in by and "clutter1000" in by:
        ratio = by["clutter1000"]["total_s"] / by["clutter35"]["total_s"]
        cpu = by["clutter1000"]["cpu_s"] / by["clutter35"]["cpu_s"]
        print(f"end to end 1000 / 35: {ratio:.2f}x (CPU time {cpu:.2f}x)")
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "seed": args.seed, "ratio_1000_35": ratio}
    from mdmp_drake.result import write_atomic

    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
