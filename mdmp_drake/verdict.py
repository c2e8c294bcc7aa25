"""The independent verifier's verdict written into a Result (its only way to become feasible)."""

import time

import numpy as np

from mdmp_drake.result import FEASIBLE, INFEASIBLE, Result
from mdmp_drake.scene import Scene
from mdmp_drake.verify import Verification, verify


def record_verdict(scene: Scene, result: Result) -> Verification:
    """Verify the result's path and displacements on ``scene``; set its violations, feasible
    flag and status (feasible or infeasible), add the time to its verify timing."""
    t = time.perf_counter()
    check = verify(scene, np.asarray(result.trajectory), result.displacements())
    result.timings.verify_s += time.perf_counter() - t
    result.violations = [v.to_dict() for v in check.violations]
    result.feasible = bool(check.feasible)
    result.status = FEASIBLE if check.feasible else INFEASIBLE
    return check
