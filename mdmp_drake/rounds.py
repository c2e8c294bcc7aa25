"""The closed loop between the phases: re-plan around the obstacles the refinement could not clear.

The paper's two phases run once: when the planning phase commits to a path that no displacement
clears (a rotate-only obstacle whose pivot the path straddles, an obstacle pinned by others), the
refinement ends at ``refinement.max_increments`` and the solve is infeasible. Here, when a round's
plan is not verified, the movable obstacles the verifier names in conflict are escalated: first
their overlap weight M_i is raised (``RAISE`` times), so the planning phase prefers to pass them
by; an obstacle in conflict again is then treated as fixed, so the planning phase must go around
it. The escalated scene is planned and refined again, for at most ``planner.rounds`` rounds,
stopping at the first verified plan. The plan kept is the verified one with the lowest sum d
(else round 1's, the scene as given); every round is recorded in ``Result.rounds``.

The escalated scene is a planning device only: each round's plan is re-expressed in the scene as
given (an obstacle treated as fixed has a zero displacement) and, when that changes a mode,
re-checked by the independent verifier on that scene (a round that only raised weights keeps
its own verdict, which is the same: the verifier does not read M_i).
"""

import dataclasses as dc
import time
from collections.abc import Callable

from mdmp_drake.geometry import zero_displacement
from mdmp_drake.guide import obstacle_geometry, robot_footprint
from mdmp_drake.result import FAILED, FEASIBLE, INFEASIBLE, Result, RoundRecord
from mdmp_drake.scene import MAX_WEIGHT, Obstacle, Scene
from mdmp_drake.verdict import record_verdict
from mdmp_drake.verify import Verifier

#: Factor on an obstacle's overlap weight M_i when it is first found in conflict.
RAISE = 10.0


@dc.dataclass
class Escalation:
    """What the rounds so far changed: obstacle name -> raised M_i, and the names made fixed."""

    raised: dict[str, float] = dc.field(default_factory=dict)
    fixed: set[str] = dc.field(default_factory=set)

    def escalate(self, scene: Scene, conflicts: list[str]) -> None:
        """One step up for each obstacle in conflict: raise its M_i, or, when raised already,
        treat it as fixed."""
        by_name = {o.name: o for o in scene.obstacles}
        for name in conflicts:
            if name not in self.raised:
                self.raised[name] = RAISE * _overlap_weight(scene, by_name[name])
            elif not at_endpoints(scene, by_name[name]):
                self.fixed.add(name)
            else:  # fixed, it would wall in the start or the goal: raise the weight again
                self.raised[name] *= RAISE

    def changes(self, scene: Scene) -> list[str]:
        by_name = {o.name: o for o in scene.obstacles}
        lines = []
        for name, m in self.raised.items():
            if name in self.fixed:
                lines.append(f"{name} treated as fixed")
            else:
                was = _overlap_weight(scene, by_name[name])
                lines.append(f"{name}: overlap weight M_i {was:g} -> {m:g}")
        return lines

    def apply(self, scene: Scene) -> Scene:
        """The scene with the escalations applied (for planning only)."""
        def change(o: Obstacle) -> Obstacle:
            if o.name in self.fixed:  # a valid scene: rho belongs to planar obstacles only
                return dc.replace(o, mode="fixed", rho=None)
            if o.name in self.raised:
                return dc.replace(o, M=min(self.raised[o.name], MAX_WEIGHT))
            return o
        return dc.replace(scene, obstacles=[change(o) for o in scene.obstacles])


def at_endpoints(scene: Scene, ob: Obstacle) -> bool:
    """Whether the obstacle overlaps the robot at the start or at the goal."""
    body = obstacle_geometry(ob)
    return any(body.intersects(robot_footprint(scene, pose)) for pose in (scene.start, scene.goal))


def _overlap_weight(scene: Scene, ob: Obstacle) -> float:
    return scene.weights.M_i if ob.M is None else float(ob.M)


def conflicts(scene: Scene, result: Result) -> list[str]:
    """Movable obstacles that the verifier names in a violation of the result, in scene order."""
    named = {n for v in result.violations for n in v.get("obstacles", [])}
    return [o.name for o in scene.movable() if o.name in named]


def in_scene(scene: Scene, result: Result, verifier: Verifier | None = None) -> Result:
    """A round's result re-expressed in the scene as given (obstacles planned as fixed keep
    their original mode with a zero displacement) and, when that changed a mode, re-checked by
    the verifier on it (``verifier``, one of ``scene``, or a new one). A round that changed no
    mode keeps its own verdict: its scene differs from the scene as given only in overlap
    weights M_i, which the verifier does not read."""
    result.scene = {"name": scene.name, "hash": scene.content_hash()}
    changed = False
    for ob, ob_res in zip(scene.obstacles, result.obstacles, strict=True):
        if ob_res.mode != ob.mode:
            changed = True
            ob_res.mode = ob.mode
            ob_res.displacement = zero_displacement(ob.mode)
            ob_res.d = ob_res.d_sampling = 0.0
            ob_res.pose = [float(v) for v in ob.pose]
    if result.status == FAILED or not changed:
        return result
    record_verdict(result, (verifier or Verifier(scene)).verify)
    return result


def closed_loop(scene: Scene, solve_once: Callable[[Scene], Result], rounds: int) -> Result:
    """Solve ``scene`` with ``solve_once`` for up to ``rounds`` rounds (see the module
    docstring); returns the kept round's Result with every round in ``Result.rounds``."""
    t0 = time.perf_counter()
    results: list[Result] = []
    records: list[RoundRecord] = []
    esc = Escalation()
    verifier = Verifier(scene)
    for k in range(1, rounds + 1):
        if k > 1:
            found = conflicts(scene, results[-1])
            if results[-1].status != INFEASIBLE or not found:
                break
            esc.escalate(scene, found)
        t = time.perf_counter()
        r = in_scene(scene, solve_once(esc.apply(scene)), verifier)
        results.append(r)
        records.append(RoundRecord(k, esc.changes(scene), conflicts(scene, r), r.sum_y, r.sum_d,
                                   r.status, time.perf_counter() - t))
        if r.status == FEASIBLE:
            break
    return _keep(results, records, t0)


def _keep(results: list[Result], records: list[RoundRecord], t0: float) -> Result:
    """The verified round with the lowest sum d, else round 1; the message says why."""
    verified = [k for k, r in enumerate(results) if r.status == FEASIBLE]
    if verified:
        best = min(verified, key=lambda k: results[k].sum_d)
        why = ("the scene as given verified" if best == 0 else
               "the lowest verified sum d" if len(verified) > 1 else "the only verified plan")
    else:
        best = 0
        why = "no round gave a verified plan; the scene as given"
    kept = results[best]
    records[best].kept = True
    kept.rounds = records
    kept.timings.total_s = time.perf_counter() - t0
    if len(records) > 1:
        changed = "; ".join(records[best].changed)
        kept.message = (f"closed loop: round {best + 1} of {len(records)} kept ({why}"
                        f"{': ' + changed if changed else ''}); {kept.message}")
    return kept
