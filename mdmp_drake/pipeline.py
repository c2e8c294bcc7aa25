"""One solve end to end: planning phase, refinement, polishes, verification, Result.

``solve`` reads as the pipeline: ``plan`` (the receding-horizon planning phase), ``refine``
(Sample-Displacement), ``polish`` (the displacement polish), ``polish_more`` (the polish from
other starts when the result overshoots its overlap, and the fewest-moved rounds; ``rescue``
when the sampling stopped at its cap; ``mdmp_drake.multistart``), ``polish_jointly`` (path and
displacements together), ``on_joint_path`` (the displacements again on the joint polish's path;
also on the path of a lower joint plan the verifier rejected; ``joint_again``: a second joint
polish and the polish on its path, when the first reached its trust region's bound),
``snap`` (drop sub-millimetre leftovers) and ``_finish`` (the
independent verifier and the Result). Each step hands the next a ``Plan``: the path, its
controls and the displacements keyed by obstacle name; a polish's plan replaces the incumbent
only when the verifier accepts it and its weighted sum of |d_i| is lower.
"""

import dataclasses as dc
import functools
import math
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from mdmp_drake import global_joint, multistart, pinned, program_check
from mdmp_drake import joint_starts as jstarts
from mdmp_drake.geometry import displacement_cost, displacement_size, zero_displacement
from mdmp_drake.joint import joint_polish
from mdmp_drake.planning import (
    PlanningOptions,
    PlanningResult,
    RecedingHorizonProgram,
    plan,
    robot_system,
)
from mdmp_drake.polish_program import magnitude
from mdmp_drake.program_check import NO_TERMS, ProgramTerms
from mdmp_drake.progress import logs_said_once
from mdmp_drake.refinement import RefinementProgram, polish, sample_displacement
from mdmp_drake.result import (
    FAILED,
    INFEASIBLE,
    ObstacleResult,
    PolishRecord,
    RefinementRecord,
    Result,
    SolverRecord,
)
from mdmp_drake.rounds import closed_loop
from mdmp_drake.scale import robot_scale, scaled
from mdmp_drake.scene import Scene, validate_scene
from mdmp_drake.starts import multi_start
from mdmp_drake.systems import MODEL_INPUTS
from mdmp_drake.verdict import record_verdict
from mdmp_drake.verify import Verifier
from mdmp_drake.wording import counted, plural
from mdmp_drake.world import displaced_pose

#: Displacements below this (m or rad) left by the polishes are dropped when the plan stays
#: verified without them; for a robot smaller than ``mdmp_drake.scale.REFERENCE_SCALE``, smaller
#: in proportion (``snap_tolerance``).
SNAP_TOL = 1e-3


def snap_tolerance(scene: Scene) -> float:
    """SNAP_TOL at the scene's robot scale (``mdmp_drake.scale.scaled``)."""
    return scaled(SNAP_TOL, robot_scale(scene))


def package_version() -> str:
    try:
        return version("mdmp_drake")
    except PackageNotFoundError:
        return "0+unknown"


@dc.dataclass
class Plan:
    """The hand-off between the phases after planning: the path (N x 3), its controls
    (N-1 x n_u) and the displacements by obstacle name."""

    trajectory: np.ndarray
    controls: np.ndarray
    displacements: dict[str, np.ndarray]


@dc.dataclass
class _Run:
    """What one solve carries between its steps (one verifier for all its checks)."""

    scene: Scene
    result: Result
    messages: list[str] = dc.field(default_factory=list)
    verifier: Verifier | None = None
    objective: str = "displacement"
    #: starts of the joint polish (``mdmp_drake.joint_starts``).
    joint_starts: int = 1
    #: starts of the holonomic NLP (``mdmp_drake.global_joint``).
    global_starts: int = 0
    #: the steps where the joint polish's result reaches its trust region's bound.
    joint_bound: tuple[int, ...] = ()
    #: the robot system of the solve's program (None: the scene's, ``robot``).
    system: object = None
    #: what the user added to that program (``mdmp_drake.program_check``).
    terms: ProgramTerms = NO_TERMS

    def robot(self):
        """The robot system every phase uses: the program's, or the scene's robot."""
        if self.system is None:
            self.system = robot_system(self.scene)
        return self.system
    #: whether the displacement polishes run (``polish_result``): off, no polish runs on the
    #: joint polish's path either.
    polish: bool = True
    #: called with each phase's name as it begins (the ``phase`` method of ``progress``).
    phase: Callable[[str], None] = dc.field(default=lambda name: None)

    def verify(self, trajectory, displacements):
        if self.verifier is None:
            self.verifier = Verifier(self.scene)
        return self.verifier.verify(np.asarray(trajectory, float), displacements)


def weighted_sum(scene: Scene, displacements: dict[str, np.ndarray]) -> float:
    """sum_i c_i |d_i| over ``displacements`` (by obstacle name)."""
    by_name = {o.name: o for o in scene.obstacles}
    return float(sum(displacement_cost(by_name[n], d) for n, d in displacements.items()))


def _as_lists(displacements: dict[str, np.ndarray]) -> dict[str, list[float]]:
    return {n: [float(v) for v in d] for n, d in displacements.items()}


@logs_said_once  # Drake's repeated log messages (IPOPT's iteration limit) once, with a count
def solve(scene: Scene, *, seed: int | None = None, solver: str | None = None,
          polish_result: bool | None = None, planning_options: PlanningOptions | None = None,
          progress: Callable[[int, np.ndarray], None] | None = None,
          program: RecedingHorizonProgram | None = None, joint: bool | None = None,
          rounds: int | None = None, objective: str | None = None, starts: int | None = None,
          workers: int | None = None, joint_starts: int | None = None,
          global_starts: int | None = None) -> Result:
    """Solve a minimum displacement motion planning problem.

    Args:
        scene: a validated scene.
        seed: refinement sampling seed (default: the scene's refinement.seed).
        solver: "snopt", "ipopt" or "rti" for the planning phase (default: the scene's).
        polish_result: run the displacement polishes, on the planned path and on the joint
            polish's path (default: the scene's refinement.polish); off, the joint polishes
            still run (``joint``).
        planning_options: solver settings of the planning phase.
        progress: called after every planning step with (k, x_k); when it has a ``phase``
            method, that is called with each phase's name as the phase begins ("planning",
            "refinement", "polish", "joint polish", "polish on the joint path", "joint
            starts", "verify"; ``mdmp_drake.progress.SolveProgress``).
        joint: run the joint polish of path and displacements (default: the scene's
            refinement.joint); kept only when the verifier passes and sum d drops.
        program: a prebuilt (possibly customised) receding-horizon program, for example with
            your own robot: ``RecedingHorizonProgram(scene, system=...)``; one round only. Its
            robot system runs every phase, and the constraints and costs added to it hold
            through every phase, each meaning "in every receding-horizon window"; the final
            plan is checked against those constraints after the verifier, and a plan that
            breaks one is not feasible (``mdmp_drake.program_check``).
        rounds: rounds of the closed loop (``mdmp_drake.rounds``; default planner.rounds).
        objective: "displacement" (lowest sum d) or "moved" (fewest obstacles moved, ties
            broken by sum d; ``mdmp_drake.multistart``); default the scene's
            refinement.objective.
        starts: starts of the multi-start, one per guide route (``mdmp_drake.starts``; default
            the scene's planner.starts, 1 for none); ``progress`` is not called then.
        workers: its worker processes (``starts.multi_start``); the result does not depend on it.
        joint_starts, global_starts: starts of the joint polish (``mdmp_drake.joint_starts``)
            and of the holonomic NLP seeding it (``mdmp_drake.global_joint``); default the
            scene's refinement.joint_starts (0 or 1 for none) and global_starts (0 for none).

    Returns:
        a Result; ``status`` is "feasible" only when the independent verifier accepts the path
        and displacements, "infeasible" when the planner finished but no verified plan came out,
        "failed" when the planning phase did not reach the goal.

    Raises:
        SceneError: the scene fails the checks a scene file passes (``validate_scene``; a
            scene built in Python with a NaN size, say), naming the field.
        ValueError: ``rounds`` or ``starts`` above 1 with a ``program``, which runs one of each.
    """
    if program is not None:
        asked = {k: v for k, v in (("rounds", rounds), ("starts", starts))
                 if v is not None and v > 1}
        if asked:
            raise ValueError("solve: a prebuilt program runs one round and one start, got "
                             + ", ".join(f"{k}={v}" for k, v in asked.items()))
    validate_scene(scene if program is None else _as_model_inputs(scene), source="scene")
    once = dict(seed=seed, solver=solver, polish_result=polish_result, joint=joint,
                planning_options=planning_options, objective=objective, joint_starts=joint_starts,
                global_starts=global_starts)
    if program is None and (outer := _outer(scene, once, progress, rounds, starts, workers)):
        return outer
    t0 = time.perf_counter()
    seed = scene.refinement.seed if seed is None else int(seed)
    options = dc.replace(planning_options or PlanningOptions(),
                         **({"solver": solver} if solver else {}))
    run = _new_run(scene, seed, options, objective, joint_starts, global_starts)
    run.polish = _flag(polish_result, scene.refinement.polish)
    run.phase = getattr(progress, "phase", None) or run.phase
    if stuck := pinned.pinned_obstacles(scene):
        return _pinned(run, scene, stuck, t0)
    if program is not None:  # its robot and additions hold through every phase
        run.system, run.terms = program.system, program.added_terms()
        if run.terms.unmapped_costs:
            left = run.terms.unmapped_costs
            run.messages.append(f"added {plural(len(left), 'cost')} " + ", ".join(left)
                                + " over variables other than the program's X and U: left "
                                "out after the planning phase")
    run.phase("planning")
    p = plan(scene, options=options, progress=progress, program=program)
    _fill_planning(run.result, scene, p)
    if not p.reached_goal:
        return _planning_failed(run, p, t0)
    current, sampled, refined = _refine_and_polish(run, p, seed, run.polish)
    if refined and current.displacements and _flag(joint, scene.refinement.joint):
        run.phase("joint polish")
        current = more_joint_starts(run, on_joint_path(run, polish_jointly(run, current)))
    if refined:
        current = snap(run, current)
    run.result.message = "; ".join(run.messages)
    return _finish(run, current, sampled, t0, verify_now=True, refined=refined)


def _as_model_inputs(scene: Scene) -> Scene:
    """``scene`` as ``validate_scene`` reads it when a prebuilt program brings its own robot
    system: weights.M_u has one entry per input of that system (``RecedingHorizonProgram``
    checked it), here fitted to the scene's model (its own entries kept where they fit, so
    their ranges are still checked)."""
    n = MODEL_INPUTS.get(scene.robot.model)
    M_u = list(scene.weights.M_u)
    if n is None or len(M_u) == n:
        return scene
    return dc.replace(scene, weights=dc.replace(scene.weights, M_u=(M_u + [1.0] * n)[:n]))


def _planning_failed(run: _Run, p: PlanningResult, t0: float) -> Result:
    """Failed: the planning phase did not reach the goal; its path as far as it went."""
    run.result.status = FAILED
    run.result.message = f"planning phase: {p.status}: {p.message}"
    return _finish(run, Plan(p.trajectory, p.controls, {}), {}, t0, verify_now=False)


def _pinned(run: _Run, scene: Scene, stuck: list[tuple[str, str]], t0: float) -> Result:
    """Infeasible before planning: a rotate-only obstacle overlaps the robot at the start or
    the goal, fixed geometry or another rotate-only obstacle at every angle
    (``mdmp_drake.pinned``)."""
    start = np.asarray([scene.start], float)
    _fill_planning(run.result, scene, PlanningResult(
        start, np.zeros((0, 0)), np.zeros(1), False, "stalled", "", [], {}, 0.0))
    run.result.status = INFEASIBLE
    run.result.message = pinned.message(stuck)
    return _finish(run, Plan(start, np.zeros((0, 0)), {}), {}, t0, verify_now=False)


def _outer(scene: Scene, once: dict, progress, rounds: int | None, starts: int | None,
           workers: int | None) -> Result | None:
    """The multi-start (``mdmp_drake.starts``) or the closed loop (``mdmp_drake.rounds``)
    around single solves with the settings ``once``; None when neither runs."""
    n_starts = scene.planner.starts if starts is None else int(starts)
    if n_starts < 1:
        raise ValueError(f"starts must be 1 or more, got {starts}")
    if n_starts > 1:
        return multi_start(scene, functools.partial(_solve_route, rounds=rounds, **once),
                           n_starts, workers=workers)
    n_rounds = scene.planner.rounds if rounds is None else int(rounds)
    if n_rounds > 1:
        return closed_loop(scene, lambda s: solve(s, progress=progress, rounds=1, starts=1,
                                                  **once), n_rounds)
    return None


def _new_run(scene: Scene, seed: int, options: PlanningOptions, objective: str | None,
             joint_starts: int | None = None, global_starts: int | None = None) -> _Run:
    """A solve's state with its Result's scene, seed, version and solver records."""
    run = _Run(scene, Result(scene={"name": scene.name, "hash": scene.content_hash()},
                             seed=seed, version=package_version()),
               objective=_objective(scene, objective),
               joint_starts=jstarts.starts_asked(scene, joint_starts),
               global_starts=global_joint.starts_asked(scene, global_starts))
    run.result.solver = SolverRecord(planning=options.solver or scene.planner.solver,
                                     major_iterations=options.major_iterations,
                                     optimality_tolerance=options.optimality_tolerance)
    return run


def _solve_route(scene: Scene, route: int, *, planning_options: PlanningOptions | None,
                 **kwargs) -> Result:
    """One start of the multi-start: the whole solve with the goal pull on guide route
    ``route`` (module-level, so that it travels to worker processes)."""
    options = dc.replace(planning_options or PlanningOptions(), route=route)
    return solve(scene, planning_options=options, starts=1, **kwargs)


def _refine_and_polish(run: _Run, p: PlanningResult, seed: int, polish_on: bool
                       ) -> tuple[Plan, dict[str, np.ndarray], bool]:
    """Sample-Displacement, then the polish (and its other starts); when the sampling stops at
    its cap, the polishes from the sampling's last state and the other starts may still clear
    the plan (``rescue``). Returns the plan, the sampling's displacements and whether the
    refinement (or its rescue) left no collision."""
    run.phase("refinement")
    refinement, sampled = refine(run, p, seed)
    current = Plan(p.trajectory, p.controls, sampled)
    refined = run.result.refinement.success
    if polish_on and sampled:
        run.phase("polish")
    if polish_on and sampled and not refined:
        current, refined = rescue(run, refinement, p, current, seed)
    elif polish_on and sampled and refined:
        current = polish_displacements(run, refinement, current)
        current = polish_more(run, refinement, p, current, seed)
    run.result.sum_d_polish = weighted_sum(run.scene, current.displacements)
    return current, sampled, refined


def rescue(run: _Run, program: RefinementProgram, p: PlanningResult, current: Plan,
           seed: int) -> tuple[Plan, bool]:
    """The polish from the stopped sampling's state and from the other starts
    (``mdmp_drake.multistart``), every obstacle the sampling touched free: Sample-Displacement
    only grows a displacement by Delta per increment, so its cap bounds a rotation to
    max_increments * Delta beyond the first-order one, where a continuous polish is not
    bounded. Returns the best verified plan and True, or the plan given and False."""
    t = time.perf_counter()

    check = _checker(run, current.trajectory)
    free = set(current.displacements)
    found = [multistart.polished(program, "sampling's last state", current.displacements,
                                 free, check)]
    found += multistart.other_starts(program, p.overlaps, free, check, seed=seed, seeds=0)
    verified = [c for c in found if c.verified]
    chosen = min(verified, key=lambda c: multistart.rank(run.objective, c), default=None)
    run.result.timings.polish_s += time.perf_counter() - t
    run.result.refinement.starts = _records(found, chosen)
    if chosen is None:
        stuck = multistart.no_rotation_clears(program, sorted(free))
        run.messages.append("no polish from other starts cleared it" + (
            f"; no rotation of {', '.join(stuck)} clears the path, fixed geometry and walls "
            f"(every {math.degrees(multistart.ROTATION_STEP):g} degrees)" if stuck else ""))
        return current, False
    run.messages.append(f"polish from {chosen.label} cleared it: sum d {chosen.sum_d:.4f}, "
                        f"{chosen.moved} moved")
    return dc.replace(current, displacements=chosen.displacements), True


def _checker(run: _Run, trajectory: np.ndarray) -> multistart.Check:
    """The independent verifier's verdict on displacements along ``trajectory`` (its time is
    counted in the step that asks)."""
    return lambda displacements: run.verify(trajectory, _as_lists(displacements)).feasible


def _records(found: list, chosen) -> list[PolishRecord]:
    """One PolishRecord per candidate of ``mdmp_drake.multistart``."""
    return [PolishRecord(c.verified, f"{c.label}: {c.moved} moved"
                         + (f"; {c.message}" if c.message else ""),
                         kept=c is chosen, sum_d=c.sum_d if c.verified else None) for c in found]


def _objective(scene: Scene, objective: str | None) -> str:
    """The objective asked for, else the scene's; ValueError for an unknown one."""
    chosen = scene.refinement.objective if objective is None else objective
    if chosen not in multistart.OBJECTIVES:
        raise ValueError(f"objective must be one of {', '.join(multistart.OBJECTIVES)}, "
                         f"got {chosen!r}")
    return chosen


def more_joint_starts(run: _Run, current: Plan) -> Plan:
    """The joint polish from other seeds (``mdmp_drake.joint_starts``) and from the best
    results of the holonomic NLP (``mdmp_drake.global_joint``), when the run asks for more
    than one joint start or for global starts; the best verified plan replaces the current
    one when it beats it."""
    n, g = run.joint_starts, run.global_starts
    if n <= 1 and g == 0:
        return current
    run.phase("joint starts")
    t = time.perf_counter()
    system = run.robot()
    # The holonomic NLP's worker processes read the scene's text as a scene file: its M_u
    # fitted to the scene's model (the NLP has no control cost) for a program's own robot.
    extra = global_joint.global_seeds(_as_model_inputs(run.scene), system, current.trajectory,
                                      g, seed=run.result.seed,
                                      displacements=current.displacements) if g else None
    found = jstarts.joint_starts(
        run.scene, system, current.trajectory, current.controls,
        current.displacements, max(n, 1), seed=run.result.seed, objective=run.objective,
        check=lambda X, d: run.verify(X, _as_lists(d)).feasible,
        extra=extra.seeds if extra else (), terms=run.terms, polish_paths=run.polish)
    run.result.timings.joint_s += time.perf_counter() - t
    run.result.refinement.joint_starts = found.records
    if extra is not None:
        run.messages.append(extra.summary())
    run.messages.append(found.message)
    kept = found.kept
    return current if kept is None else Plan(kept.trajectory, kept.controls, kept.displacements)


def _flag(value: bool | None, default: bool) -> bool:
    return default if value is None else bool(value)


def refine(run: _Run, p: PlanningResult, seed: int
           ) -> tuple[RefinementProgram, dict[str, np.ndarray]]:
    """Sample-Displacement on the planned path; returns its program and displacements."""
    scene, result = run.scene, run.result
    t1 = time.perf_counter()
    program = RefinementProgram(scene, p.trajectory)
    r = sample_displacement(program, p.overlaps, delta=scene.refinement.delta,
                            samples=scene.refinement.samples,
                            max_increments=scene.refinement.max_increments, seed=seed)
    result.timings.refinement_s = time.perf_counter() - t1
    result.refinement = RefinementRecord(
        success=r.success, message=r.message, increments=r.increments, chained=r.chained,
        ghosts=len(program.ghost_poses), ghost_margin=program.ghost_margin, samples=r.samples)
    result.sum_d_sampling = weighted_sum(scene, r.displacements)
    run.messages.append(f"refinement: {r.message}")
    return program, r.displacements


def polish_displacements(run: _Run, program: RefinementProgram, current: Plan) -> Plan:
    """The displacement polish on the fixed path; kept when verified and better."""
    plan, record, run.result.timings.polish_s = _polish_fixed_path(
        run, program, current, run.result.sum_d_sampling, label="polish",
        refused="polish kept the sampling result", check_terms=False)
    run.result.refinement.polish = record
    return plan


def _polish_fixed_path(run: _Run, program: RefinementProgram, current: Plan, incumbent: float,
                       *, label: str, refused: str, check_terms: bool = True
                       ) -> tuple[Plan, PolishRecord, float]:
    """``polish`` from the current displacements on ``program``'s path, adopted by ``_adopt``
    against ``incumbent`` (``check_terms``: see ``_better``); the plan, the polish's record and
    the polish's own time (s)."""
    t = time.perf_counter()
    pr = polish(program, current.displacements)
    elapsed = time.perf_counter() - t
    record = PolishRecord(pr.success, pr.message, pr.solver_status)
    if not pr.success:
        run.messages.append(f"{label}: {pr.message}")
        return current, record, elapsed
    candidate = dc.replace(current, displacements=pr.nonzero())
    return (_adopt(run, record, current, candidate, incumbent, label=label, refused=refused,
                   check_terms=check_terms), record, elapsed)


def polish_more(run: _Run, program: RefinementProgram, p: PlanningResult, current: Plan,
                seed: int) -> Plan:
    """The polish from other starts when the polished plan overshoots its overlap, and the
    reweighted rounds of the fewest-moved objective (``mdmp_drake.multistart``); the best
    verified candidate by the objective replaces the plan."""
    scene, result = run.scene, run.result
    overshoot = multistart.overshoots(weighted_sum(scene, current.displacements), result.sum_y)
    if not (overshoot or run.objective == "moved"):
        return current
    t = time.perf_counter()

    check = _checker(run, current.trajectory)
    incumbent = multistart.candidate(program, "incumbent", current.displacements, lambda d: True)
    found = multistart.other_starts(program, p.overlaps, set(current.displacements)
                                    | set(result.refinement.chained), check, seed=seed)
    chosen = multistart.best(run.objective, incumbent, found)
    if run.objective == "moved":
        rounds = multistart.reweighted_rounds(program, chosen, check)
        found += rounds
        chosen = multistart.best(run.objective, chosen, rounds)
    result.timings.polish_s += time.perf_counter() - t
    result.refinement.starts = _records(found, chosen)
    if chosen is incumbent:
        return current
    run.messages.append(f"polish from {chosen.label}: sum d {incumbent.sum_d:.4f} -> "
                        f"{chosen.sum_d:.4f}, {incumbent.moved} -> {chosen.moved} moved")
    return dc.replace(current, displacements=chosen.displacements)


def on_joint_path(run: _Run, current: Plan) -> Plan:
    """After a kept joint polish, the displacements again on its path: the fewest-moved rounds
    under the objective moved, else the displacement polish (``path_polish``)."""
    joint = run.result.refinement.joint
    if not (joint and joint.kept):
        return current
    moved = run.objective == "moved"
    if run.polish:
        run.phase("polish on the joint path")
        current = fewest_on_path(run, current) if moved else polish_on_path(run, current)
    return current if moved else joint_again(run, current)


def joint_again(run: _Run, current: Plan) -> Plan:
    """One more joint polish, then the polish on its path, from the plan the first round left,
    when the first round's result reached its trust region's bound at some step. For a robot
    that is not one centred disc the joint program bounds each step's motion near the seed's
    (``mdmp_drake.swept_clearance``), so one solve moves the path only so far; the second is
    bounded around the first round's path (ias_lshape_short on bounding discs, bound at 1 step:
    sum d 4.158 -> 2.967; ias_lshape_short, 9 steps: 2.220 -> 2.161). A result bound nowhere
    is not solved again (ias_lshape_heavy: a second round would cost 30 s for 1.991 -> 1.942).
    Kept when verified and lower; its time goes to the joint and polish timings."""
    if not run.joint_bound:
        return current
    scene, result = run.scene, run.result
    t = time.perf_counter()
    jr = joint_polish(scene, run.robot(), current.trajectory, current.controls,
                      current.displacements, terms=run.terms)
    result.timings.joint_s += time.perf_counter() - t
    if not jr.success:
        run.messages.append(f"second joint polish: {jr.message}")
        return current
    incumbent = weighted_sum(scene, current.displacements)
    candidate = Plan(jr.trajectory, jr.controls, jr.displacements)
    if run.polish:
        t = time.perf_counter()
        pr = polish(RefinementProgram(scene, candidate.trajectory), candidate.displacements)
        result.timings.polish_s += time.perf_counter() - t
        if pr.success:
            candidate = dc.replace(candidate, displacements=pr.nonzero())
    kept, total, why = _better(run, candidate, incumbent)
    if not kept:
        run.messages.append(f"second joint polish not kept ({why})")
        return current
    run.messages.append(f"second joint polish{' and the polish on its path' * run.polish}: "
                        f"sum d {incumbent:.4f} -> {total:.4f}")
    return candidate


def polish_on_path(run: _Run, current: Plan, *, fallback: Plan | None = None,
                   refused: str = "polish on the joint path not kept") -> Plan:
    """The displacement polish on the joint polish's path, from its displacements. The joint
    program stops at its iteration limit with the path nearly settled; on that fixed path the
    displacement polish converges, and it is kept when verified and lower than ``fallback``
    (default ``current``), which is returned otherwise."""
    kept = current if fallback is None else fallback
    plan, record, elapsed = _polish_fixed_path(
        run, RefinementProgram(run.scene, current.trajectory), current,
        weighted_sum(run.scene, kept.displacements), label="polish on the joint path",
        refused=refused)
    run.result.refinement.path_polish = record
    run.result.timings.polish_s += elapsed
    return plan if record.kept else kept


def fewest_on_path(run: _Run, current: Plan) -> Plan:
    """The fewest-moved rounds again on the joint polish's path (a refinement program built on
    it), under the objective moved when that polish moved the path."""
    t = time.perf_counter()
    program = RefinementProgram(run.scene, current.trajectory)

    check = _checker(run, current.trajectory)
    incumbent = multistart.candidate(program, "joint polish", current.displacements,
                                     lambda d: True)
    rounds = multistart.reweighted_rounds(program, incumbent, check)
    chosen = multistart.best("moved", incumbent, rounds)
    run.result.timings.polish_s += time.perf_counter() - t
    run.result.refinement.starts += _records(rounds, chosen)
    if chosen is incumbent:
        return current
    run.messages.append(f"fewest moved on the joint polish's path ({chosen.label}): sum d "
                        f"{incumbent.sum_d:.4f} -> {chosen.sum_d:.4f}, {incumbent.moved} -> "
                        f"{chosen.moved} moved")
    return dc.replace(current, displacements=chosen.displacements)


def polish_jointly(run: _Run, current: Plan) -> Plan:
    """The joint polish of path and displacements; kept when verified and better."""
    scene, result = run.scene, run.result
    t4 = time.perf_counter()
    jr = joint_polish(scene, run.robot(), current.trajectory, current.controls,
                      current.displacements, terms=run.terms)
    result.timings.joint_s = time.perf_counter() - t4
    record = PolishRecord(jr.success, jr.message, jr.solver_status)
    result.refinement.joint = record
    run.joint_bound = jr.bound_steps
    if not jr.success:
        run.messages.append(f"joint polish: {jr.message}")
        return current
    candidate = Plan(jr.trajectory, jr.controls, jr.displacements)
    kept = _adopt(run, record, current, candidate, result.sum_d_polish, label="joint polish",
                  refused="joint polish not kept")
    if (run.polish and run.objective == "displacement" and not record.kept
            and record.sum_d < result.sum_d_polish):
        # Rejected by the verifier although lower (its samples per step miss a corner, or it
        # stopped a little infeasible): the polish on its path, whose clearances hold on the
        # continuous path, may repair it.
        return polish_on_path(run, candidate, fallback=kept,
                              refused="polish on the rejected joint path not kept")
    return kept


def snap(run: _Run, current: Plan) -> Plan:
    """The polishes' smooth |d| leaves sub-millimetre displacements on obstacles that need
    none: drop them when the verifier agrees."""
    tol = snap_tolerance(run.scene)
    tiny = [n for n, d in current.displacements.items() if 0 < magnitude(d) < tol]
    if not tiny:
        return current
    snapped = dc.replace(current, displacements={n: d for n, d in current.displacements.items()
                                                 if n not in tiny})
    t5 = time.perf_counter()
    ok = run.verify(snapped.trajectory, _as_lists(snapped.displacements)).feasible
    run.result.timings.verify_s += time.perf_counter() - t5
    if not ok:
        return current
    run.messages.append(f"{counted(len(tiny), 'displacement')} under {tol * 1e3:g} mm "
                        "dropped")
    return snapped


def _adopt(run: _Run, record: PolishRecord, current: Plan, candidate: Plan, incumbent: float,
           *, label: str, refused: str, check_terms: bool = True) -> Plan:
    """The candidate when ``_better`` keeps it, else the current plan; notes which in the
    record and the messages."""
    record.kept, record.sum_d, why = _better(run, candidate, incumbent, check_terms=check_terms)
    if (record.kept and run.objective == "moved"
            and _moved(run.scene, candidate) > _moved(run.scene, current)):
        record.kept, why = False, "moves more obstacles"
    if not record.kept:
        run.messages.append(f"{refused} ({why})")
        return current
    run.messages.append(f"{label}: sum d {incumbent:.4f} -> {record.sum_d:.4f}")
    return candidate


def _moved(scene: Scene, plan: Plan) -> int:
    """Obstacles moved by at least the snap tolerance (smaller ones the snap drops)."""
    by_name = {o.name: o for o in scene.obstacles}
    tol = snap_tolerance(scene)
    return sum(1 for n, d in plan.displacements.items()
               if displacement_size(by_name[n], d) >= tol)


def _better(run: _Run, candidate: Plan, incumbent: float, *, check_terms: bool = True
            ) -> tuple[bool, float, str]:
    """Whether a polished candidate replaces the incumbent: the independent verifier accepts it,
    it keeps the program's added constraints (unless ``check_terms`` is False: a candidate on
    the incumbent's own path and controls, whose breaks of them are the incumbent's, left to
    the final check) and its sum d is lower. Returns (kept, its sum d, why not)."""
    total = weighted_sum(run.scene, candidate.displacements)
    t = time.perf_counter()
    check = run.verify(candidate.trajectory, _as_lists(candidate.displacements))
    run.result.timings.verify_s += time.perf_counter() - t
    if not check.feasible:
        return False, total, "verifier rejected it"
    if check_terms and run.terms and not (
            kept := program_check.check(run.terms, candidate.trajectory, candidate.controls)).ok:
        return False, total, kept.message
    if not total < incumbent:
        return False, total, "no decrease"
    return True, total, ""


def _check_program(run: _Run, final: Plan) -> None:
    """The constraints the user added to the program, on the final plan's states and controls
    (``mdmp_drake.program_check``): one that does not hold makes the result infeasible, its
    message naming it. Nothing to do (and no time spent) when nothing was added."""
    if not run.terms:
        return
    t = time.perf_counter()
    kept = program_check.check(run.terms, final.trajectory, final.controls)
    run.result.timings.verify_s += time.perf_counter() - t
    if not kept.ok:
        run.result.feasible, run.result.status = False, INFEASIBLE
        run.result.message = f"{kept.message}; {run.result.message}"


def _fill_planning(result: Result, scene: Scene, p: PlanningResult) -> None:
    result.times = p.times.tolist()
    result.reached_goal = p.reached_goal
    result.sum_y = p.sum_y
    result.touched = p.touched
    st = p.step_times_ms()
    result.timings.planning_s = p.wall_s
    result.timings.steps = len(p.steps)
    result.timings.step_median_ms = float(np.median(st)) if len(st) else 0.0
    result.timings.step_max_ms = float(np.max(st)) if len(st) else 0.0
    result.steps = list(p.steps)
    result.obstacles = []
    for ob in scene.obstacles:
        ov = p.overlaps.get(ob.name)
        result.obstacles.append(ObstacleResult(
            name=ob.name, mode=ob.mode, y=ov.y if ov else 0.0,
            direction=list(ov.direction) if ov else [],
            profile=[[s, md] for s, md in ov.profile] if ov else [],
            pose=list(map(float, ob.pose)), displacement=zero_displacement(ob.mode)))


def _finish(run: _Run, final: Plan, sampled: dict[str, np.ndarray], t0: float, *,
            verify_now: bool, refined: bool = False) -> Result:
    """The final plan into the Result, and the independent verifier's verdict on it."""
    scene, result = run.scene, run.result
    result.trajectory = np.asarray(final.trajectory).tolist()
    if len(result.trajectory) != len(result.times):  # a joint start's path has its own steps
        result.times = (np.arange(len(result.trajectory)) * scene.robot.time_step).tolist()
    result.controls = np.asarray(final.controls).tolist()
    for ob, ob_res in zip(scene.obstacles, result.obstacles, strict=True):
        if ob.mode == "fixed":
            continue
        d = np.asarray(final.displacements.get(ob.name, zero_displacement(ob.mode)), float)
        ob_res.displacement = [float(v) for v in d]
        ob_res.d = displacement_size(ob, d)
        ob_res.d_sampling = (displacement_size(ob, sampled[ob.name]) if ob.name in sampled
                             else 0.0)
        ob_res.pose = [float(v) for v in displaced_pose(ob, d)]
    result.sum_d = weighted_sum(scene, final.displacements)
    result.moved = sum(1 for o in result.obstacles if o.d > 0)
    result.feasible = False
    if verify_now:
        run.phase("verify")
        check = record_verdict(result, run.verify)
        if not check.feasible:
            what = "refinement failed" if not refined else "the verifier rejected the plan"
            result.message = (f"{what}: {counted(len(check.violations), 'violation')}; "
                              + result.message)
        _check_program(run, final)
    result.timings.total_s = time.perf_counter() - t0
    return result
