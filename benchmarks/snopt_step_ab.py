"""Paired timing of the SNOPT planning step: its overlap cost with and without its shortcuts.

The SNOPT step's overlap cost (``mdmp_drake/overlap.py``) takes three shortcuts that leave every
number it returns unchanged: the gradient returned without the chain rule through Drake's unit
seed, the last result kept for a repeated point and the last query's pairs reused for a step's
shifted warm start, and (a robot of spheres) only the convex pairs' witness points read. Here the
planning phase of each scene runs alternately with the shortcuts turned off ("off": the cost as
it was before them) and on, in one process, so that both see the same load; their ratio holds
on a busy machine where separate runs' times do not. Per scene: the medians over runs of the
planning CPU time (this thread's, building the program included) and of the median step CPU
time (the step's attempt ladder), their paired ratios (on / off), SceneGraph queries per plan,
and whether every run made the same plan (the executed states and controls, bit for bit).
Prints a table and writes JSON.

    python benchmarks/snopt_step_ab.py --runs 15 --scenes ias clutter35
"""

import argparse
import contextlib
import json
import time
from pathlib import Path

import numpy as np

from mdmp_drake import planning, scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.planning import PlanningOptions, RecedingHorizonProgram, plan
from mdmp_drake.result import write_atomic

OPTIONS = PlanningOptions(solver="snopt")


def _shortcuts_off(rhp: RecedingHorizonProgram) -> None:
    """The program's overlap cost as it was before its shortcuts (the same numbers)."""
    rhp._unit_seeded = lambda solver: contextlib.nullcontext()
    pairs = rhp.overlap.robot_pairs
    if pairs._radius is None:  # the signed-distance query: read every witness point
        pairs._spheres = None
    pairs._reused = lambda poses, mode: None
    penalty = rhp.overlap

    def value_and_gradient(poses):
        penalty.evaluations += 1
        return penalty._value_and_gradient(poses)

    penalty.value_and_gradient = value_and_gradient


def plan_once(scene, on: bool) -> dict:
    """One planning phase: CPU s, median step CPU ms, queries, states and controls."""
    c0 = time.thread_time()
    rhp = RecedingHorizonProgram(scene, options=OPTIONS)
    if not on:
        _shortcuts_off(rhp)
    steps = []
    solve_step = planning.solve_step

    def timed(*args, **kwargs):
        c = time.thread_time()
        try:
            return solve_step(*args, **kwargs)
        finally:
            steps.append(time.thread_time() - c)

    planning.solve_step = timed
    try:
        p = plan(scene, options=OPTIONS, program=rhp)
    finally:
        planning.solve_step = solve_step
    return {"cpu_s": time.thread_time() - c0, "step_ms": float(np.median(steps)) * 1e3,
            "queries": rhp.overlap.robot_pairs.queries if rhp.overlap else 0,
            "states": p.trajectory, "controls": p.controls}


def compare(scene, runs: int) -> dict:
    got = {False: [], True: []}
    for _ in range(runs):
        for on in (False, True):
            got[on].append(plan_once(scene, on))
    first = got[False][0]
    same = all(np.array_equal(r["states"], first["states"])
               and np.array_equal(r["controls"], first["controls"])
               for r in got[False] + got[True])
    row = {"scene": scene.name, "runs": runs, "same_plan": same}
    for key in ("cpu_s", "step_ms"):
        off = np.array([r[key] for r in got[False]])
        on = np.array([r[key] for r in got[True]])
        row[key] = [float(np.median(off)), float(np.median(on))]
        row[key + "_ratio"] = float(np.median(on / off))
    row["queries"] = [got[False][0]["queries"], got[True][0]["queries"]]
    return row


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", nargs="*", default=["ias", "clutter35"],
                    help="bundled scene names or clutterN")
    ap.add_argument("--runs", type=int, default=10, help="plans per side and scene")
    ap.add_argument("--out", default="benchmarks/out/snopt_step_ab.json")
    args = ap.parse_args()
    print(f"{'scene':<18}{'plan CPU s off / on':>22}{'ratio':>7}{'step CPU ms off / on':>22}"
          f"{'ratio':>7}{'queries off / on':>18}  same plan")
    rows = []
    for name in args.scenes:
        scene = (clutter_scene(int(name[len("clutter"):])) if name.startswith("clutter")
                 else scenes.load(name))
        row = compare(scene, args.runs)
        rows.append(row)
        print(f"{row['scene']:<18}{row['cpu_s'][0]:>11.3f} / {row['cpu_s'][1]:<8.3f}"
              f"{row['cpu_s_ratio']:>7.3f}{row['step_ms'][0]:>11.2f} / {row['step_ms'][1]:<8.2f}"
              f"{row['step_ms_ratio']:>7.3f}{row['queries'][0]:>9} / {row['queries'][1]:<6}"
              f"  {'yes' if row['same_plan'] else 'NO'}", flush=True)
    write_atomic(Path(args.out), json.dumps({"rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
