"""Random valid scenes for the robustness tests and the fuzz benchmark.

One generator, two sources of randomness: ``RandomSource`` (a seeded ``random.Random``, used by
``benchmarks/fuzz.py``) and ``HypothesisSource`` (a Hypothesis ``draw``, used by
``tests/test_robustness.py`` through ``scenes()``, so that failures shrink). The generator only
asks its source for integers, reals in a range and choices, so both give the same kind of scenes.

Every scene is valid by construction: a dct robot with one centred disc, 0-8 obstacles (discs,
boxes, convex polygons, sometimes two shapes in one obstacle) that translate, rotate, do both
(planar) or stay fixed, each inside the workspace (checked with its bounding circle), fixed
obstacles clear of the robot at the start and the goal (a fixed obstacle that would overlap
either becomes a translating one). Movable obstacles may overlap each other, the start and the
goal. The special cases the planner
must survive are drawn on purpose: no obstacles, start == goal, the goal inside a movable obstacle,
a disc that rotates about its own centre (a rotation that frees nothing).

The caps keep each solve short: ``planner.max_steps`` 80 and ``refinement.max_increments`` 60.

    >>> import random
    >>> from mdmp_drake.fuzz_scenes import RandomSource, generate
    >>> s = generate(RandomSource(random.Random(0)))
    >>> from mdmp_drake.loader import load_scene_string
    >>> scene = load_scene_string(s.text)
"""

import dataclasses as dc
import math
import random

from mdmp_drake.scene import Disc, Obstacle, Planner, Polygon, Robot, Scene, Weights

#: Caps written into every generated scene.
MAX_STEPS = 80
MAX_INCREMENTS = 60
REFINEMENT_SAMPLES = 16
#: Most obstacles in one scene.
MAX_OBSTACLES = 8
#: Decimals of every number written (the YAML holds exactly the values the generator checked).
DECIMALS = 4
#: Clearance kept between an obstacle's bounding circle and the walls, and between a fixed
#: obstacle's bounding circle and the robot at the start and goal, in meters.
MARGIN = 1e-3

SHAPES = ("disc", "box", "polygon")
MODES = ("translate", "rotate", "planar", "fixed")
#: How the start and goal are placed.
LAYOUTS = ("random", "across", "start_is_goal", "goal_in_movable")


class RandomSource:
    """Draws from a seeded ``random.Random``."""

    def __init__(self, rng: random.Random):
        self.rng = rng

    def integer(self, lo: int, hi: int) -> int:
        return self.rng.randint(lo, hi)

    def real(self, lo: float, hi: float) -> float:
        return self.rng.uniform(lo, hi)

    def choice(self, options):
        return options[self.rng.randrange(len(options))]


class HypothesisSource:
    """Draws from a Hypothesis ``draw`` (inside ``st.composite``)."""

    def __init__(self, draw):
        from hypothesis import strategies as st

        self.draw = draw
        self.st = st

    def integer(self, lo: int, hi: int) -> int:
        return self.draw(self.st.integers(lo, hi))

    def real(self, lo: float, hi: float) -> float:
        return self.draw(self.st.floats(lo, hi, allow_nan=False, allow_infinity=False))

    def choice(self, options):
        return self.draw(self.st.sampled_from(options))


@dc.dataclass
class FuzzScene:
    """A generated scene: its YAML text and what was drawn."""

    text: str
    layout: str
    obstacles: int
    modes: list[str]
    shapes: list[str]
    features: list[str]


def _r(v: float) -> float:
    """Round to DECIMALS (and turn -0.0 into 0.0)."""
    return round(v, DECIMALS) + 0.0


def _num(v: float) -> str:
    return f"{_r(v):.{DECIMALS}f}"


def _list(values) -> str:
    return "[" + ", ".join(_num(v) for v in values) + "]"


def _between(src, lo: float, hi: float) -> float:
    """A value in [lo, hi], rounded inwards so that it stays in the range after rounding."""
    scale = 10**DECIMALS
    lo_r = math.ceil(lo * scale - 1e-9) / scale
    hi_r = math.floor(hi * scale + 1e-9) / scale
    if hi_r <= lo_r:
        return _r((lo + hi) / 2)
    return min(max(_r(src.real(lo_r, hi_r)), lo_r), hi_r)


@dc.dataclass
class _Shape:
    yaml: str
    extent: float  # largest distance of a point of the shape from the obstacle origin
    kind: str


def _shape(src, size: float, *, offset: bool) -> _Shape:
    """One shape about ``size`` meters in radius, at the origin or at a small offset."""
    kind = src.choice(SHAPES)
    ox = oy = oth = 0.0
    if offset:
        ox = _r(src.real(-size, size))
        oy = _r(src.real(-size, size))
        oth = _r(src.real(-math.pi, math.pi))
    reach = math.hypot(ox, oy)
    off = f", offset: {_list([ox, oy, oth])}" if offset else ""
    if kind == "disc":
        radius = _between(src, 0.02, size)
        return _Shape(f"!Disc {{radius: {_num(radius)}{off}}}", reach + radius, kind)
    if kind == "box":
        a = _between(src, 0.02, 2 * size)
        b = _between(src, 0.02, 2 * size)
        return _Shape(f"!Box {{size: {_list([a, b])}{off}}}", reach + math.hypot(a, b) / 2, kind)
    # A convex polygon: vertices on a circle (or an ellipse), angles increasing (counter-clockwise)
    # and at least 0.3 rad apart so that no two coincide and none is collinear with its neighbours.
    n = src.integer(3, 7)
    gap = 0.3
    slack = 2 * math.pi - n * gap
    cuts = sorted(_r(src.real(0.0, slack)) for _ in range(n - 1))
    widths = [b - a for a, b in zip([0.0, *cuts], [*cuts, slack], strict=True)]
    phase = _r(src.real(0.0, 2 * math.pi))
    ax = _between(src, 0.03, size)
    ay = _between(src, max(0.03, ax / 3), max(0.03, ax))
    angles = []
    t = phase
    for w in widths:
        angles.append(t)
        t += gap + w
    verts = [[_r(ax * math.cos(a)), _r(ay * math.sin(a))] for a in angles]
    extent = reach + max(math.hypot(x, y) for x, y in verts)
    rows = ", ".join(_list(v) for v in verts)
    return _Shape(f"!Polygon {{vertices: [{rows}]{off}}}", extent, kind)


@dc.dataclass
class _Room:
    """The drawn workspace, robot radius, layout, start and goal."""

    ws: list[float]
    width: float
    height: float
    radius: float
    layout: str
    start: list[float]
    goal: list[float]


def _room(src) -> _Room:
    width = _between(src, 1.5, 5.0)
    height = _between(src, 1.0, 3.0)
    cx = _between(src, -1.0, 1.0)
    cy = _between(src, -1.0, 1.0)
    ws = [_r(cx - width / 2), _r(cx + width / 2), _r(cy - height / 2), _r(cy + height / 2)]
    radius = _between(src, 0.05, min(0.25, 0.2 * height))
    # The robot disc touches a wall at the extreme positions (distance 0 is clear).
    lo_x, hi_x = ws[0] + radius, ws[1] - radius
    lo_y, hi_y = ws[2] + radius, ws[3] - radius
    layout = src.choice(LAYOUTS)
    start = [_between(src, lo_x, hi_x), _between(src, lo_y, hi_y),
             _between(src, -math.pi, math.pi)]
    if layout == "across":
        start[0] = _between(src, lo_x, lo_x + 0.2 * width)
        goal = [_between(src, hi_x - 0.2 * width, hi_x), _between(src, lo_y, hi_y), 0.0]
    elif layout == "start_is_goal":
        goal = list(start)
    else:
        goal = [_between(src, lo_x, hi_x), _between(src, lo_y, hi_y),
                _between(src, -math.pi, math.pi)]
    return _Room(ws, width, height, radius, layout, start, goal)


def _obstacle(src, i: int, room: _Room, features: list[str]) -> tuple[str, str, list[_Shape]]:
    """Obstacle ``o{i}``: its YAML line, its mode and its shapes."""
    ws, start, goal = room.ws, room.start, room.goal
    size = _between(src, 0.05, min(0.5, 0.3 * min(room.width, room.height)))
    parts = [_shape(src, size, offset=False)]
    if src.integer(0, 4) == 0:
        parts.append(_shape(src, size / 2, offset=True))
        features.append("two_shapes")
    extent = max(p.extent for p in parts)
    mode = src.choice(MODES)
    if room.layout == "goal_in_movable" and i == 0:
        mode = src.choice(("translate", "rotate"))
        x0, y0 = goal[0], goal[1]
        features.append("goal_in_movable")
    else:
        x0 = src.real(ws[0], ws[1])
        y0 = src.real(ws[2], ws[3])
    # Keep the bounding circle inside the workspace (clamping towards the middle).
    x = _r(min(max(x0, ws[0] + extent + MARGIN), ws[1] - extent - MARGIN))
    y = _r(min(max(y0, ws[2] + extent + MARGIN), ws[3] - extent - MARGIN))
    theta = _between(src, -math.pi, math.pi)
    if mode == "fixed":
        clear = extent + room.radius + MARGIN
        if (math.hypot(x - start[0], y - start[1]) < clear
                or math.hypot(x - goal[0], y - goal[1]) < clear):
            mode = "translate"
            features.append("fixed_made_movable")
    if mode == "rotate" and len(parts) == 1 and parts[0].kind == "disc":
        features.append("rotating_disc")
    weight = _between(src, 0.1, 10.0)
    geometry = ", ".join(p.yaml for p in parts)
    line = (f"  - {{name: o{i}, mode: {mode}, pose: {_list([x, y, theta])}, "
            f"weight: {_num(weight)}, geometry: [{geometry}]}}")
    return line, mode, parts


def generate(src) -> FuzzScene:
    """A random valid scene drawn from ``src`` (a RandomSource or a HypothesisSource)."""
    features: list[str] = []
    room = _room(src)
    count = src.integer(0, MAX_OBSTACLES)
    if room.layout == "goal_in_movable" and count == 0:
        count = 1
    if count == 0:
        features.append("no_obstacles")
    if room.layout == "start_is_goal":
        features.append("start_is_goal")
    obstacles, modes, shapes = [], [], []
    for i in range(count):
        line, mode, parts = _obstacle(src, i, room, features)
        obstacles.append(line)
        modes.append(mode)
        shapes.extend(p.kind for p in parts)
    horizon = src.choice((8, 12, 21))
    lines = [
        "name: fuzz",
        "robot:",
        "  model: dct",
        f"  geometry: [!Disc {{radius: {_num(room.radius)}}}]",
        f"start: {_list(room.start)}",
        f"goal: {_list(room.goal)}",
        f"workspace: {_list(room.ws)}",
        "obstacles:" if obstacles else "obstacles: []",
        *obstacles,
        f"planner: {{max_steps: {MAX_STEPS}, horizon: {horizon}}}",
        f"refinement: {{max_increments: {MAX_INCREMENTS}, samples: {REFINEMENT_SAMPLES}}}",
        "",
    ]
    return FuzzScene(text="\n".join(lines), layout=room.layout, obstacles=count, modes=modes,
                     shapes=shapes, features=sorted(set(features)))


def scenes():
    """A Hypothesis strategy of FuzzScene."""
    from hypothesis import strategies as st

    @st.composite
    def _scenes(draw):
        return generate(HypothesisSource(draw))

    return _scenes()


def random_scenes(count: int, seed: int = 0):
    """``count`` scenes from one seeded generator (the same seed gives the same scenes)."""
    src = RandomSource(random.Random(seed))
    for _ in range(count):
        yield generate(src)


# ------------------------------------------------------------------------------------------------
# Degenerate geometry: adversarial plans for the verifier
# ------------------------------------------------------------------------------------------------

#: Kinds of degenerate cases: a wall with a vertex next to a corner (``near_duplicate``), a robot
#: polygon with one (``robot_near_duplicate``), a scene scaled to an extreme and far from the
#: origin (``extreme_scale``); each with a plan that jumps over the wall in one segment, drives
#: through it, or grazes its face at a small signed distance.
DEGENERATE_KINDS = ("near_duplicate", "robot_near_duplicate", "extreme_scale")
DEGENERATE_PLANS = ("jump", "through", "graze")
#: Distances of the extra vertex from its corner, relative to the polygon's size: above and
#: below the loader's MIN_EDGE_RTOL, down to a length that squares to 0 and a subnormal one.
NEAR_DUPLICATE_RTOL = (1e-2, 1e-5, 1e-7, 1e-9, 1e-12, 1e-170, 1e-300)
#: Signed distances of a grazing path from the wall's face, relative to the smallest feature.
GRAZE_RTOL = (-1e-2, -1e-4, -1e-6, 0.0, 1e-6, 1e-4, 1e-2)
#: Scales (powers of ten) of an extreme-scale case: shapes from about 1 um to about 100 m.
SCALE_EXPONENTS = (-5, -4, -3, -2, 0, 2)


@dc.dataclass
class DegenerateCase:
    """A scene built in Python with a plan for it, and what was drawn.

    Attributes:
        scene: the scene (not validated: it may be degenerate on purpose).
        trajectory: (N x 3) robot states.
        kind: one of DEGENERATE_KINDS.
        plan: one of DEGENERATE_PLANS.
        detail: the drawn numbers (scale, relative vertex offset, graze distance).
    """

    scene: object
    trajectory: list
    kind: str
    plan: str
    detail: dict


def _square(half_w: float, half_h: float, extra: float | None) -> list[list[float]]:
    """A rectangle of half sizes (half_w, half_h) about the origin, counter-clockwise, with one
    extra vertex ``extra`` (m) along the bottom edge from the lower-left corner (a corner moved to
    the frame's origin so that a tiny offset stays a distinct number)."""
    verts = [[0.0, 0.0], [2 * half_w, 0.0], [2 * half_w, 2 * half_h], [0.0, 2 * half_h]]
    if extra is not None:
        verts.insert(1, [extra, 0.0])
    return verts


def degenerate_case(rng: random.Random) -> DegenerateCase:
    """One degenerate case (see DEGENERATE_KINDS and DEGENERATE_PLANS)."""
    kind = rng.choice(DEGENERATE_KINDS)
    plan = rng.choice(DEGENERATE_PLANS)
    scale = 10.0 ** rng.choice(SCALE_EXPONENTS) if kind == "extreme_scale" else 1.0
    r = rng.uniform(0.05, 0.3) * scale  # robot half size
    w = rng.uniform(0.02, 0.4) * scale  # wall thickness
    h = rng.uniform(4.0, 8.0) * r  # wall half height
    rel = rng.choice(NEAR_DUPLICATE_RTOL)
    detail = {"scale": scale, "robot": r, "wall": w}
    wall_extra = robot_extra = None
    if kind == "near_duplicate":
        wall_extra = rel * 2 * h
        detail["vertex_rtol"] = rel
    elif kind == "robot_near_duplicate":
        robot_extra = rel * 2 * r
        detail["vertex_rtol"] = rel
    centre = rng.choice([0.0, rng.uniform(-5e3, 5e3)])  # far out: rounding at 1e-12 of it
    detail["centre"] = centre
    wall = Polygon(vertices=_square(w / 2, h, wall_extra), offset=[-w / 2, -h, 0.0])
    if kind == "robot_near_duplicate":
        robot = Polygon(vertices=_square(r, r, robot_extra), offset=[-r, -r, 0.0])
    else:
        robot = Disc(radius=r)
    mode = rng.choice(["fixed", "translate"])
    span = 3.0 * (r + w) + 2 * h
    ws = [centre - span, centre + span, -span, span]
    touch = r + w / 2  # the robot's centre touching the wall's face
    feature = min(r, w / 2)
    if plan == "graze":
        delta = rng.choice(GRAZE_RTOL) * feature
        detail["graze"] = delta
        x = centre - touch - delta
        traj = [[x, -h - 2 * r, 0.0], [x, 0.0, 0.0], [x, h + 2 * r, 0.0]]
    else:
        standoff = touch + rng.choice([0.0, 1e-6, 1e-3]) * feature
        a, b = [centre - standoff, 0.0, 0.0], [centre + standoff, 0.0, 0.0]
        steps = 1 if plan == "jump" else rng.randint(2, 40)
        traj = [[a[0] + (b[0] - a[0]) * k / steps, 0.0, 0.0] for k in range(steps + 1)]
    scene = Scene(name="degenerate", robot=Robot(model="point", geometry=[robot]),
                  start=list(traj[0]), goal=list(traj[-1]), workspace=ws,
                  obstacles=[Obstacle(name="wall", mode=mode, pose=[centre, 0.0, 0.0],
                                      geometry=[wall])],
                  weights=Weights(M_u=[1.0, 1.0]), planner=Planner(goal_tolerance=1e-6))
    return DegenerateCase(scene, traj, kind, plan, detail)


def degenerate_cases(count: int, seed: int = 0):
    """``count`` degenerate cases from one seeded generator."""
    rng = random.Random(seed)
    for _ in range(count):
        yield degenerate_case(rng)


__all__ = ["DEGENERATE_KINDS", "DEGENERATE_PLANS", "DegenerateCase", "FuzzScene",
           "HypothesisSource", "RandomSource", "degenerate_case", "degenerate_cases", "generate",
           "random_scenes", "scenes"]
