"""Planar mobile-robot dynamics as scalar-convertible Drake LeafSystems.

Every model has the planar pose state ``(x, y, theta)`` (metres, metres, radians), a
single vector input port named ``"u"`` and a single vector output port named ``"x"`` that
reports the full state. All three systems are ``TemplateSystem`` templates instantiated for
``float``, ``AutoDiffXd`` and ``Expression``, so they can be converted with
``ToAutoDiffXd()`` / ``ToSymbolic()`` and used directly by Drake's trajectory optimizers.

Models:
    * :data:`DctRobot` -- discrete-time, input ``(D, C, T)``: down-range and cross-range
      displacement (metres) and turn (radians) per control interval.
    * :data:`BodyVelocityRobot` -- continuous-time unicycle with lateral slip, input
      ``(u, v, omega)``: body-frame forward / lateral velocity (m/s) and yaw rate (rad/s).
    * :data:`PointRobot` -- continuous-time holonomic single integrator, input
      ``(vx, vy)``: world-frame velocity (m/s); the heading is constant.

The module also provides :func:`discrete_step_expressions` (one step of any of the models
as symbolic expressions, extracted from the LeafSystem itself), :func:`step` (the same step
evaluated in floating point) and the factory :func:`make_robot`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from pydrake.autodiffutils import AutoDiffXd
from pydrake.math import cos, sin
from pydrake.symbolic import Expression, Variable
from pydrake.systems.framework import LeafSystem_
from pydrake.systems.scalar_conversion import TemplateSystem

__all__ = [
    "DEFAULT_LIMITS",
    "MODEL_INPUTS",
    "MODEL_NAMES",
    "BodyVelocityRobot",
    "BodyVelocityRobot_",
    "DctRobot",
    "DctRobot_",
    "PointRobot",
    "PointRobot_",
    "RobotParams",
    "discrete_step_expressions",
    "make_robot",
    "step",
]

_STATE_NAMES = ("x", "y", "theta")


@dataclass(frozen=True)
class RobotParams:
    """Parameters shared by all robot models.

    Attributes:
        time_step: Time step h of one control interval, in seconds. For a discrete model
            this is the period of its discrete update; for a continuous model it is the
            sampling interval a planner (and :func:`step`) uses to discretize it.
        lower: Lower control bounds, one per input, in the units of the model's inputs
            (``-inf`` allowed, ``+inf`` and NaN are not); ``None`` means unbounded below.
        upper: Upper control bounds, one per input, in the units of the model's inputs
            (``+inf`` allowed, ``-inf`` and NaN are not); ``None`` means unbounded above.
            Where both are given, ``lower <= upper`` elementwise.
    """

    time_step: float = 0.1
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None


def _validate_params(params: RobotParams, *, num_inputs: int) -> RobotParams:
    """Checks ``params`` against a model with ``num_inputs`` inputs.

    Args:
        params: The parameters to check.
        num_inputs: Number of control inputs of the model the parameters are for.

    Returns:
        ``params`` itself, when valid.

    Raises:
        TypeError: If ``params`` is not a :class:`RobotParams`.
        ValueError: If a field is invalid; the message names the field.
    """
    if not isinstance(params, RobotParams):
        raise TypeError(f"params must be a RobotParams, got {type(params).__name__}")
    try:
        h = float(params.time_step)
    except (TypeError, ValueError):
        raise ValueError(
            f"time_step must be a finite number > 0 s, got {params.time_step!r}"
        ) from None
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"time_step must be a finite number > 0 s, got {params.time_step!r}")
    bounds = {}
    for name in ("lower", "upper"):
        value = getattr(params, name)
        if value is None:
            continue
        try:
            array = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ValueError(f"{name} must be a sequence of numbers, got {value!r}") from None
        if array.shape != (num_inputs,):
            raise ValueError(f"{name} must have one entry per input ({num_inputs}), got {value!r}")
        if np.any(np.isnan(array)):
            raise ValueError(f"{name} must not contain NaN, got {value!r}")
        bounds[name] = array
    if "lower" in bounds and "upper" in bounds:
        bad = np.flatnonzero(bounds["lower"] > bounds["upper"])
        if bad.size:
            raise ValueError(
                f"lower must be <= upper elementwise; violated at input index(es) "
                f"{bad.tolist()}: lower={params.lower!r}, upper={params.upper!r}"
            )
    if "lower" in bounds and np.any(bounds["lower"] == np.inf):
        raise ValueError(f"lower must not contain +inf, got {params.lower!r}")
    if "upper" in bounds and np.any(bounds["upper"] == -np.inf):
        raise ValueError(f"upper must not contain -inf, got {params.upper!r}")
    return params


class _RobotMixin:
    """Accessors shared by the robot LeafSystems (mixed in ahead of ``LeafSystem_[T]``).

    Subclasses define the class attributes ``INPUT_NAMES`` and ``DISCRETE`` and store the
    validated parameters in ``self._params``.
    """

    STATE_NAMES: tuple[str, ...] = _STATE_NAMES
    INPUT_NAMES: tuple[str, ...] = ()
    DISCRETE: bool = False
    _params: RobotParams

    def params(self) -> RobotParams:
        """Returns the (immutable) parameters this system was built with."""
        return self._params

    def num_inputs(self) -> int:
        """Returns the number of control inputs (size of input port ``"u"``)."""
        return len(self.INPUT_NAMES)

    def num_states(self) -> int:
        """Returns the number of state variables (size of output port ``"x"``)."""
        return len(self.STATE_NAMES)

    def is_discrete(self) -> bool:
        """Returns True for a discrete-time model, False for a continuous-time one."""
        return self.DISCRETE

    def time_step(self) -> float:
        """Returns the control interval h, in seconds."""
        return float(self._params.time_step)

    def control_lower(self) -> np.ndarray:
        """Returns the lower control bounds (input units), ``-inf`` where unbounded."""
        if self._params.lower is None:
            return np.full(self.num_inputs(), -np.inf)
        return np.asarray(self._params.lower, dtype=float).copy()

    def control_upper(self) -> np.ndarray:
        """Returns the upper control bounds (input units), ``+inf`` where unbounded."""
        if self._params.upper is None:
            return np.full(self.num_inputs(), np.inf)
        return np.asarray(self._params.upper, dtype=float).copy()


def _init_robot(system, T, params: RobotParams | None, converter) -> None:
    """The construction shared by the robot templates: the LeafSystem, the validated
    parameters and the input port ``"u"``."""
    LeafSystem_[T].__init__(system, converter=converter)
    system._params = _validate_params(params if params is not None else RobotParams(),
                                      num_inputs=len(system.INPUT_NAMES))
    system.DeclareVectorInputPort("u", len(system.INPUT_NAMES))


def _construct_copy(self, other, converter=None):
    """The scalar-conversion copy of any robot template: the same parameters."""
    type(self)._construct(self, other.params(), converter=converter)


def _dct_next_state(x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """One step of the down-range / cross-range / turn model, for any scalar type.

    Args:
        x: State ``(x, y, theta)`` in (m, m, rad).
        u: Input ``(D, C, T)`` in (m, m, rad).

    Returns:
        The next state ``(x, y, theta)`` in (m, m, rad).
    """
    px, py, theta = x[0], x[1], x[2]
    d, c, t = u[0], u[1], u[2]
    heading_d = theta + t / 2.0
    heading_c = theta + (t + math.pi) / 2.0
    return np.array(
        [
            px + d * cos(heading_d) + c * cos(heading_c),
            py + d * sin(heading_d) + c * sin(heading_c),
            theta + t,
        ]
    )


@TemplateSystem.define("DctRobot_")
def DctRobot_(T):
    """Discrete-time robot with down-range / cross-range / turn inputs.

    State ``(x, y, theta)`` in (m, m, rad); input ``(D, C, T)`` in (m, m, rad) applied over
    one update period ``h = params.time_step`` seconds::

        x+     = x + D cos(theta + T/2) + C cos(theta + (T + pi)/2)
        y+     = y + D sin(theta + T/2) + C sin(theta + (T + pi)/2)
        theta+ = theta + T
    """

    class Impl(_RobotMixin, LeafSystem_[T]):
        INPUT_NAMES = ("D", "C", "T")
        DISCRETE = True

        def _construct(self, params=None, converter=None):
            _init_robot(self, T, params, converter)
            state_index = self.DeclareDiscreteState(len(self.STATE_NAMES))
            self.DeclarePeriodicDiscreteUpdateEvent(
                period_sec=self.time_step(), offset_sec=0.0, update=self._update
            )
            self.DeclareStateOutputPort("x", state_index)

        _construct_copy = _construct_copy

        def _update(self, context, discrete_state):
            x = context.get_discrete_state_vector().CopyToVector()
            u = self.get_input_port(0).Eval(context)
            discrete_state.get_mutable_vector().SetFromVector(_dct_next_state(x, u))

    return Impl


@TemplateSystem.define("BodyVelocityRobot_")
def BodyVelocityRobot_(T):
    """Continuous-time robot driven by body-frame velocities.

    State ``(x, y, theta)`` in (m, m, rad); input ``(u, v, omega)`` in (m/s, m/s, rad/s)::

        x'     = u cos(theta) - v sin(theta)
        y'     = u sin(theta) + v cos(theta)
        theta' = omega
    """

    class Impl(_RobotMixin, LeafSystem_[T]):
        INPUT_NAMES = ("u", "v", "omega")
        DISCRETE = False

        def _construct(self, params=None, converter=None):
            _init_robot(self, T, params, converter)
            state_index = self.DeclareContinuousState(len(self.STATE_NAMES))
            self.DeclareStateOutputPort("x", state_index)

        _construct_copy = _construct_copy

        def DoCalcTimeDerivatives(self, context, derivatives):
            x = context.get_continuous_state_vector().CopyToVector()
            u = self.get_input_port(0).Eval(context)
            theta = x[2]
            c, s = cos(theta), sin(theta)
            xdot = np.array([u[0] * c - u[1] * s, u[0] * s + u[1] * c, u[2]])
            derivatives.get_mutable_vector().SetFromVector(xdot)

    return Impl


@TemplateSystem.define("PointRobot_")
def PointRobot_(T):
    """Continuous-time holonomic single integrator with a constant heading.

    State ``(x, y, theta)`` in (m, m, rad); input ``(vx, vy)`` in (m/s, m/s)::

        x' = vx,  y' = vy,  theta' = 0
    """

    class Impl(_RobotMixin, LeafSystem_[T]):
        INPUT_NAMES = ("vx", "vy")
        DISCRETE = False

        def _construct(self, params=None, converter=None):
            _init_robot(self, T, params, converter)
            state_index = self.DeclareContinuousState(len(self.STATE_NAMES))
            self.DeclareStateOutputPort("x", state_index)

        _construct_copy = _construct_copy

        def DoCalcTimeDerivatives(self, context, derivatives):
            u = self.get_input_port(0).Eval(context)
            xdot = np.array([u[0], u[1], T(0.0)], dtype=object)
            derivatives.get_mutable_vector().SetFromVector(xdot)

    return Impl


DctRobot = DctRobot_[None]
BodyVelocityRobot = BodyVelocityRobot_[None]
PointRobot = PointRobot_[None]

_TEMPLATES = {
    "dct": DctRobot_,
    "body_velocity": BodyVelocityRobot_,
    "point": PointRobot_,
}

#: Model names accepted by :func:`make_robot`.
MODEL_NAMES: tuple[str, ...] = tuple(_TEMPLATES)
#: Number of control inputs of each model.
MODEL_INPUTS: dict[str, int] = {name: len(t[float].INPUT_NAMES) for name, t in _TEMPLATES.items()}
#: Default control bounds (lower, upper) per model, in the model's input units, used when a
#: scene gives none.
DEFAULT_LIMITS: dict[str, tuple[list[float], list[float]]] = {
    "dct": ([-0.1, -0.05, -0.3], [0.1, 0.05, 0.3]),
    "body_velocity": ([-1.0, -0.5, -1.5], [1.0, 0.5, 1.5]),
    "point": ([-1.0, -1.0], [1.0, 1.0]),
}


def make_robot(model: str, params: RobotParams | None = None) -> Any:
    """Builds a float robot system by model name.

    Args:
        model: One of :data:`MODEL_NAMES`: ``"dct"``, ``"body_velocity"`` or ``"point"``.
        params: Model parameters; ``None`` uses ``RobotParams()`` (h = 0.1 s, unbounded).

    Returns:
        A new ``DctRobot``, ``BodyVelocityRobot`` or ``PointRobot`` instance.

    Raises:
        ValueError: If ``model`` is not an allowed name (the message lists them), or if
            ``params`` is invalid.
    """
    try:
        template = _TEMPLATES[model]
    except (KeyError, TypeError):
        raise ValueError(
            f"unknown robot model {model!r}; allowed names: {', '.join(MODEL_NAMES)}"
        ) from None
    return template[float](params)


def _template_of(system) -> Any:
    """Returns the robot template that ``system`` instantiates, or None for another system."""
    for template in _TEMPLATES.values():
        if template.is_subclass_of_instantiation(type(system)):
            return template
    return None


def _check_robot_interface(system) -> None:
    """A robot system, this module's or a user's, must offer the planner's interface."""
    if not isinstance(system, LeafSystem_[float] | LeafSystem_[AutoDiffXd]
                      | LeafSystem_[Expression]):
        raise TypeError(f"expected a Drake LeafSystem, got {type(system).__name__}")
    missing = [m for m in ("is_discrete", "time_step", "num_inputs")
               if not callable(getattr(system, m, None))]
    if missing:
        raise TypeError(f"{type(system).__name__} lacks the robot methods {missing} "
                        "(see mdmp_drake.systems.robots for the interface)")


def _num_states(system) -> int:
    context = system.CreateDefaultContext()
    if system.is_discrete():
        return context.get_discrete_state_vector().size()
    return context.num_continuous_states()


def _names(system, attr: str, n: int, prefix: str) -> tuple[str, ...]:
    names = getattr(system, attr, None)
    return tuple(names) if names is not None else tuple(f"{prefix}{i}" for i in range(n))


def _resolve_time_step(system, time_step: float | None) -> float:
    """Returns the step length (s) for one step of ``system``.

    Raises:
        ValueError: If ``time_step`` is not a finite positive number, or if it is given
            for a discrete system and differs from that system's update period.
    """
    period = system.time_step()
    if time_step is None:
        return period
    h = float(time_step)
    if not (math.isfinite(h) and h > 0.0):
        raise ValueError(f"time_step must be a finite number > 0 s, got {time_step!r}")
    if system.is_discrete() and h != period:
        raise ValueError(
            f"time_step={time_step!r} differs from the discrete update period {period!r} s; "
            "a discrete system can only be stepped by its own period"
        )
    return h


def _one_step(system, context, x, u, h: float) -> np.ndarray:
    """Sets state ``x`` and input ``u`` on ``context`` and returns one step of ``system``."""
    system.get_input_port(0).FixValue(context, u)
    if system.is_discrete():
        context.get_mutable_discrete_state_vector().SetFromVector(x)
        return system.EvalUniquePeriodicDiscreteUpdate(context).get_vector().CopyToVector()
    context.get_mutable_continuous_state_vector().SetFromVector(x)
    xdot = system.EvalTimeDerivatives(context).CopyToVector()
    # Scalar-by-scalar on purpose: numpy's object-array ufuncs check the floating-point status
    # flags afterwards, and symbolic arithmetic can leave FE_INVALID set, which would surface
    # as spurious "invalid value encountered" RuntimeWarnings.
    return np.array([xi + h * di for xi, di in zip(x, xdot, strict=True)])


def discrete_step_expressions(
    system, *, time_step: float | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Extracts one step of ``system`` as symbolic expressions.

    The dynamics are evaluated by the LeafSystem itself on a symbolic (``Expression``)
    instance: for a discrete system, the periodic update
    (``EvalUniquePeriodicDiscreteUpdate``); for a continuous system, one explicit-Euler
    step ``x + h * f(x, u)`` with ``f`` from ``EvalTimeDerivatives``.

    Args:
        system: A robot system of any scalar type (a symbolic one is used as is; others
            are converted with ``ToSymbolic()``).
        time_step: Euler step h in seconds for a continuous system; defaults to
            ``params().time_step``. For a discrete system it must be ``None`` or equal to
            the update period.

    Returns:
        ``(x_vars, u_vars, x_next)``: arrays of ``pydrake.symbolic.Variable`` for the state
        (named as ``STATE_NAMES``) and the input (named as ``INPUT_NAMES``), and an array of
        ``pydrake.symbolic.Expression`` giving the next state in terms of them.

    Raises:
        TypeError: If ``system`` is not a robot system of this module.
        ValueError: If ``time_step`` is invalid for ``system``.
    """
    _check_robot_interface(system)
    h = _resolve_time_step(system, time_step)
    symbolic = (system if isinstance(system, LeafSystem_[Expression])
                else system.ToSymbolic())
    n_x = _num_states(symbolic)
    x_names = _names(symbolic, "STATE_NAMES", n_x, "x")
    u_names = _names(symbolic, "INPUT_NAMES", symbolic.get_input_port(0).size(), "u")
    x_vars = np.array([Variable(name) for name in x_names], dtype=object)
    u_vars = np.array([Variable(name) for name in u_names], dtype=object)
    x_exprs = np.array([Expression(v) for v in x_vars], dtype=object)
    u_exprs = np.array([Expression(v) for v in u_vars], dtype=object)
    context = symbolic.CreateDefaultContext()
    x_next = _one_step(symbolic, context, x_exprs, u_exprs, h)
    x_next = np.array(
        [e if isinstance(e, Expression) else Expression(float(e)) for e in x_next], dtype=object
    )
    return x_vars, u_vars, x_next


def step(system, x, u, *, time_step: float | None = None) -> np.ndarray:
    """Evaluates one step of ``system`` in floating point.

    This is the same step as :func:`discrete_step_expressions` (the periodic update of a
    discrete system, or one explicit-Euler step of a continuous one), computed on a float
    context of the system.

    Args:
        system: A robot system (for an ``AutoDiffXd`` or ``Expression`` instance, an
            equivalent ``float`` instance is built from its ``params()``).
        x: State ``(x, y, theta)`` in (m, m, rad).
        u: Input, one entry per ``INPUT_NAMES``, in the model's input units.
        time_step: Euler step h in seconds for a continuous system; defaults to
            ``params().time_step``. For a discrete system it must be ``None`` or equal to
            the update period.

    Returns:
        The next state ``(x, y, theta)`` in (m, m, rad), as a float array.

    Raises:
        TypeError: If ``system`` is not a robot system of this module.
        ValueError: If ``x`` or ``u`` has the wrong size, or ``time_step`` is invalid.
    """
    _check_robot_interface(system)
    h = _resolve_time_step(system, time_step)
    if not isinstance(system, LeafSystem_[float]):
        template = _template_of(system)
        if template is None:
            raise TypeError(f"step() needs a float instance of {type(system).__name__}")
        system = template[float](system.params())
    x = np.asarray(x, dtype=float).reshape(-1)
    u = np.asarray(u, dtype=float).reshape(-1)
    n_x = _num_states(system)
    if x.shape != (n_x,):
        raise ValueError(f"x must have {n_x} entries, got shape {x.shape}")
    if u.shape != (system.num_inputs(),):
        raise ValueError(f"u must have {system.num_inputs()} entries, got shape {u.shape}")
    context = system.CreateDefaultContext()
    return np.asarray(_one_step(system, context, x, u, h), dtype=float)
