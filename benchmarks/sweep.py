"""Sweep benchmark: wall time of one 32-task sweep on a LocalCluster of 1 and of 2 workers.

The tasks: one_obstacle and two_side_by_side x M_i in {25, 50, 100, 200} x seeds 0-3 (each a
whole solve, about a second, in its own process). Each worker count runs the same tasks into a
fresh folder (nothing skipped); the cluster's start-up is timed apart from the sweep. "task CPU
s" is the CPU time of all the task processes together, "CPU share" that over workers x sweep
time (1.0 when every worker's task has a core to itself). Prints a table, writes JSON (default
benchmarks/out/sweep.json).

    python benchmarks/sweep.py
    python benchmarks/sweep.py --workers 1 2 --repeats 3
"""

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from mdmp_drake import sweep
from mdmp_drake.result import write_atomic

SCENES = ("one_obstacle", "two_side_by_side")
M_I = (25.0, 50.0, 100.0, 200.0)
SEEDS = (0, 1, 2, 3)


def tasks() -> list[sweep.Task]:
    out = []
    for name in SCENES:
        label, text = sweep.scene_text(name)
        for m_i in M_I:
            for seed in SEEDS:
                out.append(sweep.Task(label, text, {"weights.M_i": m_i}, seed))
    return out


def run_once(workers: int, todo: list[sweep.Task]) -> dict:
    t0 = time.perf_counter()
    client = sweep.open_client(workers=workers)
    t1 = time.perf_counter()
    try:
        with tempfile.TemporaryDirectory() as tmp:
            rows, skipped = sweep.run_sweep(todo, Path(tmp), client=client)
    finally:
        sweep.close_client(client)
    t2 = time.perf_counter()
    assert skipped == 0
    return {"workers": workers, "startup_s": t1 - t0, "sweep_s": t2 - t1,
            "feasible": sum(r["feasible"] for r in rows), "tasks": len(rows),
            "task_wall_s_median": statistics.median(r["wall_s"] for r in rows),
            "task_cpu_s_total": sum(r["cpu_s"] for r in rows)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", nargs="*", type=int, default=[1, 2])
    ap.add_argument("--repeats", type=int, default=1, help="runs per worker count")
    ap.add_argument("--out", default="benchmarks/out/sweep.json")
    args = ap.parse_args()
    todo = tasks()
    header = (f"{'workers':>8}{'run':>5}{'tasks':>7}{'feasible':>10}{'startup s':>11}"
              f"{'sweep s':>9}{'task s (median)':>17}{'task CPU s':>12}{'CPU share':>11}")
    print(header)
    print("-" * len(header))
    runs = []
    for repeat in range(args.repeats):
        for workers in args.workers:
            r = run_once(workers, todo)
            runs.append(r)
            print(f"{workers:>8}{repeat:>5}{r['tasks']:>7}{r['feasible']:>10}"
                  f"{r['startup_s']:>11.2f}{r['sweep_s']:>9.2f}{r['task_wall_s_median']:>17.2f}"
                  f"{r['task_cpu_s_total']:>12.1f}"
                  f"{r['task_cpu_s_total'] / (workers * r['sweep_s']):>11.2f}", flush=True)
    medians = {w: statistics.median(r["sweep_s"] for r in runs if r["workers"] == w)
               for w in args.workers}
    base = medians[min(medians)]
    for w, m in medians.items():
        print(f"{w} worker(s): median sweep {m:.2f} s, speed-up {base / m:.2f}x "
              f"over {min(medians)}")
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": os.cpu_count(), "tasks": len(todo)}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "runs": runs,
                                             "median_sweep_s": medians}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
