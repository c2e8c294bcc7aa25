"""Quality benchmark: the whole solve with and without the closed loop, at K starts, N joint starts.

Per scene, per planner.rounds setting (1: the paper's two phases once; the scene's default: the
closed loop) and per planner.starts K (1: one route; K: the multi-start over up to K guide
routes, ``mdmp_drake.starts``) and per refinement.joint_starts N (1: one joint polish; N: the
joint polish from N - 1 more seeds, ``mdmp_drake.joint_starts``) and per refinement.global_starts
G (0: none; G: the holonomic NLP from G starts, its best results polished for the robot,
``mdmp_drake.global_joint``): status, sum y, the final sum
d, obstacles moved, the rounds run, the starts run and the kept one, the joint starts verified
and the kept one, and the solve time (wall, all starts together; CPU, this process and its
worker processes). Scenes are
bundled ones, generated clutter (``clutter<N>``) or the scenes of ``mdmp_drake.hard_scenes``
(pivot, pivot_square, building, walled_off). Prints a table, writes JSON (default
benchmarks/out/quality.json).

    python benchmarks/quality.py
    python benchmarks/quality.py --scenes ias clutter35 pivot --rounds 1 3
    python benchmarks/quality.py --scenes ias clutter35 --rounds 3 --starts 1 2 4 8
    python benchmarks/quality.py --scenes clutter35 ias --rounds 3 --joint-starts 1 4 8 16
    python benchmarks/quality.py --scenes clutter35 ias --rounds 3 --global-starts 0 8 16 31
"""

import argparse
import dataclasses as dc
import json
import platform
import resource
import time

from bench_scenes import load

from mdmp_drake.pipeline import solve
from mdmp_drake.result import write_atomic

DEFAULT_SCENES = ["pivot", "pivot_square", "building", "walled_off", "doorway", "clutter35"]


def _cpu() -> float:
    """CPU seconds of this process and of its finished worker processes."""
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return time.process_time() + children.ru_utime + children.ru_stime


def run(name: str, rounds: int, seed: int, starts: int = 1, workers: int | None = None,
        joint_starts: int = 1, global_starts: int = 0) -> dict:
    scene = load(name, seed)
    scene = dc.replace(scene, planner=dc.replace(scene.planner, rounds=rounds, starts=starts),
                       refinement=dc.replace(scene.refinement, joint_starts=joint_starts,
                                             global_starts=global_starts))
    t, cpu = time.perf_counter(), _cpu()
    r = solve(scene, seed=seed, workers=workers)
    js = r.refinement.joint_starts if r.refinement else []
    return {"scene": name, "rounds_cap": rounds, "starts_cap": starts,
            "joint_starts_cap": joint_starts, "global_starts_cap": global_starts,
            "status": r.status,
            "sum_y": r.sum_y, "sum_d": r.sum_d, "moved": r.moved,
            "rounds_run": max(1, len(r.rounds)),
            "kept_round": next((k.round for k in r.rounds if k.kept), 1),
            "starts_run": max(1, len(r.starts)),
            "kept_start": next((s.route for s in r.starts if s.kept), 1),
            "starts": [dc.asdict(s) for s in r.starts],
            "joint_verified": sum(1 for j in js if j.success),
            "joint_kept": next((k + 2 for k, j in enumerate(js) if j.kept), 1),
            "joint_starts": [dc.asdict(j) for j in js],
            "time_s": time.perf_counter() - t, "cpu_s": _cpu() - cpu,
            "message": r.message}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=DEFAULT_SCENES)
    ap.add_argument("--rounds", nargs="*", type=int, default=[1, 3])
    ap.add_argument("--starts", nargs="*", type=int, default=[1])
    ap.add_argument("--joint-starts", nargs="*", type=int, default=[1],
                    help="refinement.joint_starts values (1: the single joint polish)")
    ap.add_argument("--global-starts", nargs="*", type=int, default=[0],
                    help="refinement.global_starts values (0: no holonomic NLP)")
    ap.add_argument("--workers", type=int, default=None,
                    help="worker processes of a multi-start (default: one per start and CPU)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/out/quality.json")
    args = ap.parse_args()
    header = (f"{'scene':<16}{'rounds':>7}{'K':>3}{'N':>3}{'G':>4}{'status':>12}{'sum y':>8}"
              f"{'sum d':>8}{'moved':>6}{'run':>5}{'kept':>5}{'starts':>7}{'kept':>5}"
              f"{'j.ver':>6}{'j.kept':>7}{'time s':>8}{'cpu s':>8}")
    print(header)
    print("-" * len(header))
    rows = []
    for name in args.scenes:
        for rounds in args.rounds:
            for k in args.starts:
                for n, g in ((n, g) for n in args.joint_starts for g in args.global_starts):
                    row = run(name, rounds, args.seed, k, args.workers, n, g)
                    rows.append(row)
                    print(f"{name:<16}{rounds:>7}{k:>3}{n:>3}{g:>4}{row['status']:>12}"
                          f"{row['sum_y']:>8.3f}{row['sum_d']:>8.3f}{row['moved']:>6}"
                          f"{row['rounds_run']:>5}{row['kept_round']:>5}{row['starts_run']:>7}"
                          f"{row['kept_start']:>5}{row['joint_verified']:>6}"
                          f"{row['joint_kept']:>7}{row['time_s']:>8.2f}{row['cpu_s']:>8.2f}",
                          flush=True)
    out = {"machine": platform.platform(), "seed": args.seed, "rows": rows}
    write_atomic(args.out, json.dumps(out, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
