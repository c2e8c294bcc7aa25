"""The independent verifier's verdict written into a Result (its only way to become feasible)."""

import time
from collections.abc import Callable

import numpy as np

from mdmp_drake.result import FEASIBLE, INFEASIBLE, Result
from mdmp_drake.verify import Verification


def record_verdict(result: Result, check_plan: Callable[..., Verification]) -> Verification:
    """Check the result's path and displacements with ``check_plan(trajectory, displacements)``
    (a ``Verifier``'s ``verify`` on the scene); set its violations, feasible flag and status
    (feasible or infeasible), add the time to its verify timing."""
    t = time.perf_counter()
    check = check_plan(np.asarray(result.trajectory, float), result.displacements())
    result.timings.verify_s += time.perf_counter() - t
    result.violations = [v.to_dict() for v in check.violations]
    result.feasible = bool(check.feasible)
    result.status = FEASIBLE if check.feasible else INFEASIBLE
    return check
