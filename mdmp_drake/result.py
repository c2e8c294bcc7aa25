"""The Result of a solve, its JSON form, and atomic file writing."""

import dataclasses as dc
import enum
import errno
import json
import math
import os
import stat
import tempfile
import types
import typing
from pathlib import Path
from typing import Any, Literal

from mdmp_drake import reading

#: Status of a Result: "feasible" only when the independent verifier accepts the plan,
#: "infeasible" when the planner finished but no verified plan came out, "failed" when the
#: planning phase did not reach the goal.
ResultStatus = Literal["feasible", "infeasible", "failed"]
FEASIBLE: ResultStatus = "feasible"
INFEASIBLE: ResultStatus = "infeasible"
FAILED: ResultStatus = "failed"
STATUSES = (FEASIBLE, INFEASIBLE, FAILED)


@dc.dataclass
class StepRecord:
    """Solver statistics of one receding-horizon step.

    Attributes:
        k: the step.
        solver: the solver whose solve was used ("none" when every attempt failed).
        status: its solution result ("failed" when every attempt failed).
        info: the solver's own code (SNOPT info, Ipopt SolverReturn; -1 when failed).
        wall_ms: wall time of the step's attempts (ms).
        evaluations: overlap-penalty evaluations during the step.
        attempts: one line per attempt ("<solver><start>: <status> (<code>)").
        overlap_scale: the overlap weights' continuation scale during the step.
    """

    k: int
    solver: str
    status: str
    info: int
    wall_ms: float
    evaluations: int
    attempts: list[str]
    overlap_scale: float


@dc.dataclass
class SolverRecord:
    """Settings of the planning phase's solver.

    Attributes:
        planning: "snopt", "ipopt" or "rti".
        major_iterations: iteration limit per step.
        optimality_tolerance: the solver's optimality tolerance.
    """

    planning: str = ""
    major_iterations: int = 0
    optimality_tolerance: float = 0.0


@dc.dataclass
class PolishRecord:
    """Outcome of a polish (the displacement polish or the joint polish).

    Attributes:
        success: the polish ran and left no collision (by its own check).
        message: what happened.
        solver_status: the solver's result and code.
        kept: whether it replaced the incumbent (None when it did not succeed).
        sum_d: its weighted sum of |d_i| (None when it did not succeed).
    """

    success: bool = False
    message: str = ""
    solver_status: str = ""
    kept: bool | None = None
    sum_d: float | None = None


@dc.dataclass
class RefinementRecord:
    """Outcome of the refinement phase.

    Attributes:
        success: Sample-Displacement left no collision.
        message: what happened.
        increments: Delta increments made.
        chained: names of untouched obstacles that joined through a chain.
        ghosts: number of ghost poses of the executed path.
        ghost_margin: clearance kept from the ghosts (m).
        samples: obstacle name -> candidate poses tried, rows (x, y, theta, accepted).
        polish: the displacement polish, when it ran.
        joint: the joint polish, when it ran.
        path_polish: the displacement polish on the joint polish's path, when the joint polish
            was kept (objective displacement).
        starts: the polish from other starts and the fewest-moved rounds
            (``mdmp_drake.multistart``), one record per candidate, when they ran.
        joint_starts: the joint polish from other seeds (``mdmp_drake.joint_starts``), one
            record per seed, when refinement.joint_starts is 2 or more.
    """

    success: bool = False
    message: str = ""
    increments: int = 0
    chained: list[str] = dc.field(default_factory=list)
    ghosts: int = 0
    ghost_margin: float = 0.0
    samples: dict[str, list[list[float]]] = dc.field(default_factory=dict)
    polish: PolishRecord | None = None
    joint: PolishRecord | None = None
    path_polish: PolishRecord | None = None
    starts: list[PolishRecord] = dc.field(default_factory=list)
    joint_starts: list[PolishRecord] = dc.field(default_factory=list)

    def __post_init__(self):
        for key in ("polish", "joint"):
            value = getattr(self, key)
            if isinstance(value, dict):
                setattr(self, key, _record(PolishRecord, value, f"refinement.{key}"))
        for key in ("starts", "joint_starts"):
            setattr(self, key, [_record(PolishRecord, v, f"refinement.{key}[{k}]")
                                if isinstance(v, dict) else v
                                for k, v in enumerate(getattr(self, key))])


def _record(cls, value: dict, where: str):
    """A typed record from its JSON form; ValueError names what is malformed."""
    try:
        return cls(**value)
    except TypeError as e:
        raise ValueError(f"malformed {where}: {e}") from None


@dc.dataclass
class RoundRecord:
    """One round of the closed loop between the phases (``mdmp_drake.rounds``).

    Attributes:
        round: 1 for the scene as given, then 2, 3, ...
        changed: what this round changed from the scene as given, one line per obstacle.
        conflicts: movable obstacles the verifier found in conflict after this round.
        sum_y: the planning phase's total overlap.
        sum_d: the final weighted sum of |d_i|.
        status: the round's status (feasible, infeasible or failed).
        wall_s: the round's wall time (s).
        kept: whether this round's plan is the Result's.
    """

    round: int
    changed: list[str]
    conflicts: list[str]
    sum_y: float
    sum_d: float
    status: str
    wall_s: float
    kept: bool = False


@dc.dataclass
class StartRecord:
    """One start of the multi-start solve (``mdmp_drake.starts``): the whole pipeline with the
    planner's goal pull following one guide route.

    Attributes:
        route: 1 for the guide as in a single solve, r > 1 for the guide's route r.
        sum_y: the planning phase's total overlap.
        sum_d: the final weighted sum of |d_i|.
        moved: obstacles displaced.
        status: the start's status (feasible, infeasible or failed).
        wall_s: the start's solve time (s), in its worker.
        kept: whether this start's plan is the Result's.
    """

    route: int
    sum_y: float
    sum_d: float
    moved: int
    status: str
    wall_s: float
    kept: bool = False


@dc.dataclass
class ObstacleResult:
    """Per-obstacle outcome.

    Attributes:
        name: the obstacle's name.
        mode: translate, rotate, planar or fixed.
        y: planning-phase overlap y_i = max_j |md_ij| (m), or for a rotate obstacle the rotation
            (rad) that clears it to first order, for a planar one the cheaper first-order
            clearing |(dx, dy)| + rho_i |dtheta| (m).
        d: final displacement magnitude |d_i| (m for translate, rad for rotate, |(dx, dy)| +
            rho_i |dtheta| in m for planar).
        displacement: [dx, dy] (m) for translate, [dtheta] (rad) for rotate, [dx, dy, dtheta]
            for planar (the turn about the pose origin, then the shift), [] for fixed.
        pose: displaced pose [x, y, theta] in the world.
        direction: unit push direction [x, y] found by the planning phase (translate), the sign
            of the rotation ([+-1]), or for planar (dx, dy, dtheta) per meter of y (empty when
            untouched).
        d_sampling: |d_i| after the sampling refinement, before the polish.
        profile: the planning-phase overlap along the path, [[s, md], ...], s the path parameter
            (state index, fractional between states) and md <= 0 the signed distance (m); only
            samples where the robot touches this obstacle.
    """

    name: str
    mode: str
    y: float = 0.0
    d: float = 0.0
    displacement: list[float] = dc.field(default_factory=list)
    pose: list[float] = dc.field(default_factory=list)
    direction: list[float] = dc.field(default_factory=list)
    d_sampling: float = 0.0
    profile: list[list[float]] = dc.field(default_factory=list)


@dc.dataclass
class Timings:
    planning_s: float = 0.0
    refinement_s: float = 0.0
    polish_s: float = 0.0
    joint_s: float = 0.0
    verify_s: float = 0.0
    total_s: float = 0.0
    steps: int = 0
    step_median_ms: float = 0.0
    step_max_ms: float = 0.0


@dc.dataclass
class Result:
    """Everything one solve produced; saved as ``result.json``.

    ``sum_y`` is the planning phase's total overlap, ``sum_d_sampling`` the total displacement
    after the paper's Sample-Displacement, ``sum_d_polish`` after the displacement polish, and
    ``sum_d`` the final one (after the joint polish of path and displacements when it was kept;
    the trajectory is then the joint polish's). Sums are weighted by the obstacles' c_i.
    """

    status: ResultStatus = FAILED
    feasible: bool = False
    message: str = ""
    sum_y: float = 0.0
    sum_d: float = 0.0
    sum_d_sampling: float = 0.0
    sum_d_polish: float = 0.0
    moved: int = 0
    touched: int = 0
    reached_goal: bool = False
    trajectory: list[list[float]] = dc.field(default_factory=list)
    times: list[float] = dc.field(default_factory=list)
    controls: list[list[float]] = dc.field(default_factory=list)
    obstacles: list[ObstacleResult] = dc.field(default_factory=list)
    violations: list[dict] = dc.field(default_factory=list)
    timings: Timings = dc.field(default_factory=Timings)
    solver: SolverRecord = dc.field(default_factory=SolverRecord)
    steps: list[StepRecord] = dc.field(default_factory=list)
    #: None when the planning phase did not reach the goal (no refinement ran).
    refinement: RefinementRecord | None = None
    #: the closed loop's rounds (empty when it did not run).
    rounds: list[RoundRecord] = dc.field(default_factory=list)
    #: the multi-start's starts, one per guide route (empty for a single start).
    starts: list[StartRecord] = dc.field(default_factory=list)
    scene: dict = dc.field(default_factory=dict)
    seed: int = 0
    version: str = ""

    def __post_init__(self):
        # The JSON form holds the sub-records as objects (an empty one for "none").
        if isinstance(self.solver, dict):
            self.solver = _record(SolverRecord, self.solver, "solver")
        if isinstance(self.refinement, dict):
            self.refinement = (_record(RefinementRecord, self.refinement, "refinement")
                               if self.refinement else None)
        self.steps = [_record(StepRecord, s, f"steps[{k}]") if isinstance(s, dict) else s
                      for k, s in enumerate(self.steps)]
        self.rounds = [_record(RoundRecord, r, f"rounds[{k}]") if isinstance(r, dict) else r
                       for k, r in enumerate(self.rounds)]
        self.starts = [_record(StartRecord, r, f"starts[{k}]") if isinstance(r, dict) else r
                       for k, r in enumerate(self.starts)]

    def displacements(self) -> dict[str, list[float]]:
        """Obstacle name -> displacement, as the verifier takes them."""
        return {o.name: list(o.displacement) for o in self.obstacles if o.displacement}

    def to_dict(self) -> dict[str, Any]:
        data = dc.asdict(self)
        if data["refinement"] is None:
            data["refinement"] = {}
        return json_safe(data)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=1, allow_nan=False)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> "Result":
        """Build a Result from its JSON form; ValueError names what is malformed.

        First the shipped JSON schema (all but the solution: trajectory and displacements),
        then every field against its type hint (nested records included: numbers, integers,
        strings, lists and mappings where they belong, the solution too), then the obstacles'
        modes, names and displacement sizes. The solution's values are the verifier's to judge.
        """
        from mdmp_drake import schemas

        if isinstance(data, dict):
            _check_depth(data)  # before the schema walk, which recurses
            schemas.check("result", _without_solution(data))
            if data.get("refinement") == {}:
                data = {**data, "refinement": None}  # the JSON form of "no refinement record"
        result = from_json(cls, data, "result")
        _check_obstacle_records(result.obstacles)
        if result.status not in STATUSES:
            raise ValueError(f"result.status: expected one of {', '.join(STATUSES)}, got "
                             f"{result.status!r}")
        return result

    def save(self, path: str | Path) -> Path:
        """Write the result as JSON atomically (temporary file, then rename)."""
        return write_atomic(path, self.to_json() + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        """Read a result file: a regular file of at most MAX_RESULT_BYTES of strict JSON, nested
        at most MAX_JSON_DEPTH deep. Raises ValueError or OSError saying why not."""
        data = read_json(path, max_bytes=MAX_RESULT_BYTES)
        return cls.from_dict(data)


#: Largest result file read, in bytes (a 10,000-state path with 1,000 obstacles is ~10 MB).
MAX_RESULT_BYTES = 64_000_000
#: Deepest nesting of JSON arrays and objects accepted in a result file (it needs 4).
MAX_JSON_DEPTH = reading.MAX_JSON_DEPTH
#: Displacement entries per obstacle mode (none at all is an untouched obstacle).
DISPLACEMENT_SIZES = {"translate": (0, 2), "rotate": (0, 1), "planar": (0, 3), "fixed": (0,)}


def read_json(path: str | Path, *, max_bytes: int) -> Any:
    """Parse a JSON file, refusing what is not a regular file (a FIFO, /dev/zero), larger than
    ``max_bytes``, or nested deeper than MAX_JSON_DEPTH (``mdmp_drake.reading``)."""
    try:
        return reading.read_json(path, max_bytes=max_bytes, max_depth=MAX_JSON_DEPTH)
    except reading.ReadError as e:
        raise ValueError(e.reason) from None


def _check_depth(data: Any) -> None:
    reading.check_json_depth(data, max_depth=MAX_JSON_DEPTH)


def _check_obstacle_records(obstacles: list[ObstacleResult]) -> None:
    names: set[str] = set()
    for i, o in enumerate(obstacles):
        path = f"result.obstacles[{i}]"
        if not o.name or o.name in names:
            raise ValueError(f"{path}.name: empty or repeated obstacle name {o.name!r}")
        names.add(o.name)
        if o.mode not in DISPLACEMENT_SIZES:
            raise ValueError(f"{path}.mode: expected {', '.join(DISPLACEMENT_SIZES)}, got "
                             f"{o.mode!r}")
        if len(o.displacement) not in DISPLACEMENT_SIZES[o.mode]:
            raise ValueError(f"{path}.displacement: a {o.mode} obstacle takes "
                             f"{' or '.join(map(str, DISPLACEMENT_SIZES[o.mode]))} entries, got "
                             f"{len(o.displacement)}")
        if len(o.pose) not in (0, 3):
            raise ValueError(f"{path}.pose: expected [x, y, theta], got {len(o.pose)} entries")


_JSON_SCALARS = {float: "a number", int: "an integer", str: "a string", bool: "true or false"}


def _scalar_from_json(tp: type, value: Any, path: str) -> Any:
    if tp is float and value is None:
        return math.nan  # json_safe writes non-finite numbers as null
    ok = (isinstance(value, int | float) if tp is float else isinstance(value, tp))
    if not ok or (tp is not bool and isinstance(value, bool)):
        raise ValueError(f"{path}: expected {_JSON_SCALARS[tp]}, got {_json_kind(value)}")
    return float(value) if tp is float else value


def _json_kind(value: Any) -> str:
    kind = {dict: "an object", list: "a list", str: "a string", bool: "a boolean",
            type(None): "null"}.get(type(value), "a number")
    return f"{kind} ({str(value)[:40]!r})" if not isinstance(value, dict | list) else kind


def from_json(tp: Any, value: Any, path: str) -> Any:
    """A value of type hint ``tp`` built from JSON data: dataclass records from objects (unknown
    or missing fields refused), lists, tuples and str-keyed mappings item by item, scalars by
    kind. ValueError names the field path. Hints it does not know take the value as it is."""
    origin, args = typing.get_origin(tp), typing.get_args(tp)
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        options = [a for a in args if a is not type(None)]
        for a in options[:-1]:
            try:
                return from_json(a, value, path)
            except ValueError:
                pass
        return from_json(options[-1], value, path)
    if origin is typing.Literal:
        if value not in args:
            raise ValueError(f"{path}: expected one of {list(args)}, got {value!r}")
        return value
    if dc.is_dataclass(tp):
        return _record_from_json(tp, value, path)
    if tp in (list, tuple) or origin in (list, tuple):
        if not isinstance(value, list):
            raise ValueError(f"{path}: expected a list, got {_json_kind(value)}")
        item = args[0] if args else Any
        if origin is tuple and args and args[-1] is not Ellipsis:
            if len(value) != len(args):
                raise ValueError(f"{path}: expected {len(args)} entries, got {len(value)}")
            return tuple(from_json(a, v, f"{path}[{i}]") for i, (a, v) in
                         enumerate(zip(args, value, strict=True)))
        out = [from_json(item, v, f"{path}[{i}]") for i, v in enumerate(value)]
        return tuple(out) if origin is tuple or tp is tuple else out
    if tp is dict or origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{path}: expected an object, got {_json_kind(value)}")
        item = args[1] if len(args) == 2 else Any
        return {k: from_json(item, v, f"{path}.{k}") for k, v in value.items()}
    if tp in _JSON_SCALARS:
        return _scalar_from_json(tp, value, path)
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            raise ValueError(f"{path}: expected one of {[m.value for m in tp]}, got "
                             f"{value!r}") from None
    return value


def _record_from_json(cls: type, value: Any, path: str) -> Any:
    if not isinstance(value, dict):
        raise ValueError(f"{path}: expected an object, got {_json_kind(value)}")
    fields = {f.name: f for f in dc.fields(cls) if f.init}
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise ValueError(f"{path}: unknown fields {unknown}")
    missing = [n for n, f in fields.items() if n not in value and
               f.default is dc.MISSING and f.default_factory is dc.MISSING]
    if missing:
        raise ValueError(f"{path}: missing fields {missing}")
    hints = typing.get_type_hints(cls)
    return cls(**{k: from_json(hints[k], v, f"{path}.{k}") for k, v in value.items()})


def _without_solution(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` less the trajectory and the obstacles' displacements."""
    out = {k: v for k, v in data.items() if k != "trajectory"}
    if isinstance(out.get("obstacles"), list):
        out["obstacles"] = [{k: v for k, v in o.items() if k != "displacement"}
                            if isinstance(o, dict) else o for o in out["obstacles"]]
    return out


def json_safe(value):
    """JSON-safe copy: non-finite floats become None (inf) so that the file stays strict JSON."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_safe(v) for v in value]
    if hasattr(value, "item") and callable(value.item):  # numpy scalars
        return json_safe(value.item())
    return value


def write_atomic(path: str | Path, data: str | bytes) -> Path:
    """Write ``data`` to ``path`` through a temporary file in the same folder and a rename, so a
    reader never sees a half-written file. Only a regular file (or a link, itself replaced) is
    replaced: a device, FIFO or socket at ``path`` is an OSError (the rename would put a file in
    its place, for root even under /dev)."""
    path = Path(path)
    try:
        kind = os.lstat(path).st_mode
    except (FileNotFoundError, NotADirectoryError):
        kind = None
    if kind is not None and not (stat.S_ISREG(kind) or stat.S_ISLNK(kind)):
        raise OSError(errno.EEXIST, "exists and is not a regular file (never replaced)",
                      str(path))
    path.parent.mkdir(parents=True, exist_ok=True)
    mode = "wb" if isinstance(data, bytes) else "w"
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, mode, **({} if mode == "wb" else {"encoding": "utf-8"})) as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)  # mkstemp makes 0600; give the file the usual mode
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise
    return path
