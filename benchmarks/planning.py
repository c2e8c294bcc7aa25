"""Planning-phase benchmark: bundled scenes and generated clutter of 35-1000 discs.

Prints a table and writes JSON (default benchmarks/out/planning.json). Per scene: receding-horizon
steps, total wall time, median and max time per step, sum y, obstacles touched, goal reached.

    python benchmarks/planning.py                 # everything
    python benchmarks/planning.py --clutter 35    # one generated scene
"""

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from mdmp_drake import scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.planning import plan
from mdmp_drake.result import write_atomic


def run(scene) -> dict:
    t0 = time.perf_counter()
    p = plan(scene)
    wall = time.perf_counter() - t0
    st = p.step_times_ms()
    return {
        "scene": scene.name, "obstacles": len(scene.obstacles), "steps": len(p.steps),
        "wall_s": wall, "step_median_ms": float(np.median(st)) if len(st) else 0.0,
        "step_max_ms": float(st.max()) if len(st) else 0.0,
        "evaluations_median": float(np.median([s.evaluations for s in p.steps]))
        if p.steps else 0.0,
        "sum_y": p.sum_y, "touched": p.touched, "reached_goal": p.reached_goal,
        "status": p.status,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=None,
                    help="bundled scenes to run (default: all)")
    ap.add_argument("--clutter", nargs="*", type=int, default=[35, 100, 300, 1000],
                    help="generated clutter sizes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/out/planning.json")
    args = ap.parse_args()
    todo = [scenes.load(n) for n in (scenes.names() if args.bundled is None else args.bundled)]
    todo += [clutter_scene(n, seed=args.seed) for n in args.clutter]
    rows = []
    header = (f"{'scene':<22}{'obst':>6}{'steps':>7}{'wall s':>9}{'med ms':>9}{'max ms':>9}"
              f"{'evals':>7}{'sum y':>9}{'touched':>8}  reached")
    print(header)
    print("-" * len(header))
    for scene in todo:
        row = run(scene)
        rows.append(row)
        print(f"{row['scene']:<22}{row['obstacles']:>6}{row['steps']:>7}{row['wall_s']:>9.2f}"
              f"{row['step_median_ms']:>9.1f}{row['step_max_ms']:>9.1f}"
              f"{row['evaluations_median']:>7.0f}{row['sum_y']:>9.3f}{row['touched']:>8}  "
              f"{row['reached_goal']}", flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "processor": platform.processor(), "cpus": __import__("os").cpu_count()}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
