"""The verdict a solve records (``mdmp_drake.verdict`` and the verifier's calls in
``mdmp_drake.pipeline`` and ``mdmp_drake.rounds``): no solution is verified twice, and the
verdict recorded is the one a fresh ``verify`` gives on the saved result."""

import dataclasses as dc
import importlib

import numpy as np
import pytest

from mdmp_drake import hard_scenes, scenes
from mdmp_drake.pipeline import SNAP_TOL, Plan, _Run, snap, solve
from mdmp_drake.result import FEASIBLE, INFEASIBLE, Result

vmod = importlib.import_module("mdmp_drake.verify")


@pytest.fixture
def fresh_checks(monkeypatch):
    """Every solution the verifier checks afresh (a kept verdict is not a check), keyed by the
    obstacles' modes (the closed loop's scenes differ from the scene as given only in modes and
    in M_i, which the verifier does not read) and the solution's digest."""
    seen: list[tuple] = []
    original = vmod.Verifier._verify

    def spy(self, traj, disp, violations, problems, *settings):
        seen.append((tuple(o.mode for o in self.scene.obstacles),
                     vmod._digest(traj, disp, settings)))
        return original(self, traj, disp, violations, problems, *settings)

    monkeypatch.setattr(vmod.Verifier, "_verify", spy)
    return seen


@pytest.fixture(scope="module")
def pivot():
    # The closed loop: round 1 infeasible, round 2 raises the pivot's M_i (no mode changes) and
    # verifies after the polish, the joint polish and the snap.
    return hard_scenes.pivot_scene()


def test_no_solution_of_a_solve_is_verified_twice(pivot, fresh_checks):
    r = solve(pivot)
    assert r.status == FEASIBLE and [k.status for k in r.rounds] == [INFEASIBLE, FEASIBLE]
    # Round 1's plan; round 2's polish and joint polish candidates, and the snap's when it had
    # sub-millimetre displacements to drop (where the joint polish ends on exact zeros it has
    # none; the final plan's verdict is the kept one of its candidate either way).
    snapped = "dropped" in r.message
    assert len(fresh_checks) >= 3 + snapped
    assert len(set(fresh_checks)) == len(fresh_checks)


@pytest.mark.parametrize("rounds", [1, 3])
def test_the_recorded_verdict_is_a_fresh_verify_of_the_saved_result(pivot, rounds, tmp_path):
    # rounds=1: an infeasible plan with violations; rounds=3: the kept round of the closed loop,
    # whose verdict came from the round's own scene (M_i raised).
    r = solve(pivot, rounds=rounds)
    back = Result.load(r.save(tmp_path / "result.json"))
    check = vmod.verify(pivot, back.trajectory, back.displacements())
    assert back.feasible == check.feasible
    assert back.status == (FEASIBLE if check.feasible else INFEASIBLE)
    assert back.violations == [v.to_dict() for v in check.violations]
    assert bool(back.violations) == (rounds == 1)


def test_a_round_that_changed_no_mode_keeps_its_verdict(monkeypatch):
    scene = scenes.load("one_obstacle")
    r = solve(scene, rounds=1)
    recorded = (r.status, r.feasible, list(r.violations))

    def refuse(*args, **kwargs):
        raise AssertionError("verified again")

    rounds = importlib.import_module("mdmp_drake.rounds")
    monkeypatch.setattr(rounds, "record_verdict", refuse)
    kept = rounds.in_scene(scene, r)
    assert (kept.status, kept.feasible, kept.violations) == recorded


def test_the_snap_drops_only_what_the_verifier_lets_go():
    # A sub-millimetre displacement no obstacle needs is dropped after a fresh check; one the
    # path needs (a sofa it drives through when undone) stays, and so does the plan.
    scene = scenes.load("sofa")
    r = solve(scene)
    moved = {n: np.asarray(d, float) for n, d in r.displacements().items() if any(d)}
    plan = Plan(np.asarray(r.trajectory), np.asarray(r.controls), dict(moved))
    run = _Run(scene, Result(scene={"name": scene.name}))
    tiny = np.array([SNAP_TOL / 2, 0.0])
    kept = snap(run, dc.replace(plan, displacements={**moved, "coffee_table": tiny}))
    assert set(kept.displacements) == set(moved) and "dropped" in run.messages[-1]
    needed = max(moved, key=lambda n: np.linalg.norm(moved[n]))
    shrunk = dc.replace(plan, displacements={
        **moved, needed: moved[needed] / np.linalg.norm(moved[needed]) * SNAP_TOL / 2})
    assert snap(run, shrunk) is shrunk
