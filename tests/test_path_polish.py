"""The displacement polish on the joint polish's path (``pipeline.polish_on_path``)."""

import dataclasses

import pytest

from mdmp_drake import scenes, solve
from mdmp_drake.verify import verify

#: Recorded sums are the same floats the Result's sum d is computed from; 1e-12 only absorbs
#: the order of the weighted sum.
SUM_TOL = 1e-12


@pytest.fixture(scope="module")
def doorway():
    return scenes.load("doorway")


def _verified(scene, r) -> bool:
    """The independent verifier's verdict on the Result's path and displacements."""
    return verify(scene, r.trajectory,
                  {o.name: o.displacement for o in r.obstacles if o.d > 0}).feasible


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
    assert _verified(doorway, r)


def test_not_run_without_the_joint_polish(doorway):
    r = solve(doorway, seed=0, joint=False)
    assert r.refinement.joint is None
    assert r.refinement.path_polish is None


#: The joint polish's displacements shrunk by this factor: lower sum d, but the displaced
#: obstacles then overlap the path, so the verifier must reject the plan.
SHRINK = 0.9


def test_a_rejected_joint_plan_is_repaired_on_its_path(doorway, monkeypatch):
    from mdmp_drake import pipeline

    real = pipeline.joint_polish

    def shrunk(*args, **kwargs):
        jr = real(*args, **kwargs)
        return dataclasses.replace(jr, displacements={
            n: SHRINK * d for n, d in jr.displacements.items()})

    monkeypatch.setattr(pipeline, "joint_polish", shrunk)
    r = solve(doorway, seed=0)
    joint, pp = r.refinement.joint, r.refinement.path_polish
    assert joint is not None and joint.kept is False
    assert "joint polish not kept (verifier rejected it)" in r.message
    assert joint.sum_d < r.sum_d_polish
    assert pp is not None and pp.kept
    assert r.sum_d < r.sum_d_polish
    assert abs(r.sum_d - pp.sum_d) < SUM_TOL
    assert r.status == "feasible"
    assert _verified(doorway, r)


def test_no_repair_when_the_joint_plan_is_kept(doorway):
    r = solve(doorway, seed=0)
    assert r.refinement.joint.kept
    assert "rejected joint path" not in r.message
