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
import numbers
import pickle
import re
import types
import typing
from collections import OrderedDict
from pathlib import Path
from typing import Any, Union

import numpy as np
import yaml
from pydrake.common.yaml import yaml_dump_typed, yaml_load_typed

from mdmp_drake import reading
from mdmp_drake.systems import DEFAULT_LIMITS, MODEL_INPUTS, MODEL_NAMES, RobotParams, make_robot

#: Robot dynamics models known to the planner, and their input counts (``mdmp_drake.systems``).
ROBOT_MODELS = MODEL_NAMES
#: Displacement modes of an obstacle.
OBSTACLE_MODES = ("translate", "rotate", "planar", "fixed")
#: Planning-phase solvers (planner.solver).
PLANNER_SOLVERS = ("snopt", "ipopt", "rti")
#: Refinement objectives (refinement.objective): lowest total displacement, or fewest moved.
REFINEMENT_OBJECTIVES = ("displacement", "moved")
#: Largest scene file accepted, in bytes (a scene of 10,000 obstacles is about 1.5 MB).
MAX_SCENE_BYTES = 8_000_000
#: Largest number of YAML nodes accepted (guards against alias bombs).
MAX_YAML_NODES = reading.MAX_YAML_NODES


class SceneError(reading.FieldError):
    """A scene that cannot be loaded or is not valid; the message names the file and field."""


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
    # translate (x, y), rotate (about the pose origin), planar (both: displacement [dx, dy,
    # dtheta], the turn about the pose origin first, then the shift in world axes) or fixed (a
    # wall: never moves, never touched).
    mode: str = "translate"
    # Original pose x, y (m), theta (rad) of the obstacle frame in the world.
    pose: list[float] = dc.field(default_factory=_zeros3)
    # Shapes in the obstacle frame; their union is the obstacle.
    geometry: list[Shape] = dc.field(default_factory=list)
    # Displacement cost weight c_i (dimensionless) in sum_i c_i |d_i|.
    weight: float = 1.0
    # Overlap penalty weight M_i of the planning phase; None takes weights.M_i.
    M: float | None = None
    # Planar obstacles only: rho_i (m per radian) in the displacement cost c_i (|(dx, dy)| +
    # rho_i |dtheta|); None takes the circumradius about the pose origin (the distance the
    # obstacle's farthest point moves per radian).
    rho: float | None = None


@dc.dataclass
class Weights:
    """Weights of the planning-phase cost J_k (paper eq. cost_fn)."""

    # Diagonal of M_u, the control-effort weight, one per input; when a scene file gives none,
    # 1 for every input of the robot model (2 for point, 3 otherwise).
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
    # Goal reached when the position is within this distance of the goal, in meters. A scene
    # file without it gets 0.05 at the robot's scale (default_goal_tolerance); a Planner built
    # in Python gets 0.05.
    goal_tolerance: float = 0.05
    # ... and the heading within this angle, in radians (pi or more ignores the heading).
    goal_angle_tolerance: float = 0.2
    # NLP solver: snopt, ipopt or rti (Gauss-Newton QPs).
    solver: str = "snopt"
    # Rounds of the closed loop between the phases (1 to 10; 1 turns it off): when a round's
    # plan is not verified, the obstacles in conflict get a higher overlap weight, then are
    # treated as fixed, and the scene is planned and refined again (mdmp_drake.rounds).
    rounds: int = 3
    # Starts of the multi-start solve (1 to 16; 1 turns it off): the whole pipeline once per
    # guide route that differs in the gaps it takes, in worker processes, keeping the best
    # verified sum d (mdmp_drake.starts).
    starts: int = 1


@dc.dataclass
class Refinement:
    """Settings of the refinement phase."""

    # Increment Delta of the displacement magnitude (m for translation, rad for rotation; a
    # planar obstacle's |(dx, dy)| + rho |dtheta| grows by Delta m, its candidate turns are
    # multiples of Delta rad).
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
    # What the polishes minimise: displacement (sum_i c_i |d_i|) or moved (fewest obstacles
    # moved, ties broken by the displacement; reweighted rounds of the polish).
    objective: str = "displacement"
    # Starts of the joint polish (0 to 64; 0 and 1 turn it off): after the joint polish, it
    # runs again from joint_starts - 1 other seeds (guide routes and shifted paths with small
    # displacements), each verified, and the best verified plan is kept
    # (mdmp_drake.joint_starts).
    joint_starts: int = 1
    # Starts of the holonomic NLP over a path and every displacement near the corridor (0 to
    # 256; 0 turns it off): its best results seed the joint polish as well, each verified, and
    # the best verified plan is kept (mdmp_drake.global_joint).
    global_starts: int = 0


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
        """SHA-256 of the canonical YAML dump; identifies the problem in a Result.

        The dump costs about 0.3 s at 1,000 obstacles and a solve asks for the hash of the
        same content more than once (each round of the closed loop, then the scene as given),
        so hashes are kept by a digest of the scene's pickle (about 100 times cheaper): equal
        pickles load to equal scenes, hence equal dumps, so a kept hash is the dump's own.
        A scene changed in place pickles differently and is dumped again."""
        try:
            key = hashlib.sha256(pickle.dumps(self, protocol=5)).digest()
        except (pickle.PicklingError, TypeError, AttributeError):
            return hashlib.sha256(self.to_yaml().encode()).hexdigest()
        found = _HASHES.pop(key, None)
        if found is None:
            found = hashlib.sha256(self.to_yaml().encode()).hexdigest()
        _HASHES[key] = found
        while len(_HASHES) > HASH_CACHE_SIZE:
            _HASHES.popitem(last=False)
        return found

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


#: Content hashes ``Scene.content_hash`` keeps (least recently used dropped).
HASH_CACHE_SIZE = 16
_HASHES: OrderedDict[bytes, str] = OrderedDict()


# ------------------------------------------------------------------------------------------------
# Safe YAML reading with field paths
# ------------------------------------------------------------------------------------------------

_TAGS = {cls.__name__: cls for cls in SHAPE_TYPES}


@dc.dataclass
class _Tagged:
    tag: str
    value: object


def json_form(value: Any) -> Any:
    """A value read from YAML as plain JSON data: a tagged shape ``!Disc {radius: 0.2}`` is the
    one-key object ``{"Disc": {"radius": 0.2}}`` (the scene schema's form)."""
    if isinstance(value, _Tagged):
        return {value.tag: json_form(value.value)}
    if isinstance(value, dict):
        return {k: json_form(v) for k, v in value.items()}
    if isinstance(value, list):
        return [json_form(v) for v in value]
    return value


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

# Plain scalars are read with the YAML 1.2 core schema (as Drake's own loader reads them), not
# PyYAML's YAML 1.1 one: 010 is not octal 8, 3:20 is not sexagesimal 200, 0x1F, 1_000 and yes/no
# are no numbers or booleans. Those forms stay strings, so that a numeric field refuses them by
# name instead of taking a value the author did not write.
_INT_TAG, _FLOAT_TAG, _BOOL_TAG = ("tag:yaml.org,2002:" + t for t in ("int", "float", "bool"))
_SafeLoader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers if tag not in (_INT_TAG, _FLOAT_TAG, _BOOL_TAG)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
_SafeLoader.add_implicit_resolver(_BOOL_TAG, re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
                                  list("tTfF"))
_SafeLoader.add_implicit_resolver(_INT_TAG, re.compile(r"^[-+]?(?:0|[1-9][0-9]*)$"),
                                  list("-+0123456789"))
_SafeLoader.add_implicit_resolver(
    _FLOAT_TAG,
    re.compile(r"""^(?:[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?
                  |[-+]?[0-9]+[eE][-+]?[0-9]+
                  |[-+]?\.(?:inf|Inf|INF)
                  |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))
#: Deepest nesting of YAML collections accepted (the guard of ``mdmp_drake.reading``, which every
#: reader of the package shares).
MAX_YAML_DEPTH = reading.MAX_YAML_DEPTH


def _read_raw(text: str, source: str) -> object:
    try:
        return reading.load_yaml(text, source=source, loader=_SafeLoader,
                                 max_nodes=MAX_YAML_NODES, max_depth=MAX_YAML_DEPTH)
    except reading.ReadError as e:
        raise SceneError(e.reason + _bare_tag_hint(text, e.reason), source=source,
                         field=e.field) from None


#: A shape tag written without its "!" inside a line ("- Box {size: [0.3, 0.2]}").
_BARE_TAG_IN_LINE = re.compile(r"(?:^|[\s\[,:-])(Disc|Box|Polygon)\s*\{")


def _bare_tag_hint(text: str, reason: str) -> str:
    """A hint for a YAML syntax error whose line holds a shape tag without its "!"."""
    line = re.match(r"not valid YAML \(line (\d+),", reason)
    lines = text.splitlines()
    if not line or not 0 < int(line.group(1)) <= len(lines):
        return ""
    found = _BARE_TAG_IN_LINE.search(lines[int(line.group(1)) - 1])
    return f" (a shape tag starts with '!': write !{found.group(1)} {{...}})" if found else ""


def _type_name(tp: object) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false"}.get(
        tp, getattr(tp, "__name__", str(tp)))


def _yaml11_hint(value: object) -> str:
    if isinstance(value, str) and re.match(r"^[-+]?[0-9.]", value):
        return (" (write a plain decimal number: YAML 1.1 forms such as 010, 0x1F, 1_000 or 3:20 "
                "are not read as numbers)")
    return ""


#: The key that only one shape has, by shape: what a missing or wrong tag is guessed from.
_SHAPE_KEYS = {"radius": Disc, "size": Box, "vertices": Polygon}
#: An untagged mapping key that is a shape tag written without its "!" ("Disc {radius").
_BARE_TAG = re.compile(r"^\s*(\w+)\s*(?:\{|$)")


def _flow(value: object) -> str:
    """A value in YAML flow style, as a scene file writes it."""
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {_flow(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list):
        return "[" + ", ".join(_flow(v) for v in value) + "]"
    return str(value)


def _tag_example(cls: type, value: object = None) -> str:
    """``!Box {size: [0.6, 0.4]}``: the tagged form of ``value`` (a mapping), or an example."""
    if isinstance(value, dict) and value:
        return f"!{cls.__name__} {_flow(value)}"
    body = {Disc: "radius: 0.2", Box: "size: [0.6, 0.4]",
            Polygon: "vertices: [[0, 0], [0.4, 0], [0.2, 0.3]]"}[cls]
    return f"!{cls.__name__} {{{body}}}"


def _check_shape_keys(value: dict, cls: type | None, options: list, path: str,
                      source: str) -> None:
    """Name the missing or wrong shape tag of a shape mapping before its keys are checked one
    by one (``cls``: its tag's class; None when untagged, and so read as a Disc): a shape tag
    written without its "!" (``- Disc {radius: 0.25}`` is the mapping
    ``{"Disc {radius": "0.25}"}``), or the keys of another shape (size: a Box, vertices: a
    Polygon)."""
    for key, sub in value.items():
        bare = _BARE_TAG.match(key) if cls is None and isinstance(key, str) else None
        if bare and _TAGS.get(bare.group(1)) in options:
            tag = _TAGS[bare.group(1)]
            written = f"{key.strip()}: {_flow(sub)}"
            fix = ("!" + written if "{" in key else
                   _tag_example(tag, sub if isinstance(sub, dict) else None))
            raise SceneError(f"the shape {written!r} lacks the '!' of its tag: write {fix}",
                             source=source, field=path)
    read_as = cls or options[0]
    known = {f.name for f in dc.fields(read_as)}
    unknown = [k for k in value if k not in known]
    guessed = [_SHAPE_KEYS[k] for k in unknown if k in _SHAPE_KEYS]
    if not guessed:
        return
    want = guessed[0]
    if cls is None:
        raise SceneError(f"a shape without a tag is read as a {read_as.__name__}, and "
                         f"{unknown[0]!r} is a key of a {want.__name__}: write "
                         f"{_tag_example(want, value)}", source=source, field=path)
    raise SceneError(f"unknown key {unknown[0]!r} for !{cls.__name__} (allowed: "
                     f"{', '.join(sorted(known))}); a {want.__name__} is written "
                     f"{_tag_example(want, value)}", source=source,
                     field=f"{path}.{unknown[0]}")


def _check_union(value: object, args: tuple, path: str, source: str) -> None:
    """An optional field, or a shape: a tagged mapping (an untagged one is a Disc)."""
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
            if isinstance(value.value, dict):
                _check_shape_keys(value.value, cls, options, path, source)
            _check_raw(value.value, cls, path, source)
            return
        if isinstance(value, dict):
            # As in yaml_load_typed, an untagged mapping is the first option (a Disc).
            _check_shape_keys(value, None, options, path, source)
            _check_raw(value, options[0], path, source)
            return
        raise SceneError("expected a tagged shape such as !Disc {radius: 0.2}",
                         source=source, field=path)
    _check_raw(value, options[0], path, source)


def _check_raw(value: object, tp: object, path: str, source: str) -> None:
    """Walk raw YAML data against a schema type; raise SceneError naming the field."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if origin in (Union, types.UnionType):
        _check_union(value, args, path, source)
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
            raise SceneError(f"expected a number, got {value!r}{_yaml11_hint(value)}",
                             source=source, field=path)
        try:
            float(value)
        except OverflowError:
            raise SceneError("number too large", source=source, field=path) from None
        return
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise SceneError(f"expected an integer, got {value!r}{_yaml11_hint(value)}",
                             source=source, field=path)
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


#: Largest coordinate (m) of any pose, offset, vertex, start, goal or workspace bound.
MAX_COORD = 1e4
#: Largest heading or angle (rad) of any pose or offset (a few hundred turns).
MAX_ANGLE = 1e3
#: Smallest and largest shape dimension (m): radius, box side.
LENGTH_RANGE = (1e-6, 1e4)
#: Largest control bound (model units: m, rad, m/s or rad/s per input).
MAX_CONTROL = 1e3
#: Largest cost weight (M_u, M_x, M_g, M_i, M; c_i).
MAX_WEIGHT = 1e9
#: Most vertices of one polygon.
MAX_VERTICES = 1000

_XY = (-MAX_COORD, MAX_COORD)
_POSE = [_XY, _XY, (-MAX_ANGLE, MAX_ANGLE)]
_WEIGHT = (0.0, MAX_WEIGHT)

#: The accepted range of every numeric field, (low, high), both inclusive; for a list field one
#: range for every entry or one per entry. Checked at load, naming the field. Only
#: ``weights.huber_delta`` may also be .inf (the paper's purely quadratic goal terms); nothing
#: else may be NaN or infinite.
FIELD_RANGES: dict[type, dict[str, object]] = {
    Disc: {"radius": LENGTH_RANGE, "offset": _POSE},
    Box: {"size": LENGTH_RANGE, "offset": _POSE},
    Polygon: {"offset": _POSE},
    Limits: {"lower": (-MAX_CONTROL, MAX_CONTROL), "upper": (-MAX_CONTROL, MAX_CONTROL)},
    # Seconds per control interval.
    Robot: {"time_step": (1e-4, 10.0)},
    Scene: {"start": _POSE, "goal": _POSE, "workspace": _XY},
    Obstacle: {"pose": _POSE, "weight": (1e-6, 1e6), "M": _WEIGHT, "rho": LENGTH_RANGE},
    Weights: {"M_u": _WEIGHT, "M_x": _WEIGHT, "M_i": _WEIGHT, "M_g": _WEIGHT,
              "huber_delta": (1e-6, math.inf)},
    # A horizon of 200 samples is ten times the default; 100,000 steps is hours of planning.
    Planner: {"horizon": (1, 200), "max_steps": (1, 100_000), "goal_tolerance": (1e-6, 1e3),
              "goal_angle_tolerance": (1e-6, 100.0), "rounds": (1, 10),
              "starts": (1, 16)},
    # The sampling seed is a numpy seed (0 .. 2**32 - 1).
    Refinement: {"delta": (1e-6, 10.0), "samples": (1, 10_000), "max_increments": (1, 100_000),
                 "seed": (0, 2**32 - 1), "joint_starts": (0, 64),
                 "global_starts": (0, 256)},
}


def _check_number(v: float, bounds: tuple, path: str, source: str) -> None:
    # A scene built in Python may hold anything here: a string, None, an array.
    if isinstance(v, bool | np.bool_) or not isinstance(v, numbers.Real):
        raise SceneError(f"must be a number, got {_shown(v)}", source=source, field=path)
    lo, hi = bounds
    if math.isnan(v) or not lo <= v <= hi or (math.isinf(v) and hi != math.inf):
        raise SceneError(f"must be in [{lo:g}, {hi:g}], got {v}", source=source, field=path)


def check_ranges(obj: object, path: str = "", *, source: str = "<scene>") -> None:
    """Check every numeric field of a scene tree against FIELD_RANGES, naming the field."""
    if isinstance(obj, list):
        for i, item in enumerate(obj):
            check_ranges(item, f"{path}[{i}]", source=source)
        return
    if not dc.is_dataclass(obj):
        return
    ranges = FIELD_RANGES.get(type(obj), {})
    for f in dc.fields(obj):
        value = getattr(obj, f.name)
        sub = f"{path}.{f.name}" if path else f.name
        bounds = ranges.get(f.name)
        listed = f.default_factory is not dc.MISSING  # the list fields
        if bounds is None or (value is None and f.default is None):
            check_ranges(value, sub, source=source)
        elif listed != _is_sequence(value):
            want = "a list of numbers" if listed else "a number"
            raise SceneError(f"must be {want}, got {_shown(value)}", source=source, field=sub)
        elif listed:
            for i, v in enumerate(value):
                b = bounds[min(i, len(bounds) - 1)] if isinstance(bounds, list) else bounds
                _check_number(v, b, f"{sub}[{i}]", source)
        else:
            _check_number(value, bounds, sub, source)


def _is_sequence(value: object) -> bool:
    """Whether a value read as a list of entries is one (a list, a tuple or a numpy array with
    at least one dimension)."""
    return isinstance(value, list | tuple) or (isinstance(value, np.ndarray) and value.ndim > 0)


def _shown(value: object) -> str:
    """A value in a message: its repr, cut to 60 characters."""
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _length(values: list, n: int, path: str, source: str) -> None:
    if not _is_sequence(values):
        raise SceneError(f"expected a list of {n} entries, got {_shown(values)}", source=source,
                         field=path)
    if len(values) != n:
        raise SceneError(f"expected {n} entries, got {len(values)}", source=source, field=path)


def polygon_area2(vertices: np.ndarray) -> float:
    """Twice the signed area of a polygon (positive when counter-clockwise)."""
    x, y = vertices[:, 0], vertices[:, 1]
    return float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y))


#: Relative tolerance for polygon convexity: a cross product may be this far below zero (scaled by
#: the edge lengths) and still count as a straight angle, so that collinear vertices are accepted.
CONVEXITY_RTOL = 1e-9
#: Tolerance (rad) on a convex polygon's total turning, which is exactly 2 pi (one turn); a
#: polygon winding twice (a pentagram) turns 4 pi.
TURNING_TOL = 1e-6
#: Shortest polygon edge, relative to the polygon's size (the larger side of its bounding box):
#: an edge's outward normal is computed from the difference of its two vertices, so a shorter
#: edge has a normal from the last digits of its coordinates, and one 1e-170 m long squares to
#: 0 (a NaN normal, a shape the distances cannot see). Every bundled polygon's shortest edge is
#: above 0.1 of its size.
MIN_EDGE_RTOL = 1e-6


def polygon_defect(vertices) -> str | None:
    """Why ``vertices`` are not a simple convex counter-clockwise polygon, or None when they are.

    Accepted: at least 3 distinct finite vertices, no edge shorter than MIN_EDGE_RTOL of the
    polygon's size, every turn a left turn or straight (collinear vertices on an edge), no edge
    doubling back, a total turning of exactly one turn (so the boundary does not wind round
    twice and cross itself), a positive area, and a least width (over its edges' normals) of
    at least the smallest shape dimension, LENGTH_RANGE[0].
    """
    v = np.asarray(vertices, float)
    n = len(v)
    if v.ndim != 2 or v.shape[1] != 2 or n < 3:
        return f"a polygon needs at least 3 vertices [x, y], got shape {v.shape}"
    if not np.isfinite(v).all():
        return "vertices must be finite"
    scale = max(float(np.ptp(v, axis=0).max()), 1e-300)
    if not polygon_area2(v) > 1e-12 * scale**2:
        return ("polygon is clockwise; vertices must be counter-clockwise"
                if polygon_area2(v) < 0 else "polygon is degenerate (zero area)")
    _, first = np.unique(v, axis=0, return_index=True)
    if len(first) < n:
        i = sorted(set(range(n)) - set(first.tolist()))[0]
        return f"vertex {i} repeats an earlier vertex"
    e1 = v - np.roll(v, 1, axis=0)  # edge into vertex i
    e2 = np.roll(v, -1, axis=0) - v  # edge out of vertex i
    lengths = np.hypot(e2[:, 0], e2[:, 1])  # hypot: no underflow where a square would
    short = np.flatnonzero(~(lengths >= MIN_EDGE_RTOL * scale))
    if len(short):
        i = int(short[0])
        return (f"the edge from vertex {i} to vertex {(i + 1) % n} is {lengths[i]:.3g} m long, "
                f"shorter than {MIN_EDGE_RTOL:g} of the polygon's size ({scale:.3g} m); "
                "merge the two vertices")
    cross = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    dot = (e1 * e2).sum(axis=1)
    scale2 = np.linalg.norm(e1, axis=1) * np.linalg.norm(e2, axis=1)
    for i in range(n):
        if cross[i] < -CONVEXITY_RTOL * scale2[i]:
            return f"polygon is not convex at vertex {i}"
        if abs(cross[i]) <= CONVEXITY_RTOL * scale2[i] and dot[i] < 0:
            return f"the boundary doubles back at vertex {i}"
    turning = float(np.arctan2(cross, dot).sum())
    if abs(turning - 2 * math.pi) > TURNING_TOL:
        return (f"the boundary winds {turning / (2 * math.pi):.3g} times round; a convex polygon "
                "turns exactly once (it must not cross itself)")
    width = polygon_width(v)
    if not width >= LENGTH_RANGE[0]:
        return (f"polygon is {width:.3g} m wide at its narrowest, below the smallest shape "
                f"dimension {LENGTH_RANGE[0]:g} m")
    return None


def polygon_width(vertices) -> float:
    """Least width (m) of a convex counter-clockwise polygon: over its edges, the largest
    distance of a vertex from the edge's line (for a convex polygon the least width is attained
    across one of its edges)."""
    v = np.asarray(vertices, float)
    e = np.roll(v, -1, axis=0) - v
    lengths = np.hypot(e[:, 0], e[:, 1])
    normals = np.stack([e[:, 1], -e[:, 0]], axis=1) / lengths[:, None]
    depth = (normals * v).sum(axis=1)[None, :] - v @ normals.T  # vertex j behind edge i's line
    return float(depth.max(axis=0).min())


def _check_shape(shape: Shape, path: str, source: str) -> None:
    _length(shape.offset, 3, f"{path}.offset", source)
    if isinstance(shape, Box):
        _length(shape.size, 2, f"{path}.size", source)
    elif isinstance(shape, Polygon):
        if not _is_sequence(shape.vertices):
            raise SceneError(f"expected a list of vertices [x, y], got {_shown(shape.vertices)}",
                             source=source, field=f"{path}.vertices")
        if not 3 <= len(shape.vertices) <= MAX_VERTICES:
            raise SceneError(f"a polygon needs 3 to {MAX_VERTICES} vertices, got "
                             f"{len(shape.vertices)}", source=source, field=f"{path}.vertices")
        for i, v in enumerate(shape.vertices):
            _length(v, 2, f"{path}.vertices[{i}]", source)
            for k, c in enumerate(v):
                _check_number(c, _XY, f"{path}.vertices[{i}][{k}]", source)
        defect = polygon_defect(shape.vertices)
        if defect is not None:
            raise SceneError(defect, source=source, field=f"{path}.vertices")


def _check_geometry(shapes: list[Shape], path: str, source: str) -> None:
    if not shapes:
        raise SceneError("geometry is empty; give at least one shape", source=source, field=path)
    for j, shape in enumerate(shapes):
        if not isinstance(shape, SHAPE_TYPES):
            raise SceneError(f"expected a Disc, Box or Polygon, got {_shown(shape)}",
                             source=source, field=f"{path}[{j}]")
        _check_shape(shape, f"{path}[{j}]", source)


def _check_choice(value: str, allowed: tuple, what: str, path: str, source: str) -> None:
    if value not in allowed:
        raise SceneError(f"unknown {what} {value!r} (allowed: {', '.join(allowed)})",
                         source=source, field=path)


def _check_robot(robot: Robot, source: str) -> None:
    _check_choice(robot.model, ROBOT_MODELS, "robot model", "robot.model", source)
    _check_geometry(robot.geometry, "robot.geometry", source)
    if robot.limits is not None:
        n_u = MODEL_INPUTS[robot.model]
        for key in ("lower", "upper"):
            _length(getattr(robot.limits, key), n_u, f"robot.limits.{key}", source)
        for i, (lo, hi) in enumerate(zip(robot.limits.lower, robot.limits.upper, strict=True)):
            if lo > hi:
                raise SceneError(f"lower bound {lo} exceeds upper bound {hi}", source=source,
                                 field=f"robot.limits.lower[{i}]")


def _check_states(scene: Scene, source: str) -> None:
    for key in ("start", "goal"):
        _length(getattr(scene, key), 3, key, source)
    ws = scene.workspace
    _length(ws, 4, "workspace", source)
    if not (ws[0] < ws[1] and ws[2] < ws[3]):
        raise SceneError(f"needs xmin < xmax and ymin < ymax, got {ws}", source=source,
                         field="workspace")
    for key in ("start", "goal"):
        x, y = getattr(scene, key)[:2]
        if not (ws[0] <= x <= ws[1] and ws[2] <= y <= ws[3]):
            raise SceneError(f"({x}, {y}) lies outside the workspace {ws}", source=source,
                             field=key)


def _check_obstacle_list(scene: Scene, source: str) -> None:
    """``scene.obstacles`` is a list of Obstacle (a scene built in Python may hold anything)."""
    if not _is_sequence(scene.obstacles):
        raise SceneError(f"must be a list of obstacles, got {_shown(scene.obstacles)}",
                         source=source, field="obstacles")
    for i, ob in enumerate(scene.obstacles):
        if not isinstance(ob, Obstacle):
            raise SceneError(f"expected an Obstacle, got {_shown(ob)}", source=source,
                             field=f"obstacles[{i}]")


def _check_obstacles(scene: Scene, source: str) -> None:
    _check_obstacle_list(scene, source)
    names: set[str] = set()
    for i, ob in enumerate(scene.obstacles):
        path = f"obstacles[{i}]"
        if not ob.name:
            raise SceneError("must not be empty", source=source, field=f"{path}.name")
        if ob.name in names:
            raise SceneError(f"duplicate obstacle name {ob.name!r}", source=source,
                             field=f"{path}.name")
        names.add(ob.name)
        _check_choice(ob.mode, OBSTACLE_MODES, "mode", f"{path}.mode", source)
        if ob.rho is not None and ob.mode != "planar":
            raise SceneError(f"rho applies to planar obstacles only (this one is {ob.mode})",
                             source=source, field=f"{path}.rho")
        _length(ob.pose, 3, f"{path}.pose", source)
        _check_geometry(ob.geometry, f"{path}.geometry", source)


def _check_weights(scene: Scene, source: str) -> None:
    w = scene.weights
    for key, n in (("M_u", MODEL_INPUTS[scene.robot.model]), ("M_x", 3), ("M_g", 3)):
        _length(getattr(w, key), n, f"weights.{key}", source)


#: The sections of a Scene and the record type each must hold.
_SECTIONS = {"robot": Robot, "weights": Weights, "planner": Planner, "refinement": Refinement}


def _check_sections(scene: Scene, source: str, keys=tuple(_SECTIONS)) -> None:
    """Each section of a scene built in Python is its record (a ``Planner``, not None)."""
    if not isinstance(scene, Scene):
        raise SceneError(f"expected a Scene, got {type(scene).__name__}", source=source)
    for key in keys:
        value = getattr(scene, key)
        if not isinstance(value, _SECTIONS[key]):
            raise SceneError(f"must be a {_SECTIONS[key].__name__}, got "
                             f"{type(value).__name__}", source=source, field=key)


def validate_scene(scene: Scene, *, source: str = "<scene>") -> Scene:
    """Check every value of ``scene``; raise SceneError naming the first bad field.

    Numeric fields are checked against FIELD_RANGES first. Geometric checks that need the Drake
    world (start or goal inside fixed geometry) are made by
    ``mdmp_drake.world.check_scene_geometry``, which ``mdmp_drake.loader.load_scene`` also runs.
    """
    _check_sections(scene, source)
    if not scene.name:
        raise SceneError("must not be empty", source=source, field="name")
    check_ranges(scene, source=source)
    _check_robot(scene.robot, source)
    _check_states(scene, source)
    _check_obstacles(scene, source)
    _check_weights(scene, source)
    _check_choice(scene.planner.solver, PLANNER_SOLVERS, "solver", "planner.solver", source)
    _check_choice(scene.refinement.objective, REFINEMENT_OBJECTIVES, "objective",
                  "refinement.objective", source)
    return scene


def validate_geometry(scene: Scene, *, source: str = "<scene>") -> Scene:
    """The part of ``validate_scene`` that Definition 1 reads: the robot's shapes, the start,
    the goal, the workspace, the goal tolerances, and every obstacle's name, mode, pose and
    shapes; raise SceneError naming the first bad field. The verifier checks a scene this way
    (the closed loop's planning scenes differ from a valid scene only in what it does not
    read: overlap weights, and modes turned fixed)."""
    _check_sections(scene, source, ("robot", "planner"))
    _check_obstacle_list(scene, source)
    for key, n in (("start", 3), ("goal", 3), ("workspace", 4)):
        _length(getattr(scene, key), n, key, source)
    for shapes, path in [(scene.robot.geometry, "robot.geometry")] + [
            (ob.geometry, f"obstacles[{i}].geometry") for i, ob in enumerate(scene.obstacles)]:
        check_ranges(shapes, path, source=source)
        _check_geometry(shapes, path, source)
    for key in ("start", "goal", "workspace"):
        values = getattr(scene, key)
        bounds = FIELD_RANGES[Scene][key]
        for i, v in enumerate(values):
            _check_number(v, bounds[min(i, 2)] if isinstance(bounds, list) else bounds,
                          f"{key}[{i}]", source)
    for key in ("goal_tolerance", "goal_angle_tolerance"):
        _check_number(getattr(scene.planner, key), FIELD_RANGES[Planner][key],
                      f"planner.{key}", source)
    _check_states(scene, source)
    names: set[str] = set()
    for i, ob in enumerate(scene.obstacles):
        path = f"obstacles[{i}]"
        if not ob.name or ob.name in names:
            raise SceneError("must be a unique name, not empty", source=source,
                             field=f"{path}.name")
        names.add(ob.name)
        _check_choice(ob.mode, OBSTACLE_MODES, "mode", f"{path}.mode", source)
        _length(ob.pose, 3, f"{path}.pose", source)
        for k, v in enumerate(ob.pose):
            _check_number(v, _POSE[k], f"{path}.pose[{k}]", source)
    return scene


# ------------------------------------------------------------------------------------------------
# Loading
# ------------------------------------------------------------------------------------------------


def _model_defaults(scene: Scene, raw: dict) -> None:
    """Defaults that follow the robot model: M_u has one entry per input of the model when the
    scene gives none (the class default is the 3-input models')."""
    weights = raw.get("weights") or {}
    n_u = MODEL_INPUTS.get(scene.robot.model)
    if "M_u" not in weights and n_u is not None:
        scene.weights.M_u = [1.0] * n_u
    if "goal_tolerance" not in (raw.get("planner") or {}):
        scene.planner.goal_tolerance = default_goal_tolerance(scene)


#: Robot scale (m) from which every length tolerance keeps its absolute value
#: (``mdmp_drake.scale``): below the smallest bundled scale (0.1118 m, the step of the bundled
#: dct limits 0.1 x 0.05 m), so that every bundled scene keeps its tolerances to the bit.
REFERENCE_SCALE = 0.1
#: Default goal tolerance (m) of a robot at least REFERENCE_SCALE in scale (every bundled one).
GOAL_TOLERANCE = 0.05


def scale_factor(scale: float) -> float:
    """How much an absolute tolerance shrinks for a robot of scale ``scale`` (m):
    min(1, scale / REFERENCE_SCALE); 1 for a scale that is not a positive finite number."""
    if not (math.isfinite(scale) and scale > 0.0):
        return 1.0
    return min(1.0, scale / REFERENCE_SCALE)


def scaled(absolute: float, scale: float) -> float:
    """An absolute tolerance (m) for a robot of scale ``scale`` (m):
    ``absolute * scale_factor(scale)``; exactly ``absolute`` at or above REFERENCE_SCALE."""
    factor = scale_factor(scale)
    return absolute if factor == 1.0 else absolute * factor


def robot_extent(scene: Scene) -> float:
    """Radius (m) of the smallest disc about the robot origin that holds all its shapes."""
    return max(_shape_extent(s) for s in scene.robot.geometry)


def robot_step(scene: Scene) -> float:
    """Largest planar distance (m) the robot covers in one time step: the norm of the bounds of
    its first two inputs (an unbounded input counted as 1, as
    ``mdmp_drake.transcription.step_reach`` does), times the time step for a continuous model."""
    lo, hi = scene.control_limits()
    bound = np.maximum(np.abs(lo), np.abs(hi))
    bound = np.where(np.isfinite(bound), bound, 1.0)
    planar = float(np.linalg.norm(bound[:2]))
    system = make_robot(scene.robot.model, RobotParams(time_step=scene.robot.time_step,
                                                       lower=tuple(lo), upper=tuple(hi)))
    return planar if system.is_discrete() else planar * scene.robot.time_step


def robot_scale(scene: Scene, *, step: float | None = None) -> float:
    """The robot's scale (m): the larger of its extent and its longest step.

    Args:
        scene: a validated scene.
        step: the robot's longest step (m) when its system is not the scene's model (a user's
            LeafSystem); None computes it from the scene (``robot_step``).
    """
    return max(robot_extent(scene), robot_step(scene) if step is None else float(step))


def default_goal_tolerance(scene: Scene) -> float:
    """The goal tolerance (m) of a scene file that gives none: GOAL_TOLERANCE at the robot's
    scale (``scaled(GOAL_TOLERANCE, robot_scale(scene))``, the rule of every planner
    tolerance), at least the field's least value; GOAL_TOLERANCE for a robot whose shapes,
    model or limits are not valid (the validation names them)."""
    try:
        scale = robot_scale(scene)
    except Exception:  # any bad field: validate_scene names it
        return GOAL_TOLERANCE
    return max(scaled(GOAL_TOLERANCE, scale), FIELD_RANGES[Planner]["goal_tolerance"][0])


def _shape_extent(shape: Shape) -> float:
    """Farthest point (m) of a shape from its body origin (``geometry.shape_extent``'s value,
    here without the Drake rotation, which this module does not import)."""
    x, y, th = (float(c) for c in shape.offset)
    if isinstance(shape, Disc):
        return math.hypot(x, y) + float(shape.radius)
    if isinstance(shape, Box):
        a, b = float(shape.size[0]) / 2, float(shape.size[1]) / 2
        v = np.array([[-a, -b], [a, -b], [a, b], [-a, b]])
    else:
        v = np.asarray(shape.vertices, float)
    c, s = math.cos(th), math.sin(th)
    placed = v @ np.array([[c, s], [-s, c]]) + [x, y]
    return float(np.hypot(placed[:, 0], placed[:, 1]).max())


def parse_scene_string(text: str, *, source: str = "<string>") -> Scene:
    """Read and validate a scene from YAML text, without the geometric checks that need the
    Drake world (``mdmp_drake.loader.load_scene_string`` adds them).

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
    _model_defaults(scene, raw)
    return validate_scene(scene, source=source)


def read_scene_text(path: str | Path) -> str:
    """The text of a scene file: a regular UTF-8 file of at most MAX_SCENE_BYTES (a symlink's
    target checked; a FIFO, device or folder refused; ``mdmp_drake.reading``)."""
    try:
        return reading.read_text(path, max_bytes=MAX_SCENE_BYTES)
    except reading.ReadError as e:
        raise SceneError(e.reason, source=str(path)) from None


def parse_scene(path: str | Path) -> Scene:
    """Read and validate a scene file without the geometric checks (see ``parse_scene_string``)."""
    return parse_scene_string(read_scene_text(path), source=str(path))
