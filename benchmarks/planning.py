"""Planning-phase benchmark: snopt, ipopt and rti on the bundled scenes and generated clutter.

Prints a table and writes JSON (default benchmarks/out/planning.json). Per scene and solver:
receding-horizon steps, the program's build time, the planning wall time and this thread's CPU
time (build included: the guide, every step, the executed path's overlap samples), median wall
and CPU time per step solve (its attempt ladder), max wall time per step,
overlap evaluations per step, steps that fell back to another solver, sum y, obstacles touched,
goal reached, a digest of the executed states (two runs made the same plan when they agree),
and (``--solve``) the end-to-end verified sum d of the whole solve with that
planner. With ``--repeat N`` each scene and solver is planned N times and the times are medians.

    python benchmarks/planning.py                                 # everything, all solvers
    python benchmarks/planning.py --bundled ias --clutter 35 --solvers snopt rti
    python benchmarks/planning.py --bundled --clutter 35 --solvers rti rti:osqp rti:clarabel

A solver "rti:NAME" is the rti step with the QP solver NAME (daqp, osqp, clarabel).
"""

import argparse
import hashlib
import json
import os
import platform
import time
from pathlib import Path

import numpy as np

from mdmp_drake import planning, scenes, solve
from mdmp_drake.generate import clutter_scene
from mdmp_drake.planning import PlanningOptions, RecedingHorizonProgram, plan
from mdmp_drake.result import write_atomic
from mdmp_drake.rti import RtiOptions

CORE = ["ias", "one_obstacle", "doorway", "two_side_by_side", "rotate_bar"]


def options_for(solver: str) -> PlanningOptions:
    name, _, qp = solver.partition(":")
    return PlanningOptions(solver=name, rti=RtiOptions(qp_solver=qp or "daqp"))


def plan_once(scene, options: PlanningOptions) -> tuple:
    """One planning phase: (result, build s, wall s, CPU s, CPU ms of each step's solve)."""
    step_cpu = []
    solve_step = planning.solve_step

    def timed(*args, **kwargs):  # the step's attempt ladder, timed in this thread's CPU time
        c = time.thread_time()
        try:
            return solve_step(*args, **kwargs)
        finally:
            step_cpu.append((time.thread_time() - c) * 1e3)

    t0, c0 = time.perf_counter(), time.thread_time()
    rhp = RecedingHorizonProgram(scene, options=options)
    build = time.perf_counter() - t0
    planning.solve_step = timed
    try:
        p = plan(scene, options=options, program=rhp)
    finally:
        planning.solve_step = solve_step
    wall, cpu = time.perf_counter() - t0, time.thread_time() - c0
    return p, build, wall, cpu, np.array(step_cpu)


def run(scene, solver: str, *, end_to_end: bool, repeat: int = 1) -> dict:
    options = options_for(solver)
    runs = [plan_once(scene, options) for _ in range(repeat)]
    p = runs[-1][0]  # the plan is the same in every run
    build, wall, cpu = (float(np.median([r[j] for r in runs])) for j in (1, 2, 3))
    st = p.step_times_ms()
    per_step = [float(np.median(r[4])) for r in runs if len(r[4])]
    primary = options.solver
    row = {
        "scene": scene.name, "obstacles": len(scene.obstacles), "solver": solver,
        "steps": len(p.steps), "build_s": build, "wall_s": wall, "cpu_s": cpu,
        "step_cpu_median_ms": float(np.median(per_step)) if per_step else 0.0,
        "step_median_ms": float(np.median(st)) if len(st) else 0.0,
        "step_max_ms": float(st.max()) if len(st) else 0.0,
        "evaluations_median": float(np.median([s.evaluations for s in p.steps]))
        if p.steps else 0.0,
        "fallback_steps": sum(s.solver != primary for s in p.steps),
        "sum_y": p.sum_y, "touched": p.touched, "reached_goal": p.reached_goal,
        "status": p.status, "sum_d": None, "verified": None,
        # The executed states to the last bit: two runs made the same plan when these agree.
        "trajectory_sha1": hashlib.sha1(np.ascontiguousarray(p.trajectory, float).tobytes()
                                        ).hexdigest(),
    }
    if end_to_end:
        r = solve(scene, planning_options=options)
        row["sum_d"] = r.sum_d
        row["verified"] = r.status == "feasible"
        row["solve_s"] = r.timings.total_s
    return row


def _print(row: dict) -> None:
    sum_d = "-" if row["sum_d"] is None else f"{row['sum_d']:.3f}"
    verified = "-" if row["verified"] is None else ("yes" if row["verified"] else "NO")
    print(f"{row['scene']:<20}{row['obstacles']:>6} {row['solver']:<13}{row['steps']:>6}"
          f"{row['build_s']:>8.3f}{row['wall_s']:>8.3f}{row['cpu_s']:>8.3f}"
          f"{row['step_median_ms']:>8.2f}{row['step_cpu_median_ms']:>8.2f}"
          f"{row['step_max_ms']:>8.1f}{row['evaluations_median']:>6.0f}"
          f"{row['fallback_steps']:>6}{row['sum_y']:>8.3f}{row['touched']:>8}"
          f"  {'yes' if row['reached_goal'] else 'NO':<4}{sum_d:>8} {verified:<9}"
          f"{row['trajectory_sha1'][:10]}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=None,
                    help="bundled scenes to run (default: all; no names: the five core scenes)")
    ap.add_argument("--clutter", nargs="*", type=int, default=[35, 100, 300, 1000],
                    help="generated clutter sizes")
    ap.add_argument("--solvers", nargs="*", default=["snopt", "ipopt", "rti"])
    ap.add_argument("--solve", nargs="*", default=None,
                    help="scenes to solve end to end for the verified sum d (default: the core "
                         "scenes and clutter35; 'all' for every scene)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=1,
                    help="planning runs per scene and solver (times are their medians)")
    ap.add_argument("--out", default="benchmarks/out/planning.json")
    args = ap.parse_args()
    names = scenes.names() if args.bundled is None else (args.bundled or CORE)
    todo = [scenes.load(n) for n in names]
    todo += [clutter_scene(n, seed=args.seed) for n in args.clutter]
    solve_names = set([*CORE, "clutter35"] if args.solve is None else args.solve)
    header = (f"{'scene':<20}{'obst':>6} {'solver':<13}{'steps':>6}{'build':>8}{'wall s':>8}"
              f"{'cpu s':>8}{'med ms':>8}{'cpu ms':>8}{'max ms':>8}{'evals':>6}{'fallb':>6}"
              f"{'sum y':>8}{'touched':>8}"
              f"  {'goal':<4}{'sum d':>8} verified plan")
    print(header)
    print("-" * len(header))
    rows = []
    for scene in todo:
        for solver in args.solvers:
            end_to_end = "all" in solve_names or scene.name in solve_names
            row = run(scene, solver, end_to_end=end_to_end, repeat=args.repeat)
            rows.append(row)
            _print(row)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "processor": platform.processor(), "cpus": os.cpu_count()}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
