"""Tests for the joint polish of a robot that is not one centred disc
(``mdmp_drake.swept_clearance`` and its use in ``mdmp_drake.joint``)."""

import math

import numpy as np
import pytest
from pydrake.solvers import MathematicalProgram
from shapely import points as shapely_points
from shapely.geometry import Polygon as ShapelyPolygon

import mdmp_drake.swept_clearance as mut
from mdmp_drake import scenes, solve
from mdmp_drake.geometry import rotation_2d, shape_vertices
from mdmp_drake.scene import Box, Disc, Polygon

#: Dense poses per gap between samples in the soundness check: a robot point moves at most
#: 0.2 m over a step in these cases, so a point of the robot moves under 1 mm between
#: neighbouring dense poses (the check can miss a closer approach by at most half that).
DENSE = 200
#: Floating-point slack (m) of the distance comparisons (shapely's distances are exact up to
#: rounding of coordinates of order 1 m).
ROUND = 1e-9


def _random_geometry(rng):
    """An L-like robot of a box, a convex polygon and a disc, each offset from the origin."""
    box = Box(size=list(rng.uniform(0.05, 0.6, 2)),
              offset=[*rng.uniform(-0.2, 0.2, 2), rng.uniform(-math.pi, math.pi)])
    angles = np.sort(rng.uniform(0, 2 * math.pi, 6))
    radius = rng.uniform(0.05, 0.25)
    poly = Polygon(vertices=(radius * np.c_[np.cos(angles), np.sin(angles)]).tolist(),
                   offset=[*rng.uniform(-0.3, 0.3, 2), rng.uniform(-math.pi, math.pi)])
    disc = Disc(radius=float(rng.uniform(0.02, 0.2)), offset=[*rng.uniform(-0.4, 0.4, 2), 0.0])
    return [box, poly, disc]


def _distance(geometry, poses, obstacle_points) -> np.ndarray:
    """Per obstacle point, its smallest distance to the robot over ``poses`` (polygons by
    shapely, discs in closed form)."""
    pts = shapely_points(obstacle_points)
    out = np.full(len(obstacle_points), np.inf)
    for pose in poses:
        rot = rotation_2d(pose[2])
        for s in geometry:
            if isinstance(s, Disc):
                centre = rot @ np.asarray(s.offset[:2]) + pose[:2]
                d = np.hypot(*(obstacle_points - centre).T) - s.radius
            else:
                local = shape_vertices(s) @ rotation_2d(s.offset[2]).T + s.offset[:2]
                d = ShapelyPolygon(local @ rot.T + pose[:2]).distance(pts)
            out = np.minimum(out, d)
    return out


@pytest.mark.parametrize("kinds", [(Box, Polygon), (Disc,)])
def test_the_sample_clearance_covers_the_path_between_samples(kinds):
    # Random robots (polygons; off-centre discs, whose gap is the tighter one) and steps within
    # the trust region of a random seed step: an obstacle point
    # whose distance to every sample is at least the clearance is never closer than that minus
    # the clearance (margin 0 here) at any pose between them. The bound is not vacuous: some
    # point gets closer by more than a quarter of it (the steps are drawn inside the trust
    # region, mostly shorter than its bound).
    rng = np.random.default_rng(0)
    tightest = 0.0
    for _ in range(15):
        geometry = [g for g in _random_geometry(rng) if isinstance(g, kinds)]
        a = np.array([*rng.uniform(-1, 1, 2), rng.uniform(-math.pi, math.pi)])
        delta = np.array([*rng.uniform(-0.07, 0.07, 2), rng.uniform(-0.1, 0.1)])
        seed = np.array([a, a + delta])
        rho, tau = mut.step_bounds(seed, 0.12, 0.15)
        angle = rng.uniform(0, 2 * math.pi)
        step = np.array([*(rho[0] * rng.uniform(0.8, 1) * np.array([math.cos(angle),
                                                                  math.sin(angle)])),
                         tau[0] * rng.choice([-1, 1])])
        samples = int(rng.integers(1, 5))
        clearance = mut.sample_clearances(geometry, rho, tau, samples, 0.0)[0]
        fractions = np.linspace(0, 1, samples + 1)
        sample_poses = a + fractions[:, None] * step
        dense_poses = a + np.linspace(0, 1, samples * DENSE + 1)[:, None] * step
        obstacle = a[:2] + rng.uniform(-0.8, 0.8, (300, 2))
        at_samples = _distance(geometry, sample_poses, obstacle)
        between = _distance(geometry, dense_poses, obstacle)
        outside = at_samples > 0  # the claim is about points clear of every sample
        assert np.all(between[outside] >= at_samples[outside] - clearance - ROUND)
        tightest = max(tightest, float(np.max((at_samples - between)[outside])) / clearance)
    assert tightest > 0.25


def test_the_step_bounds_hold_the_seed_and_bound_the_motion():
    # The seed steps satisfy the trust region; any step that satisfies it moves at most rho_k
    # and turns at most tau_k. A step at the system's reach gets no translation bound.
    rng = np.random.default_rng(1)
    T = 30
    steps = np.c_[rng.uniform(-0.05, 0.05, (T + 1, 2)), rng.uniform(-0.1, 0.1, T + 1)]
    steps[5, :2] = [0.2, 0.0]  # step 4 at the reach
    X0 = np.cumsum(steps, axis=0)
    rho, tau = mut.step_bounds(X0, 0.2, 0.15)
    assert rho[4] == 0.2 and np.all(rho <= 0.2) and np.all(tau <= 0.15)
    prog = MathematicalProgram()
    X = prog.NewContinuousVariables(T + 1, 3, "x")
    steps = mut.add_step_bounds(prog, X, rho, tau, 0.2)
    assert [len(s) for s in steps] == [1 if r >= 0.2 else 2 for r in rho]
    assert sum(r >= 0.2 for r in rho) == 1

    order = prog.FindDecisionVariableIndices(X.reshape(-1))

    def holds(b, states, tol=1e-12):
        values = np.empty(prog.num_vars())
        values[order] = states.reshape(-1)
        return b.evaluator().CheckSatisfied(prog.GetBindingVariableValues(b, values), tol)

    assert all(holds(b, X0) for s in steps for b in s)
    checked = 0
    for _ in range(2000):
        trial = X0 + rng.uniform(-0.03, 0.03, X0.shape)
        moved = np.hypot(*np.diff(trial[:, :2], axis=0).T)
        turned = np.abs(np.diff(trial[:, 2]))
        for k, s in enumerate(steps):
            if holds(s[0], trial):
                assert turned[k] <= tau[k] * (1 + 1e-9)
            if len(s) > 1 and holds(s[1], trial):
                assert moved[k] <= rho[k] * (1 + 1e-9)
                checked += 1
    assert checked > 1000


def test_step_samples_keep_the_gap():
    geometry = [Box(size=[0.6, 0.15]), Box(size=[0.15, 0.4], offset=[-0.225, 0.125, 0.0])]
    rho = np.array([0.0, 0.02, 0.1118])
    tau = np.array([0.0, 0.02, 0.15])
    s = mut.step_samples(geometry, rho, tau, 0.005, 2, 8)
    assert list(s) == [2, 3, 8]
    gap = mut.sample_clearances(geometry, rho, tau, s, 0.0)
    assert gap[1] <= 0.005 + mut.LEVEL and gap[2] > 0.005  # capped at 8 samples
    with pytest.raises(ValueError, match="samples per step"):
        mut.step_samples(geometry, rho, tau, 0.005, 0, 8)


@pytest.mark.slow
def test_the_lshape_joint_result_is_kept_and_verified():
    # ias_lshape_short: the joint polish's own result (before the polish on its path) is
    # verified and below its seed.
    result = solve(scenes.load("ias_lshape_short"), seed=0)
    assert result.feasible, result.message
    joint = result.refinement.joint
    assert joint.kept, result.message
    assert joint.sum_d < result.sum_d_polish
    # Its result reached the trust bound at some step: the second round ran (kept or not).
    assert "second joint polish" in result.message, result.message


def test_bound_steps_are_the_steps_at_their_trust_bound():
    # A path whose step 2 moves to its octagon's face and step 5 turns to its bound; step 4 at
    # the system's reach (no trust bound there) and the others inside their bounds.
    T = 8
    X0 = np.c_[np.arange(T + 1) * 0.01, np.zeros(T + 1), np.zeros(T + 1)]
    X0[5:, 0] += 0.19  # step 4 at the reach 0.2
    reach, turn = 0.2, 0.3
    rho, tau = mut.step_bounds(X0, reach, turn)
    assert rho[4] == reach and np.all(rho[[0, 1, 2, 3, 5, 6, 7]] < reach)
    assert list(mut.bound_steps(X0, rho, tau, reach, turn)) == []
    X = X0.copy()
    X[3:, 0] += rho[2] * math.cos(math.pi / 8) - 0.01  # step 2 reaches its face along x
    X[6:, 2] += tau[5]  # step 5 turns by its bound
    assert list(mut.bound_steps(X, rho, tau, reach, turn)) == [2, 5]
    X[3:, 0] -= 2 * mut.BOUND_TOL  # just inside the face: not bound
    assert list(mut.bound_steps(X, rho, tau, reach, turn)) == [5]
    assert list(mut.bound_steps(X, rho, np.full(T, turn), reach, turn)) == []  # at the system's


def test_no_second_joint_polish_without_a_bound_step(monkeypatch):
    # pipeline.joint_again solves again only from a result that reached its trust bound.
    from mdmp_drake import pipeline

    def fail(*args, **kwargs):
        raise AssertionError("joint polish called")

    monkeypatch.setattr(pipeline, "joint_polish", fail)
    scene = scenes.load("ias_lshape_short")
    run = pipeline._Run(scene, pipeline.Result())
    current = pipeline.Plan(np.zeros((2, 3)), np.zeros((1, 3)), {"a": np.ones(2)})
    assert pipeline.joint_again(run, current) is current
    run.joint_bound = (3,)
    with pytest.raises(AssertionError, match="joint polish called"):
        pipeline.joint_again(run, current)
