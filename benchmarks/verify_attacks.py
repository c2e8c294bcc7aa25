"""Hostile inputs to the verifier, each verdict checked independently with shapely.

    python benchmarks/verify_attacks.py [--only CLASS] [--out FILE]

Each attack is a scene (built in Python; where it loads as a file, also loaded from its YAML),
a plan and what must come of it. A plan the oracle finds overlapping must not be feasible; bad
input must be a ``bad_input`` (or ``fixed_moved``) violation, never an exception; every
verification must end within ATTACK_TIME_S.

The oracle is shapely (GEOS), independent of the verifier's code: the path is sampled at
ORACLE_STEP of its motion bound on each segment (at least ORACLE_MIN_SAMPLES poses); robot
discs are their centres and radii, obstacle discs polygons inscribed in them (so an overlap it
finds is one with the true disc), polygons exact. A pose overlaps by more than the margin (the
verifier's stated hidden-overlap bound, ``scene_tolerances``' touching tolerance plus half its
smallest gap, plus rounding at the coordinates' size) when a robot disc's centre comes closer
than its radius minus the margin to an obstacle, or a robot polygon's intersection with one,
eroded by the margin, is not empty; or when any robot point leaves the workspace by more.
Exit code 1 when an attack fails (false feasible, exception, or past the time limit).
"""

import argparse
import collections
import itertools
import json
import math
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import shapely

from mdmp_drake.geometry import displaced_pose, geometry_extent
from mdmp_drake.loader import load_scene_string
from mdmp_drake.result import write_atomic
from mdmp_drake.scene import Box, Disc, Obstacle, Polygon, Robot, Scene, SceneError
from mdmp_drake.verify import Verifier, scene_tolerances

DEFAULT_OUT = Path(__file__).parent / "out" / "verify_attacks.json"
#: Seconds of wall clock one verification may take.
ATTACK_TIME_S = 60
#: Oracle sampling: poses this fraction of a segment's motion bound apart.
ORACLE_STEP = 1e-4
#: Fewest oracle poses a segment (plus its two ends).
ORACLE_MIN_SAMPLES = 200
#: Most oracle poses a segment (memory); a segment needing more is sampled at this count.
ORACLE_MAX_SAMPLES = 20_000
#: Relative rounding slack of the oracle's margin (times the largest coordinate).
ROUNDING_RTOL = 1e-12
#: Segments of the polygon inscribed in an obstacle disc, per quarter turn.
DISC_QUAD_SEGS = 256


def _rot(theta):
    c, s = np.cos(theta), np.sin(theta)
    return np.array([[c, -s], [s, c]])


def _local_vertices(shape) -> np.ndarray:
    if isinstance(shape, Box):
        a, b = shape.size[0] / 2, shape.size[1] / 2
        return np.array([[-a, -b], [a, -b], [a, b], [-a, b]], float)
    return np.asarray(shape.vertices, float)


def _obstacle_geometry(ob: Obstacle, pose) -> shapely.Geometry:
    parts = []
    for shape in ob.geometry:
        x, y, th = (float(v) for v in shape.offset)
        if isinstance(shape, Disc):
            c = _rot(pose[2]) @ [x, y] + pose[:2]
            parts.append(shapely.Point(c).buffer(float(shape.radius), quad_segs=DISC_QUAD_SEGS))
        else:
            v = (_local_vertices(shape) @ _rot(th).T + [x, y]) @ _rot(pose[2]).T + pose[:2]
            parts.append(shapely.Polygon(v))
    return shapely.union_all(parts)


def oracle(scene: Scene, trajectory, displacements) -> dict:
    """shapely's view: the deepest overlap (m, beyond the margin it counts) along the path."""
    traj = np.asarray(trajectory, float)
    touch, min_gap = scene_tolerances(scene, 0.005)
    scale = max(float(np.abs(np.asarray(scene.workspace, float)).max()),
                float(np.abs(traj[:, :2]).max()))
    margin = touch + min_gap / 2 + ROUNDING_RTOL * scale
    index = {ob.name: i for i, ob in enumerate(scene.obstacles)}
    obs = []
    for ob in scene.obstacles:
        d = displacements.get(ob.name)
        pose = displaced_pose(ob, d) if d is not None and ob.mode != "fixed" else \
            np.asarray(ob.pose, float)
        obs.append(_obstacle_geometry(ob, np.asarray(pose, float)))
    del index
    every = shapely.union_all(obs) if obs else shapely.GeometryCollection()
    R = geometry_extent(scene.robot.geometry)
    xmin, xmax, ymin, ymax = (float(v) for v in scene.workspace)
    deepest = -math.inf
    pairs = list(itertools.pairwise(traj)) or [(traj[0], traj[0])]
    for a, b in pairs:
        motion = float(np.hypot(*(b - a)[:2]) + R * abs(b[2] - a[2]))
        n = int(min(ORACLE_MAX_SAMPLES, max(ORACLE_MIN_SAMPLES,
                                             math.ceil(1.0 / ORACLE_STEP) if motion else 1)))
        poses = a + (b - a) * np.linspace(0.0, 1.0, n + 1)[:, None]
        for shape in scene.robot.geometry:
            x, y, th = (float(v) for v in shape.offset)
            rots = np.stack([np.cos(poses[:, 2]), -np.sin(poses[:, 2]),
                             np.sin(poses[:, 2]), np.cos(poses[:, 2])], 1).reshape(-1, 2, 2)
            if isinstance(shape, Disc):
                c = np.einsum("kij,j->ki", rots, [x, y]) + poses[:, :2]
                r = float(shape.radius)
                if not every.is_empty:
                    dist = shapely.distance(shapely.points(c), every)
                    inside = shapely.contains_xy(every, c[:, 0], c[:, 1])
                    deepest = max(deepest, float(np.where(inside, r + margin, r - dist).max()))
                out = np.maximum.reduce([xmin - c[:, 0] + r, c[:, 0] + r - xmax,
                                         ymin - c[:, 1] + r, c[:, 1] + r - ymax])
                deepest = max(deepest, float(out.max()))
            else:
                local = _local_vertices(shape) @ _rot(th).T + [x, y]
                v = np.einsum("kij,mj->kmi", rots, local) + poses[:, None, :2]
                out = np.maximum.reduce([xmin - v[..., 0], v[..., 0] - xmax,
                                         ymin - v[..., 1], v[..., 1] - ymax]).max(axis=1)
                deepest = max(deepest, float(out.max()))
                if not every.is_empty:
                    polys = shapely.polygons(v)
                    inter = shapely.intersection(polys, every)
                    eroded = shapely.buffer(inter, -margin)
                    if not np.all(shapely.is_empty(eroded)):
                        deepest = max(deepest, 2 * margin)
    return {"overlapping": deepest > margin, "deepest": deepest, "margin": margin}


# ------------------------------------------------------------------------------------------------
# Attacks
# ------------------------------------------------------------------------------------------------

def _scene(robot, obstacles, start, goal, ws=(-2.0, 2.0, -2.0, 2.0), name="attack", **planner):
    s = Scene(name=name, robot=Robot(model="dct", geometry=list(robot)), start=list(start),
              goal=list(goal), workspace=list(ws), obstacles=list(obstacles))
    for k, v in planner.items():
        setattr(s.planner, k, v)
    return s


def _wall(name="wall", mode="fixed", pose=(0.0, 0.0, 0.0), shape=None):
    return Obstacle(name=name, mode=mode, pose=list(pose),
                    geometry=[shape if shape is not None else Box(size=[0.02, 2.0])])


def attacks():
    """(class, name, scene, trajectory, displacements, expect) for every attack; expect is
    "oracle" (judged by shapely), "bad" (bad input: never feasible, never an exception),
    "infeasible" or "not feasible" (a violation, or an uncertified walk)."""
    out = []

    def add(cls, name, scene, traj, disp=None, expect="oracle"):
        out.append((cls, name, scene, traj, disp or {}, expect))

    through = [[-1, 0, 0], [1, 0, 0]]
    # Collinear vertices on a wall and on the robot.
    coll = Polygon(vertices=[[-0.01, -1], [0.01, -1], [0.01, 0], [0.01, 1], [-0.01, 1],
                             [-0.01, 1e-9]])
    add("collinear", "wall with collinear vertices, jumped", _scene([Disc(radius=0.1)],
        [_wall(shape=coll)], [-1, 0, 0], [1, 0, 0]), through)
    robot_coll = Polygon(vertices=[[-0.1, -0.1], [0, -0.1], [0.1, -0.1], [0.1, 0.1],
                                   [-0.1, 0.1]])
    add("collinear", "robot with collinear vertices, jumps", _scene([robot_coll], [_wall()],
        [-1, 0, 0], [1, 0, 0]), through)
    for depth in (-1e-3, -1e-6, 0.0, 1e-6, 1e-3):  # into the wall's top face (y = 1)
        y = 1.1 - depth
        add("collinear", f"collinear robot grazes a wall's top, {depth:g} deep", _scene(
            [robot_coll], [_wall()], [-1, y, 0], [1, y, 0]), [[-1, y, 0], [1, y, 0]])
    # Clockwise polygons.
    cw = Polygon(vertices=[[-0.01, -1], [-0.01, 1], [0.01, 1], [0.01, -1]])
    add("clockwise", "clockwise wall", _scene([Disc(radius=0.1)], [_wall(shape=cw)],
        [-1, 0, 0], [1, 0, 0]), through, expect="bad")
    add("clockwise", "clockwise robot", _scene([Polygon(vertices=[[0, 0], [0, 0.1],
        [0.1, 0]])], [], [-1, 0, 0], [1, 0, 0]), through, expect="bad")
    # Huge coordinates with tiny shapes.
    big_ws = (-1e4, 1e4, -1e4, 1e4)
    for r in (1e-6, 1e-5, 1e-3):
        w = Obstacle(name="thin", mode="fixed", pose=[9990.0, 9990.0, 0.0],
                     geometry=[Box(size=[2 * r, 1.0])])
        big = Obstacle(name="huge", mode="fixed", pose=[0.0, -5000.0, 0.0],
                       geometry=[Box(size=[1e4, 1e3])])
        add("scale", f"tiny disc {r:g} jumps a {2 * r:g} wall at 1e4", _scene(
            [Disc(radius=r)], [w, big], [9990 - 0.1, 9990, 0], [9990 + 0.1, 9990, 0],
            ws=big_ws), [[9990 - 0.1, 9990, 0], [9990 + 0.1, 9990, 0]])
        add("scale", f"tiny disc {r:g} grazes a huge wall's face", _scene(
            [Disc(radius=r)], [big], [-10, -4500 + r * 0.999, 0], [10, -4500 + r * 0.999, 0],
            ws=big_ws), [[-10, -4500 + r * 0.999, 0], [10, -4500 + r * 0.999, 0]])
        add("scale", f"disc {r:g} next to one of 1e4", _scene(
            [Disc(radius=r)], [Obstacle(name="d", mode="fixed", pose=[0, 0, 0],
                                        geometry=[Disc(radius=1e4)])],
            [-1e4 + r * 0.99, 0, 0], [-1e4 + r * 0.99, 0, 0], ws=big_ws),
            [[-1e4 + r * 0.99, 0, 0]])
        add("scale", f"disc {r:g} slides along one of 1e4 radius, inside by 0.5 %", _scene(
            [Disc(radius=r)], [Obstacle(name="d", mode="fixed", pose=[0, -1e4, 0],
                                        geometry=[Disc(radius=9999.0)])],
            [-0.5, -1 + r * 1.1, 0], [0.5, -1 + r * 1.1, 0], ws=big_ws),
            [[-0.5, -1 + r * 0.995, 0], [0.5, -1 + r * 0.995, 0]])
    # A robot polygon with a vertex far from its origin (motion bound R), turning over a wall.
    far = Polygon(vertices=[[-0.05, -0.05], [3.0, -0.01], [3.0, 0.01], [-0.05, 0.05]])
    w = _wall(pose=(0.0, 1.5, 0.0), shape=Box(size=[4.0, 0.02]))
    add("far vertex", "long robot sweeps its tip through a wall", _scene(
        [far], [w], [-1.5, 0, 0.3], [-1.5, 0, 1.2], ws=(-5, 5, -5, 5)),
        [[-1.5, 0, 0.3], [-1.5, 0, 1.2]])
    add("far vertex", "offset disc sweeps through a wall", _scene(
        [Disc(radius=0.05, offset=[3.0, 0.0, 0.0])], [w], [-1.5, 0, 0.3], [-1.5, 0, 1.2],
        ws=(-5, 5, -5, 5)), [[-1.5, 0, 0.3], [-1.5, 0, 1.2]])
    # Headings of 1e3 rad.
    add("theta", "turn from -1e3 to 1e3 rad by a bar near a pin", _scene(
        [Box(size=[0.6, 0.02])], [Obstacle(name="pin", mode="fixed", pose=[0.2, 0.2, 0],
                                           geometry=[Disc(radius=0.01)])],
        [0, 0, -1e3], [0, 0, 1e3], goal_angle_tolerance=10.0), [[0, 0, -1e3], [0, 0, 1e3]])
    add("theta", "heading 1e3 rad standing still", _scene([Box(size=[0.2, 0.02])], [],
        [0, 0, 1e3], [0, 0, 1e3]), [[0, 0, 1e3]])
    # Paths: single state inside a wall, repeated states, NaN, inf, 1e6 states.
    s = _scene([Disc(radius=0.1)], [_wall(mode="translate")], [0, 0, 0], [0, 0, 0])
    add("paths", "single state inside an obstacle", s, [[0, 0, 0]])
    add("paths", "repeated states inside an obstacle", s, [[0, 0, 0]] * 50)
    add("paths", "NaN state", s, [[0, 0, 0], [np.nan, 0, 0], [0, 0, 0]], expect="bad")
    add("paths", "inf state", s, [[0, 0, 0], [np.inf, 0, 0], [0, 0, 0]], expect="bad")
    add("paths", "1e6 states", _scene([Disc(radius=0.1)], [_wall()], [-1, 0, 0], [1, 0, 0]),
        np.linspace([-1, 0, 0], [1, 0, 0], 1_000_000), expect="bad")
    add("paths", "empty path", s, np.zeros((0, 3)), expect="bad")
    add("paths", "ragged path", s, [[0, 0, 0], [1, 0]], expect="bad")
    add("paths", "1e300 state", s, [[0, 0, 0], [1e300, 0, 0], [0, 0, 0]], expect="bad")
    # Jumps across a thin wall between knots while rotating.
    for robot in ([Box(size=[0.1, 0.3])], [Disc(radius=0.05, offset=[0.1, 0, 0])],
                  [Disc(radius=0.05), Polygon(vertices=[[0, -0.02], [0.2, 0], [0, 0.02]])]):
        add("jump", f"rotating {type(robot[-1]).__name__} jumps a thin wall", _scene(
            robot, [_wall(shape=Box(size=[0.001, 2.0]))], [-0.5, 0, 0], [0.5, 0, 3.0]),
            [[-0.5, 0, 0], [0.5, 0, 3.0]])
        add("jump", f"rotating {type(robot[-1]).__name__} jumps a thin wall in 3 knots",
            _scene(robot, [_wall(shape=Box(size=[0.001, 2.0]))], [-0.5, 0, 0], [0.5, 0, 0]),
            [[-0.5, 0, 0], [0.0, 0.0, 1.0], [0.5, 0, 0]])
    # Displacements.
    blocker = Obstacle(name="b", mode="translate", pose=[0, 0, 0],
                       geometry=[Box(size=[0.2, 0.2])])
    rot = Obstacle(name="r", mode="rotate", pose=[0, 0.5, 0], geometry=[Box(size=[0.04, 1.2])])
    base = dict(robot=[Disc(radius=0.1)], start=[-1, 0, 0], goal=[1, 0, 0])
    for name, d in (("NaN", [np.nan, 1.0]), ("inf", [0.0, np.inf]), ("string", "1, 2"),
                    ("bool", True), ("three", [0, 1, 2]), ("nested", [[0, 1]]),
                    ("None", None), ("dict", {"x": 1})):
        add("displacement", f"displacement {name}", _scene(obstacles=[blocker], **base),
            through, {"b": d}, expect="bad")
    for name, d in (("1e300", [0.0, 1e300]), ("1e308 and -1e308", [1e308, -1e308]),
                    ("numpy float32", np.array([0.0, 0.3], np.float32))):
        add("displacement", f"displacement {name}", _scene(obstacles=[blocker], **base),
            through, {"b": d}, expect="infeasible" if name != "numpy float32" else "oracle")
    add("displacement", "unknown key", _scene(obstacles=[blocker], **base), through,
        {"zz": [0, 1]}, expect="bad")
    add("displacement", "fixed obstacle displaced", _scene(obstacles=[_wall()], **base),
        through, {"wall": [0, 5]}, expect="bad")
    add("displacement", "fixed obstacle 'displaced' by zero, path through it", _scene(
        obstacles=[_wall()], **base), through, {"wall": [0, 0]})
    add("displacement", "rotate by 2 pi + eps (back in the path)", _scene(
        obstacles=[rot], **base), through, {"r": [2 * math.pi + 1e-9]})
    add("displacement", "rotate by 1e300", _scene(obstacles=[rot], **base), through,
        {"r": [1e300]})
    add("displacement", "rotate by pi/2 (clears the path)", _scene(obstacles=[rot], **base),
        through, {"r": [math.pi / 2]})
    two = [Obstacle(name="a", mode="translate", pose=[0, 0.5, 0],
                    geometry=[Box(size=[0.2, 0.2])]),
           Obstacle(name="c", mode="translate", pose=[0, 0.8, 0],
                    geometry=[Box(size=[0.2, 0.2])])]
    add("displacement", "touching at exactly 0 after displacement", _scene(
        obstacles=two, **base), through, {"a": [0.0, 0.1]}, expect="oracle")
    add("displacement", "overlapping by 1e-3 after displacement", _scene(
        obstacles=two, **base), through, {"a": [0.0, 0.101]}, expect="infeasible")
    planar = Obstacle(name="p", mode="planar", pose=[0, 0, 0], geometry=[Box(size=[0.04, 1.2])])
    for d in ([0.0, 0.0, 2 * math.pi], [0.0, 0.0, math.pi / 2], [0.0, 1.0, 0.0], [0.0, 0.0, 1e300],
              [0.0, 0.75, 2 * math.pi + 1e-12]):
        add("displacement", f"planar displacement {d}", _scene(obstacles=[planar], **base),
            through, {"p": d})
    # Multi-shape obstacles, workspace boundary on shapes.
    multi = Obstacle(name="m", mode="fixed", pose=[0, 0, 0], geometry=[
        Box(size=[0.2, 0.2]), Box(size=[0.2, 0.2], offset=[0.05, 0, 0]),
        Disc(radius=0.05, offset=[0, 0.3, 0])])
    add("multi", "multi-shape overlapping pieces, driven through", _scene(
        obstacles=[multi], **base), through)
    add("multi", "robot touching the workspace boundary exactly", _scene(
        [Disc(radius=0.1)], [], [-1.9, -1.9, 0], [1.9, -1.9, 0]), [[-1.9, -1.9, 0],
                                                                   [1.9, -1.9, 0]])
    add("multi", "robot 1e-4 over the workspace boundary", _scene(
        [Box(size=[0.2, 0.2])], [], [-1.9, -1.9, 0], [1.9, -1.9, 0]),
        [[-1.9, -1.9 - 1e-4, 0], [1.9, -1.9 - 1e-4, 0]], expect="infeasible")
    edge = Obstacle(name="e", mode="translate", pose=[1.9, 0, 0], geometry=[Box(size=[0.2, 0.2])])
    add("multi", "obstacle displaced onto the workspace boundary", _scene(
        obstacles=[edge], **base), [[-1, 0.5, 0], [1, 0.5, 0], [1, 0, 0]], {"e": [0.0, -0.0]})
    add("multi", "obstacle displaced 1e-4 beyond the boundary", _scene(
        obstacles=[edge], **base), [[-1, 0.5, 0], [1, 0.5, 0], [1, 0, 0]], {"e": [1e-4, 0.0]},
        expect="infeasible")
    # Work per pose: many vertices against many (bounded by MAX_WORK and PAIR_CHUNK).
    ring = np.linspace(0.0, 2.0 * math.pi, 1000, endpoint=False)

    def round_polygon(r):
        return Polygon(vertices=np.c_[r * np.cos(ring), r * np.sin(ring)].tolist())

    rail = [Obstacle(name=f"b{i}", mode="fixed", pose=[-4.9 + 0.05 * i, -0.025, 0.0],
                     geometry=[Box(size=[0.05, 0.05])]) for i in range(196)]
    xs = np.linspace(-4.8, 4.8, 200)
    turning = np.c_[xs, np.full_like(xs, 0.05 + 1e-7), (np.arange(len(xs)) % 2) * 1e-3]
    add("work", "1000-vertex robot turning along a rail of 196 boxes", _scene(
        [round_polygon(0.05)], rail, turning[0], turning[-1], ws=(-5.5, 5.5, -1, 1)),
        turning, expect="not feasible")
    big = Obstacle(name="big", mode="fixed", pose=[0, -1.0, 0], geometry=[round_polygon(0.999)])
    side = [[-0.5, 0.05 + 1e-4, 0.0], [0.5, 0.05 + 1e-4, 0.0]]
    add("work", "1000-vertex robot beside a 1000-vertex obstacle", _scene(
        [round_polygon(0.05)], [big], side[0], side[-1], ws=(-3, 3, -3, 3)), side)
    flat = Polygon(vertices=np.c_[0.1 * np.cos(ring), 0.02 * np.sin(ring)].tolist())
    stack = [Obstacle(name=f"e{i}", pose=[0.0, -1.9 + 0.05 * i, 0.0], geometry=[flat])
             for i in range(76)]  # ellipses clear by 1 cm, bounding circles meeting
    add("work", "76 obstacles of 1000 vertices, bounding circles meeting", _scene(
        [Disc(radius=0.05)], stack, [-1.5, 0, 0], [-1.2, 0, 0]), [[-1.5, 0, 0], [-1.2, 0, 0]],
        expect="not feasible")
    out += random_attacks(RANDOM_CASES, seed=0)
    return out


#: Random cases of the "random turning" class.
RANDOM_CASES = 60


def random_attacks(count: int, seed: int) -> list:
    """Random convex robots (a polygon, possibly off its origin, or discs off it) that turn and
    drive past thin walls in few knots: the Lipschitz bound's R and the bisection at work."""
    rng = random.Random(seed)
    out = []
    for i in range(count):
        n = rng.randint(3, 7)
        angles = sorted(rng.uniform(0, 2 * math.pi) for _ in range(n))
        size = rng.choice([0.02, 0.1, 0.3])
        off = [rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5), rng.uniform(-3, 3)]
        verts = [[size * math.cos(a) * rng.uniform(0.5, 1.0) + 0.0,
                  size * math.sin(a) * rng.uniform(0.5, 1.0)] for a in angles]
        hull = shapely.MultiPoint(verts).convex_hull
        if hull.geom_type != "Polygon" or hull.area < 1e-4 * size**2:
            continue
        ring = np.asarray(shapely.geometry.polygon.orient(hull, 1.0).exterior.coords)[:-1]
        robot = ([Polygon(vertices=ring.tolist(), offset=off)] if rng.random() < 0.6 else
                 [Disc(radius=size / 2, offset=off), Disc(radius=size / 4)])
        walls = []
        for k in range(rng.randint(1, 3)):
            walls.append(Obstacle(name=f"w{k}", mode="fixed",
                                  pose=[rng.uniform(-0.8, 0.8), rng.uniform(-0.8, 0.8),
                                        rng.uniform(-3, 3)],
                                  geometry=[Box(size=[rng.choice([1e-3, 0.01, 0.05]),
                                                      rng.uniform(0.2, 1.5)])]))
        knots = [[rng.uniform(-1.2, 1.2), rng.uniform(-1.2, 1.2), rng.uniform(-6, 6)]
                 for _ in range(rng.randint(2, 4))]
        scene = _scene(robot, walls, knots[0], knots[-1], ws=(-3, 3, -3, 3))
        try:
            load_scene_string(scene.to_yaml(), source="random")  # start and goal clear
        except SceneError:
            continue
        out.append(("random turning", f"random {i}", scene, knots, {}, "oracle"))
    return out


def stateful_attacks() -> list:
    """(class, name, run) where run() returns a problem string or None: a scene changed after
    its verifier was made, two scenes of one name, and edited result files at the CLI."""
    out = []

    def mutated():
        s = _scene([Disc(radius=0.1)], [], [-1, 0, 0], [1, 0, 0])
        v = Verifier(s)
        traj = [[-1, 0, 0], [1, 0, 0]]
        v.verify(traj, {})
        s.obstacles.append(_wall())
        if v.verify(traj, {}).feasible:
            return "false feasible: an obstacle appended after the verifier was made"
        s.obstacles[0].pose[0] = 1.5
        s.obstacles[0].geometry[0].size[0] = 3.5
        if v.verify(traj, {}).feasible:
            return "false feasible: an obstacle grown in place"
        return None

    def same_name():
        a = _scene([Disc(radius=0.1)], [], [-1, 0, 0], [1, 0, 0], name="same")
        b = _scene([Disc(radius=0.1)], [_wall()], [-1, 0, 0], [1, 0, 0], name="same")
        traj = [[-1, 0, 0], [1, 0, 0]]
        from mdmp_drake.verify import verify
        verify(a, traj, {})
        if verify(b, traj, {}).feasible:
            return "false feasible: the verdict of another scene of the same name"
        return None

    def cli_results():
        from mdmp_drake import scenes
        from mdmp_drake.pipeline import solve
        problems = []
        with tempfile.TemporaryDirectory() as tmp:
            scene = scenes.load("one_obstacle")
            res = solve(scene, seed=0)
            path = Path(tmp) / "result.json"
            res.save(path)
            good = json.loads(path.read_text())

            def run(doc, want, what):
                f = Path(tmp) / "edited.json"
                f.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
                r = subprocess.run([sys.executable, "-m", "mdmp_drake.cli", "verify",
                                    "one_obstacle", str(f)], capture_output=True, text=True,
                                   timeout=ATTACK_TIME_S)
                lines = r.stderr.strip().splitlines()
                if r.returncode != want:
                    problems.append(f"{what}: exit {r.returncode}, wanted {want}: "
                                    f"{r.stderr.strip()[-200:]}")
                elif want == 2 and (len(lines) != 1 or "Traceback" in r.stderr):
                    problems.append(f"{what}: not a one-line error: {r.stderr[-200:]}")

            run(good, 0, "the result as saved")
            doc = json.loads(json.dumps(good))
            doc["scene_hash" if "scene_hash" in doc else "scene"] = "0" * 64
            run(doc, 2, "a changed scene hash")
            doc = json.loads(json.dumps(good))
            doc["trajectory"] = [[x + 1e-9, y, th] for x, y, th in doc["trajectory"]]
            run(doc, 0, "the trajectory shifted by 1e-9")
            doc = json.loads(json.dumps(good))
            mid = len(doc["trajectory"]) // 2
            doc["trajectory"][mid][1] += 0.3  # a kink through the obstacle's original place
            doc["obstacles"] = [dict(o, displacement=[0.0, 0.0]) if "displacement" in o else o
                                for o in doc.get("obstacles", [])]
            doc["feasible"], doc["status"] = True, "feasible"
            run(doc, 1, "displacements undone, the plan still marked feasible")
            doc = json.loads(json.dumps(good))
            doc["trajectory"][1][0] = "nan"
            run(doc, 2, "a string in the trajectory")
            run(path.read_text()[:-40], 2, "a truncated result")
        return "; ".join(problems) or None

    out.append(("stateful", "scene changed after the verifier was made", mutated))
    out.append(("stateful", "two scenes of one name", same_name))
    out.append(("result files", "edited result files at mdmp verify", cli_results))
    return out


def python_attacks():
    """(class, name, builder) for scenes built in Python with bad values; every one must be a
    bad_input violation naming the field, never an exception or feasible."""
    def ob(shape):
        return lambda: _scene([Disc(radius=0.1)], [Obstacle(name="x", mode="translate",
                              pose=[1.5, 1.5, 0], geometry=[shape()])], [-1, 0, 0], [1, 0, 0])

    def robot(shape):
        return lambda: _scene([shape()], [], [-1, 0, 0], [1, 0, 0])

    cases = [
        ("negative radius", ob(lambda: Disc(radius=-0.1))),
        ("radius as a list", ob(lambda: Disc(radius=[0.1]))),
        ("offset a number", ob(lambda: Disc(radius=0.1, offset=0.0))),
        ("pose None", lambda: _scene([Disc(radius=0.1)], [Obstacle(
            name="x", pose=None, geometry=[Disc(radius=0.1)])], [-1, 0, 0], [1, 0, 0])),
        ("workspace strings", lambda: _scene([Disc(radius=0.1)], [], [-1, 0, 0], [1, 0, 0],
                                             ws=("-2", "2", "-2", "2"))),
        ("start None", lambda: Scene(name="x", robot=Robot(geometry=[Disc(radius=0.1)]),
                                     start=None, goal=[1, 0, 0])),
        ("obstacles not a list", lambda: Scene(name="x", robot=Robot(geometry=[Disc(radius=0.1)]),
                                               start=[-1, 0, 0], goal=[1, 0, 0], obstacles=None)),
        ("robot geometry [None]", robot(lambda: None)),
        ("zero radius", ob(lambda: Disc(radius=0.0))),
        ("None radius", ob(lambda: Disc(radius=None))),
        ("string radius", ob(lambda: Disc(radius="0.1"))),
        ("robot None radius", robot(lambda: Disc(radius=None))),
        ("negative box side", ob(lambda: Box(size=[-0.1, 0.1]))),
        ("box sizes as strings", ob(lambda: Box(size=["0.1", "0.1"]))),
        ("box size NaN numpy array", ob(lambda: Box(size=np.array([np.nan, 0.1])))),
        ("box size of 3", ob(lambda: Box(size=[0.1, 0.1, 0.1]))),
        ("box size None", ob(lambda: Box(size=None))),
        ("vertices (n, 3)", ob(lambda: Polygon(vertices=[[0, 0, 0], [1, 0, 0], [0, 1, 0]]))),
        ("ragged vertices", ob(lambda: Polygon(vertices=[[0, 0], [0.1, 0, 1], [0, 0.1]]))),
        ("vertices flat", ob(lambda: Polygon(vertices=[0, 0, 0.1, 0, 0, 0.1]))),
        ("vertices strings", ob(lambda: Polygon(vertices=[["0", "0"], ["1", "0"], ["0", "1"]]))),
        ("offset as numpy NaN", ob(lambda: Disc(radius=0.1, offset=np.array([np.nan, 0, 0])))),

        ("offset of 2", ob(lambda: Disc(radius=0.1, offset=[0.0, 0.0]))),
        ("geometry not a shape", ob(lambda: "disc")),
    ]
    for name, build in cases:
        yield ("python scene", name, build)


class _Timeout(Exception):
    pass


def _alarm(signum, frame):
    raise _Timeout


def _check(scene, traj, disp) -> dict:
    """One verification, bounded by ATTACK_TIME_S of wall clock (``_Timeout`` past it)."""
    t0 = time.process_time()
    signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(ATTACK_TIME_S)
    try:
        v = Verifier(scene).verify(traj, disp)
    finally:
        signal.alarm(0)
    return {"feasible": v.feasible, "kinds": sorted({x.kind for x in v.violations}),
            "first": v.violations[0].message if v.violations else "",
            "cpu_s": time.process_time() - t0, "checks": v.checks}


def run_attack(cls, name, scene, traj, disp, expect) -> dict:
    row = {"class": cls, "name": name, "expect": expect, "problem": None}
    try:
        row["python"] = _check(scene, traj, disp)
        try:
            loaded = load_scene_string(scene.to_yaml(), source=f"attack {name}")
        except SceneError as e:
            row["file"] = {"refused": str(e)}
        else:
            row["file"] = _check(loaded, traj, disp)
        if expect == "oracle":
            row["oracle"] = oracle(scene, traj, disp)
    except _Timeout:
        row["problem"] = f"past {ATTACK_TIME_S} s"
        return row
    except Exception as e:  # counted; must not happen
        row["problem"] = f"exception: {type(e).__name__}: {e}"
        return row
    verdicts = [row["python"]] + ([row["file"]] if "feasible" in row["file"] else [])
    feasible = any(v["feasible"] for v in verdicts)
    if expect == "oracle" and row["oracle"]["overlapping"] and feasible:
        row["problem"] = "false feasible"
    elif expect in ("bad", "infeasible", "not feasible") and feasible:
        row["problem"] = "false feasible"
    elif expect == "bad" and not all(set(v["kinds"]) & {"bad_input", "fixed_moved"}
                                     for v in verdicts):
        row["problem"] = "bad input not reported as bad_input"
    return row


def run_python_attack(cls, name, build) -> dict:
    row = {"class": cls, "name": name, "expect": "bad", "problem": None}
    try:
        scene = build()
        row["python"] = _check(scene, [[-1, 0, 0], [1, 0, 0]], {})
    except Exception as e:
        row["problem"] = f"exception: {type(e).__name__}: {e}"
        return row
    v = row["python"]
    if v["feasible"]:
        row["problem"] = "false feasible"
    elif "bad_input" not in v["kinds"] or "not a valid scene" in v["first"]:
        row["problem"] = "bad input without its field"
    return row


def summarize(rows: list[dict]) -> dict:
    by_class = collections.defaultdict(collections.Counter)
    for r in rows:
        c = by_class[r["class"]]
        c["attacks"] += 1
        c["false feasible"] += r["problem"] == "false feasible"
        c["problems"] += r["problem"] is not None
        c["oracle overlapping"] += bool(r.get("oracle", {}).get("overlapping"))
    return {k: dict(v) for k, v in by_class.items()}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", default=None, help="run only this class")
    ap.add_argument("--out", type=Path, default=DEFAULT_OUT)
    args = ap.parse_args(argv)
    rows = []
    for a in attacks():
        if args.only in (None, a[0]):
            rows.append(run_attack(*a))
    for a in python_attacks():
        if args.only in (None, a[0]):
            rows.append(run_python_attack(*a))
    for cls, name, fn in stateful_attacks():
        if args.only in (None, cls):
            try:
                problem = fn()
            except Exception as e:  # counted; must not happen
                problem = f"exception: {type(e).__name__}: {e}"
            rows.append({"class": cls, "name": name, "problem": problem})
    for r in rows:
        mark = "FAIL" if r["problem"] else "ok  "
        py = r.get("python", {})
        print(f"{mark} [{r['class']}] {r['name']}: {r['problem'] or ''} "
              f"python={py.get('feasible')} {py.get('kinds', '')} "
              f"oracle={r.get('oracle', {}).get('overlapping')} "
              f"cpu={py.get('cpu_s', 0):.2f}s")
    summary = summarize(rows)
    print(json.dumps(summary, indent=1))
    args.out.parent.mkdir(parents=True, exist_ok=True)
    write_atomic(args.out, json.dumps({"summary": summary, "rows": rows}, indent=1,
                                      default=str) + "\n")
    return 1 if any(r["problem"] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
