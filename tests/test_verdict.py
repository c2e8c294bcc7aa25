"""The verdict a solve records (``mdmp_drake.verdict`` and the verifier's calls in
``mdmp_drake.pipeline`` and ``mdmp_drake.rounds``): no solution is verified twice, and the
verdict recorded is the one a fresh ``verify`` gives on the saved result."""

import importlib

import pytest

from mdmp_drake import hard_scenes, scenes
from mdmp_drake.pipeline import solve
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
    assert "dropped" in r.message  # the snap checked a plan of its own
    # Round 1's plan; round 2's polish, joint polish and snap candidates (its final plan is the
    # snapped one, whose verdict was kept).
    assert len(fresh_checks) >= 4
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
