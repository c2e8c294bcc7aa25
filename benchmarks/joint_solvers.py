"""Joint polish solvers: the joint program solved by SNOPT as the joint polish runs it, by SNOPT
with a full-memory quasi-Newton Hessian, by IPOPT and by NLopt's SLSQP.

Per scene: the planning phase, Sample-Displacement and the displacement polish run once (seed 0,
not timed, as in ``benchmarks/joint_eval.py``); from that seed the program ``joint_polish``
solves first is built (``mdmp_drake.joint.build_program``: its window, its per-step clearances
for a robot that is not one centred disc) and solved by each solver from the same initial guess,
timed with ``time.process_time``. For each solution: sum d (sum_i c_i |d_i| of its
displacements; the joint polish's result is that before the rollout and the polish on its path)
and the largest violation of the program's constraints, each in its own units (the robot
clearance ``MinimumDistanceLowerBoundConstraint`` is a penalty with bound 1, the others meters
or radians). Prints a table and writes JSON (default benchmarks/out/joint_solvers.json).

    python benchmarks/joint_solvers.py --bundled ias --clutter 35
    python benchmarks/joint_solvers.py --bundled ias_lshape_heavy --clutter --solvers snopt ipopt
"""

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
from joint_eval import first_program, joint_input
from pydrake.solvers import IpoptSolver, NloptSolver, SolverOptions

from mdmp_drake import joint
from mdmp_drake.geometry import displacement_cost
from mdmp_drake.joint import _solve
from mdmp_drake.planning import robot_system
from mdmp_drake.polish_program import snopt
from mdmp_drake.result import write_atomic

MAJOR_ITERATIONS = 70
#: IPOPT: iteration limit, first barrier parameter (small: the guess is the seed, near a
#: solution), tolerance.
IPOPT_ITERATIONS = 200
IPOPT_MU_INIT = 1e-2
IPOPT_TOL = 1e-6
#: NLopt's SLSQP: evaluations at most.
NLOPT_EVALUATIONS = 200


def _snopt_full(majors: int):
    """SNOPT with the joint polish's options and a full-memory Hessian, ``majors`` iterations."""
    def solve(prog):
        solver, opts = snopt(majors, joint.OPTIMALITY_TOL, hessian_updates=joint.HESSIAN_UPDATES,
                             minor_iterations=joint.MINOR_ITERATIONS)
        opts.SetOption(solver.id(), "Hessian full memory", 1)
        return solver.Solve(prog, prog.initial_guess(), opts)
    return solve


def _nlopt_slsqp(prog):
    solver, opts = NloptSolver(), SolverOptions()
    opts.SetOption(solver.id(), NloptSolver.AlgorithmName(), "LD_SLSQP")
    opts.SetOption(solver.id(), NloptSolver.MaxEvalName(), NLOPT_EVALUATIONS)
    return solver.Solve(prog, prog.initial_guess(), opts)


def _ipopt(prog):
    solver, opts = IpoptSolver(), SolverOptions()
    for key, value in (("max_iter", IPOPT_ITERATIONS), ("mu_init", IPOPT_MU_INIT),
                       ("tol", IPOPT_TOL), ("warm_start_init_point", "yes"),
                       ("print_level", 0)):
        opts.SetOption(solver.id(), key, value)
    return solver.Solve(prog, prog.initial_guess(), opts)


#: name -> (solve(prog) -> result, what it is)
SOLVERS = {
    "snopt": (lambda prog: _solve(prog, MAJOR_ITERATIONS),
              f"as joint_polish: {MAJOR_ITERATIONS} majors, {joint.HESSIAN_UPDATES} pairs"),
    "snopt-full": (_snopt_full(MAJOR_ITERATIONS),
                   f"full-memory Hessian, {MAJOR_ITERATIONS} majors"),
    "snopt-full-150": (_snopt_full(150), "full-memory Hessian, 150 majors"),
    "ipopt": (_ipopt, f"limited-memory, {IPOPT_ITERATIONS} iterations"),
    "nlopt-slsqp": (_nlopt_slsqp, f"NLopt's SLSQP (dense BFGS), {NLOPT_EVALUATIONS} evaluations"),
}


def _violation(prog, x: np.ndarray) -> float:
    """Largest violation of the program's constraints at ``x`` (each in its own units)."""
    worst = 0.0
    for b in prog.GetAllConstraints():
        e = b.evaluator()
        v = np.asarray(e.Eval(x[prog.FindDecisionVariableIndices(b.variables())]), float)
        worst = max(worst, float(np.max(np.maximum(e.lower_bound() - v, v - e.upper_bound()),
                                        initial=0.0)))
    return worst


def _status(res) -> str:
    details = res.get_solver_details()
    code = getattr(details, "info", None)
    if code is None:
        code = getattr(details, "status", "")
    return f"{res.get_solution_result().name} ({code})"


def measure(scene, seed: int, names: list[str]) -> dict:
    """One scene's joint program solved by each solver of ``names``."""
    X0, U0, d = joint_input(scene, seed)
    system = robot_system(scene)
    margin, steps = joint.robot_clearance(scene, system, X0)
    jp = first_program(scene, system, X0, U0, d, margin, steps)
    prog = jp.prog

    def sum_d(x):
        return sum(displacement_cost(scene.obstacles[i], x[prog.FindDecisionVariableIndices(v)])
                   for i, v in jp.D.items())

    x0 = prog.initial_guess()
    rows = [{"solver": "seed", "cpu_s": 0.0, "sum_d": sum_d(x0), "violation": _violation(prog, x0),
             "status": ""}]
    for name in names:
        solve, _ = SOLVERS[name]
        t = time.process_time()
        res = solve(prog)
        cpu = time.process_time() - t
        x = res.GetSolution()
        rows.append({"solver": name, "cpu_s": cpu, "sum_d": sum_d(x),
                     "violation": _violation(prog, x), "status": _status(res)})
    return {"scene": scene.name, "variables": prog.num_vars(), "rows": rows}


def main() -> None:
    from bench_scenes import load

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundled", nargs="*", default=["ias"], help="bundled scenes")
    ap.add_argument("--clutter", nargs="*", type=int, default=[35],
                    help="generated clutter sizes")
    ap.add_argument("--solvers", nargs="*", default=list(SOLVERS), choices=list(SOLVERS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default="benchmarks/out/joint_solvers.json")
    args = ap.parse_args()
    names = list(args.bundled) + [f"clutter{n}" for n in args.clutter]
    print(f"{'scene':<20}{'vars':>6}  {'solver':<16}{'cpu s':>8}{'sum d':>9}{'violation':>11}"
          f"  status")
    out = []
    for name in names:
        scene = load(name, seed=args.seed)
        found = measure(scene, args.seed, args.solvers)
        out.append(found)
        for r in found["rows"]:
            print(f"{name:<20}{found['variables']:>6}  {r['solver']:<16}{r['cpu_s']:>8.2f}"
                  f"{r['sum_d']:>9.4f}{r['violation']:>11.2e}  {r['status']}", flush=True)
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "seed": args.seed, "solvers": {n: SOLVERS[n][1] for n in args.solvers}}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "scenes": out}, indent=1) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
