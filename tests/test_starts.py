"""Several guide routes and the multi-start solve (mdmp_drake.guide routes, mdmp_drake.starts)."""

import dataclasses as dc

import numpy as np
import pytest
import shapely

from mdmp_drake import guide as mut_guide
from mdmp_drake import starts as mut
from mdmp_drake.cli import STARTS_RANGE, main
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.planning import PlanningOptions, plan
from mdmp_drake.result import FAILED, FEASIBLE, INFEASIBLE, Result
from mdmp_drake.scene import FIELD_RANGES, Planner, SceneError

#: A 4 x 4 m room split at x = 0 by a fixed wall with two 0.6 m gaps, centred at y = +-1 (the
#: robot's disc is 0.4 m across); the start and the goal face each other across the wall's middle.
TWO_GAPS = """
name: two_gaps
robot: {{model: dct, geometry: [!Disc {{radius: 0.2}}]}}
start: [-1.5, 0, 0]
goal: [1.5, 0, 0]
workspace: [-2, 2, -2, 2]
planner: {{goal_angle_tolerance: 3.2, max_steps: 300}}
obstacles:
  - {{name: top, mode: fixed, pose: [0, 1.65, 0], geometry: [!Box {{size: [0.2, 0.7]}}]}}
  - {{name: mid, mode: fixed, pose: [0, 0, 0], geometry: [!Box {{size: [0.2, 1.4]}}]}}
  - {{name: bottom, mode: fixed, pose: [0, -1.65, 0], geometry: [!Box {{size: [0.2, 0.7]}}]}}
{movable}
"""
#: A movable disc in the upper gap, so that one route pushes it and the other passes free.
UPPER_DISC = "  - {name: plug, pose: [0, 1, 0], geometry: [!Disc {radius: 0.15}]}"


def two_gaps(movable: str = ""):
    return load_scene_string(TWO_GAPS.format(movable=movable))


def crossing_y(line: shapely.LineString) -> float:
    """Where a route crosses the wall's line x = 0."""
    hit = line.intersection(shapely.LineString([(0, -2), (0, 2)]))
    return float(np.asarray(hit.coords if hit.geom_type == "Point" else hit.geoms[0].coords)[0, 1])


def test_routes_take_different_gaps_and_no_repeats():
    scene = two_gaps()
    lines = mut_guide.guide_for(scene).routes(scene.start, 4)
    # Two gaps, each narrower than the band about a route: a third route would repeat one.
    assert len(lines) == 2
    ys = sorted(crossing_y(line) for line in lines)
    assert ys[0] == pytest.approx(-1.0, abs=0.3) and ys[1] == pytest.approx(1.0, abs=0.3)
    for line in lines:
        np.testing.assert_allclose(line.coords[0], scene.start[:2], rtol=0, atol=1e-12)
        np.testing.assert_allclose(line.coords[-1], scene.goal[:2], rtol=0, atol=1e-12)
    assert mut.route_count(scene, 4) == 3  # the field's carrot, then the two routes


def test_no_routes_when_start_is_goal_or_goal_unreachable(make_scene):
    at_goal = make_scene(start="[1.5, 0, 0]")
    assert mut_guide.guide_for(at_goal).routes(at_goal.start, 3) == []
    assert mut.route_count(at_goal, 3) == 1
    walled = make_scene(obstacles="  - {name: w, mode: fixed, pose: [0, 0, 0], "
                                  "geometry: [!Box {size: [0.2, 2.0]}]}")
    assert mut_guide.guide_for(walled).routes(walled.start, 3) == []
    assert mut.route_count(walled, 3) == 1


def test_first_route_avoids_the_movable_obstacle():
    """Route cost is higher inside movable obstacles, so the cheapest route takes the free gap."""
    scene = two_gaps(UPPER_DISC)
    first, second = mut_guide.guide_for(scene).routes(scene.start, 2)
    assert crossing_y(first) < 0 < crossing_y(second)


def test_guide_is_built_once_per_scene_geometry():
    scene = two_gaps()
    g = mut_guide.guide_for(scene)
    assert mut_guide.guide_for(two_gaps()) is g  # an equal scene
    # planner settings and overlap weights do not change the field
    other = dc.replace(scene, planner=dc.replace(scene.planner, max_steps=10),
                       weights=dc.replace(scene.weights, M_i=1.0))
    assert mut_guide.guide_for(other) is g
    assert mut_guide.guide_for(two_gaps(UPPER_DISC)) is not g


def test_route_follower_follows_its_route_with_the_goal_in_sight(make_scene):
    """No fixed geometry: the field's target is the goal itself, the follower's a point of its
    route, which bends round the disc on the straight line."""
    scene = make_scene(obstacles="  - {name: a, pose: [0, 0, 0], geometry: [!Disc {radius: 0.3}]}")
    base = mut_guide.guide_for(scene)
    follower = mut_guide.guide_for(scene, 2)
    assert isinstance(follower, mut_guide.RouteFollower)
    x = np.asarray(scene.start, float)
    np.testing.assert_array_equal(base.target(x, 0.5), base.goal)
    target = follower.target(x, 0.5)
    assert not np.allclose(target, base.goal)
    assert follower.path.distance(shapely.Point(target)) < 1e-9
    before = follower.remaining(x)
    assert before >= np.hypot(*(x[:2] - base.goal)) - 1e-9  # the route is no shorter
    assert follower.remaining(base.goal) == pytest.approx(0.0, abs=1e-9)


def test_planning_follows_each_route_through_its_gap():
    scene = two_gaps()
    lines = mut_guide.guide_for(scene).routes(scene.start, 2)
    for route, line in zip((2, 3), lines, strict=True):
        side = np.sign(crossing_y(line))
        p = plan(scene, options=PlanningOptions(route=route))
        assert p.reached_goal, p.message
        near_wall = p.trajectory[np.abs(p.trajectory[:, 0]) < 0.1]
        assert len(near_wall) and np.all(np.sign(near_wall[:, 1]) == side)


def _result(status: str, sum_d: float, moved: int) -> Result:
    return Result(status=status, feasible=status == FEASIBLE, sum_d=sum_d, moved=moved,
                  message="m")


@pytest.mark.parametrize(("results", "kept"), [
    # the lowest verified sum d; an infeasible one with less does not count
    ([(FEASIBLE, 1.0, 3), (INFEASIBLE, 0.1, 1), (FEASIBLE, 0.5, 4)], 3),
    # ties on sum d: fewer moved; then the lower route
    ([(FEASIBLE, 0.5, 3), (FEASIBLE, 0.5, 2), (FEASIBLE, 0.5, 2)], 2),
    # nothing verified: route 1's
    ([(FAILED, 0.0, 0), (INFEASIBLE, 0.1, 1)], 1),
])
def test_keep_rule(results, kept):
    done = [(_result(*r), 0.1) for r in results]
    r = mut._keep(done, len(done), 1.0)
    assert [s.kept for s in r.starts] == [k + 1 == kept for k in range(len(done))]
    assert r is done[kept - 1][0]
    assert r.message.startswith(f"starts: route {kept} of {len(done)} kept (")
    assert [s.route for s in r.starts] == list(range(1, len(done) + 1))


def test_multi_start_keeps_the_free_gap_and_does_not_depend_on_workers():
    scene = two_gaps(UPPER_DISC)
    serial = solve(scene, starts=3, workers=1)
    pooled = solve(scene, starts=3, workers=2)
    for r in (serial, pooled):
        assert r.status == FEASIBLE, r.message
        assert [s.route for s in r.starts] == [1, 2, 3]
        verified = [s.sum_d for s in r.starts if s.status == FEASIBLE]
        assert r.sum_d == min(verified)
    np.testing.assert_array_equal(serial.trajectory, pooled.trajectory)
    assert [(s.sum_y, s.sum_d, s.moved, s.status, s.kept) for s in serial.starts] == \
        [(s.sum_y, s.sum_d, s.moved, s.status, s.kept) for s in pooled.starts]
    # the route through the lower gap leaves the plug where it is
    assert serial.sum_d == 0.0 and serial.moved == 0
    single = solve(scene)
    assert serial.starts[0].sum_d == single.sum_d and serial.starts[0].sum_y == single.sum_y
    assert Result.from_dict(serial.to_dict()).starts == serial.starts  # through the schema


def test_starts_field_and_flag_ranges(make_scene, capsys):
    assert FIELD_RANGES[Planner]["starts"] == STARTS_RANGE
    with pytest.raises(SceneError, match=r"planner\.starts"):
        make_scene(extra="planner: {starts: 17}")
    with pytest.raises(ValueError, match="starts must be 1 or more"):
        solve(make_scene(), starts=0)
    with pytest.raises(SystemExit) as e:
        main(["solve", "one_obstacle", "--starts", "0"])
    assert e.value.code == 2
    assert "--starts must be 1 to 16, got 0" in capsys.readouterr().err


def test_scene_starts_run_one_multi_start_around_the_closed_loop(monkeypatch):
    """planner.starts in the scene: one multi-start, whose starts each run the closed loop
    with single solves inside (no multi-start within a start or a round)."""
    import mdmp_drake.pipeline as pipeline

    calls = []

    def counted(scene, solve_route, starts, *, workers=None):
        calls.append(starts)
        return mut.multi_start(scene, solve_route, starts, workers=1)

    monkeypatch.setattr(pipeline, "multi_start", counted)
    scene = two_gaps(UPPER_DISC)
    scene = dc.replace(scene, planner=dc.replace(scene.planner, starts=2))
    r = solve(scene)
    assert calls == [2]
    assert [s.route for s in r.starts] == [1, 2]


#: The fuzz benchmark's commonest failure: the goal inside a movable obstacle. The overlap
#: penalty holds the robot at the obstacle's edge until the stall handling lowers it; with one
#: halving per 20-step window this scene hit its 80-step cap 0.38 m from the goal.
GOAL_IN_MOVABLE = """
name: goal_in_movable
robot: {model: dct, geometry: [!Disc {radius: 0.2}]}
start: [-1.0, 0, 0]
goal: [0.5, 0, 0]
workspace: [-1.5, 1.5, -1, 1]
planner: {max_steps: 80}
obstacles:
  - {name: disc, pose: [0.5, 0, 0], geometry: [!Disc {radius: 0.2}]}
"""


def test_goal_inside_a_movable_obstacle_is_reached_within_a_small_step_cap():
    p = plan(load_scene_string(GOAL_IN_MOVABLE))
    assert p.reached_goal, p.message
    scales = [r.overlap_scale for r in p.steps]
    assert scales[0] == 1.0 and min(scales) < 0.5  # it got there by lowering the penalty
