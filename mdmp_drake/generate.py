"""Generated clutter scenes for benchmarks and tests.

``clutter_scene(n)`` places n disc obstacles (radii 0.15-0.35 m) uniformly at random, without
overlaps, at the density of 35 discs in the 5 x 2.6 m band of a 7 x 3 m room; the room grows with
n (keeping that density) and the dct disc robot crosses 6 m from (-3, 0) to (3, 0) through it.
``scaled_scene(scene, s)`` is a scene with every length multiplied by s (the same problem for a
robot s times the size).
"""

import copy
import dataclasses as dc
import math

import numpy as np

from mdmp_drake.loader import load_scene_string
from mdmp_drake.scene import Box, Disc, Limits, Scene, Shape, validate_scene

#: Area per obstacle: 35 discs in a 5 m x 2.6 m band.
AREA_PER_OBSTACLE = 5.0 * 2.6 / 35
#: Clear radius kept around the start and the goal, in meters.
START_GOAL_CLEARANCE = 0.6
#: Smallest gap between two generated discs, in meters.
MIN_GAP = 0.02


def clutter_scene(n: int = 35, *, seed: int = 0, robot_radius: float = 0.2,
                  r_min: float = 0.15, r_max: float = 0.35) -> Scene:
    """A random disc clutter of ``n`` obstacles (see the module docstring).

    Args:
        n: number of obstacles.
        seed: random seed (the same seed gives the same scene).
        robot_radius: radius of the robot's disc, in meters.
        r_min, r_max: range of the obstacle radii, in meters.
    """
    rng = np.random.default_rng(seed)
    area = AREA_PER_OBSTACLE * n
    height = 2.6 if n <= 35 else max(2.6, math.sqrt(area / 2.0))
    width = max(5.0, area / height)
    hw = max(3.5, width / 2 + 0.5)
    hh = max(1.5, height / 2 + 0.2)
    start, goal = np.array([-3.0, 0.0]), np.array([3.0, 0.0])
    cell = 2 * r_max + MIN_GAP
    grid: dict[tuple[int, int], list[int]] = {}
    centres, radii = [], []
    tries = 0
    while len(centres) < n and tries < 200 * n + 1000:
        tries += 1
        c = rng.uniform([-width / 2, -height / 2], [width / 2, height / 2])
        r = rng.uniform(r_min, r_max)
        if min(np.hypot(*(c - start)), np.hypot(*(c - goal))) < START_GOAL_CLEARANCE + r:
            continue
        if abs(c[0]) + r > hw - MIN_GAP or abs(c[1]) + r > hh - MIN_GAP:
            continue
        gx, gy = int(c[0] // cell), int(c[1] // cell)
        ok = True
        for ix in (gx - 1, gx, gx + 1):
            for iy in (gy - 1, gy, gy + 1):
                for j in grid.get((ix, iy), []):
                    if np.hypot(*(c - centres[j])) < r + radii[j] + MIN_GAP:
                        ok = False
        if ok:
            grid.setdefault((gx, gy), []).append(len(centres))
            centres.append(c)
            radii.append(r)
    lines = [
        f"name: clutter{n}",
        f"robot: {{model: dct, geometry: [!Disc {{radius: {robot_radius}}}]}}",
        "start: [-3.0, 0.0, 0.0]",
        "goal: [3.0, 0.0, 0.0]",
        f"workspace: [{-hw:.3f}, {hw:.3f}, {-hh:.3f}, {hh:.3f}]",
        "planner: {goal_angle_tolerance: 3.2}",
        "obstacles:" if centres else "obstacles: []",
    ]
    for i, (c, r) in enumerate(zip(centres, radii, strict=True)):
        lines.append(f"  - {{name: o{i}, pose: [{c[0]:.4f}, {c[1]:.4f}, 0.0], "
                     f"geometry: [!Disc {{radius: {r:.4f}}}]}}")
    return load_scene_string("\n".join(lines) + "\n", source=f"<clutter{n} seed={seed}>")


#: Obstacles of ``weave_case``: 35 in 5 rows of 7 across 6 m.
WEAVE_ROWS = (-1.6, -0.8, 0.3, 0.8, 1.6)
WEAVE_SHAPES = ("!Disc {radius: 0.15}", "!Box {size: [0.3, 0.2]}",
                "!Polygon {vertices: [[-0.15, -0.1], [0.15, -0.1], [0.0, 0.15]]}")


def weave_case(lift: float = 0.151) -> tuple[Scene, np.ndarray, dict[str, list[float]]]:
    """A 6.4 m path of a 0.2 m disc weaving along y = 0 through 35 obstacles (discs, boxes,
    triangles in 5 rows); its crests pass under the columns of the row at y = 0.3, which is
    displaced up by ``lift`` (m): 0.151 leaves 1 to 2 mm of clearance, 0.149 grazes o18.

    Returns:
        (scene, path (121 x 3), displacements by obstacle name) for the verifier.
    """
    obstacles = []
    for i in range(35):
        x = -3.0 + 6.0 * (i % 7) / 6
        y = WEAVE_ROWS[i // 7]
        obstacles.append(f"  - {{name: o{i}, mode: translate, pose: [{x}, {y}, 0], "
                         f"geometry: [{WEAVE_SHAPES[i % 3]}]}}")
    lines = [
        "name: weave",
        "robot: {model: body_velocity, geometry: [!Disc {radius: 0.2}]}",
        "start: [-3.2, 0.0, 0.0]",
        "goal: [3.2, 0.0, 0.0]",
        "workspace: [-3.5, 3.5, -2.5, 2.5]",
        "planner: {goal_tolerance: 0.05, goal_angle_tolerance: 0.2}",
        "obstacles:",
        *obstacles,
    ]
    scene = load_scene_string("\n".join(lines), check_geometry=False)
    x = np.linspace(-3.2, 3.2, 121)
    path = np.c_[x, 0.1 * np.cos(2 * np.pi * (x + 3.0)), np.zeros_like(x)]
    return scene, path, {f"o{i}": [0.0, lift] for i in range(14, 21)}


#: Inputs of each robot model that are lengths (m, or m/s); the others are turns (rad, rad/s).
LENGTH_INPUTS = {"dct": (0, 1), "body_velocity": (0, 1), "point": (0, 1)}


def _scaled_shape(shape: Shape, s: float) -> Shape:
    offset = [shape.offset[0] * s, shape.offset[1] * s, shape.offset[2]]
    if isinstance(shape, Disc):
        return dc.replace(shape, radius=shape.radius * s, offset=offset)
    if isinstance(shape, Box):
        return dc.replace(shape, size=[v * s for v in shape.size], offset=offset)
    return dc.replace(shape, vertices=[[x * s, y * s] for x, y in shape.vertices], offset=offset)


def _pose(pose, s: float) -> list[float]:
    return [pose[0] * s, pose[1] * s, pose[2]]


def scaled_scene(scene: Scene, s: float) -> Scene:
    """The scene with every length multiplied by ``s``: shapes, offsets, poses, the workspace,
    the robot's length inputs' limits, the goal tolerance, the goal terms' ``huber_delta``, the
    planar obstacles' rho and, where an obstacle translates, the refinement's increment.

    Every term of the planning cost J_k is then s^2 times the original one: the lengths'
    terms by themselves, the heading and turn terms (angles keep their values) because their
    weights (M_u of the turn input, M_x and M_g of theta) are multiplied by s^2. So the scaled
    problem has the original's solutions scaled by s, and its translations' sum d is s times
    the original's (a rotation's d is in radians and stays).

    Args:
        scene: a validated scene.
        s: the length factor (> 0).

    Raises:
        ValueError: s is not a positive finite number.
        SceneError: the scaled scene breaks a field's range (a length below the smallest one
            a scene may hold).
    """
    if not (math.isfinite(s) and s > 0.0):
        raise ValueError(f"scaled_scene: the factor must be a positive finite number, not {s}")
    out = copy.deepcopy(scene)
    robot = out.robot
    robot.geometry = [_scaled_shape(g, s) for g in robot.geometry]
    lo, hi = scene.control_limits()
    lengths = LENGTH_INPUTS.get(robot.model, (0, 1))
    lo = [float(v) * (s if i in lengths else 1.0) for i, v in enumerate(lo)]
    hi = [float(v) * (s if i in lengths else 1.0) for i, v in enumerate(hi)]
    robot.limits = Limits(lower=lo, upper=hi)
    out.start, out.goal = _pose(scene.start, s), _pose(scene.goal, s)
    out.workspace = [v * s for v in scene.workspace]
    for ob in out.obstacles:
        ob.pose = _pose(ob.pose, s)
        ob.geometry = [_scaled_shape(g, s) for g in ob.geometry]
        if ob.rho is not None:
            ob.rho = ob.rho * s
    w = out.weights
    turns = [i for i in range(len(w.M_u)) if i not in lengths]
    w.M_u = [m * s * s if i in turns else m for i, m in enumerate(w.M_u)]
    w.M_x = [*w.M_x[:2], w.M_x[2] * s * s]
    w.M_g = [*w.M_g[:2], w.M_g[2] * s * s]
    w.huber_delta = w.huber_delta * s
    out.planner.goal_tolerance = scene.planner.goal_tolerance * s
    if any(o.mode in ("translate", "planar") for o in scene.obstacles):
        out.refinement.delta = scene.refinement.delta * s
    out.name = f"{scene.name}_x{s:g}"
    return validate_scene(out, source=f"<{out.name}>")
