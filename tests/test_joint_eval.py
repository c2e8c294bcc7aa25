"""Tests for the joint polish's evaluation plants (``mdmp_drake.joint._ProximityWorld``)."""

import numpy as np
import pytest
from pydrake.autodiffutils import ExtractGradient, ExtractValue, InitializeAutoDiff
from pydrake.geometry import Role
from pydrake.multibody.inverse_kinematics import (
    DistanceConstraint,
    MinimumDistanceLowerBoundConstraint,
)

import mdmp_drake.joint as mut
from mdmp_drake import scenes
from mdmp_drake.world import World


def _worlds(scene, **kwargs):
    return World(scene, **kwargs), mut._ProximityWorld(scene, **kwargs)


def _roles(world) -> tuple[int, int]:
    inspector = world.query_object.inspector()
    return (inspector.NumGeometriesWithRole(Role.kProximity),
            inspector.NumGeometriesWithRole(Role.kIllustration))


def test_the_plants_hold_the_proximity_geometry_only():
    scene = scenes.load("ias")
    full, lean = _worlds(scene, robot_copies=1, obstacle_pairs=False, obstacles=range(10))
    assert _roles(lean) == (_roles(full)[0], 0)
    assert _roles(full)[1] > 0
    assert lean.nq == full.nq and list(lean.owners.values()) == list(full.owners.values())


@pytest.mark.parametrize("name", ["ias", "sofa"])
def test_robot_clearance_is_the_same_to_the_bit(name):
    # The constraint of ``_add_robot_clearance`` on both plants at random poses and
    # displacements near the obstacles: values and gradients equal exactly (illustration
    # geometry takes no part in distance queries), and active at some of the samples.
    scene = scenes.load(name)
    full, lean = _worlds(scene, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=True)
    cs = [MinimumDistanceLowerBoundConstraint(w.plant, 0.002, w.plant_context, None,
                                              mut.INFLUENCE) for w in (full, lean)]
    rng = np.random.default_rng(0)
    xmin, xmax, ymin, ymax = scene.workspace
    active = 0
    for _ in range(40):
        q = rng.normal(0.0, 0.05, full.nq)
        q[full.robot_q_indices()[0]] = [rng.uniform(xmin, xmax), rng.uniform(ymin, ymax),
                                       rng.uniform(-np.pi, np.pi)]
        a, b = (c.Eval(InitializeAutoDiff(q)) for c in cs)
        assert np.array_equal(ExtractValue(a), ExtractValue(b))
        assert np.array_equal(ExtractGradient(a), ExtractGradient(b))
        active += int(ExtractValue(a)[0, 0] > 0)
    assert active > 0


def test_obstacle_pairs_are_the_same_to_the_bit():
    scene = scenes.load("ias")
    full, lean = _worlds(scene, robot_copies=0, obstacle_pairs=True)
    pairs = [(r.id_A, r.id_B) for r in
             full.query_object.ComputeSignedDistancePairwiseClosestPoints(0.3)]
    assert pairs
    rng = np.random.default_rng(1)
    q = rng.normal(0.0, 0.1, full.nq)
    same = {g: lean.geometry_ids(o.kind, o.index)[o.shape] for g, o in full.owners.items()}
    for pair in pairs:
        a, b = (DistanceConstraint(w.plant, p, w.plant_context, 0.0, np.inf)
                .Eval(InitializeAutoDiff(q))
                for w, p in ((full, pair), (lean, tuple(same[g] for g in pair))))
        assert np.array_equal(ExtractValue(a), ExtractValue(b))
        assert np.array_equal(ExtractGradient(a), ExtractGradient(b))
