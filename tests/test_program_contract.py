"""The program contract: what a user adds to the receding-horizon program (constraints, costs,
bounds) holds through every phase of ``solve``, and the final plan is checked against it
(``mdmp_drake.program_check``); a user's robot LeafSystem goes through every phase."""

import dataclasses as dc
import itertools

import numpy as np
import pytest
from mdmp_drake.systems import MODEL_NAMES, RobotParams, make_robot, step
from pydrake.solvers import BoundingBoxConstraint, MathematicalProgram, QuadraticCost

from mdmp_drake import pipeline, program_check, scenes, solve
from mdmp_drake.planning import RecedingHorizonProgram
from mdmp_drake.program_check import CONSTRAINT_TOL, CONTROL, STATE
from mdmp_drake.result import FEASIBLE, INFEASIBLE
from mdmp_drake.scene import Box
from mdmp_drake.testing import Unicycle_
from mdmp_drake.transcription import control_bound, step_reach, step_turn

#: The lateral bound of the doorway tests (m): the default doorway plan reaches |y| = 0.21 (its
#: joint polish bends the path through the door), the planning phase alone stays within 0.1.
Y_BOUND = 0.1


def _bounded(scene, bound: float = Y_BOUND, **kwargs) -> RecedingHorizonProgram:
    """The scene's program with |y| <= bound at every planned knot."""
    rhp = RecedingHorizonProgram(scene, **kwargs)
    wall = rhp.prog.AddBoundingBoxConstraint(-bound, bound, rhp.X[1:, 1])
    wall.evaluator().set_description("lateral bound")
    return rhp


def test_nothing_added_records_nothing():
    scene = scenes.load("one_obstacle")
    rhp = RecedingHorizonProgram(scene)
    assert not rhp.added_terms()
    rhp.set_target(np.array([0.5, 0.3]))  # the goal pull's costs are replaced: still its own
    assert not rhp.added_terms()
    assert program_check.check(rhp.added_terms(), np.zeros((3, 3)), np.zeros((2, 3))).ok


def test_a_bound_on_every_knot_maps_to_every_planned_state():
    scene = scenes.load("one_obstacle")
    rhp = _bounded(scene)
    terms = rhp.added_terms()
    assert len(terms.constraints) == rhp.L and not terms.costs and not terms.unmapped
    # On a path of 5 steps each knot's part reaches every state it can become: states 1..5.
    copies = program_check.path_copies(terms.constraints, 5)
    assert sorted(refs for _, _, refs, _ in copies) == [((STATE, k, 1),) for k in range(1, 6)]
    X = np.zeros((6, 3))
    X[3, 1] = Y_BOUND + 0.05
    found = program_check.check(terms, X, np.zeros((5, 3)))
    assert not found.ok and "'lateral bound'" in found.message and "x[3][1]" in found.message
    assert found.worst == pytest.approx(0.05)
    X[3, 1] = Y_BOUND + CONSTRAINT_TOL / 2
    assert program_check.check(terms, X, np.zeros((5, 3))).ok


def test_a_coupled_constraint_maps_to_the_windows_that_hold_it():
    scene = scenes.load("one_obstacle")
    rhp = RecedingHorizonProgram(scene)
    # |u_1[0] - u_0[0]| <= 0.01 through a nonlinear (not split) form: one copy per window.
    rhp.prog.AddConstraint((rhp.U[1, 0] - rhp.U[0, 0]) ** 2 <= 1e-4)
    (term,) = rhp.added_terms().constraints
    assert sorted(term.refs) == [(CONTROL, 0, 0), (CONTROL, 1, 0)]
    assert [t for t, _ in term.copies(4)] == [0, 1, 2]
    U = np.zeros((4, 3))
    U[3, 0] = 0.05
    found = program_check.check(rhp.added_terms(), np.zeros((5, 3)), U)
    assert not found.ok and "u[3][0]" in found.message


def test_costs_are_added_once_per_window():
    prog = MathematicalProgram()
    X = prog.NewContinuousVariables(3, 3, "x")
    U = prog.NewContinuousVariables(2, 2, "u")
    own = program_check.own_bindings(prog)
    prog.AddQuadraticCost(sum((X[k, 1] - 0.3) ** 2 for k in (1, 2)))
    terms = program_check.added_terms(prog, X, U, own)
    assert len(terms.costs) == 2  # one per knot of the horizon
    # On a path of 4 steps: knot 1's part reaches states 1..4, knot 2's states 2..4; equal
    # copies are merged and scaled by their count.
    copies = program_check.path_copies(terms.costs, 4)
    assert sorted((refs[0][1], n) for _, _, refs, n in copies) == [(1, 1), (2, 2), (3, 2),
                                                                    (4, 2)]
    joint = MathematicalProgram()
    JX = np.full((5, 3), None, dtype=object)
    JX[2:] = joint.NewContinuousVariables(3, 3, "jx")
    JU = np.full((4, 2), None, dtype=object)
    JU[2:] = joint.NewContinuousVariables(2, 2, "ju")
    X0, U0 = np.zeros((5, 3)), np.zeros((4, 2))
    # States 0 and 1 are held at the seed and state 2 is a fixed knot: only 3 and 4 can move.
    assert program_check.add_to_program(joint, terms, JX, JU, X0, U0, fixed={2}) == 2
    costs = joint.GetAllCosts()
    assert len(costs) == 2 and all(isinstance(c.evaluator(), QuadraticCost) for c in costs)
    assert all(c.evaluator().Q()[0, 0] == pytest.approx(4.0) for c in costs)  # 2 x 2 copies


def test_a_constraint_over_other_variables_is_not_claimed_feasible():
    scene = scenes.load("one_obstacle")
    rhp = RecedingHorizonProgram(scene)
    slack = rhp.prog.NewContinuousVariables(1, "s")
    c = rhp.prog.AddConstraint(BoundingBoxConstraint([0.0], [1.0]), slack)
    c.evaluator().set_description("slack range")
    r = solve(scene, program=rhp, joint=False)
    assert r.status == INFEASIBLE and not r.feasible
    assert "'slack range'" in r.message and "no phase can keep" in r.message


def test_a_binding_bound_is_kept_through_every_phase():
    scene = scenes.load("doorway")
    rhp = _bounded(scene)
    r = solve(scene, program=rhp)
    T = np.asarray(r.trajectory)
    assert r.status == FEASIBLE and r.feasible, r.message
    assert np.abs(T[1:, 1]).max() <= Y_BOUND + CONSTRAINT_TOL
    # The joint polish moved the path and was kept: the bound held in its program.
    assert r.refinement.joint is not None and r.refinement.joint.kept, r.message
    # Without the bound that phase takes the path beyond it: that plan is verified, and a
    # phase that proposed it under the bound would not be kept.
    free = solve(scene)
    assert free.feasible and np.abs(np.asarray(free.trajectory)[1:, 1]).max() > Y_BOUND + 0.05
    run = pipeline._Run(scene, pipeline.Result(), terms=rhp.added_terms())
    candidate = pipeline.Plan(np.asarray(free.trajectory), np.asarray(free.controls),
                              free.displacements())
    kept, _, why = pipeline._better(run, candidate, np.inf)
    assert not kept and "'lateral bound'" in why


def _unicycle_scene(name: str):
    base = scenes.load(name)
    scene = dc.replace(base, weights=dc.replace(base.weights, M_u=[1.0, 0.1]))
    robot = Unicycle_[None](RobotParams(time_step=scene.robot.time_step,
                                            lower=(-0.5, -3.0), upper=(1.0, 3.0)))
    return scene, robot


def test_a_user_leafsystem_goes_through_every_phase():
    scene, robot = _unicycle_scene("one_obstacle")
    rhp = _bounded(scene, 0.3, system=robot)
    r = solve(scene, program=rhp, joint=True, joint_starts=2, global_starts=1)
    assert r.status == FEASIBLE, r.message
    assert np.asarray(r.controls).shape == (len(r.trajectory) - 1, 2)
    assert r.refinement.joint is not None and r.refinement.joint.success, r.message
    # The joint polish from one more seed and from the holonomic NLP's result ran.
    assert len(r.refinement.joint_starts) == 2 and "global starts: 1 of 1" in r.message
    assert np.abs(np.asarray(r.trajectory)[1:, 1]).max() <= 0.3 + CONSTRAINT_TOL


def test_a_user_systems_step_bounds_come_from_its_own_step():
    # The unicycle's inputs are (v, omega): two inputs, yet it turns omega h a step.
    _, robot = _unicycle_scene("one_obstacle")
    assert step_turn(robot, 0.1) == pytest.approx(3.0 * 0.1)
    assert step_reach(robot, 0.1) >= 1.0 * 0.1  # its largest forward step, or more


def test_a_user_leafsystem_with_a_box_robot_goes_through_the_joint_polish():
    scene, robot = _unicycle_scene("one_obstacle")
    scene = dc.replace(scene, robot=dc.replace(scene.robot, geometry=[Box(size=[0.36, 0.24])]))
    r = solve(scene, program=_bounded(scene, 0.3, system=robot))
    assert r.status == FEASIBLE, r.message
    assert r.refinement.joint is not None and r.refinement.joint.success, r.message
    assert "margins" in r.refinement.joint.message  # the per-step clearances of a box robot
    assert np.abs(np.asarray(r.trajectory)[1:, 1]).max() <= 0.3 + CONSTRAINT_TOL


#: Relative agreement of the input-bound formula with a bundled model's own step: the same
#: arithmetic up to rounding.
FORMULA_RTOL = 1e-12


@pytest.mark.parametrize("model", MODEL_NAMES)
def test_the_bundled_models_step_bounds_are_their_own_steps(model):
    # The bundled models are not probed (transcription.BUNDLED): the formula must be the
    # largest step of their own dynamics over the control box's corners.
    robot = make_robot(model, RobotParams(time_step=0.1))
    h = None if robot.is_discrete() else 0.1
    ends = [step(robot, np.zeros(3), control_bound(robot) * np.array(signs), time_step=h)
            for signs in itertools.product((-1.0, 1.0), repeat=robot.num_inputs())]
    assert step_reach(robot, 0.1) == pytest.approx(max(np.hypot(e[0], e[1]) for e in ends),
                                                   rel=FORMULA_RTOL)
    assert step_turn(robot, 0.1) == pytest.approx(max(abs(e[2]) for e in ends),
                                                  rel=FORMULA_RTOL, abs=0.0)


def test_a_cost_over_other_variables_is_named_in_the_message():
    scene = scenes.load("one_obstacle")
    rhp = RecedingHorizonProgram(scene)
    slack = rhp.prog.NewContinuousVariables(1, "s")
    c = rhp.prog.AddQuadraticCost(slack[0] ** 2 + rhp.X[3, 1] ** 2)
    c.evaluator().set_description("soft lane")
    terms = rhp.added_terms()
    assert terms.unmapped_costs == ("'soft lane'",) and not terms.costs
    r = solve(scene, program=rhp, joint=False)
    assert r.feasible, r.message  # a cost does not decide feasibility
    assert "'soft lane'" in r.message and "left out after the planning phase" in r.message


#: The doorway's change of turn rate between consecutive controls (rad/s): the default plan
#: changes it by up to 0.0196; the planning phase cannot keep this bound between windows (window
#: t + 1 does not hold u_t), the joint polish can.
TURN_RATE_STEP = 0.01


def test_a_bound_between_windows_is_left_to_the_phases_that_move_the_path():
    """A constraint coupling consecutive controls, which the planned path breaks where two
    windows meet: the displacement polish on that path is still kept (the break is the path's,
    not the polish's), the joint polish makes the path keep it, and without the joint polish
    the final check says the plan breaks it."""
    scene = scenes.load("doorway")

    def coupled() -> RecedingHorizonProgram:
        rhp = RecedingHorizonProgram(scene)
        for k in range(rhp.U.shape[0] - 1):
            step = rhp.prog.AddLinearConstraint(rhp.U[k + 1, 2] - rhp.U[k, 2], -TURN_RATE_STEP,
                                                TURN_RATE_STEP)
            step.evaluator().set_description("turn rate step")
        return rhp

    r = solve(scene, program=coupled())
    assert r.status == FEASIBLE and r.feasible, r.message
    assert r.refinement.polish.kept, r.message
    assert np.abs(np.diff(np.asarray(r.controls)[:, 2])).max() <= TURN_RATE_STEP + CONSTRAINT_TOL
    held = solve(scene, program=coupled(), joint=False)
    assert held.status == INFEASIBLE and not held.feasible
    assert held.refinement.polish.kept and "'turn rate step'" in held.message


@pytest.mark.parametrize("option", ["rounds", "starts"])
def test_a_program_solve_refuses_more_rounds_or_starts(option):
    """A prebuilt program runs one round and one start: asking for more is refused, not
    ignored."""
    scene = scenes.load("one_obstacle")
    with pytest.raises(ValueError, match=f"one round and one start, got {option}=3"):
        solve(scene, program=RecedingHorizonProgram(scene), **{option: 3})
