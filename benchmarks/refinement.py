"""Refinement benchmark: the whole solve on the bundled scenes and generated disc clutter.

Per scene: sum y (planning), sum d after the paper's sampling refinement, after the
displacement polish and after the joint polish of path and displacements (the final one),
obstacles moved, verifier verdict, and the time of each stage. Prints a table, writes JSON
(default benchmarks/out/refinement.json).

    python benchmarks/refinement.py
    python benchmarks/refinement.py --bundled ias --clutter 35
"""

import argparse
import json
import platform
from pathlib import Path

from mdmp_drake import scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.pipeline import solve
from mdmp_drake.result import write_atomic


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=None,
                    help="bundled scenes (default: all)")
    ap.add_argument("--clutter", nargs="*", type=int, default=[35, 100],
                    help="generated clutter sizes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/out/refinement.json")
    args = ap.parse_args()
    todo = [scenes.load(n) for n in (scenes.names() if args.bundled is None else args.bundled)]
    todo += [clutter_scene(n, seed=args.seed) for n in args.clutter]
    header = (f"{'scene':<22}{'sum y':>8}{'samp':>8}{'polish':>8}{'final':>8}{'d/y':>6}"
              f"{'moved':>6}{'feas':>6}{'plan s':>8}{'ref s':>7}{'pol s':>7}{'joint s':>8}"
              f"{'ver s':>7}{'total':>7}")
    print(header)
    print("-" * len(header))
    rows = []
    for scene in todo:
        r = solve(scene, seed=args.seed)
        t = r.timings
        row = {"scene": scene.name, "obstacles": len(scene.obstacles), "status": r.status,
               "feasible": r.feasible, "sum_y": r.sum_y, "sum_d_sampling": r.sum_d_sampling,
               "sum_d_polish": r.sum_d_polish, "sum_d": r.sum_d, "moved": r.moved,
               "touched": r.touched, "timings": {
                   "planning_s": t.planning_s, "refinement_s": t.refinement_s,
                   "polish_s": t.polish_s, "joint_s": t.joint_s, "verify_s": t.verify_s,
                   "total_s": t.total_s, "steps": t.steps, "step_median_ms": t.step_median_ms}}
        rows.append(row)
        ratio = r.sum_d / r.sum_y if r.sum_y > 0 else float("nan")
        print(f"{scene.name:<22}{r.sum_y:>8.3f}{r.sum_d_sampling:>8.3f}{r.sum_d_polish:>8.3f}"
              f"{r.sum_d:>8.3f}{ratio:>6.2f}{r.moved:>6}{r.feasible!s:>6}{t.planning_s:>8.2f}"
              f"{t.refinement_s:>7.2f}{t.polish_s:>7.2f}{t.joint_s:>8.2f}{t.verify_s:>7.2f}"
              f"{t.total_s:>7.2f}", flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "cpus": __import__("os").cpu_count()}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
