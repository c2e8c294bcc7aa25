"""Joint polish profile: what one joint solve spends on building, evaluating and SNOPT.

Per scene: the planning phase, Sample-Displacement and the displacement polish run once (seed 0,
not timed), as in ``benchmarks/polish_speed.py``; from that seed the joint program is built
(``mdmp_drake.joint.build_program``) and solved ``--repeat`` times, timed with
``time.process_time``. Also measured at the seed: the CPU time of one evaluation of every
binding of each kind, with AutoDiff (what SNOPT asks for) and with doubles, called from Python
(so each includes the conversion of its arguments, an overstatement of the in-solver cost); and,
in one more solve with a zero cost that counts SNOPT's function calls (which moves SNOPT's path
a little, so the count is approximate), the number of evaluations. The program is the one
``joint_polish`` solves first (its window, its per-step clearances for a robot that is not one
centred disc); ``--full`` builds it over the whole path. ``eval share`` is evaluations x (one
AutoDiff evaluation of all bindings) / solve CPU: an upper bound of the share of the solve spent
in the nonlinear constraints and costs; the rest is SNOPT's own work. Writes JSON (default
benchmarks/out/joint_eval.json).

    python benchmarks/joint_eval.py --bundled ias ias_dct_few --clutter 35
"""

import argparse
import json
import platform
import statistics
import time
from pathlib import Path

import numpy as np
from pydrake.autodiffutils import InitializeAutoDiff
from pydrake.geometry import Role

from mdmp_drake import scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.joint import _solve, build_program, robot_clearance, seed_reach
from mdmp_drake.planning import plan, robot_system
from mdmp_drake.refinement import RefinementProgram, polish, sample_displacement
from mdmp_drake.result import write_atomic

MAJOR_ITERATIONS = 70
#: Kinds SNOPT never evaluates (Drake hands them over as linear rows and bounds).
LINEAR = ("LinearEqualityConstraint", "BoundingBoxConstraint", "LinearConstraint")


def joint_input(scene, seed: int):
    """The joint polish's input: the plan and the displacement polish's result (by index)."""
    p = plan(scene)
    r = scene.refinement
    program = RefinementProgram(scene, p.trajectory)
    sampled = sample_displacement(program, p.overlaps, delta=r.delta, samples=r.samples,
                                  max_increments=r.max_increments, seed=seed)
    pr = polish(program, sampled.displacements)
    index = {o.name: i for i, o in enumerate(scene.obstacles)}
    d = {index[n]: np.asarray(v, float) for n, v in pr.displacements.items()
         if np.linalg.norm(v) > 1e-9}
    X0 = np.asarray(p.trajectory, float)
    return X0, np.asarray(p.controls, float).reshape(len(X0) - 1, -1), d


def first_program(scene, system, X0, U0, d, margin: float, steps, *, full: bool = False):
    """The program ``joint_polish`` solves first from this seed: its window (``full``: the
    whole path instead), its per-step clearances for a robot that is not one centred disc."""
    reach = None if full else seed_reach(scene, X0, d, margin)[0]
    return build_program(scene, system, X0, U0, d, margin, reach, steps)[0]


def _kinds(prog) -> dict[str, list]:
    """The program's bindings by kind."""
    out: dict[str, list] = {}
    for b in prog.GetAllConstraints():
        out.setdefault(type(b.evaluator()).__name__, []).append(b)
    out["costs"] = list(prog.GetAllCosts())
    return out


def _eval_cpu(prog, bindings, reps: int) -> tuple[float, float]:
    """CPU seconds of one evaluation of all ``bindings`` at the initial guess (AutoDiff with
    identity gradients, doubles)."""
    x0 = prog.initial_guess()
    args = [(b.evaluator(), x0[prog.FindDecisionVariableIndices(b.variables())])
            for b in bindings]
    ads = [InitializeAutoDiff(v) for _, v in args]
    t = time.process_time()
    for _ in range(reps):
        for (e, _), ad in zip(args, ads, strict=True):
            e.Eval(ad)
    ad_s = (time.process_time() - t) / reps
    t = time.process_time()
    for _ in range(reps):
        for e, v in args:
            e.Eval(v)
    return ad_s, (time.process_time() - t) / reps


def _geometries(jp) -> dict[str, int]:
    worlds = {id(w): w for w in [*jp.robot_worlds, jp.obstacle_world] if w is not None}.values()
    counts = {"plants": len(worlds), "proximity": 0, "illustration": 0}
    for w in worlds:
        inspector = w.query_object.inspector()
        counts["proximity"] += inspector.NumGeometriesWithRole(Role.kProximity)
        counts["illustration"] += inspector.NumGeometriesWithRole(Role.kIllustration)
    return counts


def measure(scene, seed: int, repeat: int, eval_reps: int, full: bool = False) -> dict:
    """The profile of one scene's joint solve (see the module docstring)."""
    X0, U0, d = joint_input(scene, seed)
    system = robot_system(scene)
    margin, steps = robot_clearance(scene, system, X0)
    build_s, solve_s = [], []

    def program():
        return first_program(scene, system, X0, U0, d, margin, steps, full=full)

    for _ in range(repeat):
        t = time.process_time()
        jp = program()
        build_s.append(time.process_time() - t)
        t = time.process_time()
        _solve(jp.prog, MAJOR_ITERATIONS)
        solve_s.append(time.process_time() - t)
    kinds = {k: (len(b), *_eval_cpu(jp.prog, b, eval_reps)) for k, b in _kinds(jp.prog).items()}
    calls = [0]

    def counter(x):
        calls[0] += 1
        return x[0] * 0.0

    counted = program()
    counted.prog.AddCost(counter, [next(iter(counted.D.values()))[0]])
    _solve(counted.prog, MAJOR_ITERATIONS)
    one_eval = sum(ad for k, (_, ad, _) in kinds.items() if k not in LINEAR)
    solve = statistics.median(solve_s)
    window = len(U0) if jp.reach.steps is None else len(jp.reach.steps)
    return {"scene": scene.name, "variables": jp.prog.num_vars(), "steps": len(U0),
            "window": window, **_geometries(jp),
            "build_cpu_s": statistics.median(build_s), "solve_cpu_s": solve,
            "evaluations": calls[0], "eval_ad_s": one_eval,
            "eval_share": calls[0] * one_eval / solve,
            "kinds": {k: {"bindings": n, "ad_s": ad, "double_s": dbl}
                      for k, (n, ad, dbl) in kinds.items()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=["ias"], help="bundled scenes")
    ap.add_argument("--clutter", nargs="*", type=int, default=[35],
                    help="generated clutter sizes")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--eval-reps", type=int, default=20)
    ap.add_argument("--full", action="store_true",
                    help="the program over the whole path (no window)")
    ap.add_argument("--out", default="benchmarks/out/joint_eval.json")
    args = ap.parse_args()
    todo = [scenes.load(n) for n in args.bundled]
    todo += [clutter_scene(n, seed=args.seed) for n in args.clutter]
    print(f"{'scene':<18}{'window':>8}{'vars':>6}{'plants':>7}{'geoms':>7}{'build s':>9}"
          f"{'solve s':>9}{'evals':>7}{'eval ms':>9}{'eval share':>11}  per kind: bindings, AD ms")
    rows = []
    for scene in todo:
        row = measure(scene, args.seed, args.repeat, args.eval_reps, args.full)
        rows.append(row)
        kinds = ", ".join(f"{k} {v['bindings']} {v['ad_s'] * 1e3:.2f}"
                          for k, v in row["kinds"].items())
        print(f"{scene.name:<18}{row['window']:>4}/{row['steps']:<3}{row['variables']:>6}"
              f"{row['plants']:>7}"
              f"{row['proximity'] + row['illustration']:>7}{row['build_cpu_s']:>9.3f}"
              f"{row['solve_cpu_s']:>9.3f}{row['evaluations']:>7}{row['eval_ad_s'] * 1e3:>9.2f}"
              f"{row['eval_share']:>11.2f}  {kinds}", flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "repeat": args.repeat, "seed": args.seed}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
