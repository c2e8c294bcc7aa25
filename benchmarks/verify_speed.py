"""Verifier speed, in CPU seconds of this process (steadier than wall time on a shared machine).

Cases:

- ``weave_35``: one ``verify`` of the 6.4 m weaving path of a 0.2 m disc through 35 obstacles
  (``mdmp_drake.generate.weave_case``, the case ``tests/test_verify.py`` checks); budget
  WEAVE_BUDGET_S.
- ``crossing_N``: one ``verify`` of the straight 6 m crossing of ``clutter_scene(N)`` (N = 35 and
  1,000), every disc in the robot's band pushed sideways until it clears the robot by 2 mm (and
  the discs those would then overlap taken out of the scene): a feasible plan.
- ``ias_solve``: the verifier's share of a whole default ``solve`` of the ``ias`` scene, seed 0:
  every ``Verifier.verify`` call of the solve, with the number of calls and of path checks
  actually run (a kept verdict runs none); budget SOLVE_SHARE_BUDGET_S.

Prints min / median / max over the runs and writes JSON (default
benchmarks/out/verify_speed.json); exit code 1 when a median exceeds its budget.

    python benchmarks/verify_speed.py --runs 5
"""

import argparse
import dataclasses as dc
import importlib
import json
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from mdmp_drake import scenes, solve
from mdmp_drake.generate import clutter_scene, weave_case
from mdmp_drake.result import write_atomic

vmod = importlib.import_module("mdmp_drake.verify")

#: Target for one verification of the weave case, CPU seconds.
WEAVE_BUDGET_S = 1.0
#: Target for the verifier's share of one default ias solve, CPU seconds.
SOLVE_SHARE_BUDGET_S = 0.25
#: Clearance left between the robot and each disc pushed out of its band (m).
PUSH_CLEARANCE = 2e-3


def crossing_case(n: int):
    """clutter_scene(n) less the discs that the pushed ones below would meet, its straight
    crossing (1 cm knots), and the displacements that push every disc the robot's band meets
    sideways (away from the path) until it clears the robot by PUSH_CLEARANCE (of two that
    would then meet, the second is taken out too)."""
    scene = clutter_scene(n, seed=0)
    robot_r = scene.robot.geometry[0].radius
    centres = np.array([ob.pose[:2] for ob in scene.obstacles], float)
    radii = np.array([ob.geometry[0].radius for ob in scene.obstacles])
    need = robot_r + radii + PUSH_CLEARANCE
    pushed = (np.abs(centres[:, 0]) < 3.0 + need) & (np.abs(centres[:, 1]) < need)
    to = centres.copy()
    to[pushed, 1] = np.where(centres[pushed, 1] >= 0, 1.0, -1.0) * need[pushed]
    gap = (np.hypot(*(to[:, None, :] - to[None, :, :]).transpose(2, 0, 1))
           - radii[:, None] - radii[None, :])
    dropped = np.zeros(len(radii), bool)
    for i in np.flatnonzero(pushed):  # of two pushed discs that would meet, keep the first
        if (gap[i, :i] < PUSH_CLEARANCE)[pushed[:i]].any():
            pushed[i], dropped[i] = False, True
    met = ((gap[pushed] < PUSH_CLEARANCE).any(axis=0) & ~pushed) | dropped
    kept = [ob for ob, m in zip(scene.obstacles, met, strict=True) if not m]
    disp = {ob.name: [0.0, float(to[i, 1] - centres[i, 1])]
            for i, ob in enumerate(scene.obstacles) if pushed[i]}
    return (dc.replace(scene, obstacles=kept), np.linspace(scene.start, scene.goal, 601), disp)


class _Spy:
    """CPU time and calls of every Verifier.verify and Verifier.check_path while installed."""

    def __init__(self):
        self.cpu, self.calls, self.paths = 0.0, 0, 0

    def __enter__(self):
        self._verify, self._path = vmod.Verifier.verify, vmod.Verifier.check_path
        spy, verify, check_path = self, self._verify, self._path

        def timed(self, *args, **kwargs):
            t = time.process_time()
            try:
                return verify(self, *args, **kwargs)
            finally:
                spy.cpu += time.process_time() - t
                spy.calls += 1

        def counted(self, *args, **kwargs):
            spy.paths += 1
            return check_path(self, *args, **kwargs)

        vmod.Verifier.verify, vmod.Verifier.check_path = timed, counted
        return self

    def __exit__(self, *exc):
        vmod.Verifier.verify, vmod.Verifier.check_path = self._verify, self._path


def one_verify(case) -> tuple[float, dict]:
    scene, path, disp = case
    t = time.process_time()
    result = vmod.verify(scene, path, disp)
    return time.process_time() - t, {"feasible": bool(result.feasible), "checks": result.checks}


def ias_share() -> tuple[float, dict]:
    scene = scenes.load("ias")
    with _Spy() as spy:
        r = solve(scene, seed=0)
    return spy.cpu, {"feasible": r.status == "feasible", "calls": spy.calls,
                     "path_checks": spy.paths, "sum_d": r.sum_d}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--out", default="benchmarks/out/verify_speed.json")
    args = ap.parse_args()
    weave, small, large = weave_case(), crossing_case(35), crossing_case(1000)
    cases = {"weave_35": (lambda: one_verify(weave), WEAVE_BUDGET_S),
             "crossing_35": (lambda: one_verify(small), None),
             "crossing_1000": (lambda: one_verify(large), None),
             "ias_solve": (ias_share, SOLVE_SHARE_BUDGET_S)}
    rows, ok = [], True
    print(f"{'case':<14}{'runs':>5}{'min s':>8}{'median s':>10}{'max s':>8}  details")
    for name, (run, budget) in cases.items():
        times, details = [], {}
        for _ in range(max(1, args.runs)):
            t, details = run()
            times.append(t)
        row = {"case": name, "runs": len(times), "min_s": min(times),
               "median_s": statistics.median(times), "max_s": max(times), "budget_s": budget,
               **details}
        ok &= budget is None or row["median_s"] <= budget
        rows.append(row)
        print(f"{name:<14}{row['runs']:>5}{row['min_s']:>8.3f}{row['median_s']:>10.3f}"
              f"{row['max_s']:>8.3f}  {details}")
    meta = {"python": platform.python_version(), "machine": platform.machine(),
            "clock": "process CPU time"}
    write_atomic(Path(args.out), json.dumps({"meta": meta, "rows": rows}, indent=1) + "\n")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
