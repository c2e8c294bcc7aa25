"""Joint polish: Definition 1 as one NLP over the path, its controls and the displacements.

The two phases of the paper fix the path before choosing displacements, so a path that brushes
an obstacle it could have missed by a centimetre pays for it in the refinement. Seeded with the
refined solution, this program moves both at once:

    min  sum_i c_i sqrt(|d_i|^2 + eps^2) + w_u sum_k ||u_k||^2
    s.t. x_0 = x^0, x_T within the goal tolerance, x_{k+1} = f(x_k, u_k) (the robot LeafSystem's
         own step, as in the planning phase), u_k in U,
         the robot clear of every obstacle (displaced), fixed geometry and the walls at S samples
         per step (``MinimumDistanceLowerBoundConstraint`` on a one-robot plant, per sample),
         displaced obstacles clear of each other, fixed geometry and walls (``DistanceConstraint``
         per pair within reach).

Between two samples of a step the robot may cut a corner the samples do not see; the sample
clearance covers it: for a robot that is one centred disc of radius r and samples s apart, the
sagitta r - sqrt(r^2 - (s/2)^2). Any other robot gets a clearance per step, half the largest
motion of a robot point between its samples, under a trust region on that step's motion near
the seed's, and more samples in the steps that move more (``mdmp_drake.swept_clearance``): the
bound from the system's largest step alone (4.5 cm for the paper's L-shaped robot) kept every
contact so far apart that the result was never below its seed (ias_lshape_heavy). The result's
trajectory is the rollout of the optimised controls through the system's step, and the caller
keeps it only when the independent verifier passes and sum d drops. A
result whose path or displacements reach beyond the program's plants is solved once more on the
grown plants, unless its sum d is not below its seed's (the stop rule: no caller keeps it).

The program optimises only a window of the path (``mdmp_drake.joint_window``): the steps near a
displaced obstacle and a few on each side; the other steps are the seed's, and the knots that
end a run of the window are held at the seed. A result whose displaced obstacles come near a
held step, or whose pins bind (the objective would drop with that stretch free, ``PIN_DUAL``),
is solved once more with those steps in the window, as for the plants.
"""

import dataclasses as dc
import math
import time

import numpy as np
from pydrake.multibody.inverse_kinematics import MinimumDistanceLowerBoundConstraint
from pydrake.solvers import MathematicalProgram, SolutionResult

from mdmp_drake import joint_window as jw
from mdmp_drake.active import ACTIVE_MARGIN, ActiveSet, near_path
from mdmp_drake.geometry import displacement_cost, wrap_angle
from mdmp_drake.polish_program import (
    OBSTACLE_MARGIN,
    POLISH_SLACK,
    add_displacement_cost,
    add_pair_constraint,
    magnitude,
    snopt,
    solution_status,
)
from mdmp_drake.program_check import NO_TERMS, ProgramTerms, add_to_program
from mdmp_drake.scene import Scene, robot_scale, scaled
from mdmp_drake.swept_clearance import (
    add_step_bounds,
    bound_steps,
    sample_clearances,
    step_bounds,
    step_samples,
)
from mdmp_drake.systems import step
from mdmp_drake.transcription import (
    add_dynamics,
    add_interpolated_pose,
    sample_gap,
    state_size,
    step_reach,
    step_turn,
)
from mdmp_drake.wording import counted
from mdmp_drake.world import OBSTACLE, World, centred_disc_radius, geometry_extent

#: Robot poses checked per step of the path.
SAMPLES_PER_STEP = 2
#: Robot poses checked per step for a robot that is not one centred disc
#: (``mdmp_drake.swept_clearance``).
SWEPT_SAMPLES_PER_STEP = 2
#: Gap (m) between samples that a step's samples are added for, up to SWEPT_SAMPLES_MOST.
SWEPT_GAP = 0.005
SWEPT_SAMPLES_MOST = 8
#: Steps per robot-clearance plant: each holds only the obstacles its samples can reach.
GROUP_STEPS = 8
#: Weight of the control effort that keeps the optimised path smooth.
CONTROL_WEIGHT = 1e-4
#: Pairs of obstacle geometries closer than this (m) at the seed get a distance constraint.
PAIR_DISTANCE = 0.3
#: Influence distance of the robot clearance constraint, in meters.
INFLUENCE = 0.1
#: SNOPT major optimality tolerance of the joint polish.
OPTIMALITY_TOL = 1e-4
#: Quasi-Newton pairs SNOPT keeps in the joint polish (its default is 10). The solve ends on
#: its iteration limit (70 major iterations); with 20 pairs it gets there about as far as the
#: default does in 80, and where it ends depends much less on the last digits of the
#: evaluations (ias_dct_less at 60 iterations: sum d 1.659-1.667 over five groupings of the
#: clearance plants, against 1.660-1.808 and two unverified results with the default).
HESSIAN_UPDATES = 20
#: Major iterations of the second try with SNOPT's default Hessian (``_solve``).
FALLBACK_ITERATIONS = 80
#: Minor iterations of the whole joint solve with HESSIAN_UPDATES pairs (the limit SNOPT
#: applies to the smaller scenes, which never reach it): each minor iteration costs more with
#: 20 pairs, and ias_lshape_heavy's joint polish, which no setting makes acceptable, ran to the
#: larger default limit in 29 s of CPU (main: 8.7 s); 7.5 s with this one. Its first solve from
#: today's seed (sum d 2.68) reaches this limit in 4.4 s of CPU (10.5 s under the default
#: limit, 9.7 s with SNOPT's defaults altogether); a lower one is reached by ias_dct_less
#: (5,000) and ias_dct_few (3,000), whose results it then changes.
MINOR_ITERATIONS = 10000
#: Margin (m) of the active set the program holds beyond the constraints' reach; a result whose
#: path or displacements reach beyond it is solved once more on the grown set.
PATH_REACH = ACTIVE_MARGIN
#: Margin (m) of each robot-clearance plant beyond the constraint's reach.
GROUP_REACH = PATH_REACH



@dc.dataclass(frozen=True)
class JointLengths:
    """The joint polish's lengths (m) at the robot's scale (``mdmp_drake.scale``): each the
    module's absolute constant on every bundled scene, in proportion below REFERENCE_SCALE."""

    #: Clearance kept from obstacles (``polish_program.OBSTACLE_MARGIN``).
    margin: float
    #: Extra clearance of the pair constraints (``polish_program.POLISH_SLACK``).
    slack: float
    #: SWEPT_GAP.
    swept_gap: float
    #: PAIR_DISTANCE.
    pair_distance: float
    #: INFLUENCE.
    influence: float
    #: PATH_REACH (= GROUP_REACH).
    path_reach: float


def joint_lengths(scene: Scene) -> JointLengths:
    """The joint polish's lengths for the robot of ``scene``."""
    scale = robot_scale(scene)
    return JointLengths(*(scaled(v, scale) for v in (
        OBSTACLE_MARGIN, POLISH_SLACK, SWEPT_GAP, PAIR_DISTANCE, INFLUENCE, PATH_REACH)))


#: A knot held at the seed whose pin has a multiplier above this (objective per m or rad)
#: binds: the result would be lower with the path free there, so the held steps next to it join
#: the window and the program is solved again. Measured at the seed's window: doorway 300,
#: sofa and planar_bar 2.4-2.7, ias_dct_few 0.31 (all of them lower once solved again);
#: ias_lshape_heavy at most 0.029, ias, rotate_bar and rotation_discs at most 5e-5 (no
#: better without the pins).
PIN_DUAL = 0.05

#: Noted in the message of a result whose sum d is not below its seed's: it is returned as it
#: is, not solved again on grown sets.
NOT_IMPROVING = "not improving on its seed, not solved again"


@dc.dataclass
class JointResult:
    """Outcome of the joint polish (displacements keyed by obstacle name)."""

    success: bool
    message: str
    trajectory: np.ndarray
    controls: np.ndarray
    displacements: dict[str, np.ndarray]
    solver_status: str
    wall_s: float
    #: a robot that is not one centred disc: the steps of the result whose motion reaches its
    #: trust region's bound (``swept_clearance.bound_steps``); empty for a disc robot.
    bound_steps: tuple[int, ...] = ()


def _sample_margin(scene: Scene, reach: float, turn: float) -> float:
    """Clearance covering the gaps between robot samples (see the module docstring)."""
    motion = (reach + geometry_extent(scene.robot.geometry) * turn) / SAMPLES_PER_STEP
    return sample_gap(scene.robot.geometry, reach / SAMPLES_PER_STEP,
                      other=motion / 2) + joint_lengths(scene).margin


@dc.dataclass
class _JointProgram:
    """The joint program's variables and its two plants (robot clearance, obstacle pairs)."""

    prog: MathematicalProgram
    #: (T + 1) x n_x states (the robot's pose first): variables at the window's knots, None
    #: elsewhere.
    X: np.ndarray
    #: T x n_u controls: variables at the window's steps, None elsewhere.
    U: np.ndarray
    #: obstacle index -> displacement variables (free obstacles only).
    D: dict[int, np.ndarray]
    #: the robot-clearance plant of each group of GROUP_STEPS steps (``_Reach.groups``;
    #: groups whose obstacles another plant holds share it; None for a group with no window
    #: step).
    robot_worlds: list["World | None"]
    obstacle_world: World
    reach: "_Reach"
    #: the knots held at the seed that end a run of the window, with their bindings.
    pins: list = dc.field(default_factory=list)
    #: the lengths at the robot's scale (``joint_lengths``).
    lengths: JointLengths | None = None


@dc.dataclass
class _Reach:
    """The obstacles the joint program's plants hold: ``members`` (the obstacle-pair plant) and,
    per group of GROUP_STEPS consecutive steps, those its robot samples can reach."""

    members: set[int]
    groups: list[set[int]]
    #: the window: the steps the program optimises (``mdmp_drake.joint_window``); None: all.
    steps: "set[int] | None" = None
    #: after a solve: the held steps next to a knot whose pin binds (``PIN_DUAL``).
    wanted: set[int] = dc.field(default_factory=set)

    def covers(self, other: "_Reach") -> bool:
        if self.steps is not None and (other.steps is None or not other.steps <= self.steps):
            return False
        used = (set(range(len(self.groups))) if other.steps is None
                else {k // GROUP_STEPS for k in other.steps})
        return other.members <= self.members and all(
            b <= a for g, (a, b) in enumerate(zip(self.groups, other.groups, strict=True))
            if g in used)

    def union(self, other: "_Reach") -> "_Reach":
        steps = (None if self.steps is None or other.steps is None
                 else self.steps | other.steps)
        return _Reach(self.members | other.members,
                      [a | b for a, b in zip(self.groups, other.groups, strict=True)], steps)


@dc.dataclass
class _Window:
    """What the joint program's window needs (``mdmp_drake.joint_window``): a plant of the
    robot and the active set (the free obstacles on their joints), the seed and its
    displacements, the robot's extent and the seed's knots (``joint_window.seed_knots``,
    queried once)."""

    world: World
    X0: np.ndarray
    seed_d: dict[int, np.ndarray]
    extent: float
    knots: jw.SeedKnots
    #: the robot's scale (m, ``mdmp_drake.scale``).
    scale: float = math.inf

    def grown(self, also: set[int] = frozenset()) -> set[int]:
        """The seed's window with the steps ``also``."""
        return self.knots.window(also)

    def needed(self, d: dict[int, np.ndarray], steps: set[int]) -> set[int]:
        """The steps outside ``steps`` that the free obstacles at ``d`` come too close to."""
        return jw.steps_needed(self.world, self.X0, d, steps, set(self.seed_d), self.extent,
                               scale=self.scale)


def joint_polish(scene: Scene, system, trajectory: np.ndarray, controls: np.ndarray,
                 displacements: dict[str, np.ndarray], *, major_iterations: int = 70,
                 terms: ProgramTerms = NO_TERMS) -> JointResult:
    """Optimise the path and the displacements together (see the module docstring);
    ``displacements`` by obstacle name; ``terms``: the constraints and costs a user added to
    the receding-horizon program, held on the whole path (``mdmp_drake.program_check``)."""
    t0 = time.perf_counter()
    X0 = np.asarray(trajectory, float)
    n_u = system.num_inputs()
    U0 = np.asarray(controls, float).reshape(len(X0) - 1, n_u)
    index = {o.name: i for i, o in enumerate(scene.obstacles)}
    start_d = {index[n]: np.asarray(d, float) for n, d in displacements.items()}
    free = sorted(i for i, d in start_d.items() if magnitude(d) > 0)
    if len(U0) == 0 or not free:
        return JointResult(False, "nothing to optimise", X0, U0, dict(displacements), "none",
                           time.perf_counter() - t0)
    margin, steps = robot_clearance(scene, system, X0)
    seed_d = {i: start_d[i] for i in free}
    seed_sum = _weighted_sum(scene, seed_d)
    reach, window = seed_reach(scene, X0, seed_d, margin)
    for _ in range(2):  # once more on grown sets if the result reached beyond the first
        r, reach = _solve_on(scene, system, X0, U0, seed_d, margin, major_iterations, reach,
                             steps, terms)
        if not r.success:
            break
        if _weighted_sum(scene, {index[n]: d for n, d in r.displacements.items()}) >= seed_sum:
            # The stop rule: a result whose sum d is not below the seed's is never kept, and a
            # solve on the grown sets starts again from the same seed (ias_lshape_heavy: sum d
            # 6.24 against its seed's 2.68 in 4.8 s, then 2.78 in 19 s more).
            r = dc.replace(r, message=f"{r.message}; {NOT_IMPROVING}")
            break
        needed = _reach_of(scene, r, margin, index)
        if reach.steps is not None:
            needed.steps = reach.steps | reach.wanted | window.needed(
                {index[n]: v for n, v in r.displacements.items()}, reach.steps)
        if reach.covers(needed):
            break
        reach = reach.union(needed)
        if reach.steps is not None:
            reach.steps = window.grown(reach.steps)
    return dc.replace(r, wall_s=time.perf_counter() - t0)


def _weighted_sum(scene: Scene, d: dict[int, np.ndarray]) -> float:
    """sum_i c_i |d_i| over ``d`` (by obstacle index)."""
    return sum(displacement_cost(scene.obstacles[i], v) for i, v in d.items())


def _solve_on(scene: Scene, system, X0: np.ndarray, U0: np.ndarray,
              seed_d: dict[int, np.ndarray], margin: float, major_iterations: int,
              reach: "_Reach | None", steps: "_StepClearance | None" = None,
              terms: ProgramTerms = NO_TERMS) -> tuple[JointResult, "_Reach"]:
    """The joint program on ``reach`` (default: ``_seed_reach``), solved; the result (its
    trajectory the rollout of the optimised controls) and the reach used. ``steps``: the
    per-step clearances of a robot that is not one centred disc (else ``margin`` at every
    sample); ``terms``: the user's additions to the receding-horizon program."""
    free = sorted(seed_d)
    jp, count = build_program(scene, system, X0, U0, seed_d, margin, reach, steps, terms)
    seed = {scene.obstacles[i].name: d for i, d in seed_d.items()}
    try:
        res = _solve(jp.prog, major_iterations)
    except RuntimeError as e:
        return JointResult(False, f"joint solve raised: {e}", X0, U0, seed, "error",
                           0.0), jp.reach
    status = solution_status(res)
    window = _window_steps(jp)
    jp.reach.wanted = jw.held_runs(
        {j for j, b in jp.pins if np.max(np.abs(res.GetDualSolution(b))) > PIN_DUAL},
        set(window), len(U0))
    Us = np.array(U0, float)
    Us[window] = res.GetSolution(jp.U[window])
    if not np.all(np.isfinite(Us)):
        return JointResult(False, "joint solve returned non-finite values", X0, U0, seed,
                           status, 0.0), jp.reach
    Us = np.clip(Us, system.control_lower(), system.control_upper())
    Xs = [np.asarray(scene.start, float)]
    for k in range(len(Us)):
        Xs.append(np.asarray(step(system, Xs[-1], Us[k]), float))
    out = {scene.obstacles[i].name: np.asarray(res.GetSolution(jp.D[i]), float) for i in free}
    out = {n: d for n, d in out.items() if magnitude(d) > 1e-9}
    bound = () if steps is None else tuple(int(k) for k in bound_steps(
        Xs, steps.rho, steps.tau, steps.reach, steps.turn, scale=steps.scale))
    what = (f"margin {margin:.2e} m" if steps is None else
            f"margins {steps.clearance.min():.2e}-{margin:.2e} m, trust bound at "
            f"{counted(len(bound), 'step')}")
    return JointResult(True, f"joint polish ({counted(count, 'obstacle pair')}, {what}, window "
                       f"{len(window)} of {len(Us)} steps)", np.array(Xs), Us, out, status,
                       0.0, bound), jp.reach


def build_program(scene: Scene, system, X0: np.ndarray, U0: np.ndarray,
                  seed_d: dict[int, np.ndarray], margin: float,
                  reach: "_Reach | None" = None, steps: "_StepClearance | None" = None,
                  terms: ProgramTerms = NO_TERMS) -> tuple[_JointProgram, int]:
    """The joint program on ``reach`` (default: ``_seed_reach``, over the whole path) with its
    initial guess (the seed: path X0, controls U0, displacements ``seed_d`` by obstacle index),
    and its number of obstacle pairs. ``steps``: the per-step clearances of a robot that is not
    one centred disc (else ``margin`` at every sample); ``terms``: the constraints and costs a
    user added to the receding-horizon program, on the window's variables
    (``program_check.add_to_program``). ``_solve`` solves it; ``benchmarks/joint_eval.py``
    profiles it."""
    free = sorted(seed_d)
    if reach is None:
        reach = _seed_reach(scene, X0, seed_d, margin)
    jp = _new_program(scene, state_size(system), len(U0[0]), len(U0), free, reach)
    _add_path(jp, scene, system, X0)
    if terms:
        add_to_program(jp.prog, terms, jp.X, jp.U, X0, U0, _held_knots(jp))
    for i in free:
        add_displacement_cost(jp.prog, scene, scene.obstacles[i], jp.D[i])
    if steps is None:
        _add_robot_clearance(jp, margin, X0, U0, seed_d)
    else:
        _add_stepwise_clearance(jp, steps, X0, U0, seed_d)
    return jp, _add_obstacle_pairs(jp, seed_d)


def robot_clearance(scene: Scene, system, X0: np.ndarray) -> tuple[float, "_StepClearance | None"]:
    """The joint program's robot clearance along the seed path ``X0``: the margin at every
    sample (``sample_margin``) and None for a robot that is one centred disc; else the largest
    per-step clearance and the per-step clearances (``_step_clearance``)."""
    steps = _step_clearance(scene, system, X0)
    return (sample_margin(scene, system) if steps is None else float(steps.clearance.max()),
            steps)


def sample_margin(scene: Scene, system) -> float:
    """The robot clearance's margin for ``system`` on ``scene`` (see the module docstring)."""
    return _sample_margin(scene, step_reach(system, scene.robot.time_step),
                          step_turn(system, scene.robot.time_step))


def _solve(prog: MathematicalProgram, major_iterations: int):
    """SNOPT with HESSIAN_UPDATES quasi-Newton pairs and MINOR_ITERATIONS; where that
    declares the constraints infeasible, once more with SNOPT's default Hessian and limits and
    FALLBACK_ITERATIONS (which get through on rotation_exact)."""
    solver, opts = snopt(major_iterations, OPTIMALITY_TOL, hessian_updates=HESSIAN_UPDATES,
                         minor_iterations=MINOR_ITERATIONS)
    res = solver.Solve(prog, prog.initial_guess(), opts)
    if res.get_solution_result() == SolutionResult.kInfeasibleConstraints:
        solver, opts = snopt(max(major_iterations, FALLBACK_ITERATIONS), OPTIMALITY_TOL)
        res = solver.Solve(prog, prog.initial_guess(), opts)
    return res


def _active(scene: Scene, X: np.ndarray, d: dict[int, np.ndarray], clearance: float,
            margin: float) -> set[int]:
    """The active set of path X with the obstacles at displacements ``d`` (by index)."""
    lengths = joint_lengths(scene)
    active = ActiveSet(scene, X, clearance=max(clearance, lengths.margin),
                       margin=margin + max(lengths.influence, lengths.pair_distance))
    active.grow(d)
    for i, di in d.items():
        active.grow_around(i, magnitude(di))
    return active.members | set(d)


def _groups(scene: Scene, X: np.ndarray, d: dict[int, np.ndarray], reach: float,
            members: set[int]) -> list[set[int]]:
    """Per group of GROUP_STEPS steps, the members within ``reach`` of its path (the chords of
    the knots it spans, ``mdmp_drake.active.near_path``)."""
    T = len(X) - 1
    return [near_path(scene, X[k:min(k + GROUP_STEPS, T) + 1], d, reach) & members
            for k in range(0, T, GROUP_STEPS)]


def _seed_reach(scene: Scene, X0: np.ndarray, seed_d: dict[int, np.ndarray],
                clearance: float) -> _Reach:
    """The plants' obstacles at the seed: the active set of the seed path and displacements
    (``mdmp_drake.active``, with the robot's ``clearance`` and a margin of ``PATH_REACH``
    beyond the constraints' reach ``INFLUENCE`` and ``PAIR_DISTANCE``), and per group the
    members within ``clearance`` + ``INFLUENCE`` + ``PATH_REACH`` of its samples."""
    lengths = joint_lengths(scene)
    members = _active(scene, X0, seed_d, clearance, lengths.path_reach)
    return _Reach(members, _groups(scene, X0, seed_d,
                                   clearance + lengths.influence + lengths.path_reach, members))


def seed_reach(scene: Scene, X0: np.ndarray, seed_d: dict[int, np.ndarray],
               clearance: float) -> tuple[_Reach, _Window]:
    """``_seed_reach`` with the seed's window (``mdmp_drake.joint_window``), and what the window
    needs to grow."""
    reach = _seed_reach(scene, X0, seed_d, clearance)
    sub = _welded_scene(scene, set(seed_d))
    world = _ProximityWorld(sub, robot_copies=1, obstacle_pairs=False,
                            robot_fixed_pairs=True, obstacles=reach.members)
    extent, scale = jw.robot_extent(scene), robot_scale(scene)
    window = _Window(world, X0, seed_d, extent,
                     jw.seed_knots(world, X0, seed_d, extent, clearance, scale=scale), scale)
    reach.steps = window.grown()
    return reach, window


def _welded_scene(scene: Scene, free: set[int]) -> Scene:
    """``scene`` with every movable obstacle but the ``free`` ones fixed."""
    return dc.replace(scene, obstacles=[o if (i in free or o.mode == "fixed")
                                        else dc.replace(o, mode="fixed")
                                        for i, o in enumerate(scene.obstacles)])


def _reach_of(scene: Scene, r: JointResult, clearance: float, index: dict[str, int]
              ) -> _Reach:
    """What a program must hold for the result ``r``: the active set of its path and
    displacements, and per group what its samples reach, with no margin beyond the
    constraints' reach."""
    d = {index[n]: v for n, v in r.displacements.items()}
    members = _active(scene, r.trajectory, d, clearance, 0.0)
    every = set(range(len(scene.obstacles)))
    return _Reach(members, _groups(scene, r.trajectory, d,
                                   clearance + joint_lengths(scene).influence, every))


class _ProximityWorld(World):
    """A World without illustration geometry: the joint program's plants are only queried for
    distances, and registering an illustration shape costs about as much as its proximity
    shape (the distances are unchanged: queries see proximity geometry only)."""

    def _register(self, *args, **kwargs):
        kwargs["illustrate"] = False
        super()._register(*args, **kwargs)


def _new_program(scene: Scene, n_x: int, n_u: int, T: int, free: list[int], reach: _Reach
                 ) -> _JointProgram:
    """Variables over T steps (n_x states, n_u inputs), and the plants of ``reach``: the
    obstacle-pair plant over its members, one robot-clearance plant per group of steps over
    what that group reaches. Obstacles that stay put are welded: the constraints' gradients
    then cover only the path and the free obstacles (of that plant)."""
    sub = _welded_scene(scene, set(free))
    window = set(range(T)) if reach.steps is None else reach.steps
    used = {k // GROUP_STEPS for k in window}
    robot_worlds = _shared_worlds(sub, [g if n in used else None
                                        for n, g in enumerate(reach.groups)])
    obstacle_world = _ProximityWorld(sub, robot_copies=0, obstacle_pairs=True,
                                     obstacles=reach.members)
    prog = MathematicalProgram()
    X = np.full((T + 1, n_x), None, dtype=object)
    U = np.full((T, n_u), None, dtype=object)
    for a, b in jw.runs(window):
        X[a:b + 1] = prog.NewContinuousVariables(b + 1 - a, n_x, "x")
        U[a:b] = prog.NewContinuousVariables(b - a, n_u, "u")
    D = {i: prog.NewContinuousVariables(len(obstacle_world.obstacle_q_indices(i)), f"d{i}")
         for i in free}
    return _JointProgram(prog, X, U, D, robot_worlds, obstacle_world, reach,
                         lengths=joint_lengths(scene))


def _shared_worlds(sub: Scene, groups: list[set[int]]) -> list[World]:
    """A robot-clearance World per group, built once per distinct set of obstacles: a group
    whose set lies within a larger group's uses that group's World (the smallest such)."""
    built: list[tuple[set[int], World]] = []
    for group in sorted({frozenset(g) for g in groups if g is not None}, key=len,
                        reverse=True):
        if not any(group <= held for held, _ in built):
            built.append((set(group), _ProximityWorld(
                sub, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=True,
                obstacles=group)))
    return [None if g is None else
            min((w for held, w in built if g <= held), key=lambda w: len(w.obstacle_indices))
            for g in groups]


def _window_steps(jp: _JointProgram) -> list[int]:
    """The steps of the program's window, in order."""
    return [k for k in range(len(jp.U)) if jp.U[k, 0] is not None]


def _held_knots(jp: _JointProgram) -> set[int]:
    """The knots that are variables held fixed (``_add_path``): the first of each run of the
    window (the start, or held at the seed), and the last unless it is the goal's."""
    runs = jw.runs(set(_window_steps(jp)))
    return {a for a, _ in runs} | {b for _, b in runs if b < len(jp.U)}


def _add_path(jp: _JointProgram, scene: Scene, system, X0: np.ndarray) -> None:
    """Per run of the window: its first knot x_0 = x^0 (the start) or held at the seed, its
    last within the goal tolerance (x_T) or held at the seed, the dynamics; u in U and the
    control effort over the window's steps."""
    prog, X, U = jp.prog, jp.X, jp.U
    T, n_u = U.shape
    start = np.asarray(scene.start, float)
    for a, b in jw.runs(set(_window_steps(jp))):
        first = start if a == 0 else X0[a]
        pin = prog.AddBoundingBoxConstraint(first, first, X[a])
        if a > 0:
            jp.pins.append((a, pin))
        if b == T:
            prog.AddBoundingBoxConstraint(*_goal_box(scene, X0), X[T, :3])
        else:
            jp.pins.append((b, prog.AddBoundingBoxConstraint(X0[b], X0[b], X[b])))
        add_dynamics(prog, system, X[a:b + 1], U[a:b])
    window = _window_steps(jp)
    Uw, m = U[window].reshape(-1), len(window) * n_u
    lo_u, hi_u = system.control_lower(), system.control_upper()
    prog.AddBoundingBoxConstraint(np.tile(lo_u, len(window)), np.tile(hi_u, len(window)), Uw)
    prog.AddQuadraticCost(2 * CONTROL_WEIGHT * np.eye(m), np.zeros(m), Uw, is_convex=True)


def _goal_box(scene: Scene, X0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of x_T: within the goal tolerance, the heading near the seed's."""
    goal = np.asarray(scene.goal, float)
    tol = scene.planner.goal_tolerance / math.sqrt(2) * 0.9
    ang = scene.planner.goal_angle_tolerance
    g_lo = np.array([goal[0] - tol, goal[1] - tol, -np.inf if ang >= math.pi else X0[-1, 2]])
    g_hi = np.array([goal[0] + tol, goal[1] + tol, np.inf if ang >= math.pi else X0[-1, 2]])
    if ang < math.pi:  # keep the heading within the tolerance of the goal's, near the seed's
        near = X0[-1, 2] - wrap_angle(X0[-1, 2] - goal[2])
        g_lo[2], g_hi[2] = near - 0.9 * ang, near + 0.9 * ang
    return g_lo, g_hi


def _seed_guess(jp: _JointProgram, X0: np.ndarray, U0: np.ndarray,
                seed_d: dict[int, np.ndarray]) -> None:
    """The initial guess: the seed's path, controls and displacements."""
    window = _window_steps(jp)
    knots = sorted({j for k in window for j in (k, k + 1)})
    jp.prog.SetInitialGuess(jp.X[knots], X0[knots])
    jp.prog.SetInitialGuess(jp.U[window], U0[window])
    for i, d in jp.D.items():
        jp.prog.SetInitialGuess(d, seed_d[i])


def _plant_vars(jp: _JointProgram, rw: World):
    """pose variables -> the q of robot-clearance plant ``rw``: the robot's pose and the
    displacements of the free obstacles it holds."""
    held = [i for i in sorted(jp.D) if i in rw.obstacle_indices]
    rq = rw.robot_q_indices()[0]

    def robot_vars(pose_vars):
        v = np.empty(rw.nq, dtype=object)
        v[rq] = pose_vars
        for i in held:
            v[rw.obstacle_q_indices(i)] = jp.D[i]
        return v

    return robot_vars


def _add_robot_clearance(jp: _JointProgram, margin: float, X0: np.ndarray, U0: np.ndarray,
                         seed_d: dict[int, np.ndarray]) -> None:
    """The robot clear of everything at SAMPLES_PER_STEP poses per step (each knot and the
    poses between knots), on the plant of the step's group, and the initial guess (the
    seed)."""
    prog, X = jp.prog, jp.X[:, :3]  # the robot's pose
    _seed_guess(jp, X0, U0, seed_d)
    window = set(_window_steps(jp))
    constraints = {}
    for g, rw in enumerate(jp.robot_worlds):
        if rw is None:
            continue
        if id(rw) not in constraints:
            constraints[id(rw)] = MinimumDistanceLowerBoundConstraint(
                rw.plant, margin, rw.plant_context, None, jp.lengths.influence)
        robot_c = constraints[id(rw)]
        robot_vars = _plant_vars(jp, rw)

        for k in range(g * GROUP_STEPS, min((g + 1) * GROUP_STEPS, len(U0))):
            if k not in window:
                continue
            if k > 0 and k - 1 not in window:  # a knot held at the seed starts the run
                prog.AddConstraint(robot_c, robot_vars(X[k]))
            prog.AddConstraint(robot_c, robot_vars(X[k + 1]))
            for j in range(1, SAMPLES_PER_STEP):
                a = j / SAMPLES_PER_STEP
                P = prog.NewContinuousVariables(3, f"p{k}_{j}")
                add_interpolated_pose(prog, P, X[k], X[k + 1], a)
                prog.AddConstraint(robot_c, robot_vars(P))
                prog.SetInitialGuess(P, (1 - a) * X0[k] + a * X0[k + 1])


@dc.dataclass
class _StepClearance:
    """A robot that is not one centred disc: per step, the trust region on its motion
    (``mdmp_drake.swept_clearance``) and the clearance at its samples."""

    rho: np.ndarray
    tau: np.ndarray
    reach: float
    turn: float
    samples: np.ndarray
    clearance: np.ndarray
    #: the robot's scale (m) that the trust region's lengths follow (``mdmp_drake.scale``).
    scale: float = math.inf


def _step_clearance(scene: Scene, system, X0: np.ndarray) -> "_StepClearance | None":
    """The per-step clearances of a robot that is not one centred disc; None for a disc robot,
    whose samples keep the sagitta (``_sample_margin``)."""
    geometry = scene.robot.geometry
    if centred_disc_radius(geometry) is not None:
        return None
    reach = step_reach(system, scene.robot.time_step)
    turn = step_turn(system, scene.robot.time_step)
    scale = robot_scale(scene)
    rho, tau = step_bounds(X0, reach, turn, scale=scale)
    lengths = joint_lengths(scene)
    samples = step_samples(geometry, rho, tau, lengths.swept_gap, SWEPT_SAMPLES_PER_STEP,
                           SWEPT_SAMPLES_MOST)
    return _StepClearance(rho, tau, reach, turn, samples,
                          sample_clearances(geometry, rho, tau, samples, lengths.margin,
                                            scale=scale), scale)


def _add_stepwise_clearance(jp: _JointProgram, steps: _StepClearance, X0: np.ndarray,
                            U0: np.ndarray, seed_d: dict[int, np.ndarray]) -> None:
    """As ``_add_robot_clearance``, with ``steps.samples`` samples per step, each step's own
    clearance and its trust region (``swept_clearance.add_step_bounds``)."""
    prog, X = jp.prog, jp.X[:, :3]  # the robot's pose
    _seed_guess(jp, X0, U0, seed_d)
    window = set(_window_steps(jp))
    for a, b in jw.runs(window):
        add_step_bounds(prog, X[a:b + 1], steps.rho[a:b], steps.tau[a:b], steps.reach)
    constraints = {}
    for g, rw in enumerate(jp.robot_worlds):
        if rw is None:
            continue
        robot_vars = _plant_vars(jp, rw)

        def clear(bound, rw=rw):
            bound = float(bound)
            if (id(rw), bound) not in constraints:
                constraints[id(rw), bound] = MinimumDistanceLowerBoundConstraint(
                    rw.plant, bound, rw.plant_context, None, jp.lengths.influence)
            return constraints[id(rw), bound]

        for k in range(g * GROUP_STEPS, min((g + 1) * GROUP_STEPS, len(U0))):
            if k not in window:
                continue
            if k == 0 or k - 1 not in window:  # the start, or a knot held at the seed
                prog.AddConstraint(clear(steps.clearance[k]), robot_vars(X[k]))
            # A knot ends this step's last gap and starts the next step's first.
            prog.AddConstraint(clear(max(steps.clearance[k:k + 2])), robot_vars(X[k + 1]))
            for j in range(1, steps.samples[k]):
                a = j / steps.samples[k]
                P = prog.NewContinuousVariables(3, f"p{k}_{j}")
                add_interpolated_pose(prog, P, X[k], X[k + 1], a)
                prog.AddConstraint(clear(steps.clearance[k]), robot_vars(P))
                prog.SetInitialGuess(P, (1 - a) * X0[k] + a * X0[k + 1])


def _add_obstacle_pairs(jp: _JointProgram, seed_d: dict[int, np.ndarray]) -> int:
    """Obstacle clearance, one constraint per pair within reach of a free obstacle at the seed;
    returns the number of pairs."""
    ow = jp.obstacle_world
    for i in jp.D:
        ow.set_displacement(i, seed_d[i])
    ovars = np.empty(ow.nq, dtype=object)
    for i, d in jp.D.items():
        ovars[ow.obstacle_q_indices(i)] = d
    count = 0
    lengths = jp.lengths
    for r in ow.query_object.ComputeSignedDistancePairwiseClosestPoints(lengths.pair_distance):
        oa, ob = ow.owners[r.id_A], ow.owners[r.id_B]
        if not ((oa.kind == OBSTACLE and oa.index in jp.D)
                or (ob.kind == OBSTACLE and ob.index in jp.D)):
            continue
        add_pair_constraint(jp.prog, ow, (r.id_A, r.id_B), lengths.margin, ovars,
                            slack=lengths.slack)
        count += 1
    return count
