"""One solve end to end: planning phase, refinement, polishes, verification, Result."""

import dataclasses as dc
import time
from collections.abc import Callable
from importlib.metadata import PackageNotFoundError, version

import numpy as np

from mdmp_drake.joint import joint_polish
from mdmp_drake.planning import (
    PlanningOptions,
    PlanningResult,
    RecedingHorizonProgram,
    plan,
    robot_system,
)
from mdmp_drake.refinement import RefinementProgram, magnitude, polish, sample_displacement
from mdmp_drake.result import FAILED, FEASIBLE, INFEASIBLE, ObstacleResult, Result
from mdmp_drake.scene import Scene
from mdmp_drake.verify import verify
from mdmp_drake.world import displaced_pose

#: Displacements below this (m or rad) left by the polishes are dropped when the plan stays
#: verified without them.
SNAP_TOL = 1e-3


def package_version() -> str:
    try:
        return version("mdmp_drake")
    except PackageNotFoundError:
        return "0+unknown"


def _by_name(scene: Scene, displacements: dict[int, np.ndarray]) -> dict[str, list[float]]:
    return {scene.obstacles[i].name: [float(v) for v in d] for i, d in displacements.items()}


def _weighted_sum(scene: Scene, displacements: dict[int, np.ndarray]) -> float:
    return float(sum(scene.obstacles[i].weight * magnitude(d) for i, d in displacements.items()))


def solve(scene: Scene, *, seed: int | None = None, solver: str | None = None,
          polish_result: bool | None = None, planning_options: PlanningOptions | None = None,
          progress: Callable[[int, np.ndarray], None] | None = None,
          program: RecedingHorizonProgram | None = None, joint: bool | None = None) -> Result:
    """Solve a minimum displacement motion planning problem.

    Args:
        scene: a validated scene.
        seed: refinement sampling seed (default: the scene's refinement.seed).
        solver: "snopt", "ipopt" or "rti" for the planning phase (default: the scene's).
        polish_result: run the optimisation polish (default: the scene's refinement.polish).
        planning_options: solver settings of the planning phase.
        progress: called after every planning step with (k, x_k).
        joint: run the joint polish of path and displacements (default: the scene's
            refinement.joint); kept only when the verifier passes and sum d drops.
        program: a prebuilt (possibly customised) receding-horizon program, for example one
            built with your own robot system: ``RecedingHorizonProgram(scene, system=...)``.

    Returns:
        a Result; ``status`` is "feasible" only when the independent verifier accepts the path
        and displacements, "infeasible" when the planner finished but no verified plan came out,
        "failed" when the planning phase did not reach the goal.
    """
    t0 = time.perf_counter()
    seed = scene.refinement.seed if seed is None else int(seed)
    do_polish = scene.refinement.polish if polish_result is None else bool(polish_result)
    do_joint = scene.refinement.joint if joint is None else bool(joint)
    options = dc.replace(planning_options or PlanningOptions(),
                         **({"solver": solver} if solver else {}))
    result = Result(scene={"name": scene.name, "hash": scene.content_hash()}, seed=seed,
                    version=package_version())
    result.solver = {"planning": options.solver or scene.planner.solver,
                     "major_iterations": options.major_iterations,
                     "optimality_tolerance": options.optimality_tolerance}

    p: PlanningResult = plan(scene, options=options, progress=progress, program=program)
    _fill_planning(result, scene, p)
    if not p.reached_goal:
        result.status = FAILED
        result.message = f"planning phase: {p.status}: {p.message}"
        return _finish(result, scene, {}, {}, t0, verify_now=False)

    t1 = time.perf_counter()
    program = RefinementProgram(scene, p.trajectory)
    r = sample_displacement(program, p.overlaps, delta=scene.refinement.delta,
                            samples=scene.refinement.samples,
                            max_increments=scene.refinement.max_increments, seed=seed)
    result.timings.refinement_s = time.perf_counter() - t1
    result.refinement = {
        "success": r.success, "message": r.message, "increments": r.increments,
        "chained": [scene.obstacles[i].name for i in r.chained],
        "ghosts": len(program.ghost_poses), "ghost_margin": program.ghost_margin,
        "samples": {scene.obstacles[i].name: rows for i, rows in r.samples.items()},
    }
    sampled = r.displacements
    final = sampled
    result.sum_d_sampling = _weighted_sum(scene, sampled)
    messages = [f"refinement: {r.message}"]
    if r.success and do_polish and sampled:
        t2 = time.perf_counter()
        pr = polish(program, sampled)
        result.timings.polish_s = time.perf_counter() - t2
        result.refinement["polish"] = {"success": pr.success, "message": pr.message,
                                       "solver_status": pr.solver_status}
        if pr.success:
            candidate = {i: d for i, d in pr.displacements.items() if magnitude(d) > 1e-9}
            kept, total, why = _better(scene, result, p.trajectory, candidate,
                                       result.sum_d_sampling)
            result.refinement["polish"].update(kept=kept, sum_d=total)
            if kept:
                final = candidate
                messages.append(f"polish: sum d {result.sum_d_sampling:.4f} -> {total:.4f}")
            else:
                messages.append(f"polish kept the sampling result ({why})")
        else:
            messages.append(f"polish: {pr.message}")
    result.sum_d_polish = _weighted_sum(scene, final)
    if r.success and do_joint and final:
        t4 = time.perf_counter()
        jr = joint_polish(scene, robot_system(scene), p.trajectory, p.controls, final)
        result.timings.joint_s = time.perf_counter() - t4
        result.refinement["joint"] = {"success": jr.success, "message": jr.message,
                                      "solver_status": jr.solver_status}
        if jr.success:
            kept, total, why = _better(scene, result, jr.trajectory, jr.displacements,
                                       result.sum_d_polish)
            result.refinement["joint"].update(kept=kept, sum_d=total)
            if kept:
                final = jr.displacements
                result.trajectory = jr.trajectory.tolist()
                result.controls = jr.controls.tolist()
                messages.append(f"joint polish: sum d {result.sum_d_polish:.4f} -> {total:.4f}")
            else:
                messages.append(f"joint polish not kept ({why})")
        else:
            messages.append(f"joint polish: {jr.message}")
    # The polishes' smooth |d| leaves sub-millimetre displacements on obstacles that need none:
    # drop them when the verifier agrees.
    tiny = [i for i, d in final.items() if 0 < magnitude(d) < SNAP_TOL]
    if tiny and r.success:
        snapped = {i: d for i, d in final.items() if i not in tiny}
        t5 = time.perf_counter()
        if verify(scene, np.asarray(result.trajectory), _by_name(scene, snapped)).feasible:
            final = snapped
            messages.append(f"{len(tiny)} displacement(s) under {SNAP_TOL * 1e3:g} mm dropped")
        result.timings.verify_s += time.perf_counter() - t5
    result.message = "; ".join(messages)
    return _finish(result, scene, final, sampled, t0, verify_now=True, refined=r.success)


def _better(scene: Scene, result: Result, trajectory, candidate: dict, incumbent: float
            ) -> tuple[bool, float, str]:
    """Whether a polished candidate replaces the incumbent: the independent verifier accepts it
    on ``trajectory`` and its sum d is lower. Returns (kept, its sum d, why not)."""
    total = _weighted_sum(scene, candidate)
    t = time.perf_counter()
    check = verify(scene, trajectory, _by_name(scene, candidate))
    result.timings.verify_s += time.perf_counter() - t
    if not check.feasible:
        return False, total, "verifier rejected it"
    if not total < incumbent:
        return False, total, "no decrease"
    return True, total, ""


def _fill_planning(result: Result, scene: Scene, p: PlanningResult) -> None:
    result.trajectory = p.trajectory.tolist()
    result.times = p.times.tolist()
    result.controls = p.controls.tolist()
    result.reached_goal = p.reached_goal
    result.sum_y = p.sum_y
    result.touched = p.touched
    st = p.step_times_ms()
    result.timings.planning_s = p.wall_s
    result.timings.steps = len(p.steps)
    result.timings.step_median_ms = float(np.median(st)) if len(st) else 0.0
    result.timings.step_max_ms = float(np.max(st)) if len(st) else 0.0
    result.steps = [dc.asdict(s) for s in p.steps]
    result.obstacles = []
    for i, ob in enumerate(scene.obstacles):
        ov = p.overlaps.get(i)
        result.obstacles.append(ObstacleResult(
            name=ob.name, mode=ob.mode, y=ov.y if ov else 0.0,
            direction=list(ov.direction) if ov else [],
            profile=[[s, md] for s, md in ov.profile] if ov else [],
            pose=list(map(float, ob.pose)),
            displacement=[] if ob.mode == "fixed" else
            ([0.0, 0.0] if ob.mode == "translate" else [0.0])))


def _finish(result: Result, scene: Scene, final: dict, sampled: dict, t0: float, *,
            verify_now: bool, refined: bool = False) -> Result:
    for i, ob_res in enumerate(result.obstacles):
        ob = scene.obstacles[i]
        if ob.mode == "fixed":
            continue
        d = np.asarray(final.get(i, np.zeros(2 if ob.mode == "translate" else 1)), float)
        ob_res.displacement = [float(v) for v in d]
        ob_res.d = magnitude(d)
        ob_res.d_sampling = magnitude(sampled[i]) if i in sampled else 0.0
        ob_res.pose = [float(v) for v in displaced_pose(ob, d)]
    result.sum_d = _weighted_sum(scene, final)
    result.moved = sum(1 for o in result.obstacles if o.d > 0)
    if verify_now:
        t = time.perf_counter()
        check = verify(scene, np.asarray(result.trajectory), result.displacements())
        result.timings.verify_s += time.perf_counter() - t
        result.violations = [v.to_dict() for v in check.violations]
        result.feasible = bool(check.feasible)
        if check.feasible:
            result.status = FEASIBLE
        else:
            result.status = INFEASIBLE
            what = "refinement failed" if not refined else "the verifier rejected the plan"
            result.message = (f"{what}: {len(check.violations)} violation(s); "
                              + result.message)
    else:
        result.feasible = False
    result.timings.total_s = time.perf_counter() - t0
    return result
