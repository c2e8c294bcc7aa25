"""A constraint between consecutive controls through ``solve``: the doorway with
``|u_{k+1}[2] - u_k[2]| <= STEP`` (rad/s) added to its receding-horizon program, solved with and
without the joint polish. The planning phase cannot keep such a constraint where two windows
meet (window t + 1 does not hold u_t); the joint polish can. Each row: status, sum d, whether
the displacement polish on the planned path was kept, and the largest step of u[2].

    python benchmarks/coupled_controls.py            # the code as it is
    python benchmarks/coupled_controls.py --refuse   # that polish refused for the planned path's
                                                     # own breaks (the code before 9fc1f0c)
"""

import argparse

import numpy as np

from mdmp_drake import pipeline, scenes, solve
from mdmp_drake.planning import RecedingHorizonProgram

#: The bound on the change of turn rate between consecutive controls (rad/s); the default
#: doorway plan changes it by up to 0.0196.
STEP = 0.01


def coupled(scene) -> RecedingHorizonProgram:
    rhp = RecedingHorizonProgram(scene)
    for k in range(rhp.U.shape[0] - 1):
        rhp.prog.AddLinearConstraint(rhp.U[k + 1, 2] - rhp.U[k, 2], -STEP, STEP)
    return rhp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--refuse", action="store_true",
                        help="check the added constraints on the polish of the planned path too")
    args = parser.parse_args()
    if args.refuse:
        fixed_path = pipeline._polish_fixed_path

        def refusing(*a, **k):
            return fixed_path(*a, **{**k, "check_terms": True})

        pipeline._polish_fixed_path = refusing
    scene = scenes.load("doorway")
    print("| joint polish | status | sum d | polish kept | max step of u[2] |")
    print("|---|---|---|---|---|")
    for joint in (True, False):
        r = solve(scene, program=coupled(scene), joint=joint)
        step = np.abs(np.diff(np.asarray(r.controls)[:, 2])).max()
        print(f"| {'on' if joint else 'off'} | {r.status} | {r.sum_d:.4f} | "
              f"{'yes' if r.refinement.polish.kept else 'no'} | {step:.4f} |")


if __name__ == "__main__":
    main()
