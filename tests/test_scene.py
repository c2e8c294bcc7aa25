"""Tests for ``mdmp_drake.scene``: the schema, the YAML round trip, and every validation rule."""

import math
import time

import numpy as np
import pytest

import mdmp_drake.scene as mut
from mdmp_drake import loader

# A billion-laughs document must be refused in well under this many seconds: the node count stops
# at MAX_YAML_NODES (about 0.1 s of work), while expanding the document would never finish.
BOMB_SECONDS = 2.0

# A valid scene using every shape tag and every obstacle mode; each test below breaks one thing.
BASE = """\
name: base
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.2}
  limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}
  time_step: 0.1
start: [-1.5, 0.0, 0.0]
goal: [1.5, 0.0, 0.0]
workspace: [-2.0, 2.0, -1.0, 1.0]
obstacles:
  - name: crate
    mode: translate
    pose: [0.0, 0.5, 0.0]
    geometry:
      - !Disc {radius: 0.25}
    weight: 1.0
  - name: table
    mode: rotate
    pose: [0.0, -0.5, 0.3]
    geometry:
      - !Box {size: [0.6, 0.3], offset: [0.05, 0.0, 0.1]}
  - name: wedge
    mode: translate
    pose: [0.8, 0.0, 0.0]
    geometry:
      - !Polygon {vertices: [[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]}
  - name: pillar
    mode: fixed
    pose: [-0.8, -0.6, 0.0]
    geometry:
      - !Box {size: [0.2, 0.2]}
"""


def edit(old: str, new: str, text: str = BASE) -> str:
    """``text`` with its single occurrence of ``old`` replaced by ``new``."""
    assert text.count(old) == 1, old
    return text.replace(old, new)


def load_error(text: str, **kwargs) -> mut.SceneError:
    with pytest.raises(mut.SceneError) as info:
        loader.load_scene_string(text, source="case.yaml", **kwargs)
    return info.value


def billion_laughs(levels: int = 9, width: int = 9) -> str:
    lines = ["l0: &l0 [" + ", ".join(["lol"] * width) + "]"]
    for k in range(1, levels + 1):
        lines.append(f"l{k}: &l{k} [" + ", ".join([f"*l{k - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


# ------------------------------------------------------------------------------------------------
# Round trip and defaults
# ------------------------------------------------------------------------------------------------


def test_base_loads():
    scene = loader.load_scene_string(BASE)
    assert [o.name for o in scene.obstacles] == ["crate", "table", "wedge", "pillar"]
    assert [o.mode for o in scene.obstacles] == ["translate", "rotate", "translate", "fixed"]
    assert scene.obstacles[0].geometry == [mut.Disc(radius=0.25)]
    assert scene.obstacles[1].geometry == [mut.Box(size=[0.6, 0.3], offset=[0.05, 0.0, 0.1])]
    assert scene.obstacles[2].geometry == [mut.Polygon(vertices=[[0, 0], [0.3, 0], [0, 0.3]])]
    assert [o.name for o in scene.movable()] == ["crate", "table", "wedge"]


ROUND_TRIP_SCENES = {
    "base": loader.load_scene_string(BASE),
    "defaults": mut.Scene(robot=mut.Robot(geometry=[mut.Disc(radius=0.1)])),
    "everything": mut.Scene(
        name="everything",
        robot=mut.Robot(model="body_velocity",
                        geometry=[mut.Box(size=[0.6, 0.2]),
                                  mut.Box(size=[0.2, 0.4], offset=[0.2, 0.3, 0.0]),
                                  mut.Disc(radius=0.05, offset=[-0.3, 0.0, 1.0]),
                                  mut.Polygon(vertices=[[0, 0], [0.1, 0], [0.1, 0.1], [0, 0.1]],
                                              offset=[0.0, -0.3, -0.5])],
                        limits=mut.Limits(lower=[-1.0, -0.5, -2.0], upper=[1.0, 0.5, 2.0]),
                        time_step=0.05),
        start=[-2.5, -1.0, 0.5], goal=[2.5, 1.0, -3.0], workspace=[-3.0, 3.0, -2.0, 2.0],
        obstacles=[
            mut.Obstacle(name="bar", mode="rotate", pose=[0.0, 0.0, math.pi / 2],
                         geometry=[mut.Box(size=[0.9, 0.1])], weight=2.5, M=50.0),
            mut.Obstacle(name="wall", mode="fixed", pose=[1.0, -1.5, 0.1],
                         geometry=[mut.Box(size=[0.5, 0.2]), mut.Disc(radius=0.1)]),
            mut.Obstacle(name="hex", pose=[-1.0, 1.0, -0.7], weight=0.1,
                         geometry=[mut.Polygon(vertices=[[math.cos(a), math.sin(a)] for a in
                                                         np.linspace(0, 2 * math.pi, 6,
                                                                     endpoint=False)])]),
        ],
        weights=mut.Weights(M_u=[1.0, 2.0, 3.0], M_x=[0.1, 0.0, 0.0], M_i=10.0, M_g=[1, 1, 0]),
        planner=mut.Planner(horizon=5, max_steps=10, goal_tolerance=0.1, goal_angle_tolerance=4.0,
                            solver="ipopt"),
        refinement=mut.Refinement(delta=0.05, samples=4, max_increments=3, seed=11, polish=False),
    ),
    "point": mut.Scene(
        name="point", robot=mut.Robot(model="point", geometry=[mut.Disc(radius=0.1)],
                                      limits=mut.Limits(lower=[-2.0, -2.0], upper=[2.0, 2.0])),
        weights=mut.Weights(M_u=[1.0, 1.0]),
        obstacles=[mut.Obstacle(name="o", pose=[0.5, 0.5, 0.0],
                                geometry=[mut.Disc(radius=0.2)])]),
}


@pytest.mark.parametrize("name", ROUND_TRIP_SCENES)
def test_round_trip(name):
    scene = ROUND_TRIP_SCENES[name]
    mut.validate_scene(scene)
    text = scene.to_yaml()
    back = loader.load_scene_string(text)
    assert back == scene
    assert back.to_yaml() == text
    assert back.content_hash() == scene.content_hash()


def test_round_trip_keeps_shape_types():
    back = loader.load_scene_string(ROUND_TRIP_SCENES["everything"].to_yaml())
    assert [type(s) for s in back.robot.geometry] == [mut.Box, mut.Box, mut.Disc, mut.Polygon]
    assert [type(o.geometry[0]) for o in back.obstacles] == [mut.Box, mut.Box, mut.Polygon]


def test_content_hash_changes_with_content():
    a = loader.load_scene_string(BASE)
    b = loader.load_scene_string(edit("radius: 0.25", "radius: 0.26"))
    assert a.content_hash() != b.content_hash()
    assert len(a.content_hash()) == 64


def test_content_hash_is_the_dump_hash_and_kept_once(monkeypatch):
    import hashlib

    scene = loader.load_scene_string(BASE)
    want = hashlib.sha256(scene.to_yaml().encode()).hexdigest()
    dumps = []
    monkeypatch.setattr(mut.Scene, "to_yaml", lambda self: dumps.append(1) or mut.yaml_dump_typed(
        self))
    mut._HASHES.clear()
    copy = loader.load_scene_string(BASE)  # equal content, another object
    assert scene.content_hash() == want and copy.content_hash() == want
    assert len(dumps) == 1  # the copy's hash was the kept one
    copy.obstacles[0].pose[0] += 0.125  # changed in place: dumped again, another hash
    assert copy.content_hash() != want and len(dumps) == 2
    assert copy.content_hash() == hashlib.sha256(mut.yaml_dump_typed(copy).encode()).hexdigest()


def test_defaults_filled():
    scene = loader.load_scene_string("robot:\n  geometry: [!Disc {radius: 0.1}]\n")
    default = mut.Scene()
    assert scene.name == "scene"
    assert scene.robot.model == "dct"
    assert scene.robot.limits is None
    assert scene.robot.time_step == 0.1
    assert scene.robot.geometry == [mut.Disc(radius=0.1, offset=[0.0, 0.0, 0.0])]
    assert (scene.start, scene.goal, scene.workspace) == (default.start, default.goal,
                                                          default.workspace)
    assert scene.obstacles == []
    assert scene.weights == mut.Weights()
    assert scene.planner == mut.Planner()
    assert scene.refinement == mut.Refinement()


def test_obstacle_defaults_filled():
    scene = loader.load_scene_string(edit("    mode: fixed\n", ""))
    pillar = scene.obstacles[3]
    assert (pillar.mode, pillar.weight, pillar.M) == ("translate", 1.0, None)
    scene = loader.load_scene_string(edit("    pose: [0.0, 0.5, 0.0]\n", "").replace(
        "{radius: 0.25}", "{radius: 0.25, offset: [0.0, 0.5, 0.0]}"))
    assert scene.obstacles[0].pose == [0.0, 0.0, 0.0]


def test_control_limits_and_overlap_weight():
    scene = loader.load_scene_string(edit("  limits: {lower: [-0.1, -0.05, -0.3], upper: "
                                       "[0.1, 0.05, 0.3]}\n", ""))
    lo, hi = scene.control_limits()
    np.testing.assert_array_equal(lo, mut.DEFAULT_LIMITS["dct"][0])
    np.testing.assert_array_equal(hi, mut.DEFAULT_LIMITS["dct"][1])
    scene = loader.load_scene_string(edit("weight: 1.0", "weight: 1.0\n    M: 7.0"))
    assert scene.overlap_weight(scene.obstacles[0]) == 7.0
    assert scene.overlap_weight(scene.obstacles[1]) == scene.weights.M_i


def test_untagged_mapping_is_a_disc():
    """As in yaml_load_typed (and in to_yaml's output), an untagged shape mapping is a Disc."""
    scene = loader.load_scene_string(edit("!Disc {radius: 0.25}", "{radius: 0.25}"))
    assert scene.obstacles[0].geometry == [mut.Disc(radius=0.25)]


def test_collinear_polygon_vertices_accepted():
    scene = loader.load_scene_string(edit("[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]",
                                       "[[0.0, 0.0], [0.15, 0.0], [0.3, 0.0], [0.0, 0.3]]"))
    assert len(scene.obstacles[2].geometry[0].vertices) == 4


def test_infinite_control_limit_refused():
    """An unbounded limit once passed and then crashed the planner: limits are finite and at most
    MAX_CONTROL."""
    err = load_error(edit("upper: [0.1, 0.05, 0.3]", "upper: [.inf, 0.05, 0.3]"))
    assert err.field == "robot.limits.upper[0]"
    err = load_error(edit("lower: [-0.1, -0.05, -0.3]", "lower: [-0.1, -2000.0, -0.3]"))
    assert err.field == "robot.limits.lower[1]"


def test_start_in_a_movable_obstacle_accepted():
    """The robot may start inside a movable obstacle: the planner pushes it away."""
    loader.load_scene_string(edit("start: [-1.5, 0.0, 0.0]", "start: [0.0, 0.5, 0.0]"))


def test_check_geometry_off():
    text = edit("start: [-1.5, 0.0, 0.0]", "start: [-0.8, -0.6, 0.0]")  # inside the pillar
    assert load_error(text).field == "start"
    loader.load_scene_string(text, check_geometry=False)


# ------------------------------------------------------------------------------------------------
# Validation rules: each case breaks BASE once and names the field
# ------------------------------------------------------------------------------------------------

SHAPE0 = "obstacles[0].geometry[0]"
BOX = "obstacles[1].geometry[0]"
POLY = "obstacles[2].geometry[0]"

CASES = [
    # Numbers that are not finite.
    ("nan_radius", "radius: 0.25", "radius: .nan", f"{SHAPE0}.radius"),
    ("inf_radius", "radius: 0.25", "radius: .inf", f"{SHAPE0}.radius"),
    ("nan_box_size", "size: [0.6, 0.3]", "size: [.NaN, 0.3]", f"{BOX}.size[0]"),
    ("inf_offset", "offset: [0.05, 0.0, 0.1]", "offset: [0.05, -.inf, 0.1]", f"{BOX}.offset[1]"),
    ("nan_vertex", "[0.3, 0.0], [0.0, 0.3]]", "[.nan, 0.0], [0.0, 0.3]]", f"{POLY}.vertices[1][0]"),
    ("nan_start", "start: [-1.5, 0.0, 0.0]", "start: [-1.5, .nan, 0.0]", "start[1]"),
    ("inf_goal", "goal: [1.5, 0.0, 0.0]", "goal: [1.5, 0.0, .inf]", "goal[2]"),
    ("inf_pose", "pose: [0.0, 0.5, 0.0]", "pose: [.inf, 0.5, 0.0]", "obstacles[0].pose[0]"),
    ("nan_workspace", "workspace: [-2.0, 2.0, -1.0, 1.0]", "workspace: [-2.0, 2.0, .nan, 1.0]",
     "workspace[2]"),
    ("nan_limit", "lower: [-0.1, -0.05, -0.3]", "lower: [-0.1, .nan, -0.3]",
     "robot.limits.lower[1]"),
    ("nan_time_step", "time_step: 0.1", "time_step: .nan", "robot.time_step"),
    ("inf_weight", "weight: 1.0", "weight: .inf", "obstacles[0].weight"),
    # Sizes.
    ("zero_radius", "radius: 0.25", "radius: 0", f"{SHAPE0}.radius"),
    ("negative_radius", "radius: 0.25", "radius: -0.25", f"{SHAPE0}.radius"),
    ("zero_robot_radius", "{radius: 0.2}", "{radius: 0.0}", "robot.geometry[0].radius"),
    ("zero_box_size", "size: [0.6, 0.3]", "size: [0.0, 0.3]", f"{BOX}.size[0]"),
    ("negative_box_size", "size: [0.6, 0.3]", "size: [0.6, -0.3]", f"{BOX}.size[1]"),
    # Polygons.
    ("clockwise_polygon", "[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]",
     "[[0.0, 0.0], [0.0, 0.3], [0.3, 0.0]]", f"{POLY}.vertices"),
    ("non_convex_polygon", "[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]",
     "[[0.0, 0.0], [0.3, 0.0], [0.1, 0.1], [0.3, 0.3], [0.0, 0.3]]", f"{POLY}.vertices"),
    ("two_vertices", "[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]", "[[0.0, 0.0], [0.3, 0.0]]",
     f"{POLY}.vertices"),
    ("no_vertices", "!Polygon {vertices: [[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]}",
     "!Polygon {}", f"{POLY}.vertices"),
    ("collinear_vertices", "[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]",
     "[[0.0, 0.0], [0.3, 0.0], [0.6, 0.0]]", f"{POLY}.vertices"),
    ("repeated_vertex", "[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]",
     "[[0.0, 0.0], [0.3, 0.0], [0.3, 0.0], [0.0, 0.3]]", f"{POLY}.vertices"),
    ("vertex_with_three_coordinates", "[0.3, 0.0], [0.0, 0.3]]", "[0.3, 0.0, 0.0], [0.0, 0.3]]",
     f"{POLY}.vertices[1]"),
    # List lengths.
    ("start_length", "start: [-1.5, 0.0, 0.0]", "start: [-1.5, 0.0]", "start"),
    ("goal_length", "goal: [1.5, 0.0, 0.0]", "goal: [1.5, 0.0, 0.0, 0.0]", "goal"),
    ("pose_length", "pose: [0.0, 0.5, 0.0]", "pose: [0.0, 0.5]", "obstacles[0].pose"),
    ("offset_length", "offset: [0.05, 0.0, 0.1]", "offset: [0.05, 0.0]", f"{BOX}.offset"),
    ("box_size_length", "size: [0.6, 0.3]", "size: [0.6, 0.3, 0.2]", f"{BOX}.size"),
    ("lower_limits_length", "lower: [-0.1, -0.05, -0.3]", "lower: [-0.1, -0.05]",
     "robot.limits.lower"),
    ("upper_limits_length", "upper: [0.1, 0.05, 0.3]", "upper: [0.1, 0.05, 0.3, 1.0]",
     "robot.limits.upper"),
    ("workspace_length", "workspace: [-2.0, 2.0, -1.0, 1.0]", "workspace: [-2.0, 2.0, -1.0]",
     "workspace"),
    ("M_u_length", "time_step: 0.1\n", "time_step: 0.1\nweights: {M_u: [1.0, 1.0]}\n",
     "weights.M_u"),
    # Names, models, modes.
    ("duplicate_obstacle_names", "name: wedge", "name: crate", "obstacles[2].name"),
    ("empty_obstacle_name", "name: wedge", "name: ''", "obstacles[2].name"),
    ("empty_scene_name", "name: base", "name: ''", "name"),
    ("unknown_model", "model: dct", "model: tank", "robot.model"),
    ("unknown_mode", "mode: rotate", "mode: slide", "obstacles[1].mode"),
    ("unknown_solver", "time_step: 0.1\n", "time_step: 0.1\nplanner: {solver: cplex}\n",
     "planner.solver"),
    # Geometry lists.
    ("empty_robot_geometry", "  geometry:\n    - !Disc {radius: 0.2}", "  geometry: []",
     "robot.geometry"),
    ("empty_obstacle_geometry", "    geometry:\n      - !Disc {radius: 0.25}", "    geometry: []",
     "obstacles[0].geometry"),
    ("no_obstacle_geometry", "    geometry:\n      - !Disc {radius: 0.25}\n", "",
     "obstacles[0].geometry"),
    # Start and goal.
    ("start_outside_workspace", "start: [-1.5, 0.0, 0.0]", "start: [-2.5, 0.0, 0.0]", "start"),
    ("goal_outside_workspace", "goal: [1.5, 0.0, 0.0]", "goal: [1.5, 1.2, 0.0]", "goal"),
    ("start_across_the_boundary", "start: [-1.5, 0.0, 0.0]", "start: [-1.9, 0.0, 0.0]", "start"),
    ("start_inside_fixed", "start: [-1.5, 0.0, 0.0]", "start: [-0.8, -0.6, 0.0]", "start"),
    ("goal_inside_fixed", "goal: [1.5, 0.0, 0.0]", "goal: [-0.75, -0.4, 0.0]", "goal"),
    ("inverted_workspace", "workspace: [-2.0, 2.0, -1.0, 1.0]", "workspace: [2.0, -2.0, -1.0, 1.0]",
     "workspace"),
    ("obstacle_across_the_boundary", "pose: [0.0, 0.5, 0.0]", "pose: [0.0, 0.9, 0.0]",
     "obstacles[0].pose"),
    # Limits and weights.
    ("lower_above_upper", "lower: [-0.1, -0.05, -0.3]", "lower: [-0.1, 0.06, -0.3]",
     "robot.limits.lower[1]"),
    ("zero_time_step", "time_step: 0.1", "time_step: 0.0", "robot.time_step"),
    ("negative_weight", "weight: 1.0", "weight: -1.0", "obstacles[0].weight"),
    ("negative_M", "weight: 1.0", "weight: 1.0\n    M: -5.0", "obstacles[0].M"),
    ("zero_horizon", "time_step: 0.1\n", "time_step: 0.1\nplanner: {horizon: 0}\n",
     "planner.horizon"),
    ("negative_delta", "time_step: 0.1\n", "time_step: 0.1\nrefinement: {delta: -0.01}\n",
     "refinement.delta"),
    # Unknown keys.
    ("unknown_top_level_key", "name: base\n", "name: base\ncolour: red\n", "colour"),
    ("unknown_robot_key", "time_step: 0.1\n", "time_step: 0.1\n  speed: 2.0\n", "robot.speed"),
    ("unknown_obstacle_key", "mode: rotate\n", "mode: rotate\n    colour: red\n",
     "obstacles[1].colour"),
    ("unknown_shape_key", "{radius: 0.25}", "{radius: 0.25, colour: red}", f"{SHAPE0}.colour"),
    ("box_key_on_disc", "!Disc {radius: 0.25}", "!Disc {size: [0.25, 0.25]}", f"{SHAPE0}.size"),
    ("unknown_limits_key", "upper: [0.1, 0.05, 0.3]}", "upper: [0.1, 0.05, 0.3], middle: [0]}",
     "robot.limits.middle"),
    # Tags.
    ("unknown_tag", "!Disc {radius: 0.25}", "!Circle {radius: 0.25}", SHAPE0),
    ("tag_on_a_string", "name: base", "name: !Disc base", "name"),
    ("tagged_sequence", "!Disc {radius: 0.25}", "!Disc [0.25]", SHAPE0),
    ("untagged_list_as_shape", "!Disc {radius: 0.25}", "[0.25]", SHAPE0),
    # Types.
    ("string_for_number", "radius: 0.25", "radius: big", f"{SHAPE0}.radius"),
    ("quoted_number", "radius: 0.25", "radius: '0.25'", f"{SHAPE0}.radius"),
    ("bool_for_number", "radius: 0.25", "radius: true", f"{SHAPE0}.radius"),
    ("null_for_number", "radius: 0.25", "radius: null", f"{SHAPE0}.radius"),
    ("number_for_string", "name: base", "name: 42", "name"),
    ("float_for_integer", "time_step: 0.1\n", "time_step: 0.1\nplanner: {horizon: 2.5}\n",
     "planner.horizon"),
    ("string_for_bool", "time_step: 0.1\n", "time_step: 0.1\nrefinement: {polish: maybe}\n",
     "refinement.polish"),
    ("list_for_mapping", "limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}",
     "limits: [[-0.1, -0.05, -0.3], [0.1, 0.05, 0.3]]", "robot.limits"),
    ("mapping_for_list", "start: [-1.5, 0.0, 0.0]", "start: {x: -1.5, y: 0.0, theta: 0.0}",
     "start"),
    ("scalar_for_list", "goal: [1.5, 0.0, 0.0]", "goal: right", "goal"),
    ("scalar_for_obstacle", "  - name: crate\n    mode: translate\n    pose: [0.0, 0.5, 0.0]\n"
     "    geometry:\n      - !Disc {radius: 0.25}\n    weight: 1.0\n", "  - crate\n",
     "obstacles[0]"),
    ("scalar_for_geometry", "    geometry:\n      - !Disc {radius: 0.25}", "    geometry: 0.25",
     "obstacles[0].geometry"),
    ("number_for_key", "name: base\n", "name: base\n1: one\n", "1"),
]


@pytest.mark.parametrize(("old", "new", "field"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_validation_rule(old, new, field):
    err = load_error(edit(old, new))
    assert err.field == field
    assert str(err).startswith(f"case.yaml: {field}: ")
    assert err.source == "case.yaml"
    assert err.reason and err.reason in str(err)


def test_case_names_unique():
    names = [c[0] for c in CASES]
    assert len(names) == len(set(names))


@pytest.mark.parametrize(("text", "key"), [
    (BASE + "colour: red\n", "colour"),
    (edit("time_step: 0.1\n", "time_step: 0.1\n  speed: 2.0\n"), "speed"),
    (edit("{radius: 0.25}", "{radius: 0.25, colour: red}"), "colour"),
    (BASE + "weights: {M_z: [1, 1, 1]}\n", "M_z"),
])
def test_unknown_key_message_names_the_key(text, key):
    err = load_error(text)
    assert f"unknown key {key!r}" in err.reason
    assert "allowed:" in err.reason


def test_unknown_tag_message():
    err = load_error(edit("!Disc {radius: 0.25}", "!Circle {radius: 0.25}"))
    assert "!Circle" in err.reason
    for tag in ("!Disc", "!Box", "!Polygon"):
        assert tag in err.reason


def test_validate_scene_directly():
    scene = loader.load_scene_string(BASE)
    scene.obstacles[1].geometry[0].size[0] = -1.0
    with pytest.raises(mut.SceneError) as info:
        mut.validate_scene(scene, source="direct")
    assert info.value.field == "obstacles[1].geometry[0].size[0]"
    assert str(info.value).startswith("direct: ")


def test_validate_scene_returns_the_scene():
    scene = loader.load_scene_string(BASE)
    assert mut.validate_scene(scene) is scene


# ------------------------------------------------------------------------------------------------
# Text that is not a scene
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("text", "words"), [
    ("", "empty"),
    ("# only a comment\n", "empty"),
    ("\n\n   \n", "empty"),
    (BASE + "foo: [1, 2\n", "not valid YAML"),
    ("name: [unclosed\nrobot: {}\n", "not valid YAML"),
    ("name: a\n\tbad: tab\n", "not valid YAML"),
    (BASE + "---\nname: second\n", "not valid YAML"),
    (BASE + "x: !!python/object/apply:os.system ['true']\n", "not valid YAML"),
    (BASE + "\x00", "NUL"),
    ("42\n", "expected a mapping for Scene"),
    ("- a\n- b\n", "expected a mapping for Scene"),
])
def test_not_a_scene(text, words):
    err = load_error(text)
    assert err.field is None
    assert words in str(err)
    assert str(err).startswith("case.yaml: ")


def test_syntax_error_names_the_line():
    err = load_error(BASE + "foo: [1, 2\n")
    assert "line" in err.reason


def test_not_text():
    with pytest.raises(mut.SceneError) as info:
        loader.load_scene_string(BASE.encode())  # bytes, not str
    assert info.value.field is None


def test_too_large():
    text = BASE + "#" * mut.MAX_SCENE_BYTES + "\n"
    err = load_error(text)
    assert "larger than" in err.reason


def test_alias_bomb_refused_quickly():
    t0 = time.perf_counter()
    err = load_error(billion_laughs())
    assert time.perf_counter() - t0 < BOMB_SECONDS
    assert "aliases" in err.reason
    assert err.field is None


def test_small_aliases_allowed():
    """Anchors and aliases are fine as long as the expanded document stays small."""
    text = edit("    geometry:\n      - !Disc {radius: 0.25}",
                "    geometry: &bin\n      - !Disc {radius: 0.25}")
    text += "  - {name: crate2, pose: [1.0, 0.6, 0.0], geometry: *bin}\n"
    scene = loader.load_scene_string(text)
    assert scene.obstacles[4].geometry == scene.obstacles[0].geometry == [mut.Disc(radius=0.25)]


# ------------------------------------------------------------------------------------------------
# Files
# ------------------------------------------------------------------------------------------------


def test_load_scene_file(tmp_path):
    path = tmp_path / "base.yaml"
    path.write_text(BASE)
    assert loader.load_scene(path) == loader.load_scene_string(BASE)
    assert loader.load_scene(str(path)) == loader.load_scene_string(BASE)


def test_file_errors_name_the_file(tmp_path):
    path = tmp_path / "bad radius.yaml"
    path.write_text(edit("radius: 0.25", "radius: -1"))
    with pytest.raises(mut.SceneError) as info:
        loader.load_scene(path)
    assert info.value.source == str(path)
    assert str(info.value).startswith(f"{path}: {SHAPE0}.radius: ")


def test_missing_file(tmp_path):
    path = tmp_path / "missing.yaml"
    with pytest.raises(mut.SceneError) as info:
        loader.load_scene(path)
    assert str(path) in str(info.value)
    assert info.value.field is None


def test_directory(tmp_path):
    with pytest.raises(mut.SceneError) as info:
        loader.load_scene(tmp_path)
    assert str(tmp_path) in str(info.value)
    assert "not a file" in info.value.reason


@pytest.mark.parametrize("data", [
    bytes(range(256)),                      # invalid UTF-8
    b"\x89PNG\r\n\x1a\n" + b"\x00" * 64,    # a PNG header
    b"name: x\n\x00\x00\x00\x00",           # valid UTF-8 with NUL bytes
    b"\xff\xfe" + "name: x\n".encode("utf-16-le"),
])
def test_binary_file(tmp_path, data):
    path = tmp_path / "scene.bin"
    path.write_bytes(data)
    with pytest.raises(mut.SceneError) as info:
        loader.load_scene(path)
    assert str(path) in str(info.value)
    assert info.value.field is None


def test_oversized_file(tmp_path):
    path = tmp_path / "huge.yaml"
    with path.open("w") as f:
        f.write(BASE)
        f.write(("#" * 999 + "\n") * (mut.MAX_SCENE_BYTES // 1000 + 1))
    with pytest.raises(mut.SceneError) as info:
        loader.load_scene(path)
    assert str(path) in str(info.value)
    assert "larger than" in info.value.reason


# ------------------------------------------------------------------------------------------------
# Loader edge cases: YAML 1.2 numbers, overflow, tagged documents
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("number", ["5e-1", "0.05e1", "25E-2"])
def test_exponent_notation_accepted(number):
    scene = loader.load_scene_string(edit("radius: 0.25", f"radius: {number}"))
    assert scene.obstacles[0].geometry[0].radius == float(number)


def test_huge_integer_names_the_field():
    assert load_error(edit("radius: 0.25", "radius: " + "9" * 400)).field == f"{SHAPE0}.radius"


def test_tagged_document_has_no_field():
    assert load_error("!Disc {radius: 1.0}\n").field is None


# ------------------------------------------------------------------------------------------------
# Polygons: simple, convex, counter-clockwise (a star passes every left-turn test)
# ------------------------------------------------------------------------------------------------


def star(points: int, step: int, radius: float = 0.1) -> list[list[float]]:
    """The regular star polygon {points/step}: every turn a left turn, winding ``step`` times."""
    return [[radius * math.cos(2 * math.pi * step * k / points + math.pi / 2),
             radius * math.sin(2 * math.pi * step * k / points + math.pi / 2)]
            for k in range(points)]


def with_wedge(vertices) -> str:
    return edit("[[0.0, 0.0], [0.3, 0.0], [0.0, 0.3]]", str(vertices))


@pytest.mark.parametrize(("points", "step"), [(5, 2), (7, 2), (7, 3), (8, 3), (9, 4), (12, 5)])
def test_star_polygons_refused(points, step):
    """Each star {p/q} makes only left turns; its total turning is q turns."""
    err = load_error(with_wedge(star(points, step)))
    assert err.field == f"{POLY}.vertices"
    assert f"winds {step} times" in err.reason


@pytest.mark.parametrize(("vertices", "words"), [
    ([[0, 0], [0.3, 0], [0.3, 0.3], [0, 0], [0, 0.3]], "repeats"),  # a vertex visited twice
    ([[0, 0], [0.3, 0], [0.3, 0], [0, 0.3]], "repeats"),  # consecutive duplicate
    ([[0, 0], [0.3, 0], [0.6, 0], [0.45, 0], [0, 0.3]], "doubles back"),  # a spike along an edge
    ([[0, 0], [0.4, 0], [0, 0.3], [0.2, 0.3]], "convex"),  # a bow tie, edges crossing
    ([[0, 0], [0.1, 0], [0.2, 0]], "degenerate"),  # all on one line
])
def test_degenerate_polygons_refused(vertices, words):
    err = load_error(with_wedge(vertices))
    assert err.field == f"{POLY}.vertices" and words in err.reason


@pytest.mark.parametrize("vertices", [
    star(6, 1), star(40, 1),  # regular polygons turn exactly once
    [[0, 0], [0.15, 0], [0.3, 0], [0.3, 0.3], [0, 0.3]],  # a collinear vertex on an edge
])
def test_simple_convex_polygons_accepted(vertices):
    scene = loader.load_scene_string(with_wedge(vertices))
    assert mut.polygon_defect(scene.obstacles[2].geometry[0].vertices) is None


# ------------------------------------------------------------------------------------------------
# The YAML layer: duplicate keys, nesting, YAML 1.1 readings
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(("old", "new", "field"), [
    ("goal: [1.5, 0.0, 0.0]\n", "goal: [1.5, 0.0, 0.0]\ngoal: [1.0, 0.0, 0.0]\n", "goal"),
    ("  model: dct\n", "  model: dct\n  model: point\n", "robot.model"),
    ("    weight: 1.0\n", "    weight: 1.0\n    weight: 2.0\n", "obstacles[0].weight"),
    ("!Disc {radius: 0.25}", "!Disc {radius: 0.25, radius: 0.3}", f"{SHAPE0}.radius"),
    ("name: base\n", "name: base\nname: other\n", "name"),
])
def test_duplicate_keys_refused(old, new, field):
    err = load_error(edit(old, new))
    assert err.field == field and "duplicate key" in err.reason


@pytest.mark.parametrize("nested", [
    "[" * 500 + "]" * 500,
    "{a: " * 300 + "1" + "}" * 300,
    "\n" + "".join("  " * k + "- \n" for k in range(1, 200)),  # block sequences
])
def test_deep_nesting_is_a_scene_error(nested):
    err = load_error(edit("name: base\n", f"name: base\nextra: {nested}\n"))
    assert "nested" in err.reason


def test_aliases_cannot_nest_past_the_limit():
    """Anchors re-used inside each other: shallow as written, deep once expanded."""
    lines = ["a0: &a0 [1]"] + [f"a{k}: &a{k} [[*a{k - 1}]]" for k in range(1, 40)]
    err = load_error("\n".join(lines) + "\n")
    assert "nested" in err.reason


@pytest.mark.parametrize(("old", "new", "field"), [
    ("time_step: 0.1", "time_step: 3:20", "robot.time_step"),  # YAML 1.1: 200
    ("weight: 1.0", "weight: 010", "obstacles[0].weight"),  # YAML 1.1: 8
    ("weight: 1.0", "weight: 0x1F", "obstacles[0].weight"),
    ("weight: 1.0", "weight: 0o17", "obstacles[0].weight"),
    ("weight: 1.0", "weight: 1_0.0", "obstacles[0].weight"),
    ("weight: 1.0", "weight: 0b11", "obstacles[0].weight"),
    ("radius: 0.25", "radius: 1:30.5", f"{SHAPE0}.radius"),  # YAML 1.1: 90.5
])
def test_yaml11_numbers_refused(old, new, field):
    err = load_error(edit(old, new))
    assert err.field == field and "decimal" in err.reason


@pytest.mark.parametrize("word", ["yes", "no", "on", "off", "y", "n"])
def test_yaml11_booleans_refused(word):
    err = load_error(BASE + f"refinement: {{polish: {word}}}\n")
    assert err.field == "refinement.polish"


@pytest.mark.parametrize(("text", "value"), [("-2", -2), ("+3", 3), ("0", 0), (".5", 0.5),
                                             ("1e3", 1000.0), ("-1.5E-1", -0.15), ("7.", 7.0)])
def test_yaml12_numbers_accepted(text, value):
    scene = loader.load_scene_string(edit("pose: [0.0, 0.5, 0.0]", f"pose: [0.0, 0.5, {text}]"))
    assert scene.obstacles[0].pose[2] == value


# ------------------------------------------------------------------------------------------------
# Ranges: every numeric field, with sane upper bounds
# ------------------------------------------------------------------------------------------------

RANGE_CASES = [
    (BASE + "refinement: {seed: -1}\n", "refinement.seed"),
    (BASE + "refinement: {seed: 4294967296}\n", "refinement.seed"),
    (BASE + "refinement: {samples: 100000000}\n", "refinement.samples"),
    (BASE + "refinement: {max_increments: 0}\n", "refinement.max_increments"),
    (BASE + "refinement: {delta: 0.0}\n", "refinement.delta"),
    (BASE + "planner: {horizon: 1000000}\n", "planner.horizon"),
    (BASE + "planner: {horizon: 0}\n", "planner.horizon"),
    (BASE + "planner: {max_steps: 10000000}\n", "planner.max_steps"),
    (BASE + "planner: {goal_angle_tolerance: -1.0}\n", "planner.goal_angle_tolerance"),
    (BASE + "weights: {M_i: 1.0e+300}\n", "weights.M_i"),
    (BASE + "weights: {M_g: [1.0, -1.0, 1.0]}\n", "weights.M_g[1]"),
    (BASE + "weights: {huber_delta: 0.0}\n", "weights.huber_delta"),
    (edit("radius: 0.25", "radius: 1.0e+308"), f"{SHAPE0}.radius"),
    (edit("radius: 0.25", "radius: 1.0e-9"), f"{SHAPE0}.radius"),
    (edit("size: [0.6, 0.3]", "size: [0.6, 1.0e+5]"), f"{BOX}.size[1]"),
    (edit("workspace: [-2.0, 2.0, -1.0, 1.0]", "workspace: [-1.0e+308, 2.0, -1.0, 1.0]"),
     "workspace[0]"),
    (edit("pose: [0.0, 0.5, 0.0]", "pose: [0.0, 0.5, 1.0e+6]"), "obstacles[0].pose[2]"),
    (edit("offset: [0.05, 0.0, 0.1]", "offset: [2.0e+4, 0.0, 0.1]"), f"{BOX}.offset[0]"),
    (edit("upper: [0.1, 0.05, 0.3]", "upper: [0.1, 0.05, 5000.0]"), "robot.limits.upper[2]"),
    (edit("time_step: 0.1", "time_step: 0.0"), "robot.time_step"),
    (edit("weight: 1.0", "weight: 0.0"), "obstacles[0].weight"),
    (edit("weight: 1.0", "weight: 1.0\n    M: -5.0"), "obstacles[0].M"),
]


@pytest.mark.parametrize(("text", "field"), RANGE_CASES,
                         ids=[f for _, f in RANGE_CASES])
def test_out_of_range_refused(text, field):
    err = load_error(text)
    assert err.field == field and "must be in" in err.reason


@pytest.mark.parametrize(("extra", "attr", "value"), [
    ("refinement: {seed: 4294967295}\n", ("refinement", "seed"), 2**32 - 1),
    ("planner: {horizon: 200}\n", ("planner", "horizon"), 200),
    ("weights: {huber_delta: .inf}\n", ("weights", "huber_delta"), math.inf),
    ("refinement: {seed: 0}\n", ("refinement", "seed"), 0),
])
def test_range_bounds_accepted(extra, attr, value):
    scene = loader.load_scene_string(BASE + extra)
    assert getattr(getattr(scene, attr[0]), attr[1]) == value


def test_every_numeric_field_has_a_range():
    """FIELD_RANGES covers every float and int field of the schema (bool aside)."""
    import dataclasses as dc
    import typing

    missing = []
    for cls in (mut.Disc, mut.Box, mut.Polygon, mut.Limits, mut.Robot, mut.Obstacle,
                mut.Weights, mut.Planner, mut.Refinement, mut.Scene):
        hints = typing.get_type_hints(cls)
        for f in dc.fields(cls):
            text = str(hints[f.name])
            numeric = hints[f.name] in (int, float) or "float" in text or "int" in text
            if numeric and f.name not in mut.FIELD_RANGES.get(cls, {}) and \
                    f.name != "vertices":  # vertices: each coordinate within MAX_COORD
                missing.append(f"{cls.__name__}.{f.name}")
    assert missing == []


# ------------------------------------------------------------------------------------------------
# Defaults that follow the robot model
# ------------------------------------------------------------------------------------------------

POINT = edit("  model: dct\n", "  model: point\n").replace(
    "limits: {lower: [-0.1, -0.05, -0.3], upper: [0.1, 0.05, 0.3]}",
    "limits: {lower: [-0.1, -0.1], upper: [0.1, 0.1]}")


def test_point_robot_without_weights_loads():
    scene = loader.load_scene_string(POINT)
    assert scene.weights.M_u == [1.0, 1.0]
    assert loader.load_scene_string(BASE).weights.M_u == [1.0, 1.0, 1.0]


def test_point_robot_with_other_weights_but_no_M_u():
    scene = loader.load_scene_string(POINT + "weights: {M_i: 50.0}\n")
    assert scene.weights.M_u == [1.0, 1.0] and scene.weights.M_i == 50.0


def test_point_robot_round_trips():
    scene = loader.load_scene_string(POINT)
    assert loader.load_scene_string(scene.to_yaml()) == scene


def test_point_robot_given_three_M_u_refused():
    assert load_error(POINT + "weights: {M_u: [1.0, 1.0, 1.0]}\n").field == "weights.M_u"


# ------------------------------------------------------------------------------------------------
# The layering: scene parses, the loader adds the world's checks
# ------------------------------------------------------------------------------------------------


def test_scene_module_does_not_import_the_world():
    """No import of the world or the loader anywhere in scene.py, lazy ones included (the
    scene <-> world cycle)."""
    import ast
    from pathlib import Path

    tree = ast.parse(Path(mut.__file__).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            imported.add(node.module or "")
            imported.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.Import):
            imported.update(a.name for a in node.names)
    assert not {m for m in imported if m.startswith(("mdmp_drake.world", "mdmp_drake.loader"))}
    assert "pydrake.common.yaml" in imported  # control: the walk sees the imports


def test_load_scene_importable_where_users_import_it():
    import mdmp_drake

    inside = edit("start: [-1.5, 0.0, 0.0]", "start: [-0.8, -0.6, 0.0]")  # in the pillar
    for load in (mdmp_drake.load_scene_string, loader.load_scene_string):
        with pytest.raises(mut.SceneError) as info:
            load(inside)
        assert info.value.field == "start"
    assert mut.parse_scene_string(inside).start == [-0.8, -0.6, 0.0]  # no world checks there


#: Longest function allowed in the modules this suite covers.
MAX_FUNCTION_LINES = 60


def test_functions_fit_on_a_screen():
    import ast
    from pathlib import Path

    root = Path(mut.__file__).parent
    long = []
    for rel in ("scene.py", "loader.py", "cli.py", "visualization/meshcat_view.py"):
        tree = ast.parse((root / rel).read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    long.append(f"{rel}:{node.name} ({n} lines)")
    assert long == []


@pytest.mark.parametrize("section", ["robot", "weights", "planner", "refinement"])
def test_a_python_scene_without_a_section_is_refused_naming_it(section):
    import dataclasses as dc

    from mdmp_drake import scenes, solve, verify

    base = scenes.load("one_obstacle")
    scene = dc.replace(base, **{section: None})
    with pytest.raises(mut.SceneError, match=rf"^scene: {section}: must be a "):
        mut.validate_scene(scene, source="scene")
    with pytest.raises(mut.SceneError, match=rf": {section}: must be a "):
        solve(scene)
    verdict = verify(scene, [base.start, base.goal], {})
    assert not verdict.feasible
    if section in ("robot", "planner"):  # the sections Definition 1 reads
        assert [v.kind for v in verdict.violations] == ["bad_input"]
        assert f"{section}: must be a " in verdict.violations[0].message
