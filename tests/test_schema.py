"""The JSON Schemas of scene and result files: generated from the dataclasses, shipped, applied."""

import copy
import dataclasses as dc
import json

import pytest

import mdmp_drake.schema as mut
from mdmp_drake import scenes, schemas
from mdmp_drake.pipeline import solve
from mdmp_drake.result import Result
from mdmp_drake.scene import Obstacle, Scene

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
    assert obstacle["properties"]["M"]["anyOf"] == [{"type": "number"}, {"type": "null"}]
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
