"""The holonomic multi-start NLP and its seeds of the joint polish (mdmp_drake.global_joint,
refinement.global_starts)."""

import dataclasses as dc

import numpy as np
import pytest
import shapely

from mdmp_drake import global_joint as mut
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.planning import robot_system
from mdmp_drake.scene import SceneError

#: Clearance (m) every pair of a clear result keeps: the NLP's margin less SHORTFALL.
CLEAR = mut.MARGIN - mut.SHORTFALL  # the least of the two bounds (obstacle pairs)

# A wide disc straight across the corridor and a small one beside it: going straight costs
# pushing the wide disc aside; the cheap plan bends round it and nudges the small one.
SCENE = """
name: global_two
robot: {model: dct, geometry: [!Disc {radius: 0.2}]}
start: [-1.5, 0.0, 0.0]
goal: [1.5, 0.0, 0.0]
workspace: [-2.0, 2.0, -1.2, 1.2]
planner: {goal_angle_tolerance: 3.2, rounds: 1}
obstacles:
  - {name: wide, pose: [0.0, 0.05, 0.0], geometry: [!Disc {radius: 0.45}]}
  - {name: small, pose: [0.0, -0.75, 0.0], geometry: [!Disc {radius: 0.12}]}
"""


@pytest.fixture(scope="module")
def scene():
    return load_scene_string(SCENE)


@pytest.fixture(scope="module")
def program(scene):
    return mut.HolonomicProgram(scene, robot_system(scene))


def test_starts_asked_names_bad_values(scene):
    assert mut.starts_asked(scene, None) == 0
    assert mut.starts_asked(scene, 5) == 5
    for bad in (-1, mut.MAX_STARTS + 1, 2.5, True, "4"):
        with pytest.raises(ValueError, match="global_starts"):
            mut.starts_asked(scene, bad)
    with pytest.raises(SceneError, match="global_starts"):
        load_scene_string(SCENE + "refinement: {global_starts: -3}\n")


def test_start_guesses_are_deterministic_and_differ(program):
    a, b = program.start_guess(3, 7), program.start_guess(3, 7)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(program.start_guess(4, 7), a)
    # A random route on this two-obstacle scene is one of few (above or below the wide disc),
    # so two seeds may give the same one; over five seeds they differ.
    assert len({program.start_guess(3, s).tobytes() for s in range(7, 12)}) > 1
    assert not np.array_equal(program.start_guess(4, 8), program.start_guess(4, 7))


def test_jacobian_matches_finite_differences(program):
    z = program.start_guess(2, 0)
    rows = (program.robot_pairs, program.obstacle_pairs)
    values, jac = program.distances(z, *rows)
    h = 1e-7
    for c in (0, 5, program.nz - 4, program.nz - 1):
        e = np.zeros(program.nz)
        e[c] = h
        fd = (program.distances(z + e, *rows, jacobian=False)[0] - values) / h
        # The distances are piecewise smooth; 1e-5 allows the finite difference's own error.
        np.testing.assert_allclose(jac[:, c], fd, rtol=0, atol=1e-5, err_msg=f"column {c}")


def test_a_clear_result_keeps_every_pair_apart(program):
    h = program.solve(program.start_guess(0, 0))
    assert h.feasible, h.status
    z = program.join(h.path, np.array([h.displacements.get(program.scene.obstacles[i].name,
                                                           np.zeros(2)) for i in program.free]))
    values, _ = program.distances(z, program.robot_pairs, program.obstacle_pairs,
                                  jacobian=False)
    assert values.min() >= CLEAR - mut.ZERO * 2  # dropped displacements are below ZERO
    steps = np.linalg.norm(np.diff(h.path, axis=0), axis=1)
    assert steps.max() <= program.step * (1 + 1e-6)


@pytest.fixture(scope="module")
def single(scene):
    return solve(scene, global_starts=0)


@pytest.fixture(scope="module")
def global_run(scene):
    return solve(scene, global_starts=4)


def test_global_starts_beat_the_single_solve_verified(single, global_run):
    assert single.status == "feasible" and global_run.status == "feasible"
    assert global_run.feasible and not global_run.violations
    assert global_run.sum_d < single.sum_d - 0.05, (single.sum_d, global_run.sum_d)
    kept = [r for r in global_run.refinement.joint_starts if r.kept]
    assert len(kept) == 1 and kept[0].message.startswith("global"), kept
    assert "global starts:" in global_run.message


def test_global_starts_are_deterministic(scene, global_run):
    again = solve(scene, global_starts=4)
    assert again.sum_d == global_run.sum_d
    assert [o.displacement for o in again.obstacles] == \
        [o.displacement for o in global_run.obstacles]


def test_rotating_obstacles_stay_put_in_the_nlp(scene):
    turned = dc.replace(scene, obstacles=[dc.replace(scene.obstacles[0], mode="rotate"),
                                          scene.obstacles[1]])
    hp = mut.HolonomicProgram(turned, robot_system(turned))
    assert [turned.obstacles[i].name for i in hp.free] == ["small"]


def test_cli_takes_global_starts_and_names_bad_values(capsys):
    from mdmp_drake.cli import build_parser

    assert build_parser().parse_args(["solve", "--global-starts", "8"]).global_starts == 8
    for bad in ("-1", "257", "x"):
        with pytest.raises(SystemExit):
            build_parser().parse_args(["solve", "--global-starts", bad])
        assert "--global-starts" in capsys.readouterr().err


def test_a_box_robot_is_its_circumscribed_disc(scene):
    box = load_scene_string(SCENE.replace("[!Disc {radius: 0.2}]", "[!Box {size: [0.3, 0.4]}]"))
    hp = mut.HolonomicProgram(box, robot_system(box))
    # Half the box's diagonal, sqrt(0.15^2 + 0.2^2) = 0.25 m.
    assert hp.r == pytest.approx(0.25, abs=1e-12)
    values, jac = hp.distances(hp.start_guess(1, 0), hp.robot_pairs, hp.obstacle_pairs)
    assert np.all(np.isfinite(values)) and jac.shape == (len(values), hp.nz)


def _clearances(program, h):
    """Every pair's distance of a result (constrained or not)."""
    z = program.join(h.path, np.array([h.displacements.get(program.scene.obstacles[i].name,
                                                           np.zeros(2)) for i in program.free]))
    return program.distances(z, program.robot_pairs, program.obstacle_pairs, jacobian=False)[0]


@pytest.fixture(scope="module")
def ipopt_result(scene):
    hp = mut.HolonomicProgram(scene, robot_system(scene), solver="ipopt")
    return hp, hp.solve(hp.start_guess(1, 0))


def test_ipopt_clears_every_pair(ipopt_result):
    hp, h = ipopt_result
    assert h.feasible, h.status
    assert "ipopt" in h.status
    assert _clearances(hp, h).min() >= CLEAR - mut.ZERO * 2  # as for SNOPT's result above
    # The wide disc blocks the straight line: something moves or the path bends round it.
    assert h.sum_d > 0 or np.abs(h.path[:, 1]).max() > 0.3


def test_ipopt_is_deterministic(scene, ipopt_result):
    hp, h = ipopt_result
    again = mut.HolonomicProgram(scene, robot_system(scene), solver="ipopt").solve(
        hp.start_guess(1, 0))
    np.testing.assert_array_equal(again.path, h.path)
    assert again.sum_d == h.sum_d


def test_eps_schedule_ends_clear_at_the_last_smoothing(scene, program):
    smooth = mut.HolonomicProgram(scene, robot_system(scene), eps=(0.1, 0.01, 1e-3))
    h = smooth.solve(smooth.start_guess(1, 0))
    assert h.feasible, h.status
    assert _clearances(smooth, h).min() >= CLEAR - mut.ZERO * 2
    # On this scene the two basins are far apart (about 0.1 m of displacement; see SCENE):
    # the smooth start must not end in a worse one than the plain solve.
    plain = program.solve(program.start_guess(1, 0))
    assert h.sum_d <= plain.sum_d + 0.01, (h.sum_d, plain.sum_d)


def test_bad_solver_or_eps_is_named(scene):
    with pytest.raises(ValueError, match="solver"):
        mut.HolonomicProgram(scene, robot_system(scene), solver="cplex")
    for bad in ((), (0.1, 0.0), (-1e-3,)):
        with pytest.raises(ValueError, match="eps"):
            mut.HolonomicProgram(scene, robot_system(scene), eps=bad)


def test_a_result_the_robot_follows_is_its_own_verified_plan(scene, program):
    from mdmp_drake.verify import verify

    h = program.solve(program.start_guess(0, 0))
    assert h.feasible
    system = robot_system(scene)
    s = mut.as_seed(scene, system, np.array([scene.start, scene.goal], float), h)
    assert s.plan is not None  # the dct disc moves sideways: it follows any such path
    # The rollout through the robot's own step passes through every knot of the path.
    for p in h.path:
        assert np.linalg.norm(s.trajectory[:, :2] - p, axis=1).min() <= 1e-6
    v = verify(scene, s.trajectory, {n: list(d) for n, d in s.plan.items()})
    assert v.feasible, v.violations[:3]


def test_worker_processes_give_the_same_results(scene, program):
    guesses = [program.start_guess(k, 3) for k in range(3)]
    labels = [f"s{k}" for k in range(3)]
    here = mut.solve_starts(program, guesses, labels, workers=1)
    pooled = mut.solve_starts(program, guesses, labels, workers=2)
    assert [h.label for h in pooled] == labels
    for a, b in zip(here, pooled, strict=True):
        np.testing.assert_array_equal(a.path, b.path)
        assert a.sum_d == b.sum_d and a.feasible == b.feasible and a.status == b.status
        assert a.displacements.keys() == b.displacements.keys()


def test_random_routes_run_from_start_to_goal_and_repeat_for_a_seed(scene, program):
    a = mut.random_route(scene, np.random.default_rng(4))
    b = mut.random_route(scene, np.random.default_rng(4))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_allclose(a[0], scene.start[:2], atol=1e-12)
    np.testing.assert_allclose(a[-1], scene.goal[:2], atol=1e-12)
    # Starts k not a multiple of ROUTE_EVERY follow such a route: their knots lie on it.
    k = mut.ROUTE_EVERY + 1
    P, D = program.split(program.start_guess(k, 0))
    route = shapely.LineString(mut.random_route(scene, np.random.default_rng((0, k, 1))))
    assert max(route.distance(shapely.Point(p)) for p in P) < 1e-9
    assert np.all(D == 0)  # no initial push (PUSH = 0)
