"""Typed scene description: the YAML schema, its loader, and validation.

A scene holds everything Definition 1 of the paper needs: the robot (dynamics model, geometry,
control limits), the start x^0 and goal x^g, the workspace, and the obstacles o^i with their
displacement mode and cost weight c_i; plus the weights of the planning phase (M_u, M_x, M_i,
M_g), the look-ahead L and the refinement increment Delta.

The schema is a tree of dataclasses read by ``pydrake.common.yaml.yaml_load_typed``. Before that,
the raw YAML is read with a safe loader and walked against the schema, so that every error names
the file and the offending field (``obstacles[3].geometry[0].radius``) instead of a bare type name.
"""

import dataclasses as dc
import hashlib
import math
import re
import types
import typing
from pathlib import Path
from typing import Union

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from mdmp_drake.systems import DEFAULT_LIMITS, MODEL_INPUTS, MODEL_NAMES

#: Robot dynamics models known to the planner, and their input counts (``mdmp_drake.systems``).
ROBOT_MODELS = MODEL_NAMES
#: Displacement modes of an obstacle.
OBSTACLE_MODES = ("translate", "rotate", "fixed")
#: Largest scene file accepted, in bytes (a scene of 10,000 obstacles is about 1.5 MB).
MAX_SCENE_BYTES = 8_000_000
#: Largest number of YAML nodes accepted (guards against alias bombs).
MAX_YAML_NODES = 500_000


class SceneError(ValueError):
    """A scene that cannot be loaded or is not valid; the message names the file and field."""

    def __init__(self, message: str, *, source: str | None = None, field: str | None = None):
        self.source = source
        self.field = field
        self.reason = message
        where = ": ".join(p for p in (source, field) if p)
        super().__init__(f"{where}: {message}" if where else message)


# ------------------------------------------------------------------------------------------------
# Schema
# ------------------------------------------------------------------------------------------------


def _zeros3() -> list[float]:
    return [0.0, 0.0, 0.0]


@dc.dataclass
class Disc:
    """A disc (a sphere in the plane z = 0 in the Drake world)."""

    # Radius, in meters.
    radius: float = 0.0
    # Pose of the disc centre in its body frame: x, y in meters, theta in radians.
    offset: list[float] = dc.field(default_factory=_zeros3)


@dc.dataclass
class Box:
    """A rectangle centred at ``offset``."""

    # Side lengths along the shape's own x and y axes, in meters.
    size: list[float] = dc.field(default_factory=list)
    # Pose of the rectangle centre in its body frame: x, y in meters, theta in radians.
    offset: list[float] = dc.field(default_factory=_zeros3)


@dc.dataclass
class Polygon:
    """A convex polygon, vertices counter-clockwise."""

    # Vertices [[x, y], ...] in meters, in the shape frame, convex and counter-clockwise.
    vertices: list[list[float]] = dc.field(default_factory=list)
    # Pose of the shape frame in its body frame: x, y in meters, theta in radians.
    offset: list[float] = dc.field(default_factory=_zeros3)


Shape = Union[Disc, Box, Polygon]  # noqa: UP007  (yaml_load_typed reads typing.Union)
SHAPE_TYPES = (Disc, Box, Polygon)


@dc.dataclass
class Limits:
    """Control bounds, one entry per input of the robot model."""

    # Lower bound of each input (model units: m, rad, m/s or rad/s).
    lower: list[float] = dc.field(default_factory=list)
    # Upper bound of each input.
    upper: list[float] = dc.field(default_factory=list)


@dc.dataclass
class Robot:
    """The robot: dynamics model, geometry and control limits."""

    # Dynamics model: dct (down-range / cross-range / turn, discrete), body_velocity (u, v, omega,
    # continuous; the paper's L-shaped robot) or point (holonomic single integrator in x, y).
    model: str = "dct"
    # Shapes in the robot frame; their union is the robot.
    geometry: list[Shape] = dc.field(default_factory=list)
    # Control bounds; when absent, model defaults are used (see DEFAULT_LIMITS).
    limits: Limits | None = None
    # Time step of one control interval, in seconds.
    time_step: float = 0.1




@dc.dataclass
class Obstacle:
    """One obstacle o^i."""

    # Unique name.
    name: str = ""
    # translate (x, y), rotate (about the pose origin) or fixed (a wall: never moves, never
    # touched).
    mode: str = "translate"
    # Original pose x, y (m), theta (rad) of the obstacle frame in the world.
    pose: list[float] = dc.field(default_factory=_zeros3)
    # Shapes in the obstacle frame; their union is the obstacle.
    geometry: list[Shape] = dc.field(default_factory=list)
    # Displacement cost weight c_i (dimensionless) in sum_i c_i |d_i|.
    weight: float = 1.0
    # Overlap penalty weight M_i of the planning phase; None takes weights.M_i.
    M: float | None = None


@dc.dataclass
class Weights:
    """Weights of the planning-phase cost J_k (paper eq. cost_fn)."""

    # Diagonal of M_u, the control-effort weight, one per input.
    M_u: list[float] = dc.field(default_factory=lambda: [1.0, 1.0, 1.0])
    # Diagonal of M_x, the weight of the running state cost (the paper's ||x||^2_{M_x}, measured
    # here from the goal: rho(x_{k+l} - x^g; M_x) at every knot), x, y, theta.
    M_x: list[float] = dc.field(default_factory=lambda: [1.0, 1.0, 0.0])
    # Default overlap penalty M_i (per m^2 of squared overlap) for obstacles that give none.
    M_i: float = 100.0
    # Diagonal of M_g, the terminal goal weight (x, y, theta).
    M_g: list[float] = dc.field(default_factory=lambda: [100.0, 100.0, 1.0])
    # Distance (m) from the goal within which the goal terms are the paper's quadratic
    # ||e||^2_M; beyond it they grow linearly (pseudo-Huber), so the pull towards the goal does
    # not fade and the robot does not stall against clutter. .inf gives the purely quadratic
    # terms of the paper.
    huber_delta: float = 0.5


@dc.dataclass
class Planner:
    """Settings of the receding-horizon planning phase."""

    # Look-ahead L (number of control samples in each horizon).
    horizon: int = 21
    # Cap on receding-horizon steps; hitting it is a failure.
    max_steps: int = 600
    # Goal reached when the position is within this distance of the goal, in meters.
    goal_tolerance: float = 0.05
    # ... and the heading within this angle, in radians (pi or more ignores the heading).
    goal_angle_tolerance: float = 0.2
    # NLP solver: snopt, ipopt or rti (Gauss-Newton QPs).
    solver: str = "snopt"
    # Rounds of the closed loop between the phases (1 to 10; 1 turns it off): when a round's
    # plan is not verified, the obstacles in conflict get a higher overlap weight, then are
    # treated as fixed, and the scene is planned and refined again (mdmp_drake.rounds).
    rounds: int = 3


@dc.dataclass
class Refinement:
    """Settings of the refinement phase."""

    # Increment Delta of the displacement magnitude (m for translation, rad for rotation).
    delta: float = 0.01
    # Candidate poses sampled per obstacle per increment.
    samples: int = 32
    # Cap on increments per obstacle before giving up.
    max_increments: int = 400
    # Seed of the sampling.
    seed: int = 0
    # Run the optimisation polish of the displacements after the sampling.
    polish: bool = True
    # Then the joint polish of path and displacements (kept only when verified and better).
    joint: bool = True


@dc.dataclass
class Scene:
    """A minimum displacement motion planning problem."""

    # Scene name.
    name: str = "scene"
    # The robot.
    robot: Robot = dc.field(default_factory=Robot)
    # Start state x^0: x, y (m), theta (rad).
    start: list[float] = dc.field(default_factory=_zeros3)
    # Goal state x^g: x, y (m), theta (rad).
    goal: list[float] = dc.field(default_factory=_zeros3)
    # Workspace bounds [xmin, xmax, ymin, ymax] in meters; the robot and every obstacle stay inside.
    workspace: list[float] = dc.field(default_factory=lambda: [-1.0, 1.0, -1.0, 1.0])
    # The obstacles.
    obstacles: list[Obstacle] = dc.field(default_factory=list)
    # Planning-phase weights.
    weights: Weights = dc.field(default_factory=Weights)
    # Planning-phase settings.
    planner: Planner = dc.field(default_factory=Planner)
    # Refinement-phase settings.
    refinement: Refinement = dc.field(default_factory=Refinement)

    # --------------------------------------------------------------------------------------------
    def to_yaml(self) -> str:
        """The scene as YAML that ``load_scene_string`` reads back to an equal scene."""
        return yaml_dump_typed(self)

    def content_hash(self) -> str:
        """SHA-256 of the canonical YAML dump; identifies the problem in a Result."""
        return hashlib.sha256(self.to_yaml().encode()).hexdigest()

    def movable(self) -> list[Obstacle]:
        return [o for o in self.obstacles if o.mode != "fixed"]

    def control_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """Lower and upper control bounds (the scene's or the model default)."""
        if self.robot.limits is not None:
            return (np.asarray(self.robot.limits.lower, float),
                    np.asarray(self.robot.limits.upper, float))
        lo, hi = DEFAULT_LIMITS[self.robot.model]
        return np.asarray(lo, float), np.asarray(hi, float)

    def overlap_weight(self, obstacle: Obstacle) -> float:
        """M_i of an obstacle."""
        return self.weights.M_i if obstacle.M is None else float(obstacle.M)


# ------------------------------------------------------------------------------------------------
# Safe YAML reading with field paths
# ------------------------------------------------------------------------------------------------

_TAGS = {cls.__name__: cls for cls in SHAPE_TYPES}


@dc.dataclass
class _Tagged:
    tag: str
    value: object


class _SafeLoader(yaml.SafeLoader):
    """Safe loader that knows the shape tags and constructs nothing else."""


def _construct_tagged(loader: _SafeLoader, tag_suffix: str, node: yaml.Node) -> _Tagged:
    if isinstance(node, yaml.MappingNode):
        value = loader.construct_mapping(node, deep=True)
    elif isinstance(node, yaml.SequenceNode):
        value = loader.construct_sequence(node, deep=True)
    else:
        value = loader.construct_scalar(node)
    return _Tagged(tag_suffix, value)


_SafeLoader.add_multi_constructor("!", _construct_tagged)
# YAML 1.2 floats (as Drake's own loader reads them): 5e-1, 1E3 and .5 are numbers too.
_SafeLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)?\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                  |[-+]?[0-9][0-9_]*[eE][-+]?[0-9]+
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))


def _count_nodes(node: yaml.Node, limit: int) -> int:
    """Number of nodes with aliases expanded, stopping once past ``limit``."""
    count = 0
    stack = [node]
    while stack:
        n = stack.pop()
        count += 1
        if count > limit:
            return count
        if isinstance(n, yaml.MappingNode):
            for k, v in n.value:
                stack.append(k)
                stack.append(v)
        elif isinstance(n, yaml.SequenceNode):
            stack.extend(n.value)
    return count


def _read_raw(text: str, source: str) -> object:
    try:
        node = yaml.compose(text, Loader=_SafeLoader)
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise SceneError(f"not valid YAML{where}: {problem}", source=source) from None
    if node is None:
        raise SceneError("the file is empty", source=source)
    if _count_nodes(node, MAX_YAML_NODES) > MAX_YAML_NODES:
        raise SceneError(f"more than {MAX_YAML_NODES} YAML nodes once aliases are expanded",
                         source=source)
    try:
        return _SafeLoader(text).get_single_data()
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(e, "problem", None) or str(e).splitlines()[0]
        raise SceneError(f"not valid YAML{where}: {problem}", source=source) from None


def _type_name(tp: object) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def _check_raw(value: object, tp: object, path: str, source: str) -> None:
    """Walk raw YAML data against a schema type; raise SceneError naming the field."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        if value is None and type(None) in args:
            return
        if all(dc.is_dataclass(a) for a in options) and len(options) > 1:
            if isinstance(value, _Tagged):
                cls = _TAGS.get(value.tag)
                if cls is None or cls not in options:
                    names = ", ".join("!" + a.__name__ for a in options)
                    raise SceneError(f"unknown shape tag !{value.tag} (expected one of {names})",
                                     source=source, field=path)
                _check_raw(value.value, cls, path, source)
                return
            if isinstance(value, dict):
                # As in yaml_load_typed, an untagged mapping is the first option (a Disc).
                _check_raw(value, options[0], path, source)
                return
            raise SceneError("expected a tagged shape such as !Disc {radius: 0.2}",
                             source=source, field=path)
        _check_raw(value, options[0], path, source)
        return
    if isinstance(value, _Tagged):
        raise SceneError(f"unexpected tag !{value.tag}", source=source, field=path or None)
    if dc.is_dataclass(tp):
        if not isinstance(value, dict):
            raise SceneError(f"expected a mapping for {tp.__name__}, got {type(value).__name__}",
                             source=source, field=path or None)
        hints = typing.get_type_hints(tp)
        known = {f.name for f in dc.fields(tp)}
        for key in value:
            if not isinstance(key, str) or key not in known:
                allowed = ", ".join(sorted(known))
                raise SceneError(f"unknown key {key!r} (allowed: {allowed})", source=source,
                                 field=f"{path}.{key}" if path else str(key))
        for key, sub in value.items():
            _check_raw(sub, hints[key], f"{path}.{key}" if path else key, source)
        return
    if origin is list:
        if not isinstance(value, list):
            raise SceneError(f"expected a list, got {type(value).__name__}", source=source,
                             field=path)
        for i, item in enumerate(value):
            _check_raw(item, args[0], f"{path}[{i}]", source)
        return
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise SceneError(f"expected a number, got {value!r}", source=source, field=path)
        try:
            float(value)
        except OverflowError:
            raise SceneError("number too large", source=source, field=path) from None
        return
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"expected an integer, got {value!r}", source=source, field=path)
        return
    if tp is bool:
        if not isinstance(value, bool):
            raise SceneError(f"expected true or false, got {value!r}", source=source, field=path)
        return
    if tp is str:
        if not isinstance(value, str):
            raise SceneError(f"expected a string, got {value!r}", source=source, field=path)
        return
    raise SceneError(f"cannot check values of type {_type_name(tp)}", source=source, field=path)


# ------------------------------------------------------------------------------------------------
# Validation of values
# ------------------------------------------------------------------------------------------------


def _finite(values: list[float], path: str, source: str) -> None:
    for i, v in enumerate(values):
        if not math.isfinite(v):
            raise SceneError(f"must be finite, got {v}", source=source, field=f"{path}[{i}]")


def _length(values: list, n: int, path: str, source: str) -> None:
    if len(values) != n:
        raise SceneError(f"expected {n} entries, got {len(values)}", source=source, field=path)


def _positive(v: float, path: str, source: str) -> None:
    if not math.isfinite(v) or v <= 0:
        raise SceneError(f"must be a finite number > 0, got {v}", source=source, field=path)


def polygon_area2(vertices: np.ndarray) -> float:
    """Twice the signed area of a polygon (positive when counter-clockwise)."""
    x, y = vertices[:, 0], vertices[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


#: Relative tolerance for polygon convexity: a cross product may be this far below zero (scaled by
#: the edge lengths) and still count as a straight angle, so that collinear vertices are accepted.
CONVEXITY_RTOL = 1e-9


def _check_shape(shape: Shape, path: str, source: str) -> None:
    _length(shape.offset, 3, f"{path}.offset", source)
    _finite(shape.offset, f"{path}.offset", source)
    if isinstance(shape, Disc):
        _positive(shape.radius, f"{path}.radius", source)
    elif isinstance(shape, Box):
        _length(shape.size, 2, f"{path}.size", source)
        for i, s in enumerate(shape.size):
            _positive(s, f"{path}.size[{i}]", source)
    else:
        if len(shape.vertices) < 3:
            raise SceneError(f"a polygon needs at least 3 vertices, got {len(shape.vertices)}",
                             source=source, field=f"{path}.vertices")
        for i, v in enumerate(shape.vertices):
            _length(v, 2, f"{path}.vertices[{i}]", source)
            _finite(v, f"{path}.vertices[{i}]", source)
        verts = np.asarray(shape.vertices, float)
        area2 = polygon_area2(verts)
        scale = max(float(np.ptp(verts, axis=0).max()), 1e-300)
        if not area2 > 1e-12 * scale**2:
            what = "clockwise" if area2 < 0 else "degenerate (zero area)"
            raise SceneError(f"polygon is {what}; vertices must be counter-clockwise",
                             source=source, field=f"{path}.vertices")
        n = len(verts)
        for i in range(n):
            a, b, c = verts[i - 1], verts[i], verts[(i + 1) % n]
            e1, e2 = b - a, c - b
            cross = e1[0] * e2[1] - e1[1] * e2[0]
            if cross < -CONVEXITY_RTOL * np.linalg.norm(e1) * np.linalg.norm(e2):
                raise SceneError(f"polygon is not convex at vertex {i}", source=source,
                                 field=f"{path}.vertices")
            if np.linalg.norm(e2) == 0:
                raise SceneError(f"vertices {i} and {(i + 1) % n} coincide", source=source,
                                 field=f"{path}.vertices")


def _check_geometry(shapes: list[Shape], path: str, source: str) -> None:
    if not shapes:
        raise SceneError("geometry is empty; give at least one shape", source=source, field=path)
    for j, shape in enumerate(shapes):
        _check_shape(shape, f"{path}[{j}]", source)


def validate_scene(scene: Scene, *, source: str = "<scene>") -> Scene:
    """Check every value of ``scene``; raise SceneError naming the first bad field.

    Geometric checks that need the Drake world (start or goal inside fixed geometry) are made by
    ``mdmp_drake.world.check_scene_geometry``, which ``load_scene`` also runs.
    """
    if not scene.name:
        raise SceneError("must not be empty", source=source, field="name")
    robot = scene.robot
    if robot.model not in ROBOT_MODELS:
        allowed = ", ".join(ROBOT_MODELS)
        raise SceneError(f"unknown robot model {robot.model!r} (allowed: {allowed})",
                         source=source, field="robot.model")
    _check_geometry(robot.geometry, "robot.geometry", source)
    _positive(robot.time_step, "robot.time_step", source)
    n_u = MODEL_INPUTS[robot.model]
    if robot.limits is not None:
        for key in ("lower", "upper"):
            vals = getattr(robot.limits, key)
            _length(vals, n_u, f"robot.limits.{key}", source)
            for i, v in enumerate(vals):
                if math.isnan(v):
                    raise SceneError("must not be NaN", source=source,
                                     field=f"robot.limits.{key}[{i}]")
        for i, (lo, hi) in enumerate(zip(robot.limits.lower, robot.limits.upper, strict=True)):
            if lo > hi:
                raise SceneError(f"lower bound {lo} exceeds upper bound {hi}", source=source,
                                 field=f"robot.limits.lower[{i}]")
    for key in ("start", "goal"):
        vals = getattr(scene, key)
        _length(vals, 3, key, source)
        _finite(vals, key, source)
    ws = scene.workspace
    _length(ws, 4, "workspace", source)
    _finite(ws, "workspace", source)
    if not (ws[0] < ws[1] and ws[2] < ws[3]):
        raise SceneError(f"needs xmin < xmax and ymin < ymax, got {ws}", source=source,
                         field="workspace")
    for key in ("start", "goal"):
        x, y = getattr(scene, key)[:2]
        if not (ws[0] <= x <= ws[1] and ws[2] <= y <= ws[3]):
            raise SceneError(f"({x}, {y}) lies outside the workspace {ws}", source=source,
                             field=key)
    names: set[str] = set()
    for i, ob in enumerate(scene.obstacles):
        path = f"obstacles[{i}]"
        if not ob.name:
            raise SceneError("must not be empty", source=source, field=f"{path}.name")
        if ob.name in names:
            raise SceneError(f"duplicate obstacle name {ob.name!r}", source=source,
                             field=f"{path}.name")
        names.add(ob.name)
        if ob.mode not in OBSTACLE_MODES:
            raise SceneError(f"unknown mode {ob.mode!r} (allowed: {', '.join(OBSTACLE_MODES)})",
                             source=source, field=f"{path}.mode")
        _length(ob.pose, 3, f"{path}.pose", source)
        _finite(ob.pose, f"{path}.pose", source)
        _check_geometry(ob.geometry, f"{path}.geometry", source)
        if not (math.isfinite(ob.weight) and ob.weight > 0):
            raise SceneError(f"must be a finite number > 0, got {ob.weight}", source=source,
                             field=f"{path}.weight")
        if ob.M is not None and not (math.isfinite(ob.M) and ob.M >= 0):
            raise SceneError(f"must be a finite number >= 0, got {ob.M}", source=source,
                             field=f"{path}.M")
    w = scene.weights
    for key, n in (("M_u", n_u), ("M_x", 3), ("M_g", 3)):
        vals = getattr(w, key)
        _length(vals, n, f"weights.{key}", source)
        for i, v in enumerate(vals):
            if not (math.isfinite(v) and v >= 0):
                raise SceneError(f"must be a finite number >= 0, got {v}", source=source,
                                 field=f"weights.{key}[{i}]")
    if math.isnan(w.huber_delta) or w.huber_delta <= 0:
        raise SceneError(f"must be > 0 (.inf for purely quadratic), got {w.huber_delta}",
                         source=source, field="weights.huber_delta")
    if not (math.isfinite(w.M_i) and w.M_i >= 0):
        raise SceneError(f"must be a finite number >= 0, got {w.M_i}", source=source,
                         field="weights.M_i")
    p = scene.planner
    if p.horizon < 1:
        raise SceneError(f"must be >= 1, got {p.horizon}", source=source, field="planner.horizon")
    if p.max_steps < 1:
        raise SceneError(f"must be >= 1, got {p.max_steps}", source=source,
                         field="planner.max_steps")
    _positive(p.goal_tolerance, "planner.goal_tolerance", source)
    _positive(p.goal_angle_tolerance, "planner.goal_angle_tolerance", source)
    if not 1 <= p.rounds <= 10:
        raise SceneError(f"must be 1 to 10, got {p.rounds}", source=source,
                         field="planner.rounds")
    if p.solver not in ("snopt", "ipopt", "rti"):
        raise SceneError(f"unknown solver {p.solver!r} (allowed: snopt, ipopt, rti)", source=source,
                         field="planner.solver")
    r = scene.refinement
    _positive(r.delta, "refinement.delta", source)
    if r.samples < 1:
        raise SceneError(f"must be >= 1, got {r.samples}", source=source,
                         field="refinement.samples")
    if r.max_increments < 1:
        raise SceneError(f"must be >= 1, got {r.max_increments}", source=source,
                         field="refinement.max_increments")
    return scene


# ------------------------------------------------------------------------------------------------
# Loading
# ------------------------------------------------------------------------------------------------


def load_scene_string(text: str, *, source: str = "<string>", check_geometry: bool = True
                      ) -> Scene:
    """Load and validate a scene from YAML text.

    Args:
        text: the YAML document.
        source: a name for the text used in error messages (a file path).
        check_geometry: also check the start and goal against fixed geometry (builds a World).

    Raises:
        SceneError: the text is not a valid scene; the message names the source and field.
    """
    if not isinstance(text, str):
        raise SceneError(f"expected YAML text, got {type(text).__name__}", source=source)
    if len(text.encode("utf-8", "surrogatepass")) > MAX_SCENE_BYTES:
        raise SceneError(f"larger than {MAX_SCENE_BYTES} bytes", source=source)
    if "\x00" in text:
        raise SceneError("not a text file (contains NUL bytes)", source=source)
    raw = _read_raw(text, source)
    _check_raw(raw, Scene, "", source)
    try:
        scene = yaml_load_typed(schema=Scene, data=text)
    except Exception as e:  # the raw walk catches almost everything; keep the rest readable
        raise SceneError(str(e).splitlines()[0] if str(e) else type(e).__name__,
                         source=source) from None
    validate_scene(scene, source=source)
    if check_geometry:
        from mdmp_drake.world import check_scene_geometry  # world imports scene: import late

        check_scene_geometry(scene, source=source)
    return scene


def load_scene(path: str | Path, *, check_geometry: bool = True) -> Scene:
    """Load and validate a scene file. Raises SceneError naming the file and field."""
    path = Path(path)
    source = str(path)
    try:
        size = path.stat().st_size
    except OSError as e:
        raise SceneError(f"cannot read: {e.strerror}", source=source) from None
    if not path.is_file():
        raise SceneError("not a file", source=source)
    if size > MAX_SCENE_BYTES:
        raise SceneError(f"larger than {MAX_SCENE_BYTES} bytes", source=source)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise SceneError("not a UTF-8 text file", source=source) from None
    except OSError as e:
        raise SceneError(f"cannot read: {e.strerror}", source=source) from None
    return load_scene_string(text, source=source, check_geometry=check_geometry)
