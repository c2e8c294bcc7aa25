"""The bundled scenes that model the examples of the paper, and the claims made about them.

Every scene loads, describes itself, and solves to a plan that the independent verifier accepts.
Beyond feasibility, the comparisons the paper draws are checked on our reconstructions:

- the L-shaped robot displaces less in total when displacements are heavily penalised than when
  it takes the shortest path (paper Fig. 1 (b), (c));
- with the dct robot, the solution that moves fewer obstacles displaces more in total (paper
  Fig. C): minimum displacement does not imply the minimum number moved;
- the exact rectangles need no more rotation than their bounding discs (paper Fig. "rot").

Solves are shared through module-scoped fixtures and run one at a time. The L-shaped robot's
runs skip the optimisation polishes (the paper's refinement alone): with a non-disc robot the path
is held as thousands of welded robot copies and the polishes take minutes.
"""

import dataclasses as dc
import math

import numpy as np
import pytest

import mdmp_drake.scenes as mut
from mdmp_drake.discs import scene_with_disc_covers, shape_polygon
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve, weighted_sum
from mdmp_drake.refinement import RefinementProgram, polish
from mdmp_drake.scene import Box, Disc
from mdmp_drake.verify import verify
from mdmp_drake.world import World

PAPER_SCENES = ["ias_dct_few", "ias_dct_less", "ias_lshape_heavy", "ias_lshape_short",
                "rotation_discs", "rotation_exact", "sofa"]
IAS_SCENES = ["ias_dct_few", "ias_dct_less", "ias_lshape_heavy", "ias_lshape_short"]
LSHAPE_SCENES = ["ias_lshape_heavy", "ias_lshape_short"]

# Solve settings per scene: the L-shaped robot's runs use the paper's refinement alone.
SOLVE_KWARGS = {name: {"polish_result": False, "joint": False} for name in LSHAPE_SCENES}


# ------------------------------------------------------------------------------------------------
# Loading
# ------------------------------------------------------------------------------------------------


def test_bundled():
    assert set(PAPER_SCENES) <= set(mut.names())


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_load(name):
    scene = mut.load(name)  # runs the geometry check as well
    assert scene.name == name
    assert load_scene_string(scene.to_yaml()) == scene


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_file_starts_with_a_description_naming_the_figure(name):
    lines = mut.path(name).read_text().splitlines()
    header = []
    for line in lines:
        if not line.startswith("#"):
            break
        header.append(line)
    assert len(header) >= 3
    assert "Fig." in " ".join(header)


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_obstacles_start_apart(name):
    world = World(mut.load(name), robot_copies=0)
    assert [c for c in world.obstacle_contacts(0.0) if c.distance < 0] == []


@pytest.mark.parametrize("name", IAS_SCENES)
def test_ias_variants_share_the_ias_layout(name):
    ias, scene = mut.load("ias"), mut.load(name)
    assert scene.obstacles == ias.obstacles
    assert scene.workspace == ias.workspace
    assert scene.start == ias.start and scene.goal == ias.goal


@pytest.mark.parametrize("name", LSHAPE_SCENES)
def test_lshape_robot(name):
    robot = mut.load(name).robot
    assert robot.model == "body_velocity"
    bar, leg = robot.geometry
    assert isinstance(bar, Box) and isinstance(leg, Box)
    # The two boxes form an L: the leg stands on the rear end of the bar, sharing its corner.
    pb, pl = shape_polygon(bar), shape_polygon(leg)
    assert pb[:, 0].min() == pytest.approx(pl[:, 0].min())
    assert pb[:, 1].min() == pytest.approx(pl[:, 1].min())
    assert pl[:, 1].max() > pb[:, 1].max() + 0.1


def test_lshape_runs_differ_only_in_weights():
    short, heavy = mut.load("ias_lshape_short"), mut.load("ias_lshape_heavy")
    assert heavy.weights.M_i > 10 * short.weights.M_i
    assert dc.replace(heavy, name="x", weights=short.weights) == dc.replace(short, name="x")


def test_dct_runs_differ_only_in_weights():
    few, less = mut.load("ias_dct_few"), mut.load("ias_dct_less")
    assert few.weights != less.weights
    assert dc.replace(few, name="x", weights=less.weights) == dc.replace(less, name="x")


def test_rotation_scenes_are_one_problem():
    """rotation_discs is rotation_exact with its blocks covered by four bounding discs each."""
    exact, discs = mut.load("rotation_exact"), mut.load("rotation_discs")
    assert all(o.mode == "rotate" for o in exact.obstacles + discs.obstacles)
    assert dc.replace(discs, name="x", obstacles=[]) == dc.replace(exact, name="x", obstacles=[])
    covered = scene_with_disc_covers(exact, count=4)
    for ob_d, ob_c in zip(discs.obstacles, covered.obstacles, strict=True):
        assert ob_d.pose == ob_c.pose and ob_d.name == ob_c.name
        got = sorted((d.offset[0], d.offset[1], d.radius) for d in ob_d.geometry)
        want = sorted((d.offset[0], d.offset[1], d.radius) for d in ob_c.geometry)
        assert np.array(got) == pytest.approx(np.array(want), abs=2e-4)
        # Rounded up, never down: the discs still contain the block.
        assert all(g[2] >= w[2] for g, w in zip(got, want, strict=True))


def test_rotation_blocks_need_turning():
    """Upright, each block leaves less than the robot's diameter at both ends; the turn that
    clears an end is about 0.41 rad."""
    scene = mut.load("rotation_exact")
    (robot,) = scene.robot.geometry
    half_band = (scene.workspace[3] - scene.workspace[2]) / 2
    for ob in scene.obstacles:
        (box,) = ob.geometry
        half_len, half_wid = box.size[0] / 2, box.size[1] / 2
        assert half_band - half_len < 2 * robot.radius
        turn = next(a for a in np.linspace(0, 1, 10001)
                    if half_len * math.cos(a) + half_wid * math.sin(a)
                    <= half_band - 2 * robot.radius)
        assert 0.3 < turn < 0.5


def test_sofa_rows_block_the_room():
    scene = mut.load("sofa")
    (robot,) = scene.robot.geometry
    assert isinstance(robot, Disc)
    ymin, ymax = scene.workspace[2:]
    for x in (-1.0, 1.0):
        row = sorted((o for o in scene.obstacles if o.pose[0] == x), key=lambda o: o.pose[1])
        assert len(row) == 2
        spans = [(o.pose[1] - o.geometry[0].size[0] / 2, o.pose[1] + o.geometry[0].size[0] / 2)
                 for o in row]
        gaps = [spans[0][0] - ymin, spans[1][0] - spans[0][1], ymax - spans[1][1]]
        assert all(0 < g < 2 * robot.radius for g in gaps)


# ------------------------------------------------------------------------------------------------
# Solving
# ------------------------------------------------------------------------------------------------

_RESULTS: dict = {}


def solved(name: str):
    """The Result of the scene, solved once per test session."""
    if name not in _RESULTS:
        _RESULTS[name] = solve(mut.load(name), **SOLVE_KWARGS.get(name, {}))
    return _RESULTS[name]


@pytest.mark.parametrize("name", PAPER_SCENES)
def test_solves_to_a_verified_plan(name):
    result = solved(name)
    assert result.reached_goal, result.message
    assert result.feasible, result.message
    assert result.status == "feasible"
    assert result.moved >= 1
    assert result.sum_d > 0


def test_heavy_penalty_displaces_less_than_the_shortest_path():
    """Paper Fig. 1: sum d 12.12 with displacements heavily penalised, 18.52 for the shortest
    path (their geometry; ours differs, the ordering is the claim)."""
    short, heavy = solved("ias_lshape_short"), solved("ias_lshape_heavy")
    assert heavy.feasible and short.feasible
    assert heavy.sum_d < short.sum_d


def test_minimum_displacement_is_not_the_minimum_number_moved():
    """Paper Fig. C: 7 obstacles moved for sum d 1.32 against 10 for sum d 1.05."""
    few, less = solved("ias_dct_few"), solved("ias_dct_less")
    assert few.feasible and less.feasible
    assert few.moved < less.moved
    assert few.sum_d > less.sum_d


#: How far apart (relative) the exact and the disc solves' sum d may end: each solve ends in a
#: local optimum of the polishes from its own plan, and SNOPT's iteration-limited solves move
#: with the last bits of the linear algebra (rotation_exact: 1.063 and 1.095 on two x86-64
#: CPUs with the same wheels; rotation_discs 1.093 and 1.085).
LOCAL_OPTIMUM_SPREAD = 0.05


def test_exact_rectangles_need_no_more_rotation_than_bounding_discs():
    """Paper Fig. "rot": 0.98 rad exact against 1.01 rad with spheres. The covers contain the
    blocks, so the discs' plan is a plan for the blocks, and the polish on the blocks from it
    turns them no further; the exact solve from its own plan ends within the spread."""
    exact, discs = solved("rotation_exact"), solved("rotation_discs")
    assert exact.feasible and discs.feasible
    assert exact.moved == 2 and discs.moved == 2
    blocks = mut.load("rotation_exact")
    polished = polish(RefinementProgram(blocks, discs.trajectory), discs.displacements())
    assert polished.success, polished.message
    assert verify(blocks, discs.trajectory, polished.displacements).feasible
    assert weighted_sum(blocks, polished.displacements) <= discs.sum_d + 1e-6
    assert exact.sum_d <= discs.sum_d * (1 + LOCAL_OPTIMUM_SPREAD)


def test_rotation_plan_clears_the_blocks_for_the_discs_too():
    """The covers contain the blocks: a plan on the discs is a plan for the blocks."""
    from mdmp_drake.verify import verify

    result = solved("rotation_discs")
    check = verify(mut.load("rotation_exact"), result.trajectory, result.displacements())
    assert check.feasible


def test_sofa_moves_the_four_sofas_of_the_rows():
    """Paper Fig. "world": a 4-sofa solution."""
    result = solved("sofa")
    moved = {o.name for o in result.obstacles if o.d > 0}
    assert {n for n in moved if n.startswith("sofa_")} == {
        "sofa_west_3seat", "sofa_west_2seat", "sofa_east_2seat", "sofa_east_3seat"}
