"""Robustness of ``solve``: random valid scenes, impossible goals, solver trouble, determinism,
and atomic output.

The property test draws scenes from ``mdmp_drake.fuzz_scenes`` (the generator of the fuzz
benchmark) through Hypothesis: whatever the scene, ``solve`` returns a Result with a known
status, says why when it is not feasible, and never calls a plan feasible that the independent
verifier rejects.
"""

import dataclasses as dc
import json
import os
import re
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, assume, event, given, note, settings
from hypothesis import strategies as st
from pydrake.autodiffutils import AutoDiffXd
from pydrake.solvers import SolutionResult

from mdmp_drake import fuzz_scenes, scenes
from mdmp_drake.loader import load_scene_string
from mdmp_drake.pipeline import solve
from mdmp_drake.planning import PlanningOptions, RecedingHorizonProgram, plan
from mdmp_drake.refinement import RefinementProgram
from mdmp_drake.result import STATUSES, Result, StepRecord, write_atomic
from mdmp_drake.scene import Polygon
from mdmp_drake.verify import verify
from mdmp_drake.world import World, internal_name

#: Random scenes per property test; each solve is capped (fuzz_scenes.MAX_STEPS, MAX_INCREMENTS)
#: to a few seconds.
MAX_EXAMPLES = 15


def check_result(scene, result: Result) -> None:
    """The contract of ``solve`` on any valid scene."""
    assert isinstance(result, Result)
    assert result.status in STATUSES, result.status
    assert result.scene["hash"] == scene.content_hash()
    if result.status != "feasible":
        assert result.message, f"status {result.status} without a message"
        assert result.feasible is False
    else:
        assert result.feasible is True
        check = verify(scene, result.trajectory, result.displacements())
        assert check.feasible, (
            f"solve said feasible but the verifier rejects it: {check.violations}")
    # The result serialises to strict JSON and reads back.
    back = Result.from_dict(json.loads(result.to_json()))
    assert back.status == result.status


# ------------------------------------------------------------------------------------------------
# Random valid scenes
# ------------------------------------------------------------------------------------------------


# No shrinking: a failing example is printed in full (its scene YAML, through note()), and shrinking
# a failure re-solves hundreds of scenes (minutes).
@settings(max_examples=MAX_EXAMPLES, deadline=None, derandomize=True, database=None,
          phases=(Phase.explicit, Phase.generate),
          suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(fz=fuzz_scenes.scenes())
def test_generated_scenes(fz):
    note(fz.text)
    scene = load_scene_string(fz.text)  # valid by construction: a refusal is a bug
    result = solve(scene, seed=0)
    event(f"layout {fz.layout}")
    event(f"status {result.status}")
    check_result(scene, result)


BASE = """
name: special
robot:
  model: dct
  geometry: [!Disc {{radius: 0.2}}]
start: {start}
goal: {goal}
workspace: [-2, 2, -1, 1]
obstacles: {obstacles}
planner: {{max_steps: 80}}
refinement: {{max_increments: 60}}
"""

SPECIAL = {
    "no_obstacles": dict(start="[-1.5, 0, 0]", goal="[1.5, 0.3, 0.5]", obstacles="[]"),
    "start_is_goal": dict(start="[0.3, -0.2, 0.1]", goal="[0.3, -0.2, 0.1]", obstacles="""
  - {name: a, pose: [1.0, 0, 0], geometry: [!Disc {radius: 0.3}]}"""),
    "start_is_goal_inside_obstacle": dict(start="[0, 0, 0]", goal="[0, 0, 0]", obstacles="""
  - {name: a, pose: [0.1, 0, 0], geometry: [!Box {size: [0.4, 0.4]}]}"""),
    "goal_inside_movable": dict(start="[-1.5, 0, 0]", goal="[1.0, 0, 0]", obstacles="""
  - {name: a, pose: [1.0, 0.05, 0], geometry: [!Disc {radius: 0.35}]}"""),
    "goal_inside_rotating": dict(start="[-1.5, 0, 0]", goal="[1.0, 0, 0]", obstacles="""
  - {name: a, mode: rotate, pose: [1.0, 0.1, 0.3], geometry: [!Box {size: [0.6, 0.2]}]}"""),
    "overlapping_obstacles": dict(start="[-1.5, 0, 0]", goal="[1.5, 0, 0]", obstacles="""
  - {name: a, pose: [0, 0, 0], geometry: [!Disc {radius: 0.3}]}
  - {name: b, pose: [0.2, 0.1, 0.4], geometry: [!Box {size: [0.4, 0.3]}]}
  - {name: c, mode: rotate, pose: [-0.1, -0.2, 0],
     geometry: [!Polygon {vertices: [[-0.2, -0.1], [0.2, -0.1], [0, 0.2]]}]}"""),
    "rotating_disc_in_the_way": dict(start="[-1.5, 0, 0]", goal="[1.5, 0, 0]", obstacles="""
  - {name: a, mode: rotate, pose: [0, 0, 0], geometry: [!Disc {radius: 0.9}]}"""),
    "fixed_polygon_beside_the_path": dict(start="[-1.5, 0, 0]", goal="[1.5, 0, 0]", obstacles="""
  - {name: wedge, mode: fixed, pose: [0, 0.5, 0],
     geometry: [!Polygon {vertices: [[0.25, 0], [0.2388, 0.0739], [0.2063, 0.1412]]}]}"""),
    "fixed_and_movable": dict(start="[-1.5, 0, 0]", goal="[1.5, 0, 0]", obstacles="""
  - {name: wall, mode: fixed, pose: [0, 0.6, 0], geometry: [!Box {size: [0.4, 0.8]}]}
  - {name: a, pose: [0, -0.3, 0], geometry: [!Disc {radius: 0.3}]}"""),
}


@pytest.mark.parametrize("case", sorted(SPECIAL))
def test_special_scenes(case):
    scene = load_scene_string(BASE.format(**SPECIAL[case]), source=case)
    result = solve(scene, seed=0)
    check_result(scene, result)
    if case.startswith("start_is_goal"):
        assert result.reached_goal and len(result.trajectory) == 1
    if case == "no_obstacles":
        assert result.status == "feasible", result.message
        assert result.displacements() == {}


# A robot disc and a fixed pillar of the same radius, the pillar {y} m off the straight line from
# start to goal, in open space: the robot only has to go round it.
PILLAR = """
name: pillar
robot: {{model: dct, geometry: [!Disc {{radius: {r}}}]}}
start: [-1, 0, 0]
goal: [1, 0, 0]
workspace: [-1.5, 1.5, -1, 1]
obstacles:
  - {{name: pillar, mode: fixed, pose: [0, {y}, 0], geometry: [!Disc {{radius: {r}}}]}}
"""


def test_small_fixed_pillar_near_the_line():
    scene = load_scene_string(PILLAR.format(r=0.08, y=0.01))
    result = solve(scene, seed=0)
    check_result(scene, result)
    assert result.status == "feasible", result.message


def test_fixed_pillar_on_the_line():
    scene = load_scene_string(PILLAR.format(r=0.05, y=0))
    p = plan(scene)
    assert p.status == "reached", p.message


# The goal lies inside a movable disc: the disc must be pushed off the goal (0.47 m at most).
GOAL_IN_DISC = """
name: goal_in_disc
robot: {model: dct, geometry: [!Disc {radius: 0.2}]}
start: [-1.5, 0, 0]
goal: [1.0, 0, 0]
workspace: [-2, 2, -1, 1]
obstacles:
  - {name: bin, pose: [1.0, 0.05, 0], geometry: [!Disc {radius: 0.35}]}
"""


def test_goal_inside_a_movable_disc():
    scene = load_scene_string(GOAL_IN_DISC)
    result = solve(scene, seed=0)
    check_result(scene, result)
    assert result.reached_goal, result.message
    assert result.status == "feasible", result.message


# The robot stands still (start == goal) over one end of a bar that turns about its centre: the
# bar clears the robot once turned by asin(0.25 / 0.3) = 0.985 rad.
STAND_IN_BAR = """
name: stand_in_a_bar
robot: {model: dct, geometry: [!Disc {radius: 0.2}]}
start: [0, 0, 0]
goal: [0, 0, 0]
workspace: [-1, 1, -1, 1]
obstacles:
  - {name: bar, mode: rotate, pose: [0.3, 0, 0], geometry: [!Box {size: [0.6, 0.1]}]}
refinement: {max_increments: 60}
"""
# A door hanging from a pivot 5 cm above the robot's straight path: no rotation frees it.
HANGING_DOOR = """
name: hanging_door
robot:
  model: dct
  geometry: [!Disc {radius: 0.1}]
  limits: {lower: [0, 0, 0], upper: [0.1, 0, 0]}
start: [-1, 0, 0]
goal: [1, 0, 0]
workspace: [-1.5, 1.5, -1, 1]
obstacles:
  - {name: door, mode: rotate, pose: [0, 0.05, 0],
     geometry: [!Box {size: [0.1, 0.6], offset: [0, -0.3, 0]}]}
refinement: {max_increments: 60}
"""


def test_refinement_sees_a_one_state_path():
    scene = load_scene_string(STAND_IN_BAR)
    program = RefinementProgram(scene, np.array([scene.start], float))
    assert program.conflicts(), "the robot overlaps the bar at its only state"


@pytest.mark.parametrize("text", [
    pytest.param(STAND_IN_BAR, id="stand_in_bar"),
    pytest.param(HANGING_DOOR, id="door"),
])
def test_rotations_stay_within_half_a_turn(text):
    scene = load_scene_string(text)
    result = solve(scene, seed=0)
    check_result(scene, result)
    for ob in result.obstacles:
        if ob.mode == "rotate":
            assert abs(ob.displacement[0]) <= np.pi, (ob.name, ob.displacement)
    if scene.name == "stand_in_a_bar":
        assert result.status == "feasible", result.message


# ------------------------------------------------------------------------------------------------
# A goal that no displacement frees
# ------------------------------------------------------------------------------------------------

WALLED_OFF = """
name: walled_off
robot:
  model: dct
  geometry: [!Disc {{radius: 0.2}}]
start: [-1.5, 0, 0]
goal: [1.5, 0, 0]
workspace: [-2, 2, -1, 1]
obstacles:
  - {{name: wall, mode: fixed, pose: [0.5, 0, 0], geometry: [!Box {{size: [0.2, 1.98]}}]}}
{extra}
planner: {{max_steps: 80}}
refinement: {{max_increments: 60}}
"""


@pytest.mark.parametrize("extra", [
    "",
    "  - {name: crate, pose: [0, 0, 0], geometry: [!Disc {radius: 0.3}]}",
], ids=["wall_only", "wall_and_crate"])
def test_goal_behind_a_fixed_wall(extra):
    """A fixed wall across the corridor (gaps of 1 cm, the robot is 0.4 m wide)."""
    scene = load_scene_string(WALLED_OFF.format(extra=extra))
    result = solve(scene, seed=0)
    check_result(scene, result)
    assert result.status in ("failed", "infeasible")
    assert not result.reached_goal
    assert "planning phase" in result.message
    assert max(x for x, _, _ in result.trajectory) < 0.5 - 0.1 - 0.2 + 1e-3, "crossed the wall"


# ------------------------------------------------------------------------------------------------
# Solver trouble
# ------------------------------------------------------------------------------------------------


def test_one_major_iteration():
    scene = scenes.load("one_obstacle")
    result = solve(scene, seed=0, planning_options=PlanningOptions(major_iterations=1))
    check_result(scene, result)
    assert result.solver.major_iterations == 1
    assert result.steps and isinstance(result.steps, list)
    for rec in result.steps:
        assert isinstance(rec, StepRecord)
        assert isinstance(rec.status, str) and rec.status
        assert isinstance(rec.attempts, list) and rec.attempts


def test_ipopt_iteration_limit_is_an_early_stop():
    scene = scenes.load("one_obstacle")
    rhp = RecedingHorizonProgram(scene, options=PlanningOptions(solver="ipopt",
                                                                major_iterations=1))
    x = np.asarray(scene.start, float)
    rhp.set_initial_state(x)
    res = rhp.solve(rhp.cold_guess(x), "ipopt")
    assert res.get_solution_result() == SolutionResult.kIterationLimit
    assert np.all(np.isfinite(res.GetSolution()))
    ok, status, info = rhp.usable(res, "ipopt")
    assert ok, (status, info)


def _nan_cost(z):
    if z.dtype == object:  # AutoDiffXd
        return AutoDiffXd(np.nan, np.zeros(z[0].derivatives().size))
    return float("nan")


def test_nan_cost_is_a_solver_failure():
    scene = scenes.load("one_obstacle")
    scene = dc.replace(scene, planner=dc.replace(scene.planner, max_steps=10, horizon=8))
    rhp = RecedingHorizonProgram(scene)
    rhp.prog.AddCost(_nan_cost, rhp.X[1])
    p = plan(scene, program=rhp)  # must not raise
    assert p.steps, "no step records"
    assert all(isinstance(r.attempts, list) and r.attempts for r in p.steps)
    if not p.reached_goal:
        assert p.status == "solver_failure", (p.status, p.message, p.steps[0])
        assert "step" in p.message
        assert any(a.split(":")[0] in p.message for a in p.steps[-1].attempts)


# ------------------------------------------------------------------------------------------------
# Determinism
# ------------------------------------------------------------------------------------------------


def test_same_seed_same_result():
    # A generated scene with several movable obstacles between start and goal.
    fz = next(s for s in fuzz_scenes.random_scenes(200, seed=7)
              if s.obstacles >= 4 and s.layout == "across")
    for scene in (scenes.load("two_side_by_side"), load_scene_string(fz.text)):
        a = solve(scene, seed=3)
        b = solve(scene, seed=3)
        assert a.status == b.status
        assert a.trajectory == b.trajectory
        assert a.displacements() == b.displacements()
        assert a.sum_d == b.sum_d


# ------------------------------------------------------------------------------------------------
# Atomic output
# ------------------------------------------------------------------------------------------------

PREVIOUS = '{"previous": true}\n'


class Boom(OSError):
    pass


def _boom(*args, **kwargs):
    raise Boom("injected failure")


class _HalfWriter:
    """A file that writes half of what it is given, then fails."""

    def __init__(self, f):
        self.f = f

    def write(self, data):
        self.f.write(data[: len(data) // 2])
        self.f.flush()
        raise Boom("disk full")

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.f.close()


@pytest.fixture
def result() -> Result:
    r = Result(status="failed", message="x" * 10_000, trajectory=[[0.0, 0.0, 0.0]] * 500)
    r.sum_d = float("inf")  # non-finite values must still give strict JSON
    return r


@pytest.mark.parametrize("where", ["replace", "fsync", "write", "interrupt"])
@pytest.mark.parametrize("previous", [True, False], ids=["previous", "fresh"])
def test_atomic_save(tmp_path, monkeypatch, result, where, previous):
    path = tmp_path / "result.json"
    if previous:
        path.write_text(PREVIOUS)
    expected = Boom
    if where == "replace":
        monkeypatch.setattr(os, "replace", _boom)
    elif where == "fsync":
        monkeypatch.setattr(os, "fsync", _boom)
    elif where == "write":
        real_fdopen = os.fdopen
        monkeypatch.setattr(os, "fdopen", lambda *a, **k: _HalfWriter(real_fdopen(*a, **k)))
    else:
        def interrupt(*args, **kwargs):
            raise KeyboardInterrupt

        monkeypatch.setattr(os, "replace", interrupt)
        expected = KeyboardInterrupt
    with pytest.raises(expected):
        result.save(path)
    monkeypatch.undo()
    if previous:
        assert path.read_text() == PREVIOUS, "the previous result.json was changed"
    else:
        assert not path.exists(), "a partial result.json was left"
    assert sorted(p.name for p in tmp_path.iterdir()) == (["result.json"] if previous else []), (
        "a temporary file was left behind")


def test_atomic_save_succeeds_and_replaces(tmp_path, result):
    path = tmp_path / "result.json"
    path.write_text(PREVIOUS)
    result.save(path)
    data = json.loads(path.read_text(), parse_constant=lambda c: pytest.fail(f"bad JSON {c}"))
    assert data["status"] == "failed" and data["sum_d"] is None
    assert Result.load(path).trajectory == result.trajectory
    assert [p.name for p in tmp_path.iterdir()] == ["result.json"]
    umask = os.umask(0)
    os.umask(umask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~umask


def test_write_atomic_bytes(tmp_path):
    path = write_atomic(tmp_path / "sub" / "blob.bin", b"\x00\x01" * 1000)
    assert path.read_bytes() == b"\x00\x01" * 1000


# ------------------------------------------------------------------------------------------------
# Internal names: distinct user names never collide inside Drake or meshcat
# ------------------------------------------------------------------------------------------------

#: Suffixes the world appends to an obstacle's internal name (bodies, frames, joints, labels).
NAME_SUFFIXES = ["", "_x", "_dx", "_dy", "_dtheta", "_g0", "_g12", "_g0_vis"]
TRICKY_NAMES = ["crate", "crate_x", "crate_dx", "crate_g0", "crate_00005Fx", "crate_00005F",
                "a b", "a_b", "a/b", "a.b", "ü", "_", "__", "x_0", "obstacle_crate"]


@given(a=st.text(min_size=1, max_size=12), b=st.text(min_size=1, max_size=12),
       s=st.sampled_from(NAME_SUFFIXES), t=st.sampled_from(NAME_SUFFIXES))
@settings(max_examples=300, deadline=None, derandomize=True, database=None)
def test_internal_names_never_collide(a, b, s, t):
    assume((a, s) != (b, t))
    assert internal_name(a) + s != internal_name(b) + t
    assert re.fullmatch(r"[A-Za-z0-9_]*", internal_name(a))


def _named_scene(names: list[str]) -> str:
    modes = ["translate", "rotate", "fixed"]
    obstacles = "".join(
        f"\n  - {{name: {json.dumps(n)}, mode: {modes[i % 3]}, pose: [{-1.8 + 0.25 * i}, 0.7, 0],"
        f" geometry: [!Disc {{radius: 0.05}}, !Box {{size: [0.05, 0.05], offset: [0, 0.1, 0]}}]}}"
        for i, n in enumerate(names))
    return BASE.format(start="[-1.5, -0.5, 0]", goal="[1.5, -0.5, 0]", obstacles=obstacles)


def test_tricky_names_build_world_view_and_solve():
    """crate and crate_x once crashed Drake ("already contains a body named
    'obstacle_crate_x'"); every pair of the tricky names builds, draws and solves."""
    from mdmp_drake.visualization.meshcat_view import PlanView, make_meshcat, obstacle_path

    scene = load_scene_string(_named_scene(TRICKY_NAMES))
    World(scene, robot_copies=2)
    PlanView(scene, make_meshcat(port=0))
    assert len({obstacle_path(n) for n in TRICKY_NAMES}) == len(TRICKY_NAMES)
    result = solve(scene, seed=0)
    check_result(scene, result)
    assert [o.name for o in result.obstacles] == TRICKY_NAMES


# ------------------------------------------------------------------------------------------------
# The verifier: what the loader accepts, and any resolution
# ------------------------------------------------------------------------------------------------

PENTAGRAM = [[0, 1], [-0.587785, -0.809017], [0.951057, 0.309017], [-0.951057, 0.309017],
             [0.587785, -0.809017]]


@pytest.mark.parametrize("owner", ["obstacle", "fixed", "robot"])
def test_verifier_refuses_a_star_polygon_built_in_python(owner):
    """A Scene built without the loader: the robot at a star's point was once called clear."""
    scene = load_scene_string(BASE.format(start="[-1.5, 0, 0]", goal="[1.5, 0, 0]", obstacles="""
  - {name: star, mode: translate, pose: [0, 0.45, 0], geometry: [!Disc {radius: 0.1}]}"""))
    star = Polygon(vertices=[[0.3 * x, 0.3 * y] for x, y in PENTAGRAM])
    if owner == "robot":
        scene.robot.geometry = [star]
    else:
        scene.obstacles[0].geometry = [star]
        scene.obstacles[0].mode = "translate" if owner == "obstacle" else "fixed"
    check = verify(scene, [[-1.5, 0, 0], [1.5, 0, 0]], {})
    assert not check.feasible
    assert [v.kind for v in check.violations] == ["bad_input"]
    assert "winds 2 times" in check.violations[0].message


PIN = BASE.format(start="[-1.5, 0, 0]", goal="[1.5, 0, 0]", obstacles="""
  - {name: pin, mode: fixed, pose: [0, 0.5, 0], geometry: [!Disc {radius: 0.01}]}""")
#: Positions of the 2 cm pin across the robot's path (41, as in the report of the defect).
PIN_POSITIONS = np.linspace(-1.0, 1.0, 41)


@pytest.mark.parametrize("resolution", [0.005, 0.5, 5.0, 1000.0])
def test_coarse_resolution_still_sees_a_thin_pin(resolution):
    scene = load_scene_string(PIN)
    path = [[-1.5, 0, 0], [1.5, 0, 0]]
    missed = []
    for x in PIN_POSITIONS:
        scene.obstacles[0].pose = [float(x), 0.1, 0.0]  # on the path: 0.1 m off its axis
        if verify(scene, path, {}, resolution=resolution).feasible:
            missed.append(float(x))
    assert missed == []


# ------------------------------------------------------------------------------------------------
# Planner: a far fixed obstacle does not change the plan
# ------------------------------------------------------------------------------------------------


def _with_fixed(text: str, x: float, y: float) -> str:
    return text.replace("obstacles:\n", f"obstacles:\n- name: far\n  mode: fixed\n  pose: [{x}, "
                        f"{y}, 0.0]\n  geometry:\n  - !Disc {{radius: 0.05}}\n", 1)


@pytest.mark.parametrize("where", [(100.0, 100.0), (2.5, 1.2), (0.0, -1.3), (-1e3, 0.0)])
def test_fixed_obstacle_outside_the_workspace_changes_nothing(where):
    """It once turned one_obstacle's plan from beside the crate (sum y 0.102) to through its
    centre (0.4998)."""
    base = scenes.load("one_obstacle").to_yaml()
    alone = plan(load_scene_string(base))
    far = plan(load_scene_string(_with_fixed(base, *where)))
    np.testing.assert_array_equal(far.trajectory, alone.trajectory)
    assert far.sum_y == alone.sum_y


def test_fixed_obstacle_in_a_far_corner_keeps_the_plan_beside_the_crate():
    """Inside the workspace the constraint stays, but the cold guess no longer changes: the plan
    still passes beside the crate (sum y near the optimum 0.1, not the 0.5 of its centre)."""
    base = scenes.load("one_obstacle").to_yaml()
    far = plan(load_scene_string(_with_fixed(base, 1.9, 0.5)))
    assert far.reached_goal and far.sum_y < PASS_BESIDE_SUM_Y


#: one_obstacle passes beside the crate at sum y 0.102; through its centre is 0.4998.
PASS_BESIDE_SUM_Y = 0.2


# ------------------------------------------------------------------------------------------------
# Result files and Result.from_dict: untrusted input
# ------------------------------------------------------------------------------------------------

WRONG_KINDS = [None, 0.25, -3, "crate", ["crate"], [], {}, True, [[1.0]], {"a": [1]}]


def _leaf_paths(data, prefix=()):
    items = data.items() if isinstance(data, dict) else enumerate(data) \
        if isinstance(data, list) else None
    if items is None:
        yield prefix
        return
    yield prefix
    for k, v in items:
        yield from _leaf_paths(v, (*prefix, k))


@pytest.fixture(scope="module")
def solved_dict() -> dict:
    scene = scenes.load("one_obstacle")
    return solve(scene, seed=0, joint=False).to_dict()


def test_from_dict_raises_only_value_error(solved_dict):
    """Every field, container or leaf, replaced by every wrong kind of value: ValueError or a
    Result whose displacements() works, never a TypeError or the like."""
    import copy

    paths = [p for p in _leaf_paths(solved_dict) if p]
    assert len(paths) > 100
    refused = 0
    for path in paths[:: max(1, len(paths) // 150)]:
        for value in WRONG_KINDS:
            data = copy.deepcopy(solved_dict)
            node = data
            for k in path[:-1]:
                node = node[k]
            node[path[-1]] = copy.deepcopy(value)
            try:
                r = Result.from_dict(data)
            except ValueError:
                refused += 1
                continue
            r.displacements()
            json.loads(r.to_json())
    assert refused > 0


def test_from_dict_round_trip(solved_dict):
    assert Result.from_dict(solved_dict).to_dict() == solved_dict


@pytest.mark.parametrize(("change", "field"), [
    (lambda d: d["obstacles"][0].update(displacement=0.25), "obstacles[0].displacement"),
    (lambda d: d["obstacles"][0].update(name=["crate"]), "obstacles[0].name"),
    (lambda d: d.update(trajectory=[1.0, 2.0]), "trajectory[0]"),
    (lambda d: d["timings"].update(steps=2.5), "timings.steps"),
    (lambda d: d.update(feasible=1), "feasible"),
    (lambda d: d["obstacles"][0].update(mode="rotate"), "obstacles[0].displacement"),
    (lambda d: d["obstacles"].append(dict(d["obstacles"][0])), "obstacles[1].name"),
    (lambda d: d["obstacles"][0].pop("name"), "obstacles[0]"),
])
def test_from_dict_names_the_problem(solved_dict, change, field):
    import copy

    data = copy.deepcopy(solved_dict)
    change(data)
    with pytest.raises(ValueError) as info:
        Result.from_dict(data)
    assert field in str(info.value)


def test_load_refuses_special_and_huge_files(tmp_path, monkeypatch):
    import mdmp_drake.result as result_mod

    fifo = tmp_path / "fifo.json"
    os.mkfifo(fifo)
    for path in (fifo, Path("/dev/zero"), tmp_path):
        with pytest.raises((ValueError, OSError)):
            Result.load(path)
    big = tmp_path / "big.json"
    big.write_text(json.dumps({"message": "x" * 2000}))
    monkeypatch.setattr(result_mod, "MAX_RESULT_BYTES", 1000)
    with pytest.raises(ValueError, match="larger than 1000 bytes"):
        Result.load(big)
    monkeypatch.undo()
    deep = tmp_path / "deep.json"
    for depth in (result_mod.MAX_JSON_DEPTH + 1, 100_000):
        deep.write_text('{"solver": {"x": ' + "[" * depth + "]" * depth + "}}")
        with pytest.raises(ValueError, match="nested more than"):
            Result.load(deep)


def test_fixed_obstacle_beyond_the_horizon_leaves_the_plan():
    """A fixed pillar in the workspace but farther from every state of the path than a horizon
    can reach does not enter the steps' programs (it once moved ias's sum y by 2 %). What is
    left of it there, its unused midpoint variables, moves SNOPT's iterates by round-off,
    which the disc robot's headings (its shape does not depend on them, so they are weakly
    determined) grow to ~2e-4 rad over the last steps; the positions stay within the planner's
    feasibility tolerance (1e-5 m) and the overlaps (sum y) agree to 1e-9."""
    base = scenes.load("ias").to_yaml().replace("workspace: [-3.5, 3.5, -1.5, 1.5]",
                                                "workspace: [-3.5, 3.5, -4.5, 1.5]")
    alone = plan(load_scene_string(base))
    scene = load_scene_string(_with_fixed(base, -3.3, -4.3))
    rhp = RecedingHorizonProgram(scene)
    assert rhp.fixed_constraint is not None
    assert not any(rhp._fixed_in_reach(x) for x in alone.trajectory)
    far = plan(scene, program=rhp)
    assert far.trajectory.shape == alone.trajectory.shape
    np.testing.assert_allclose(far.trajectory[:, :2], alone.trajectory[:, :2], rtol=0,
                               atol=1e-5)
    assert abs(far.sum_y - alone.sum_y) < 1e-9
    # Where it can be reached, it is in the program.
    assert rhp._fixed_in_reach(np.array([-3.0, -2.5, 0.0]))
