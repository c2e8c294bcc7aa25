"""More starts for the displacement polish, and the fewest-moved objective.

Both wrap ``mdmp_drake.refinement.polish`` on the refinement's program (the path fixed) and hand
every candidate to the independent verifier (a ``check`` callable); a candidate replaces the
incumbent only when verified and better by the objective.

Overshoot. Sample-Displacement only ever grows a displacement and keeps the first collision-free
candidate, and an untouched obstacle that a displaced one runs into joins the sampling only after
``chain_after`` increments; meanwhile the displaced obstacle's circle of candidates grows and can
jump past that neighbour. The polish is local: seeded with such a result it settles in the basin
the sampling chose (on a namosim map, a box moved 1.57 m for a 0.054 m overlap where 0.31 m
verifies on the same path). When the polished sum d exceeds ``OVERSHOOT_RATIO`` times the planning
phase's sum y (sum_i c_i y_i), the polish runs again from other starts, every obstacle the
sampling displaced free in each:

* ``first order``: each overlapped obstacle at y_i along its push direction (the planning phase's
  first-order displacement), the others at their original poses;
* ``zero``: every obstacle at its original pose;
* ``seed k``: Sample-Displacement again with seed k (``EXTRA_SEEDS`` more seeds), then the polish.

Fewest moved (``refinement.objective: moved``). Minimum total displacement is not minimum number
moved (the paper's Fig. C pair). Reweighted-L1 rounds of the polish (Candes, Wakin and Boyd 2008)
approach the fewest moved: each round weights obstacle i's displacement by
``REWEIGHT_EPS / (|d_i| + REWEIGHT_EPS)`` from the previous round's |d_i|, so an obstacle moved a
little is made expensive to move and the push goes to those already moved far. Displacements
under ``TINY`` are dropped from each round's result when the verifier agrees. The plan kept is
the verified one with the fewest obstacles moved, ties broken by the lower sum d; the trade-off
is a larger sum d.
"""

import dataclasses as dc
import math
from collections.abc import Callable, Iterable

import numpy as np

from mdmp_drake.geometry import displacement_size
from mdmp_drake.path import ObstacleOverlap
from mdmp_drake.refinement import (
    Displacements,
    RefinementProgram,
    polish,
    sample_displacement,
)
from mdmp_drake.scene import REFINEMENT_OBJECTIVES, scaled
from mdmp_drake.world import OBSTACLE

#: The objectives of ``refinement.objective``.
OBJECTIVES = REFINEMENT_OBJECTIVES
#: The polish runs from more starts when its sum d exceeds this multiple of sum y: a polished
#: plan stays within 1.1x sum y on the bundled IAS scenes and clutter, so twice sum y says that
#: the sampling led the polish into a far basin.
OVERSHOOT_RATIO = 2.0
#: A candidate replaces the incumbent on sum d only when lower by this fraction: polishes from
#: nearby starts end a fraction of a percent apart, and the joint polish seeded with one or the
#: other can end either way (on ias, 2.347 -> 2.344 after the polish gave 1.954 -> 2.016 after
#: the joint polish).
MIN_GAIN = 0.01
#: Further sampling seeds tried on an overshoot (seed + 1 .. seed + EXTRA_SEEDS).
EXTRA_SEEDS = 2
#: Reweighted-L1 rounds of the fewest-moved objective.
REWEIGHT_ROUNDS = 4
#: Displacement (m or rad) at which a reweighted round's weight halves: the scale below which
#: a displacement counts as small (twice the sampling's default Delta).
REWEIGHT_EPS = 0.02
#: Displacements below this (m or rad) are dropped from a candidate when the verifier agrees
#: (the polishes' smooth |d| leaves sub-millimetre ones; the pipeline's snap uses the same).
TINY = 1e-3
#: Displacements below this (m or rad) in a polish's output are taken as none.
ZERO = 1e-9

#: Angles (rad) between the rotations tried when telling whether any rotation clears an
#: obstacle (5 degrees).
ROTATION_STEP = math.pi / 36

#: check(displacements) -> whether the independent verifier accepts the plan on the path.
Check = Callable[[Displacements], bool]


@dc.dataclass
class Candidate:
    """A plan's displacements on the fixed path, with its objective values.

    Attributes:
        label: where it came from ("incumbent", "first order", "zero", "seed 3", "round 2").
        displacements: obstacle name -> displacement.
        sum_d: sum_i c_i |d_i|.
        moved: obstacles with a non-zero displacement.
        verified: whether the independent verifier accepts it.
        message: what happened (the polish's message when it failed).
    """

    label: str
    displacements: Displacements
    sum_d: float
    moved: int
    verified: bool
    message: str = ""


def rank(objective: str, c: Candidate) -> tuple:
    """Sort key of a candidate by ``objective`` (lower is better)."""
    return (c.moved, c.sum_d) if objective == "moved" else (c.sum_d,)


def beats(objective: str, c: Candidate, incumbent: Candidate) -> bool:
    """Whether ``c`` is better than ``incumbent`` by ``objective``: fewer moved for "moved",
    then a sum d lower by more than ``MIN_GAIN``."""
    if objective == "moved" and c.moved != incumbent.moved:
        return c.moved < incumbent.moved
    return c.sum_d < (1.0 - MIN_GAIN) * incumbent.sum_d


def overshoots(sum_d: float, sum_y: float) -> bool:
    """Whether a polished sum d is far above the planning phase's overlap (see the module
    docstring)."""
    return sum_d > OVERSHOOT_RATIO * sum_y


def candidate(program: RefinementProgram, label: str, displacements: Displacements,
              check: Check) -> Candidate:
    """A verified-or-not candidate from a polish's displacements: zeros dropped, and the ones
    under ``TINY`` too when the verifier accepts the plan without them."""
    by_name = {o.name: o for o in program.scene.obstacles}

    def size(n, d) -> float:
        return displacement_size(by_name[n], d)

    kept = {n: np.asarray(d, float) for n, d in displacements.items() if size(n, d) > ZERO}
    tiny = scaled(TINY, program.scale)  # the pipeline's snap at the robot's scale
    small = {n: d for n, d in kept.items() if size(n, d) >= tiny}
    tries = [small, kept] if len(small) < len(kept) else [kept]
    d = next((t for t in tries if check(t)), None)
    ok = d is not None
    d = kept if d is None else d
    total = float(sum(by_name[n].weight * size(n, v) for n, v in d.items()))
    return Candidate(label, d, total, len(d), ok, "" if ok else "the verifier rejected it")


def polished(program: RefinementProgram, label: str, start: Displacements,
              free: Iterable[str], check: Check, weights: dict[str, float] | None = None
              ) -> Candidate:
    """The polish from ``start`` with ``free`` free (and ``weights`` on the costs), as a
    candidate; an unverified one with the polish's message when the polish failed."""
    pr = polish(program, start, free=free, weights=weights)
    if not pr.success:
        return Candidate(label, {}, float("inf"), 0, False, f"polish: {pr.message}")
    return candidate(program, label, pr.displacements, check)


def first_order(overlaps: dict[str, ObstacleOverlap]) -> Displacements:
    """Each overlapped obstacle at y_i along its push direction (a rotation's direction is
    its sign)."""
    return {n: float(ov.y) * np.asarray(ov.direction, float)
            for n, ov in overlaps.items() if ov.direction}


def other_starts(program: RefinementProgram, overlaps: dict[str, ObstacleOverlap],
                 free: Iterable[str], check: Check, *, seed: int, seeds: int = EXTRA_SEEDS
                 ) -> list[Candidate]:
    """The polish from the first-order start, the zero start and ``seeds`` more sampling
    seeds, each a candidate (see the module docstring); ``free``: the obstacles the sampling
    displaced."""
    free = sorted(free)
    out = [polished(program, "first order", first_order(overlaps), free, check),
           polished(program, "zero", {}, free, check)]
    settings = program.scene.refinement
    for k in range(seed + 1, seed + 1 + seeds):
        program.set_all({})
        r = sample_displacement(program, overlaps, delta=settings.delta,
                                samples=settings.samples,
                                max_increments=settings.max_increments, seed=k)
        label = f"seed {k}"
        if not r.success:
            out.append(Candidate(label, {}, float("inf"), 0, False, r.message))
            continue
        out.append(polished(program, label, r.displacements, set(free) | set(r.displacements),
                             check))
    return out


def reweighted_rounds(program: RefinementProgram, incumbent: Candidate, check: Check, *,
                      rounds: int = REWEIGHT_ROUNDS) -> list[Candidate]:
    """Reweighted-L1 rounds of the polish from ``incumbent`` (see the module docstring); every
    obstacle the incumbent moves stays free in each round. None when it moves one obstacle or
    none; stops at the first round that is not verified or, after the first, moves no fewer
    than the one before."""
    if incumbent.moved <= 1:
        return []  # one obstacle moved or none: nothing to trade
    free = sorted(incumbent.displacements)
    out: list[Candidate] = []
    current = incumbent
    for k in range(1, rounds + 1):
        eps = scaled(REWEIGHT_EPS, program.scale)  # twice Delta, which scales with the scene
        weights = {n: eps / (_size(program, n, current.displacements) + eps) for n in free}
        c = polished(program, f"round {k}", current.displacements, free, check, weights)
        out.append(c)
        if not c.verified or (c.moved >= current.moved and k > 1):
            break
        current = c
    return out


def _size(program: RefinementProgram, name: str, displacements: Displacements) -> float:
    """|d| of the named obstacle in ``displacements`` (0 when absent)."""
    d = displacements.get(name)
    return 0.0 if d is None else displacement_size(program.scene.obstacles[program.index[name]], d)


def best(objective: str, incumbent: Candidate, others: list[Candidate]) -> Candidate:
    """The verified candidate best by ``objective`` (``beats``); the incumbent unless beaten."""
    chosen = incumbent
    for c in others:
        if c.verified and beats(objective, c, chosen):
            chosen = c
    return chosen


def no_rotation_clears(program: RefinementProgram, names: Iterable[str]) -> list[str]:
    """The rotate-only obstacles among ``names`` that collide with the path, fixed geometry or
    the walls at every angle ``ROTATION_STEP`` apart (whatever the other obstacles do): no
    displacement clears them, and no sampling cap is to blame."""
    out = []
    for name in names:
        i = program.index[name]
        if program.scene.obstacles[i].mode != "rotate" or i not in program.movable:
            continue
        was = program.d[i].copy()
        blocked = True
        for angle in np.arange(-math.pi, math.pi, ROTATION_STEP):
            program.set(i, [angle])
            if not any(kind != OBSTACLE for kind, _, _ in program.conflicts_of(i)):
                blocked = False
                break
        program.set(i, was)
        if blocked:
            out.append(name)
    return out
