"""The Result of a solve, its JSON form, and atomic file writing."""

import dataclasses as dc
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Literal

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

    def __post_init__(self):
        for key in ("polish", "joint"):
            value = getattr(self, key)
            if isinstance(value, dict):
                setattr(self, key, _record(PolishRecord, value, f"refinement.{key}"))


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
class ObstacleResult:
    """Per-obstacle outcome.

    Attributes:
        name: the obstacle's name.
        mode: translate, rotate or fixed.
        y: planning-phase overlap y_i = max_j |md_ij| (m), or for a rotate obstacle the rotation
            (rad) that clears it to first order.
        d: final displacement magnitude |d_i| (m for translate, rad for rotate).
        displacement: [dx, dy] (m) for translate, [dtheta] (rad) for rotate, [] for fixed.
        pose: displaced pose [x, y, theta] in the world.
        direction: unit push direction [x, y] found by the planning phase (translate) or the sign
            of the rotation ([+-1]) (empty when untouched).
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
        """Build a Result from its JSON form; ValueError names what is malformed."""
        if not isinstance(data, dict):
            raise ValueError(f"a result must be a JSON object, got {type(data).__name__}")
        data = dict(data)
        known = {f.name for f in dc.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ValueError(f"unknown Result fields: {sorted(unknown)}")
        for key, kind in (("scene", dict), ("refinement", dict), ("solver", dict),
                          ("timings", dict), ("obstacles", list), ("trajectory", list),
                          ("controls", list), ("times", list), ("violations", list),
                          ("steps", list), ("rounds", list)):
            if key in data and not isinstance(data[key], kind):
                raise ValueError(f"field {key!r} must be a {kind.__name__}, "
                                 f"got {type(data[key]).__name__}")
        # The solution's contents (trajectory, displacements) are the verifier's to judge (a
        # "bad_input" violation); the rest is checked against the shipped schema, which names
        # the malformed field.
        from mdmp_drake import schemas

        schemas.check("result", _without_solution(data))
        try:
            data["obstacles"] = [ObstacleResult(**o) for o in data.get("obstacles", [])]
            data["timings"] = Timings(**data.get("timings", {}))
        except TypeError as e:
            raise ValueError(f"malformed obstacles or timings: {e}") from None
        return cls(**data)

    def save(self, path: str | Path) -> Path:
        """Write the result as JSON atomically (temporary file, then rename)."""
        return write_atomic(path, self.to_json() + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "Result":
        with open(path, encoding="utf-8") as f:
            return cls.from_dict(json.load(f))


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
    reader never sees a half-written file."""
    path = Path(path)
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
