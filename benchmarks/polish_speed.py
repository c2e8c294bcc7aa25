"""Polish speed benchmark: CPU time of the displacement polish and of the joint polish.

Per scene: the planning phase and Sample-Displacement run once (seed 0, not timed); then the
displacement polish and the joint polish from its result run ``--repeat`` times each, timed
with ``time.process_time`` (CPU time of this process, so that other work on a shared machine
counts less than in wall time). Prints the median CPU seconds, sum d after each polish and
whether the independent verifier accepts each result; writes JSON (default
benchmarks/out/polish_speed.json).

    python benchmarks/polish_speed.py --bundled ias --clutter 35
"""

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np

from mdmp_drake import scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.joint import joint_polish
from mdmp_drake.pipeline import weighted_sum
from mdmp_drake.planning import plan, robot_system
from mdmp_drake.refinement import RefinementProgram, polish, sample_displacement
from mdmp_drake.result import write_atomic
from mdmp_drake.verify import Verifier


def _as_lists(displacements):
    return {n: [float(v) for v in d] for n, d in displacements.items()}


def _cpu(fn, *args):
    t = time.process_time()
    out = fn(*args)
    return out, time.process_time() - t


def measure(scene, seed: int, repeat: int) -> dict:
    """The polish and the joint polish of one scene, ``repeat`` times each."""
    p = plan(scene)
    r = scene.refinement
    polish_s, joint_s = [], []
    for _ in range(repeat):
        program = RefinementProgram(scene, p.trajectory)
        sampled = sample_displacement(program, p.overlaps, delta=r.delta, samples=r.samples,
                                      max_increments=r.max_increments, seed=seed)
        pr, t_polish = _cpu(polish, program, sampled.displacements)
        polished = {n: d for n, d in pr.displacements.items() if np.linalg.norm(d) > 1e-9}
        jr, t_joint = _cpu(joint_polish, scene, robot_system(scene), p.trajectory, p.controls,
                           polished)
        polish_s.append(t_polish)
        joint_s.append(t_joint)
    verifier = Verifier(scene)
    return {
        "scene": scene.name, "sum_d_sampling": weighted_sum(scene, sampled.displacements),
        "sum_d_polish": weighted_sum(scene, polished),
        "polish_verified": verifier.verify(p.trajectory, _as_lists(polished)).feasible,
        "sum_d_joint": weighted_sum(scene, jr.displacements),
        "joint_verified": verifier.verify(jr.trajectory, _as_lists(jr.displacements)).feasible,
        "polish_cpu_s": polish_s, "joint_cpu_s": joint_s,
        "polish_cpu_median_s": statistics.median(polish_s),
        "joint_cpu_median_s": statistics.median(joint_s)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=["ias"], help="bundled scenes")
    ap.add_argument("--clutter", nargs="*", type=int, default=[35],
                    help="generated clutter sizes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--out", default="benchmarks/out/polish_speed.json")
    args = ap.parse_args()
    todo = [scenes.load(n) for n in args.bundled]
    todo += [clutter_scene(n, seed=args.seed) for n in args.clutter]
    header = (f"{'scene':<20}{'polish cpu s':>13}{'joint cpu s':>12}{'sum d polish':>13}"
              f"{'sum d joint':>12}{'verified':>10}")
    print(header)
    print("-" * len(header))
    rows = []
    for scene in todo:
        row = measure(scene, args.seed, args.repeat)
        rows.append(row)
        ok = "yes" if row["polish_verified"] and row["joint_verified"] else "no"
        print(f"{scene.name:<20}{row['polish_cpu_median_s']:>13.3f}"
              f"{row['joint_cpu_median_s']:>12.3f}{row['sum_d_polish']:>13.4f}"
              f"{row['sum_d_joint']:>12.4f}{ok:>10}", flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "repeat": args.repeat, "seed": args.seed}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
