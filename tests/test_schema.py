"""The JSON Schemas of scene and result files: generated from the dataclasses, shipped, applied."""

import copy
import dataclasses as dc
import json

import pytest

import mdmp_drake.schema as mut
from mdmp_drake import scenes, schemas
from mdmp_drake.pipeline import solve
from mdmp_drake.result import Result
from mdmp_drake.scene import MAX_WEIGHT, Obstacle, Scene

BUNDLED = scenes.names() + scenes.names("namosim")


@pytest.fixture(scope="module")
def solved() -> dict:
    result = solve(scenes.load("one_obstacle"), joint=False)
    assert result.feasible
    return json.loads(result.to_json())


@pytest.mark.parametrize("kind", schemas.KINDS)
def test_shipped_schemas_match_the_dataclasses(kind):
    """The files in the package are what the generator makes now (regenerate with
    ``python -m mdmp_drake.schema``)."""
    assert mut.shipped_path(kind).read_text(encoding="utf-8") == mut.schema_text(kind)
    assert schemas.load(kind) == mut.GENERATORS[kind]()
    assert mut.main(["--check"]) == 0


def test_schema_follows_the_fields():
    scene = schemas.load("scene")
    assert set(scene["properties"]) == {f.name for f in dc.fields(Scene)}
    obstacle = scene["$defs"]["Obstacle"]
    assert set(obstacle["properties"]) == {f.name for f in dc.fields(Obstacle)}
    assert obstacle["properties"]["mode"]["enum"] == ["translate", "rotate", "planar", "fixed"]
    # Descriptions come from the comments above the fields and the docstrings' Attributes.
    assert "c_i" in obstacle["properties"]["weight"]["description"]
    assert obstacle["properties"]["M"]["anyOf"] == [
        {"type": "number", "minimum": 0.0, "maximum": MAX_WEIGHT}, {"type": "null"}]
    assert scene["$defs"]["Planner"]["properties"]["horizon"]["default"] == 21
    result = schemas.load("result")
    assert "y_i" in result["$defs"]["ObstacleResult"]["properties"]["y"]["description"]
    assert result["properties"]["status"]["enum"] == ["feasible", "infeasible", "failed"]


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scene_is_valid(name):
    data = mut.scene_json_form(scenes.path(name).read_text(encoding="utf-8"))
    assert schemas.errors("scene", data) == []


def test_scene_errors_name_the_field():
    data = mut.scene_json_form(scenes.path("ias").read_text(encoding="utf-8"))
    data["planner"] = {"horizon": 2.5}
    data["obstacles"][3]["mode"] = "float"
    data["obstacles"][0]["geometry"][0] = {"Circle": {"radius": 0.2}}
    found = schemas.errors("scene", data)
    assert len(found) == 3
    assert any(e.startswith("planner.horizon: 2.5 is not of type 'integer'") for e in found)
    assert any(e.startswith("obstacles[3].mode: 'float' is not one of") for e in found)
    assert any(e.startswith("obstacles[0].geometry[0]") for e in found)


def test_solved_result_is_valid(solved):
    assert schemas.errors("result", solved) == []
    assert Result.from_dict(solved).status == "feasible"


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d["obstacles"][0].update(d="far"), "obstacles[0].d"),
    (lambda d: d["timings"].update(steps=1.5), "timings.steps"),
    (lambda d: d.update(status="done"), "status"),
    (lambda d: d["obstacles"][0].pop("name"), "obstacles[0]"),
])
def test_from_dict_names_the_malformed_field(solved, edit, field):
    data = copy.deepcopy(solved)
    edit(data)
    with pytest.raises(ValueError, match="not a valid result") as info:
        Result.from_dict(data)
    assert f": {field}" in str(info.value)


def test_infinite_numbers_are_null_in_results(solved):
    """Result files write non-finite floats as null (``json_safe``); the schema allows it."""
    data = copy.deepcopy(solved)
    data["sum_d"] = None
    assert schemas.errors("result", data) == []


# ------------------------------------------------------------------------------------------------
# The scene schema states the loader's contract
# ------------------------------------------------------------------------------------------------

#: Corpus files the loader refuses for a reason no JSON Schema can state, and that reason.
#: Every other corpus file the loader refuses, the schema refuses too (or has no JSON form: not
#: YAML, duplicate keys, past the nesting or node caps).
BEYOND_A_SCHEMA = {
    **dict.fromkeys(("bow_tie", "clockwise_polygon", "degenerate_polygon", "heptagram",
                     "non_convex_polygon", "pentagram", "polygon_spike", "repeated_vertex"),
                    "the shape of a polygon (convex, counter-clockwise, simple)"),
    "duplicate_obstacle_names": "a name unique across the list's items",
    **dict.fromkeys(("goal_inside_fixed", "start_inside_fixed", "start_across_boundary"),
                    "geometry: the robot against fixed obstacles and the boundary"),
    **dict.fromkeys(("goal_outside_workspace", "start_outside_workspace",
                     "obstacle_outside_workspace", "workspace_inverted", "lower_above_upper"),
                    "one number compared with another field's"),
    **dict.fromkeys(("nan_huber_delta", "nan_limit", "nan_radius", "nan_start"),
                    "NaN, which JSON has no number for and no range refuses"),
}


def test_schema_refuses_what_the_loader_refuses(bad_scene_path):
    from mdmp_drake.loader import load_scene
    from mdmp_drake.scene import SceneError

    with pytest.raises(SceneError):
        load_scene(bad_scene_path)
    try:
        data = mut.scene_json_form(bad_scene_path.read_text(encoding="utf-8", errors="replace"))
    except SceneError:
        return  # not YAML the loader reads at all: no JSON form to check
    found = schemas.errors("scene", data)
    if bad_scene_path.stem in BEYOND_A_SCHEMA:
        assert found == [], "the schema now states this: drop it from BEYOND_A_SCHEMA"
    else:
        assert found, f"{bad_scene_path.stem}: the schema accepts what the loader refuses"


@pytest.mark.parametrize(("edit", "field"), [
    (lambda d: d["robot"]["geometry"][0]["Disc"].pop("radius"), "robot.geometry[0]"),
    (lambda d: d.setdefault("planner", {}).update(horizon=21.0), "planner.horizon"),
    (lambda d: d.setdefault("refinement", {}).update(seed=-1), "refinement.seed"),
    (lambda d: d.setdefault("planner", {}).update(horizon=201), "planner.horizon"),
    (lambda d: d.update(start=[0.0, 0.0]), "start"),
    (lambda d: d["obstacles"][0].update(pose=[0.0, 0.0, 0.0, 1.0]), "obstacles[0].pose"),
    (lambda d: d["obstacles"][0].update(weight=0.0), "obstacles[0].weight"),
    (lambda d: d.setdefault("weights", {}).update(M_i=2e9), "weights.M_i"),
    (lambda d: d["robot"].update(geometry=[]), "robot.geometry"),
    (lambda d: d["obstacles"][0].update(name=""), "obstacles[0].name"),
    (lambda d: d.pop("robot"), "(top level)"),
    (lambda d: (d["robot"].update(model="point"),
                d.setdefault("weights", {}).update(M_u=[1.0, 1.0, 1.0])), "weights.M_u"),
    (lambda d: d["obstacles"][0].update(rho=0.3), "obstacles[0].rho"),
])
def test_scene_schema_states_ranges_lengths_and_required(edit, field):
    data = mut.scene_json_form(scenes.path("ias").read_text(encoding="utf-8"))
    assert schemas.errors("scene", data) == []
    edit(data)
    found = schemas.errors("scene", data)
    assert found and any(e.startswith(field) for e in found), found


def test_schema_ranges_come_from_the_loader_table():
    from mdmp_drake.scene import FIELD_RANGES, LENGTH_RANGE, Planner

    defs = schemas.load("scene")["$defs"]
    lo, hi = FIELD_RANGES[Planner]["horizon"]
    horizon = defs["Planner"]["properties"]["horizon"]
    assert (horizon["minimum"], horizon["maximum"]) == (lo, hi)
    radius = defs["Disc"]["properties"]["radius"]
    assert (radius["minimum"], radius["maximum"]) == LENGTH_RANGE
    assert "radius" in defs["Disc"]["required"] and "default" not in radius
    assert defs["Weights"]["properties"]["M_i"]["maximum"] == MAX_WEIGHT
