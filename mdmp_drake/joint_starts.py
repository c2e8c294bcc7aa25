"""Multi-start of the joint polish: other paths and displacement patterns, each polished jointly.

The planning phase, Sample-Displacement and the polishes commit to one displacement pattern:
which gaps the path takes, which obstacles move and to which side. The joint polish
(``mdmp_drake.joint.joint_polish``) is local and, seeded with that pattern, settles next to it
(on clutter35 every seed near the pipeline's plan, lateral shifts of 0.1-0.2 m or more
iterations included, ends at sum d 1.38-1.39). Here it runs again from seeds of other patterns:

* a seed path: the guide's first route, the pipeline's path, the guide's next routes
  (``Guide.routes``, routes that differ in the gaps they take; ``ROUTES`` in all), then those
  again in turn, shifted sideways by smooth random offsets (a sum of
  ``SHIFT_MODES`` sine modes vanishing at both ends, amplitudes N(0, ``SHIFT_SIGMA``) / mode,
  from ``numpy.random.default_rng(seed)``); smoothed, given ``RETIME`` times the pipeline's
  steps per metre (the pipeline's path runs at the speed limit, so a path that bends round other
  gaps needs more steps), the headings of the pipeline's path at the same fraction of the way,
  and controls that follow it through the robot's own step (``controls_for``);
* small displacements: every movable obstacle within ``FREE_REACH`` of the seed path free,
  ``TINY`` m off its pose away from the path, so that the joint program chooses the sides.

Each seed's joint polish (``MAJOR_ITERATIONS``; its start is far from feasible) is followed by
the displacement polish on its path (``mdmp_drake.refinement.polish``, which converges where the
joint program stops at its iteration limit), and the independent verifier (``check``) judges
both; a start's outcome is the better verified one. A seed with a ``plan`` (a holonomic
result of ``mdmp_drake.global_joint`` that the robot follows, ``follow``) is a plan itself:
that plan and the displacement polish on its path are judged too, so that it still gives a
verified plan where the joint polish fails on it. The caller keeps the best verified outcome
when it beats its plan. Start 1 is the caller's own plan: ``n`` starts run ``n - 1`` seeds. The
seeds depend only on the scene, the plan and ``seed``: the same seed gives the same result.
Measured (``BENCHMARKS.md``): the guide's first route wins on clutter35 (sum d 1.367 -> 1.197),
the pipeline's path with more steps and small displacements on ias (1.945 -> 1.873; 1.910 ->
1.899 since the polish holds pair clearances); no
shifted copy beat those, so four starts get the whole gain there.
"""

import dataclasses as dc
import math
import time
from collections.abc import Callable, Sequence

import numpy as np

from mdmp_drake.active import near_path
from mdmp_drake.geometry import displacement_cost, displacement_size
from mdmp_drake.guide import guide_for
from mdmp_drake.joint import joint_polish
from mdmp_drake.program_check import NO_TERMS, ProgramTerms
from mdmp_drake.program_check import check as check_terms
from mdmp_drake.refinement import RefinementProgram, polish
from mdmp_drake.result import PolishRecord
from mdmp_drake.scene import FIELD_RANGES, Refinement, Scene
from mdmp_drake.systems import step
from mdmp_drake.wording import how_many

#: Routes of the guide tried as seed paths (the first ones; the others are shifted copies).
ROUTES = 3
#: Standard deviation (m) of the first sine mode of a seed path's lateral offset.
SHIFT_SIGMA = 0.3
#: Sine modes of a lateral offset (mode j has amplitude N(0, SHIFT_SIGMA) / j).
SHIFT_MODES = 4
#: Steps per metre of a seed path, as a multiple of the pipeline path's.
RETIME = 1.25
#: Movable obstacles within this distance (m) of a seed path start free in its joint polish.
FREE_REACH = 0.2
#: Offset (m) of a free obstacle's seed displacement, away from the path (a zero displacement
#: would leave it welded in the joint program).
TINY = 1e-3
#: Major iterations of each start's joint polish (the pipeline's is 70, from a near-feasible
#: seed; these start with the path through the clutter).
MAJOR_ITERATIONS = 150
#: Points a seed polyline is resampled to before smoothing, and smoothing passes over them.
RESAMPLE = 200
SMOOTHING = 20
#: Gauss-Newton iterations per step of ``controls_for``.
NEWTON_ITERATIONS = 4
#: A followed path's steps, as a fraction of the robot's smallest planar control bound per step
#: (``follow``), and how far (m) its rollout may stray from the path.
FOLLOW_FRACTION = 0.95
FOLLOW_TOL = 1e-6
#: Largest value of ``refinement.joint_starts`` (its range in ``scene.FIELD_RANGES``).
MAX_STARTS = FIELD_RANGES[Refinement]["joint_starts"][1]

#: check(trajectory, displacements) -> whether the independent verifier accepts the plan.
Check = Callable[[np.ndarray, dict[str, np.ndarray]], bool]


@dc.dataclass
class Seed:
    """A seed of the joint polish: the path (N x 3), its controls and the displacements;
    ``plan``: displacements with which the path is a plan itself (a holonomic result the robot
    follows, ``follow``), or None."""

    label: str
    trajectory: np.ndarray
    controls: np.ndarray
    displacements: dict[str, np.ndarray]
    plan: dict[str, np.ndarray] | None = None


@dc.dataclass
class Outcome:
    """One start's best verified plan (or its joint polish's, unverified)."""

    label: str
    verified: bool
    sum_d: float
    moved: int
    trajectory: np.ndarray
    controls: np.ndarray
    displacements: dict[str, np.ndarray]
    message: str = ""
    wall_s: float = 0.0


def starts_asked(scene: Scene, joint_starts: int | None) -> int:
    """The starts asked for, else the scene's refinement.joint_starts; ValueError naming
    ``joint_starts`` outside [0, MAX_STARTS] or not an integer."""
    return count_asked("joint_starts", joint_starts, scene.refinement.joint_starts, MAX_STARTS)


def count_asked(name: str, asked, default: int, most: int) -> int:
    """``asked``, else ``default``; ValueError naming ``name`` when it is not an integer in
    [0, most]."""
    n = default if asked is None else asked
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or not 0 <= n <= most:
        raise ValueError(f"{name} must be an integer in [0, {most}], got {n!r}")
    return int(n)


def seed_paths(scene: Scene, trajectory: np.ndarray, count: int, seed: int
               ) -> list[tuple[str, np.ndarray]]:
    """``count`` labelled seed polylines (M x 2): the guide's first route, the pipeline's path,
    the guide's next routes (``ROUTES`` in all), then shifted copies of them in turn (see the
    module docstring)."""
    base = [(f"route {k + 1}", np.asarray(r.coords, float)) for k, r in
            enumerate(guide_routes(scene, ROUTES))]
    base.insert(min(1, len(base)), ("path", np.asarray(trajectory, float)[:, :2]))
    rng = np.random.default_rng(seed)
    out = base[:count]
    for k in range(count - len(out)):
        label, line = base[k % len(base)]
        out.append((f"{label} shifted {k // len(base) + 1}", _shifted(line, rng)))
    return out


def guide_routes(scene: Scene, k: int) -> list:
    guide = guide_for(scene)
    return guide.routes(scene.start, k) if guide.reachable(scene.start) else []


def resampled(line: np.ndarray, n: int) -> np.ndarray:
    """``n`` points evenly spaced along the polyline."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    q = np.linspace(0.0, s[-1], n)
    return np.column_stack([np.interp(q, s, line[:, 0]), np.interp(q, s, line[:, 1])])


def _smoothed(line: np.ndarray) -> np.ndarray:
    """The polyline resampled and smoothed (its ends kept): grid routes have corners."""
    p = resampled(line, RESAMPLE)
    for _ in range(SMOOTHING):
        p[1:-1] = 0.25 * p[:-2] + 0.5 * p[1:-1] + 0.25 * p[2:]
    return p


def _shifted(line: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The polyline moved sideways by a smooth random offset that vanishes at both ends."""
    p = _smoothed(line)
    tangent = np.gradient(p, axis=0)
    tangent /= np.maximum(np.linalg.norm(tangent, axis=1), 1e-12)[:, None]
    normal = np.column_stack([-tangent[:, 1], tangent[:, 0]])
    s = np.linspace(0.0, 1.0, len(p))
    amps = rng.normal(0.0, SHIFT_SIGMA, SHIFT_MODES) / np.arange(1, SHIFT_MODES + 1)
    offset = sum(a * np.sin((j + 1) * math.pi * s) for j, a in enumerate(amps))
    return p + offset[:, None] * normal


def _length(line: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())


def seed_path(system, trajectory: np.ndarray, line: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray]:
    """A seed polyline as a path and controls: smoothed, ``RETIME`` times the pipeline path's
    steps per metre (at least its steps), its headings at the same fraction of the way, and
    the rollout of ``controls_for``."""
    X = np.asarray(trajectory, float)
    p = _smoothed(line)
    per_metre = (len(X) - 1) / max(_length(X[:, :2]), 1e-9)
    steps = max(len(X) - 1, math.ceil(RETIME * per_metre * _length(p)))
    xy = resampled(p, steps + 1)
    frac = np.linspace(0.0, 1.0, len(X))
    heading = np.interp(np.linspace(0.0, 1.0, steps + 1), frac, np.unwrap(X[:, 2]))
    return controls_for(system, X[0], np.column_stack([xy, heading]))


def follow(system, x0: np.ndarray, goal: np.ndarray, line: np.ndarray
           ) -> tuple[np.ndarray, np.ndarray] | None:
    """The polyline ``line`` (M x 2, from x0's position) as the robot's own path: each segment
    cut into steps no longer than ``FOLLOW_FRACTION`` of the smallest planar control bound per
    step (so that the robot can take it sideways too), the heading turning evenly from x0's to
    ``goal``'s; the rollout of ``controls_for`` and its controls, or None when the rollout
    strays more than ``FOLLOW_TOL`` from the polyline (a robot that cannot follow it)."""
    lo, hi = system.control_lower()[:2], system.control_upper()[:2]
    h = 1.0 if system.is_discrete() else system.time_step()
    reach = FOLLOW_FRACTION * float(np.min(np.minimum(-lo, hi))) * h
    if not reach > 0:
        return None
    line = np.asarray(line, float)
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    parts = [np.linspace(a, b, m + 1)[1:] for a, b, m in
             zip(line[:-1], line[1:], np.maximum(1, np.ceil(seg / reach)).astype(int),
                 strict=True)]
    xy = np.vstack([line[:1], *parts])
    x0 = np.asarray(x0, float)
    turn = float(np.angle(np.exp(1j * (float(goal[2]) - x0[2]))))
    heading = x0[2] + turn * np.linspace(0.0, 1.0, len(xy))
    X, U = controls_for(system, x0, np.column_stack([xy, heading]))
    return (X, U) if np.abs(X[:, :2] - xy).max() <= FOLLOW_TOL else None


def controls_for(system, x0: np.ndarray, poses: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Controls that follow ``poses`` (N x 3) from x0 through the system's step, each step's
    by Gauss-Newton on the step's finite-difference Jacobian within the control bounds;
    returns their rollout (N x 3) and the controls (N-1 x n_u)."""
    lo, hi = system.control_lower(), system.control_upper()
    u = np.clip(np.zeros(system.num_inputs()), lo, hi)
    x = np.asarray(x0, float)
    xs, us = [x], []
    h = 1e-6
    for target in poses[1:]:
        def miss(v, x=x, target=target):
            return np.asarray(step(system, x, v), float) - target
        for _ in range(NEWTON_ITERATIONS):
            r = miss(u)
            J = np.column_stack([(miss(u + h * e) - r) / h for e in np.eye(len(u))])
            u = np.clip(u - np.linalg.lstsq(J, r, rcond=None)[0], lo, hi)
        x = np.asarray(step(system, x, u), float)
        xs.append(x)
        us.append(u.copy())
    return np.array(xs), np.array(us)


def small_displacements(scene: Scene, trajectory: np.ndarray) -> dict[str, np.ndarray]:
    """Every translating or planar obstacle within ``FREE_REACH`` of the path ``TINY`` m off
    its pose, away from the path's nearest knot; rotating ones ``TINY`` rad."""
    X = np.asarray(trajectory, float)
    out = {}
    for i in sorted(near_path(scene, X, {}, FREE_REACH)):
        ob = scene.obstacles[i]
        if ob.mode == "fixed":
            continue
        if ob.mode == "rotate":
            out[ob.name] = np.array([TINY])
            continue
        c = np.asarray(ob.pose[:2], float)
        away = c - X[np.argmin(np.linalg.norm(X[:, :2] - c, axis=1)), :2]
        away = away / n if (n := np.linalg.norm(away)) > 0 else np.array([0.0, 1.0])
        out[ob.name] = np.concatenate([TINY * away, [0.0] * (ob.mode == "planar")])
    return out


def seeds(scene: Scene, system, trajectory: np.ndarray, count: int, seed: int) -> list[Seed]:
    """``count`` seeds of the joint polish (see the module docstring)."""
    out = []
    for label, line in seed_paths(scene, trajectory, count, seed):
        X, U = seed_path(system, trajectory, line)
        out.append(Seed(label, X, U, small_displacements(scene, X)))
    return out


def _outcome(scene: Scene, label: str, X, U, displacements, check: Check,
             terms: ProgramTerms = NO_TERMS) -> Outcome:
    """A plan judged by ``check`` and, when a user added constraints to the program, by
    those (``mdmp_drake.program_check``)."""
    d = {n: np.asarray(v, float) for n, v in displacements.items()}
    by_name = {o.name: o for o in scene.obstacles}
    total = float(sum(displacement_cost(by_name[n], v) for n, v in d.items()))
    moved = sum(1 for n, v in d.items() if displacement_size(by_name[n], v) > 0)
    verified = bool(check(np.asarray(X, float), d))
    message = ""
    if verified and terms and not (kept := check_terms(terms, X, U)).ok:
        verified, message = False, kept.message
    return Outcome(label, verified, total, moved, np.asarray(X, float), np.asarray(U, float),
                   d, message)


def run_seed(scene: Scene, system, s: Seed, check: Check, terms: ProgramTerms = NO_TERMS,
             *, polish_paths: bool = True) -> Outcome:
    """The joint polish from a seed, then the displacement polish on its path; for a seed
    with a ``plan``, that plan and the displacement polish on the seed's own path too (which
    still give a plan where the joint polish fails); the verified one with the lowest sum d
    (else the joint polish's, unverified). ``terms``: the user's additions to the
    receding-horizon program, kept by the joint polish and checked on every plan.
    ``polish_paths`` off (``solve(polish_result=False)``): no displacement polish on a path."""
    t = time.perf_counter()
    found = []
    if s.plan is not None:
        found += [dc.replace(o, message=f"{how} of the seed's path" + (
            f" ({o.message})" if o.message else ""))
                  for how, o in _on_path(scene, s.label, s.trajectory, s.controls, s.plan,
                                         check, terms, polish_paths=polish_paths)]
    jr = joint_polish(scene, system, s.trajectory, s.controls, s.displacements,
                      major_iterations=MAJOR_ITERATIONS, terms=terms)
    if jr.success:
        found += [dc.replace(o, message=f"{how} after the joint polish {jr.solver_status}" + (
            f" ({o.message})" if o.message else ""))
                  for how, o in _on_path(scene, s.label, jr.trajectory, jr.controls,
                                         jr.displacements, check, terms,
                                         polish_paths=polish_paths)]
    if not found:
        return Outcome(s.label, False, math.inf, 0, s.trajectory, s.controls, {},
                       f"joint polish: {jr.message}", time.perf_counter() - t)
    best = min(found, key=lambda o: (not o.verified, o.sum_d))
    if not best.verified:
        best.message += "; the verifier rejected it"
    best.wall_s = time.perf_counter() - t
    return best


def _on_path(scene: Scene, label: str, X, U, displacements, check: Check,
             terms: ProgramTerms = NO_TERMS, *, polish_paths: bool = True
             ) -> list[tuple[str, Outcome]]:
    """The plan (path X, displacements) and (``polish_paths``) the displacement polish on its
    path from those displacements, each judged by ``check`` (and ``terms``, ``_outcome``)."""
    out = [("the plan", _outcome(scene, label, X, U, displacements, check, terms))]
    if not polish_paths:
        return out
    pr = polish(RefinementProgram(scene, X), displacements)
    if pr.success:
        out.append(("the polish", _outcome(scene, label, X, U, pr.nonzero(), check, terms)))
    return out


def rank(objective: str, o: Outcome) -> tuple:
    """Sort key of a verified outcome by the objective (lower is better)."""
    return (o.moved, o.sum_d) if objective == "moved" else (o.sum_d,)


@dc.dataclass
class JointStarts:
    """What the multi-start found: every start's outcome and record, the one kept (None when
    no start beat the caller's plan) and a line for the Result's message."""

    outcomes: list[Outcome]
    records: list[PolishRecord]
    kept: Outcome | None
    message: str


def joint_starts(scene: Scene, system, trajectory: np.ndarray, controls: np.ndarray,
                 displacements: dict[str, np.ndarray], n: int, *, seed: int, check: Check,
                 objective: str = "displacement", extra: Sequence[Seed] = (),
                 terms: ProgramTerms = NO_TERMS, polish_paths: bool = True) -> JointStarts:
    """``n`` starts of the joint polish, start 1 the plan given (see the module docstring),
    then the ``extra`` seeds (``mdmp_drake.global_joint``); the best verified outcome by
    ``objective`` is kept when it beats that plan. ``terms``: the constraints and costs a
    user added to the receding-horizon program, kept by every start's joint polish; a plan
    that breaks one is not verified. ``polish_paths`` off: no start polishes the
    displacements on its path (``run_seed``)."""
    incumbent = _outcome(scene, "the plan", trajectory, controls, displacements,
                         lambda X, d: True)
    outcomes = [run_seed(scene, system, s, check, terms, polish_paths=polish_paths)
                for s in [*seeds(scene, system, trajectory, n - 1, seed), *extra]]
    verified = [o for o in outcomes if o.verified]
    best = min(verified, key=lambda o: rank(objective, o), default=None)
    kept = best if best is not None and rank(objective, best) < rank(objective, incumbent) \
        else None
    records = [PolishRecord(o.verified, f"{o.label}: {o.moved} moved; {o.message}",
                            kept=o is kept, sum_d=o.sum_d if o.verified else None)
               for o in outcomes]
    if kept is None:
        message = (f"joint starts: the other start did not beat sum d {incumbent.sum_d:.4f} "
                   f"({'verified' if verified else 'not verified'})" if len(outcomes) == 1 else
                   f"joint starts: none of the {len(outcomes)} other starts beat sum d "
                   f"{incumbent.sum_d:.4f} ({how_many(len(verified), 'verified')})")
    else:
        message = (f"joint starts: {kept.label} kept, sum d {incumbent.sum_d:.4f} -> "
                   f"{kept.sum_d:.4f}, {incumbent.moved} -> {kept.moved} moved "
                   f"({how_many(len(verified), 'verified', of=len(outcomes))})")
    return JointStarts(outcomes, records, kept, message)
