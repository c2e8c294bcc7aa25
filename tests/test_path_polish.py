"""The displacement polish on the joint polish's path (``pipeline.polish_on_path``)."""

import pytest

from mdmp_drake import scenes, solve
from mdmp_drake.verify import verify

#: Recorded sums are the same floats the Result's sum d is computed from; 1e-12 only absorbs
#: the order of the weighted sum.
SUM_TOL = 1e-12


@pytest.fixture(scope="module")
def doorway():
    return scenes.load("doorway")


def test_runs_after_a_kept_joint_polish_and_never_raises_sum_d(doorway):
    r = solve(doorway, seed=0)
    joint, pp = r.refinement.joint, r.refinement.path_polish
    assert joint is not None and joint.kept
    assert pp is not None and pp.success
    assert pp.sum_d is not None
    if pp.kept:
        assert pp.sum_d < joint.sum_d
        assert abs(r.sum_d - pp.sum_d) < SUM_TOL
        assert "polish on the joint path: sum d" in r.message
    else:
        assert abs(r.sum_d - joint.sum_d) < SUM_TOL
    assert r.status == "feasible"
    check = verify(doorway, r.trajectory,
                   {o.name: o.displacement for o in r.obstacles if o.d > 0})
    assert check.feasible


def test_not_run_without_the_joint_polish(doorway):
    r = solve(doorway, seed=0, joint=False)
    assert r.refinement.joint is None
    assert r.refinement.path_polish is None
