"""Tests for ``mdmp_drake.active``: an obstacle outside the active set is never within the
clearance of the path's ghosts, of a member at its displacement, or of anything else."""

import numpy as np
import pytest

import mdmp_drake.active as mut
from mdmp_drake.generate import clutter_scene
from mdmp_drake.loader import load_scene_string
from mdmp_drake.world import GHOST, OBSTACLE, World

#: The refinement's largest required clearance: ghost spacing / 2 + obstacle margin (m).
CLEARANCE = 0.0022


def mixed_scene(n: int, seed: int):
    """Random boxes, polygons and discs (translate, rotate, fixed) and an L-shaped robot."""
    rng = np.random.default_rng(seed)
    shapes = ["!Disc {radius: 0.15}", "!Box {size: [0.4, 0.15], offset: [0.1, 0, 0.3]}",
              "!Polygon {vertices: [[-0.2, -0.1], [0.2, -0.1], [0.0, 0.2]]}"]
    modes = ["translate", "translate", "rotate", "fixed"]
    lines = ["name: mixed",
             "robot: {model: body_velocity, geometry: [!Box {size: [0.6, 0.05], "
             "offset: [0.3, 0, 0]}, !Box {size: [0.05, 0.3], offset: [0, 0.15, 0]}]}",
             "start: [-3.5, 0, 0]", "goal: [3.5, 0, 0]", "workspace: [-4, 4, -3, 3]",
             "obstacles:"]
    for i in range(n):
        x, y = rng.uniform(-3.7, 3.7), rng.uniform(-2.7, 2.7)
        lines.append(f"  - {{name: o{i}, mode: {modes[int(rng.integers(4))]}, pose: [{x:.3f}, "
                     f"{y:.3f}, {rng.uniform(-3, 3):.3f}], "
                     f"geometry: [{shapes[int(rng.integers(3))]}]}}")
    return load_scene_string("\n".join(lines) + "\n", check_geometry=False)


def outside_contacts(scene, traj, active, disp, *, capsules):
    """Pairs closer than CLEARANCE in the full program world that involve an outside
    obstacle."""
    world = World(scene, robot_copies=0, obstacle_pairs=True, ghosts=traj,
                  ghost_capsules=capsules, ghost_hulls=not capsules)
    world.set_displacements(disp)
    members = active.members
    bad = []
    for c in world.signed_distances(CLEARANCE):
        owners = [o for o in (c.a, c.b) if o.kind in (OBSTACLE, "fixed")]
        if any(o.index not in members for o in owners) and c.distance < CLEARANCE:
            bad.append((c.a, c.b, c.distance))
    return bad


@pytest.mark.parametrize("seed", [0, 1])
def test_outside_obstacles_never_become_conflicts(seed):
    # Random walks of the members' displacements, the set re-grown after each: no pair with an
    # outside obstacle ever comes within the clearance, in the program's own Drake world.
    scene = mixed_scene(60, seed)
    rng = np.random.default_rng(seed)
    traj = np.c_[np.linspace(-3.5, 3.5, 30), 0.4 * np.sin(np.linspace(0, 6, 30)),
                 np.linspace(0, 1.5, 30)]
    active = mut.ActiveSet(scene, traj, clearance=CLEARANCE, margin=0.05, full_fraction=1.0)
    assert 0 < len(active.members) < len(scene.obstacles)
    disp: dict[int, np.ndarray] = {}
    grew = 0
    for _ in range(4):
        movable = [i for i in sorted(active.members) if scene.obstacles[i].mode != "fixed"]
        for i in rng.choice(movable, size=min(5, len(movable)), replace=False):
            ob = scene.obstacles[i]
            step = rng.normal(0, 0.3, 2) if ob.mode == "translate" else rng.normal(0, 1.0, 1)
            disp[int(i)] = disp.get(int(i), np.zeros(len(step))) + step
        grew += len(active.grow(disp))
        assert all(active.covers(i, d) for i, d in disp.items())
        assert outside_contacts(scene, traj, active, disp, capsules=False) == []
    assert grew > 0


def test_grow_around_covers_every_candidate():
    scene = clutter_scene(100, seed=2)
    traj = np.linspace(scene.start, scene.goal, 40)
    active = mut.ActiveSet(scene, traj, clearance=CLEARANCE)
    i = min(active.members)
    active.grow_around(i, 0.8)
    for a in np.linspace(0, 2 * np.pi, 32, endpoint=False):
        assert active.covers(i, [0.8 * np.cos(a), 0.8 * np.sin(a)])


def test_disc_clutter_set_is_local():
    # A 6 m crossing of a 300-disc room holds only the discs near the corridor.
    scene = clutter_scene(300, seed=0)
    traj = np.linspace(scene.start, scene.goal, 60)
    active = mut.ActiveSet(scene, traj, clearance=CLEARANCE)
    members = active.members
    assert len(members) < 60
    # Every disc whose circle reaches the robot's corridor is held.
    world = World(scene, robot_copies=0, obstacle_pairs=False, ghosts=traj, ghost_capsules=True)
    near = {c.a.index for c in world.signed_distances(CLEARANCE)
            if c.a.kind == OBSTACLE and c.b.kind == GHOST}
    assert near and near <= members


def test_a_set_holding_most_of_the_scene_takes_it_all():
    scene = mixed_scene(20, 3)
    traj = np.c_[np.linspace(-3.5, 3.5, 30), np.zeros(30), np.zeros(30)]
    part = mut.ActiveSet(scene, traj, clearance=CLEARANCE, full_fraction=1.0)
    assert len(part.members) < len(scene.obstacles)
    frac = (len(part.members) - 1) / len(scene.obstacles)
    assert mut.ActiveSet(scene, traj, clearance=CLEARANCE,
                         full_fraction=frac).members == set(range(len(scene.obstacles)))


def test_crowded_obstacles_join():
    text = """
name: crowded
robot: {model: body_velocity, geometry: [!Disc {radius: 0.1}]}
start: [-2, 0, 0]
goal: [2, 0, 0]
workspace: [-3, 3, -3, 3]
obstacles:
  - {name: a, pose: [0, 2.0, 0], geometry: [!Disc {radius: 0.3}]}
  - {name: b, pose: [0.59, 2.0, 0], geometry: [!Disc {radius: 0.3}]}
  - {name: c, pose: [-2.0, 2.0, 0], geometry: [!Disc {radius: 0.3}]}
  - {name: edge, pose: [2.7, -2.0, 0], geometry: [!Disc {radius: 0.3}]}
"""
    scene = load_scene_string(text, check_geometry=False)
    active = mut.ActiveSet(scene, np.array([scene.start, scene.goal]), clearance=CLEARANCE,
                           full_fraction=1.0)
    assert active.members == {0, 1, 3}


def test_sampling_on_the_active_set_equals_sampling_on_the_whole_scene(monkeypatch):
    # Sample-Displacement on a 100-disc crossing: the program over the active set (re-grown as
    # it goes) and the program over every obstacle make the same moves.
    from mdmp_drake.planning import plan
    from mdmp_drake.refinement import RefinementProgram, sample_displacement

    scene = clutter_scene(100, seed=0)
    p = plan(scene)

    def run():
        program = RefinementProgram(scene, p.trajectory)
        r = sample_displacement(program, p.overlaps, delta=0.01, samples=32,
                                max_increments=400, seed=0)
        return program, r

    local, r_local = run()
    assert len(local.active.members) < len(scene.obstacles)
    whole_init = mut.ActiveSet.__init__

    def whole(self, *args, **kwargs):
        whole_init(self, *args, **kwargs)
        self.inside[:] = True

    monkeypatch.setattr(mut.ActiveSet, "__init__", whole)
    full, r_full = run()
    assert len(full.active.members) == len(scene.obstacles)
    assert r_local.success and r_full.success
    assert r_local.increments == r_full.increments
    assert r_local.displacements.keys() == r_full.displacements.keys()
    for name, d in r_local.displacements.items():
        np.testing.assert_array_equal(d, r_full.displacements[name], err_msg=name)


@pytest.mark.parametrize("seed", [0, 1])
def test_near_path_holds_every_obstacle_a_pose_on_the_chords_reaches(seed):
    # Robot poses on the path's chords (any heading) against every obstacle at random
    # displacements: each pair closer than `reach` in a Drake world of the whole scene involves
    # an obstacle that near_path names; the set is local (not the whole scene).
    scene = mixed_scene(60, seed)
    rng = np.random.default_rng(seed)
    traj = np.c_[np.linspace(-3.5, 3.5, 12), 0.4 * np.sin(np.linspace(0, 6, 12)),
                 np.linspace(0, 1.5, 12)]
    world = World(scene, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=True)
    disp = {i: rng.normal(0, 0.15, len(world.obstacle_q_indices(i)))
            for i, o in enumerate(scene.obstacles) if o.mode != "fixed"}
    world.set_displacements(disp)
    reach = 0.12
    near = mut.near_path(scene, traj, disp, reach)
    assert 0 < len(near) < len(scene.obstacles)
    checked = 0
    for k in range(len(traj) - 1):
        for a in np.linspace(0, 1, 7):
            pose = (1 - a) * traj[k] + a * traj[k + 1]
            pose[2] = rng.uniform(-np.pi, np.pi)
            world.set_robot_pose(pose)
            for c in world.robot_contacts(reach):
                if c.b.kind in (OBSTACLE, "fixed"):
                    checked += 1
                    assert c.b.index in near, (k, a, c.b, c.distance)
    assert checked > 0
