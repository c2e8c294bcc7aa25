"""The program contract measured: whole solves with a prebuilt receding-horizon program, a user's
constraint on it and a user's robot LeafSystem, each row the final plan's status, the
independent verifier's verdict, the largest |y| after the start against the bound, sum d and
the wall time.

    python benchmarks/program_contract.py                # every case
    python benchmarks/program_contract.py doorway ias    # the cases of these scenes

Cases: the scene's own robot with |y| <= bound on every planned knot
(``prog.AddBoundingBoxConstraint(-b, b, X[1:, 1])``, the README's example with a bound that
binds), and the custom_robot notebook's unicycle (input (v, omega)) without and with a bound.
It uses only the public API, so it runs on older code too (a crash is a row with its error).
"""

import argparse
import dataclasses as dc
import time

import numpy as np
from mdmp_drake.systems import RobotParams

from mdmp_drake import scenes, solve, verify
from mdmp_drake.planning import RecedingHorizonProgram
from mdmp_drake.testing import Unicycle_

#: (scene, robot, |y| bound in m or None for none).
CASES = [
    ("doorway", "scene", None), ("doorway", "scene", 0.1),
    ("one_obstacle", "scene", 0.3),
    ("ias", "scene", None), ("ias", "scene", 0.1),
    ("one_obstacle", "unicycle", None), ("one_obstacle", "unicycle", 0.3),
    ("ias", "unicycle", None), ("ias", "unicycle", 0.2),
]


def run_case(name: str, robot: str, bound: float | None) -> dict:
    scene = scenes.load(name)
    kwargs = {}
    if robot == "unicycle":
        scene = dc.replace(scene, weights=dc.replace(scene.weights, M_u=[1.0, 0.1]))
        kwargs["system"] = Unicycle_[None](RobotParams(
            time_step=scene.robot.time_step, lower=(-0.5, -3.0), upper=(1.0, 3.0)))
    t = time.perf_counter()
    try:
        rhp = RecedingHorizonProgram(scene, **kwargs)
        if bound is not None:
            rhp.prog.AddBoundingBoxConstraint(-bound, bound, rhp.X[1:, 1])
        r = solve(scene, program=rhp)
    except Exception as e:  # a row, not the end of the table
        return dict(error=f"{type(e).__name__}: {str(e).splitlines()[0]}",
                    wall=time.perf_counter() - t)
    wall = time.perf_counter() - t
    T = np.asarray(r.trajectory, float)
    return dict(status=r.status, verified=verify(scene, r.trajectory, r.displacements()).feasible,
                y=float(np.abs(T[1:, 1]).max()), sum_d=r.sum_d, wall=wall)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("scenes", nargs="*", help="only the cases of these scenes")
    args = ap.parse_args(argv)
    print("| scene | robot | bound on abs(y) (m) | status | verifier | max abs(y) after the "
          "start (m) | sum d | wall (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, robot, bound in CASES:
        if args.scenes and name not in args.scenes:
            continue
        row = run_case(name, robot, bound)
        b = "none" if bound is None else f"{bound:g}"
        if "error" in row:
            print(f"| {name} | {robot} | {b} | {row['error']} | | | | {row['wall']:.2f} |")
            continue
        print(f"| {name} | {robot} | {b} | {row['status']} | "
              f"{'feasible' if row['verified'] else 'infeasible'} | {row['y']:.6f} | "
              f"{row['sum_d']:.4f} | {row['wall']:.2f} |")


if __name__ == "__main__":
    main()
