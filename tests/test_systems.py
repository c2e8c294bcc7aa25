"""Tests for the robot dynamics LeafSystems in ``mdmp_drake.systems.robots``."""

import math

import mdmp_drake.systems as pkg
import mdmp_drake.systems.robots as mut
import numpy as np
import pytest
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, InitializeAutoDiff
from pydrake.planning import DirectTranscription
from pydrake.solvers import SnoptSolver
from pydrake.symbolic import Expression, Variable

# Float evaluation of the same formula in a different operation order: a few ulps.
ATOL_DYN = 1e-12
# Symbolic expressions evaluated at a point vs. the float system: same operations, a few ulps.
ATOL_SYM = 1e-12
# Re-simulating an SNOPT solution: the solver's default major feasibility tolerance is 1e-6
# per constraint, accumulated over ~10 dynamics steps.
ATOL_TRAJOPT = 1e-5

NUM_SAMPLES = 10  # knot points of the trajectory-optimization tests
NUM_RANDOM = 5  # random (state, input) pairs per closed-form test

START = np.array([0.0, 0.0, 0.0])
GOAL = np.array([0.5, 0.2, 0.3])
GOAL_POINT = np.array([0.5, 0.2, 0.0])  # the point robot cannot turn


def closed_form_dct(x, u):
    """Next state of the down-range / cross-range / turn model, written out by hand."""
    px, py, th = x
    d, c, t = u
    return np.array(
        [
            px + d * math.cos(th + t / 2) + c * math.cos(th + (t + math.pi) / 2),
            py + d * math.sin(th + t / 2) + c * math.sin(th + (t + math.pi) / 2),
            th + t,
        ]
    )


def closed_form_body_velocity(x, u, h):
    """One explicit-Euler step of the body-velocity unicycle."""
    th = x[2]
    xdot = np.array(
        [
            u[0] * math.cos(th) - u[1] * math.sin(th),
            u[0] * math.sin(th) + u[1] * math.cos(th),
            u[2],
        ]
    )
    return np.asarray(x) + h * xdot


def closed_form_point(x, u, h):
    """One explicit-Euler step of the holonomic single integrator."""
    return np.asarray(x) + h * np.array([u[0], u[1], 0.0])


MODELS = {
    "dct": (mut.DctRobot, lambda x, u, h: closed_form_dct(x, u)),
    "body_velocity": (mut.BodyVelocityRobot, closed_form_body_velocity),
    "point": (mut.PointRobot, closed_form_point),
}


def random_pairs(rng, num_inputs):
    """Yields random (state, input) pairs with angles spanning several turns."""
    for _ in range(NUM_RANDOM):
        x = rng.uniform([-2.0, -2.0, -2 * math.pi], [2.0, 2.0, 2 * math.pi])
        u = rng.uniform(-1.5, 1.5, size=num_inputs)
        yield x, u


def evaluate(exprs, x_vars, x, u_vars, u):
    """Evaluates an array of Expressions at state ``x`` and input ``u``."""
    env = dict(zip(x_vars, x, strict=True))
    env.update(zip(u_vars, u, strict=True))
    return np.array([e.Evaluate(env) for e in exprs])


def test_package_reexports():
    for name in pkg.__all__:
        assert getattr(pkg, name) is getattr(mut, name)


@pytest.mark.parametrize("model", sorted(MODELS))
def test_ports_and_metadata(model):
    cls, _ = MODELS[model]
    params = mut.RobotParams(time_step=0.25)
    dut = cls(params)
    assert dut.params() is params
    assert dut.STATE_NAMES == ("x", "y", "theta")
    assert dut.num_inputs() == len(dut.INPUT_NAMES)
    assert dut.num_states() == 3
    assert dut.time_step() == 0.25
    assert dut.is_discrete() == dut.DISCRETE == (model == "dct")
    assert dut.num_input_ports() == 1 and dut.num_output_ports() == 1
    assert dut.get_input_port(0).get_name() == "u"
    assert dut.get_input_port(0).size() == dut.num_inputs()
    assert dut.GetInputPort("u").size() == dut.num_inputs()
    assert dut.GetOutputPort("x").size() == 3

    # The output port reports the full state.
    context = dut.CreateDefaultContext()
    x = np.array([0.1, -0.2, 0.3])
    if dut.is_discrete():
        context.SetDiscreteState(x)
    else:
        context.SetContinuousState(x)
    np.testing.assert_array_equal(dut.GetOutputPort("x").Eval(context), x)


def test_input_names():
    assert mut.DctRobot.INPUT_NAMES == ("D", "C", "T")
    assert mut.BodyVelocityRobot.INPUT_NAMES == ("u", "v", "omega")
    assert mut.PointRobot.INPUT_NAMES == ("vx", "vy")


def test_dct_periodic_update():
    dut = mut.DctRobot(mut.RobotParams(time_step=0.3))
    attribute = dut.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attribute.period_sec() == 0.3
    assert attribute.offset_sec() == 0.0


def test_control_bounds():
    dut = mut.BodyVelocityRobot(mut.RobotParams(lower=(-1.0, -np.inf, -2.0), upper=None))
    np.testing.assert_array_equal(dut.control_lower(), [-1.0, -np.inf, -2.0])
    np.testing.assert_array_equal(dut.control_upper(), [np.inf, np.inf, np.inf])
    dut = mut.PointRobot()
    np.testing.assert_array_equal(dut.control_lower(), [-np.inf, -np.inf])
    np.testing.assert_array_equal(dut.control_upper(), [np.inf, np.inf])


@pytest.mark.parametrize("model", sorted(MODELS))
def test_step_matches_closed_form(model):
    cls, closed_form = MODELS[model]
    h = 0.2
    dut = cls(mut.RobotParams(time_step=h))
    x_vars, u_vars, x_next = mut.discrete_step_expressions(dut)
    assert [v.get_name() for v in x_vars] == list(dut.STATE_NAMES)
    assert [v.get_name() for v in u_vars] == list(dut.INPUT_NAMES)
    assert all(isinstance(v, Variable) for v in (*x_vars, *u_vars))
    assert x_next.shape == (3,) and all(isinstance(e, Expression) for e in x_next)

    rng = np.random.default_rng(1234)
    for x, u in random_pairs(rng, dut.num_inputs()):
        expected = closed_form(x, u, h)
        float_step = mut.step(dut, x, u)
        np.testing.assert_allclose(float_step, expected, rtol=0, atol=ATOL_DYN)
        symbolic_step = evaluate(x_next, x_vars, x, u_vars, u)
        np.testing.assert_allclose(symbolic_step, float_step, rtol=0, atol=ATOL_SYM)
        np.testing.assert_allclose(symbolic_step, expected, rtol=0, atol=ATOL_SYM)


@pytest.mark.parametrize("model", ["body_velocity", "point"])
def test_continuous_time_step_override(model):
    cls, closed_form = MODELS[model]
    dut = cls(mut.RobotParams(time_step=0.1))
    x, u = np.array([0.3, -0.1, 0.7]), np.full(dut.num_inputs(), 0.5)
    x_vars, u_vars, x_next = mut.discrete_step_expressions(dut, time_step=0.4)
    expected = closed_form(x, u, 0.4)
    np.testing.assert_allclose(evaluate(x_next, x_vars, x, u_vars, u), expected, atol=ATOL_SYM)
    np.testing.assert_allclose(mut.step(dut, x, u, time_step=0.4), expected, atol=ATOL_DYN)


def test_discrete_time_step_must_match_period():
    dut = mut.DctRobot(mut.RobotParams(time_step=0.1))
    mut.discrete_step_expressions(dut, time_step=0.1)
    with pytest.raises(ValueError, match="time_step"):
        mut.discrete_step_expressions(dut, time_step=0.2)
    with pytest.raises(ValueError, match="time_step"):
        mut.step(dut, START, np.zeros(3), time_step=0.2)


def test_step_rejects_bad_sizes_and_foreign_systems():
    dut = mut.PointRobot()
    with pytest.raises(ValueError, match="u must have 2"):
        mut.step(dut, START, np.zeros(3))
    with pytest.raises(ValueError, match="x must have 3"):
        mut.step(dut, np.zeros(2), np.zeros(2))
    from pydrake.systems.primitives import Integrator

    with pytest.raises(TypeError):
        mut.discrete_step_expressions(Integrator(3))


@pytest.mark.parametrize("model", sorted(MODELS))
def test_scalar_conversion(model):
    cls, _ = MODELS[model]
    template = {
        "dct": mut.DctRobot_,
        "body_velocity": mut.BodyVelocityRobot_,
        "point": mut.PointRobot_,
    }[model]
    assert cls is template[float]
    params = mut.RobotParams(time_step=0.3, lower=(-1.0,) * 3 if model != "point" else None)
    dut = cls(params)
    ad = dut.ToAutoDiffXd()
    sym = dut.ToSymbolic()
    assert isinstance(ad, template[AutoDiffXd])
    assert isinstance(sym, template[Expression])
    assert ad.params() == params and sym.params() == params
    assert sym.ToAutoDiffXd().params() == params
    np.testing.assert_array_equal(ad.control_lower(), dut.control_lower())

    # The converted systems compute the same step as the float one.
    x, u = np.array([0.2, -0.4, 1.1]), np.linspace(-0.5, 0.5, dut.num_inputs())
    expected = mut.step(dut, x, u)
    np.testing.assert_allclose(mut.step(ad, x, u), expected, atol=ATOL_DYN)
    np.testing.assert_allclose(mut.step(sym, x, u), expected, atol=ATOL_DYN)
    x_vars, u_vars, x_next = mut.discrete_step_expressions(sym)
    np.testing.assert_allclose(evaluate(x_next, x_vars, x, u_vars, u), expected, atol=ATOL_SYM)


def test_dct_autodiff_jacobian():
    dut = mut.DctRobot().ToAutoDiffXd()
    x, u = np.array([0.2, -0.4, 1.1]), np.array([0.3, -0.2, 0.5])
    xu = InitializeAutoDiff(np.concatenate([x, u])).reshape(-1)
    context = dut.CreateDefaultContext()
    context.get_mutable_discrete_state_vector().SetFromVector(xu[:3])
    dut.get_input_port(0).FixValue(context, xu[3:])
    x_next = dut.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    jac = ExtractGradient(x_next)

    # Central differences of the closed form.
    eps = 1e-6
    fd = np.zeros((3, 6))
    for i in range(6):
        dz = np.zeros(6)
        dz[i] = eps
        z_plus, z_minus = np.concatenate([x, u]) + dz, np.concatenate([x, u]) - dz
        fd[:, i] = (
            closed_form_dct(z_plus[:3], z_plus[3:]) - closed_form_dct(z_minus[:3], z_minus[3:])
        ) / (2 * eps)
    # Central differences with eps = 1e-6 are accurate to ~eps^2 plus ~1e-10 round-off.
    np.testing.assert_allclose(jac, fd, atol=1e-8)


TRAJOPT_CASES = {
    # model: (params, goal)
    "dct": (mut.RobotParams(time_step=0.1, lower=(-0.2, -0.2, -0.3), upper=(0.2, 0.2, 0.3)), GOAL),
    "body_velocity": (
        mut.RobotParams(time_step=0.1, lower=(-1.0, -1.0, -1.0), upper=(1.0, 1.0, 1.0)),
        GOAL,
    ),
    "point": (mut.RobotParams(time_step=0.1, lower=(-1.0, -1.0), upper=(1.0, 1.0)), GOAL_POINT),
}


@pytest.mark.parametrize("model", sorted(TRAJOPT_CASES))
def test_direct_transcription(model):
    solver = SnoptSolver()
    if not solver.available() or not solver.enabled():
        pytest.skip("SNOPT is not available in this Drake build")
    params, goal = TRAJOPT_CASES[model]
    dut = mut.make_robot(model, params)
    context = dut.CreateDefaultContext()
    if dut.is_discrete():
        dt = DirectTranscription(dut, context, NUM_SAMPLES)
    else:
        dt = DirectTranscription(
            dut,
            context,
            NUM_SAMPLES,
            fixed_time_step=DirectTranscription.TimeStep(params.time_step),
        )
    prog = dt.prog()
    u = dt.input()
    for k in range(NUM_SAMPLES):
        prog.AddBoundingBoxConstraint(dut.control_lower(), dut.control_upper(), dt.input(k))
    prog.AddBoundingBoxConstraint(START, START, dt.initial_state())
    prog.AddBoundingBoxConstraint(goal, goal, dt.final_state())
    # Summed in Python rather than with u.dot(u): numpy object-array ufuncs report spurious
    # "invalid value" warnings from the floating-point flags symbolic arithmetic leaves set.
    dt.AddRunningCost(sum(ui * ui for ui in u))

    result = solver.Solve(prog)
    assert result.is_success(), result.get_solution_result()

    inputs = dt.GetInputSamples(result)  # shape (num_inputs, NUM_SAMPLES)
    assert np.all(inputs >= dut.control_lower()[:, None] - ATOL_TRAJOPT)
    assert np.all(inputs <= dut.control_upper()[:, None] + ATOL_TRAJOPT)
    x = START.copy()
    for k in range(NUM_SAMPLES - 1):
        x = mut.step(dut, x, inputs[:, k])
    np.testing.assert_allclose(x, goal, rtol=0, atol=ATOL_TRAJOPT)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"time_step": 0.0}, "time_step"),
        ({"time_step": -0.1}, "time_step"),
        ({"time_step": math.nan}, "time_step"),
        ({"time_step": math.inf}, "time_step"),
        ({"time_step": "fast"}, "time_step"),
        ({"lower": (-1.0, -1.0)}, "lower"),
        ({"upper": (1.0, 1.0, 1.0, 1.0)}, "upper"),
        ({"lower": (-1.0, math.nan, -1.0)}, "lower"),
        ({"upper": (1.0, 1.0, math.nan)}, "upper"),
        ({"lower": (np.inf, -1.0, -1.0)}, "lower"),
        ({"upper": (-np.inf, 1.0, 1.0)}, "upper"),
        ({"lower": (0.0, 2.0, 0.0), "upper": (1.0, 1.0, 1.0)}, "lower"),
    ],
)
def test_invalid_params(kwargs, field):
    params = mut.RobotParams(**kwargs)
    with pytest.raises(ValueError, match=field):
        mut.DctRobot(params)
    with pytest.raises(ValueError, match=field):
        mut.make_robot("body_velocity", params)


def test_params_type_checked():
    with pytest.raises(TypeError, match="RobotParams"):
        mut.PointRobot({"time_step": 0.1})


def test_make_robot():
    assert mut.MODEL_NAMES == ("dct", "body_velocity", "point")
    params = mut.RobotParams(time_step=0.05)
    assert isinstance(mut.make_robot("dct", params), mut.DctRobot)
    assert isinstance(mut.make_robot("body_velocity", params), mut.BodyVelocityRobot)
    point = mut.make_robot("point", params)
    assert isinstance(point, mut.PointRobot)
    assert point.params() is params
    assert mut.make_robot("dct").params() == mut.RobotParams()


@pytest.mark.parametrize("name", ["unicycle", "DCT", "", None])
def test_make_robot_unknown_name(name):
    with pytest.raises(ValueError) as excinfo:
        mut.make_robot(name, mut.RobotParams())
    message = str(excinfo.value)
    for allowed in mut.MODEL_NAMES:
        assert allowed in message
