"""The global guide route (mdmp_drake.guide) and the planner following it."""

import math

import numpy as np
import pytest

from mdmp_drake import hard_scenes, verify
from mdmp_drake.guide import Guide, blocking_radius
from mdmp_drake.pipeline import solve
from mdmp_drake.result import FAILED, FEASIBLE
from mdmp_drake.scene import Box, Disc


def test_building_map_with_walls_longer_than_the_horizon_solves_feasible():
    scene = hard_scenes.building_scene()
    guide = Guide.build(scene)
    straight = math.dist(scene.start[:2], scene.goal[:2])
    assert guide.route_length(scene.start) > 1.5 * straight, "the route doubles back"
    r = solve(scene)
    assert r.status == FEASIBLE, r.message
    assert verify(scene, r.trajectory, r.displacements()).feasible
    T = np.asarray(r.trajectory)
    assert T[:, 1].max() > 6.5 and T[:, 1].min() < 1.5, "over the first wall, under the second"


def test_walled_off_goal_is_reported_unreachable_with_the_cause():
    scene = hard_scenes.walled_off_scene()
    assert not Guide.build(scene).reachable(scene.start)
    r = solve(scene)
    assert r.status == FAILED
    assert "the goal is unreachable: no route through the fixed geometry" in r.message
    assert len(r.trajectory) == 1, "nothing is planned towards a goal proved unreachable"


def test_a_gap_narrower_than_the_robot_is_unreachable_and_a_wider_one_is_not(make_scene):
    def scene(gap):
        half = (2.0 - gap) / 2  # two wall pieces across a 2 m high workspace, a gap between
        return make_scene(obstacles="\n".join(
            f"  - {{name: w{k}, mode: fixed, pose: [0, {y}, 0], "
            f"geometry: [!Box {{size: [0.2, {half}]}}]}}"
            for k, y in enumerate((-1 + half / 2, 1 - half / 2))))
    # The robot is a disc of radius 0.2: a 0.3 m gap is closed, a 0.6 m gap is open.
    assert not Guide.build(scene(0.3)).reachable([-1.5, 0, 0])
    assert Guide.build(scene(0.6)).reachable([-1.5, 0, 0])


def test_target_is_the_goal_in_sight_and_a_carrot_on_the_route_otherwise(make_scene):
    open_floor = Guide.build(make_scene(start="[2, 2, 0]", goal="[10.5, 6, 0]",
                                        workspace="[0, 12, 0, 8]"))
    assert np.array_equal(open_floor.target([2, 2, 0], 2.0), [10.5, 6])
    guide = Guide.build(hard_scenes.building_scene())
    carrot = guide.target([2, 2, 0], 2.0)
    assert not np.array_equal(carrot, guide.goal)
    assert guide.in_sight([2, 2], carrot)
    assert guide.route_length(carrot) < guide.route_length([2, 2])


def test_movable_obstacles_make_the_route_dearer_but_do_not_block_it(make_scene):
    free = Guide.build(make_scene())
    cluttered = Guide.build(make_scene(
        obstacles="  - {name: o, pose: [0, 0, 0], geometry: [!Box {size: [0.4, 2.0]}]}"))
    assert cluttered.reachable([-1.5, 0, 0])
    start = cluttered.index([-1.5, 0])
    assert cluttered.cost_to_go[start] > free.cost_to_go[start]
    assert cluttered.geodesic[start] == pytest.approx(free.geodesic[start])


@pytest.mark.parametrize("shapes, radius", [
    ([Disc(0.2)], 0.2),
    ([Disc(0.2, [0.05, 0.0, 0.0])], 0.15),
    ([Disc(0.15), Box([0.8, 0.1], [0.35, 0.0, 0.0])], 0.15),
    ([Box([0.6, 0.4])], 0.2),
])
def test_blocking_radius_is_a_disc_the_robot_contains(shapes, radius):
    assert blocking_radius(shapes) == pytest.approx(radius)



def test_geodesic_searched_on_first_use_is_the_field_ignoring_movable_obstacles(make_scene):
    from mdmp_drake import guide as mut

    scene = make_scene(obstacles=(
        "  - {name: w, mode: fixed, pose: [0, 0.3, 0], geometry: [!Box {size: [0.2, 1.4]}]}\n"
        "  - {name: m, pose: [0, -0.75, 0], geometry: [!Disc {radius: 0.25}]}"))
    guide = Guide.build(scene)
    assert guide._geodesic is None  # not searched while building
    unweighted = mut._dijkstra(guide.blocked, np.ones_like(guide.weight),
                               guide.index(guide.goal), guide.cell)
    np.testing.assert_array_equal(guide.geodesic, unweighted)
    assert guide.geodesic is guide._geodesic  # kept
    start = guide.index(scene.start)
    assert guide.cost_to_go[start] > guide.geodesic[start]  # the movable disc made it dearer
