"""Generated scenes (``benchmarks/fuzz.py --seed 0``) that ended failed or infeasible, each
as generated, at the fuzz caps (``planner.max_steps: 80``,
``refinement.max_increments: 60``)."""

import pytest

from mdmp_drake import verify
from mdmp_drake.guide import robot_footprint
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pinned import covered_radius, hit_at_every_angle, pinned_obstacles
from mdmp_drake.pipeline import solve
from mdmp_drake.planning import PlanningOptions, plan
from mdmp_drake.result import Result

# Scene 57 of the seed-0 fuzz run: the goal lies beside a rotate-only polygon (not in it at its
# pose), which the straight approach overlaps; the robot is held 0.29 m from the goal at the
# polygon's edge. With the penalty halved once per 20-step window it was still held there when
# the 80-step cap came.
HELD_BESIDE_THE_GOAL = """
name: held_beside_the_goal
robot: {model: dct, geometry: [!Disc {radius: 0.0657}]}
start: [1.0481, 1.1424, 0.8898]
goal: [-0.7171, 0.5255, 2.8870]
workspace: [-1.1176, 1.4280, -0.0551, 1.3017]
obstacles:
  - {name: o0, mode: rotate, pose: [-0.7171, 0.5255, -1.0693], weight: 3.6150, geometry: [
      !Polygon {vertices: [[0.0870, 0.2282], [-0.1130, 0.2206], [-0.2631, 0.1071],
                           [-0.2891, -0.0447], [0.1854, 0.1855]]}]}
  - {name: o1, mode: translate, pose: [0.2105, 0.7537, -0.6565], weight: 7.1641, geometry: [
      !Polygon {vertices: [[0.0465, -0.0255], [0.0080, 0.0481], [-0.0419, 0.0311]]}]}
planner: {max_steps: 80, horizon: 12}
refinement: {max_increments: 60, samples: 16}
"""

# Scene 44: the goal inside a translate polygon; the robot is held 0.13 m from the goal for a
# whole 20-step window before the first halving, and the cap came 0.059 m from the goal.
HELD_AT_THE_GOAL = """
name: held_at_the_goal
robot: {model: dct, geometry: [!Disc {radius: 0.0834}]}
start: [-1.2094, 0.0630, -0.7666]
goal: [1.8347, 0.1895, 0.0000]
workspace: [-1.3398, 2.0338, -0.1228, 1.1204]
obstacles:
  - {name: o0, mode: rotate, pose: [1.0287, -0.0332, -1.9000], weight: 2.2309, geometry: [
      !Disc {radius: 0.0393},
      !Polygon {vertices: [[-0.0247, -0.0182], [0.0140, -0.0270], [0.0300, -0.0073],
                           [0.0302, 0.0063], [0.0058, 0.0298], [-0.0036, 0.0301],
                           [-0.0273, 0.0142]], offset: [-0.0446, -0.0367, 0.4827]}]}
  - {name: o1, mode: fixed, pose: [-1.0314, 0.2204, 0.9359], weight: 3.9826,
     geometry: [!Disc {radius: 0.0559}]}
  - {name: o2, mode: translate, pose: [1.7688, 0.1757, -3.0295], weight: 2.9008, geometry: [
      !Polygon {vertices: [[-0.1512, -0.0629], [-0.0276, -0.0959], [0.0648, -0.0915],
                           [0.1328, 0.0721], [-0.1957, 0.0173]]}]}
planner: {max_steps: 80, horizon: 21}
refinement: {max_increments: 60, samples: 16}
"""


def _cut_within(p, steps: int) -> bool:
    """Whether the overlap penalty was cut below 1/4 within ``steps`` of its first cut."""
    scales = [s.overlap_scale for s in p.steps]
    first = next(k for k, v in enumerate(scales) if v < 1.0)
    return any(v < 0.25 for v in scales[first:first + steps + 1])


def test_robot_held_beside_the_goal_reaches_it_within_the_cap():
    scene = load_scene_string(HELD_BESIDE_THE_GOAL)
    p = plan(scene)
    assert p.status == "reached", p.message
    # Near the goal the stall checks look at 5-step windows and cut the penalty by 4: the next
    # cut after the first comes within one short window, not a whole 20-step one.
    assert _cut_within(p, PlanningOptions().stall_window // 4)
    r = solve(scene, seed=0)
    assert r.status == "feasible", r.message
    assert verify(scene, r.trajectory, r.displacements()).feasible


def test_robot_held_at_a_goal_inside_an_obstacle_reaches_it_within_the_cap():
    p = plan(load_scene_string(HELD_AT_THE_GOAL))
    assert p.status == "reached", p.message


# The goal at the pivot of a rotate-only bar (scene 10 of the run, reduced): the bar covers the
# disc of radius 0.05 about its pivot at every angle, and the robot stands on it at the goal.
GOAL_ON_A_PIVOT = """
name: goal_on_a_pivot
robot: {model: dct, geometry: [!Disc {radius: 0.1}]}
start: [-1.0, 0, 0]
goal: [0.8, 0.02, 0]
workspace: [-1.5, 1.5, -1, 1]
obstacles:
  - {name: bar, mode: rotate, pose: [0.8, 0.0, 0.3], geometry: [!Box {size: [0.6, 0.1]}]}
planner: {max_steps: 80}
refinement: {max_increments: 60}
"""


def test_covered_radius_of_a_bar_and_of_a_pivot_outside():
    bar = load_scene_string(GOAL_ON_A_PIVOT).obstacles[0]
    # A polygon's distances are exact: half the bar's width.
    assert covered_radius(bar) == pytest.approx(0.05, abs=1e-12)
    beside = load_scene_string(HELD_BESIDE_THE_GOAL).obstacles[0]
    assert covered_radius(beside) == 0.0, "its polygon does not contain its pivot"


def test_goal_on_the_pivot_of_a_rotate_only_bar_is_infeasible_before_planning():
    scene = load_scene_string(GOAL_ON_A_PIVOT)
    assert pinned_obstacles(scene) == [("bar", "the robot at the goal")]
    r = solve(scene, seed=0)
    assert r.status == "infeasible"
    assert "bar overlaps the robot at the goal at every angle" in r.message
    assert not r.steps, "nothing was planned"
    assert Result.from_dict(r.to_dict()).status == "infeasible"


def test_goal_beside_the_pivot_is_not_pinned():
    """0.16 m from the pivot the robot (radius 0.1) clears the 0.05 m disc the bar covers at
    every angle: the bar is no proof, and the solve goes on to plan."""
    scene = load_scene_string(GOAL_ON_A_PIVOT.replace("goal: [0.8, 0.02, 0]",
                                                      "goal: [0.8, 0.16, 0]"))
    assert pinned_obstacles(scene) == []
    p = plan(scene)
    assert p.status == "reached", p.message


def test_rotate_only_bar_pinned_by_a_fixed_disc_is_infeasible_before_planning():
    """A fixed disc 0.03 m from the bar's pivot overlaps the 0.05 m disc the bar covers at
    every angle (scene 41 of the run had such a pair): Definition 1 wants every obstacle clear
    of fixed geometry, so no plan is feasible."""
    scene = load_scene_string(GOAL_ON_A_PIVOT.replace("goal: [0.8, 0.02, 0]",
                                                      "goal: [0.8, 0.6, 0]").replace(
        "geometry: [!Box {size: [0.6, 0.1]}]}",
        "geometry: [!Box {size: [0.6, 0.1]}]}\n"
        "  - {name: peg, mode: fixed, pose: [0.8, -0.06, 0], geometry: [!Disc {radius: 0.03}]}"))
    assert pinned_obstacles(scene) == [("bar", "fixed peg")]
    r = solve(scene, seed=0)
    assert r.status == "infeasible" and "bar overlaps fixed peg at every angle" in r.message


def test_two_rotate_only_bars_whose_covered_discs_overlap_are_infeasible():
    """Pivots 0.06 m apart, each bar covering 0.05 m about its own at every angle (scene 1 of
    the run had such a pair): they overlap whatever their angles; 0.12 m apart they may not."""
    bar = "geometry: [!Box {size: [0.6, 0.1]}]}"
    pair = (f"  - {{name: a, mode: rotate, pose: [0.0, 0.5, 0], {bar}\n"
            f"  - {{name: b, mode: rotate, pose: [X, 0.5, 1.0], {bar}")
    text = GOAL_ON_A_PIVOT.replace("goal: [0.8, 0.02, 0]", "goal: [1.0, -0.5, 0]")
    text = text[:text.index("  - {name: bar")] + pair + text[text.index("\nplanner"):]
    near = load_scene_string(text.replace("X", "0.06"))
    assert pinned_obstacles(near) == [("a", "rotate-only b"), ("b", "rotate-only a")]
    assert solve(near, seed=0).status == "infeasible"
    assert pinned_obstacles(load_scene_string(text.replace("X", "0.12"))) == []


def test_offset_disc_around_the_goal_is_pinned_though_it_misses_the_pivot():
    """A disc of radius 0.1 whose centre turns 0.15 m about a pivot on the goal: it never covers
    the pivot (covered radius 0), but the robot (radius 0.1) at the goal meets it at every
    angle; 0.25 m out it does not."""
    def scene(offset: float):
        return load_scene_string(GOAL_ON_A_PIVOT.replace("goal: [0.8, 0.02, 0]",
                                                         "goal: [0.8, 0.0, 0]").replace(
            "geometry: [!Box {size: [0.6, 0.1]}]",
            f"geometry: [!Disc {{radius: 0.1, offset: [{offset}, 0, 0]}}]"))
    near = scene(0.15)
    assert covered_radius(near.obstacles[0]) == 0.0
    assert hit_at_every_angle(near.obstacles[0], robot_footprint(near, near.goal))
    assert pinned_obstacles(near) == [("bar", "the robot at the goal")]
    far = scene(0.25)
    assert not hit_at_every_angle(far.obstacles[0], robot_footprint(far, far.goal))
    assert pinned_obstacles(far) == []
