"""Small robots and small maps plan as large ones do: the planner's tolerances follow the
robot's scale (``mdmp_drake.scale``), and equal their absolute values on every bundled scene."""

import pytest

import mdmp_drake.scale as mut
from mdmp_drake import scenes
from mdmp_drake.generate import clutter_scene
from mdmp_drake.planning import robot_system
from mdmp_drake.transcription import step_reach

#: The bundled scenes whose results must stay bit-identical, and the benchmark clutter.
BUNDLED = [*scenes.names(), "clutter35"]


def _load(name: str):
    return clutter_scene(35) if name == "clutter35" else scenes.load(name)


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_scenes_keep_every_absolute_tolerance(name):
    scene = _load(name)
    scale = mut.robot_scale(scene)
    assert scale >= mut.REFERENCE_SCALE, (name, scale)
    assert mut.scale_factor(scale) == 1.0
    for absolute in (0.05, 2e-3, 1e-3, 0.1, 0.25):
        assert mut.scaled(absolute, scale) == absolute


@pytest.mark.parametrize("name", ["ias", "rotation_discs", "ias_lshape_short", "clutter35"])
def test_robot_step_is_the_planners_step_reach(name):
    scene = _load(name)
    assert mut.robot_step(scene) == step_reach(robot_system(scene), scene.robot.time_step)


def test_scale_factor_shrinks_in_proportion_below_the_reference():
    assert mut.scale_factor(mut.REFERENCE_SCALE / 10) == pytest.approx(0.1, rel=1e-15)
    assert mut.scaled(0.05, mut.REFERENCE_SCALE / 100) == pytest.approx(5e-4, rel=1e-15)
    assert mut.scale_factor(10.0) == 1.0
    assert mut.scale_factor(float("nan")) == 1.0
    assert mut.scale_factor(0.0) == 1.0
