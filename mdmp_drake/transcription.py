"""Direct transcription of a robot system over N knots.

Used by the planning program (one receding-horizon step over L knots) and by the joint polish
(the whole path): the dynamics x_{k+1} = f(x_k, u_k) from the robot LeafSystem's own symbolic
step (``mdmp_drake.systems.discrete_step_expressions``), interpolated poses between knots, the
largest step length, and the clearance that covers the straight path between samples.
"""

import itertools

import numpy as np
from pydrake.solvers import MathematicalProgram

from mdmp_drake.geometry import sagitta
from mdmp_drake.systems import (
    BodyVelocityRobot_,
    DctRobot_,
    PointRobot_,
    discrete_step_expressions,
    step,
)
from mdmp_drake.world import centred_disc_radius


def add_dynamics(prog: MathematicalProgram, system, X: np.ndarray, U: np.ndarray) -> list:
    """One n_x-row constraint x_{k+1} - f(x_k, u_k) = 0 per step (n_x, n_u: the system's
    state and input sizes, the columns of X and U); returns the bindings."""
    xs, us, f = discrete_step_expressions(system)
    n_x, n_u = len(xs), len(us)
    if X.shape[1] != n_x or U.shape[1] != n_u:
        raise ValueError(f"{type(system).__name__} has {n_x} states and {n_u} inputs; the "
                         f"transcription has {X.shape[1]} and {U.shape[1]}")
    out = []
    for k in range(len(U)):
        sub = {xs[i]: X[k, i] for i in range(n_x)} | {us[j]: U[k, j] for j in range(n_u)}
        formulas = np.array([X[k + 1, i] - f[i].Substitute(sub) == 0 for i in range(n_x)])
        out.append(prog.AddConstraint(formulas))
    return out


def state_size(system) -> int:
    """The robot system's number of states (its pose (x, y, theta) first)."""
    context = system.CreateDefaultContext()
    if system.is_discrete():
        return context.get_discrete_state_vector().size()
    return context.num_continuous_states()


def add_interpolated_pose(prog: MathematicalProgram, P, Xa, Xb, a: float):
    """Ties the pose variables P to (1 - a) Xa + a Xb (a linear equality); its binding."""
    A = np.hstack([np.eye(3), -(1 - a) * np.eye(3), -a * np.eye(3)])
    return prog.AddLinearEqualityConstraint(A, np.zeros(3), np.concatenate([P, Xa, Xb]))


def control_bound(system) -> np.ndarray:
    """max(|lower|, |upper|) per input, with unbounded inputs taken as 1."""
    lo, hi = system.control_lower(), system.control_upper()
    bound = np.maximum(np.abs(lo), np.abs(hi))
    return np.where(np.isfinite(bound), bound, 1.0)


#: A step probed at the control box's corners that exceeds the input-bound formula of
#: ``step_reach`` / ``step_turn`` by more than this (relative) replaces it: that formula reads
#: the first two inputs as the planar velocity and the third as the turn rate, which a user's
#: system need not (a unicycle's (v, omega) turns by omega h with two inputs). The bundled
#: models (``BUNDLED``) are not probed: the formula is theirs exactly.
PROBE_RTOL = 1e-9
#: The robot templates of ``mdmp_drake.systems``, whose inputs the formula reads as they are.
BUNDLED = (DctRobot_, BodyVelocityRobot_, PointRobot_)
#: Inputs up to which the control box's corners (2^n of them) are probed.
PROBE_INPUTS = 6
#: Probed steps by system (``_probe``), the last PROBED_KEPT of them: each system is held so
#: that its id stays its own while it is there.
_PROBED: dict[tuple[int, float], tuple[object, float, float]] = {}
PROBED_KEPT = 32


def step_reach(system, time_step: float) -> float:
    """Largest planar distance (m) the robot covers in one step: from the first two inputs
    read as the planar velocity (or displacement for a discrete system), or the system's own
    step at the control box's corners where that is farther (``PROBE_RTOL``)."""
    planar = float(np.linalg.norm(control_bound(system)[:2]))
    formula = planar if system.is_discrete() else planar * time_step
    probed = _probe(system, time_step)[0]
    return probed if probed > formula * (1 + PROBE_RTOL) else formula


def step_turn(system, time_step: float) -> float:
    """Largest rotation (rad) in one step: from the third input read as the turn rate (0 for
    a robot with fewer than three inputs), or the system's own step at the control box's
    corners where that turns more (``PROBE_RTOL``)."""
    if system.num_inputs() <= 2:
        formula = 0.0
    else:
        h = 1.0 if system.is_discrete() else time_step
        formula = float(control_bound(system)[2]) * h
    probed = _probe(system, time_step)[1]
    return probed if probed > formula * (1 + PROBE_RTOL) else formula


def _probe(system, time_step: float) -> tuple[float, float]:
    """The largest planar distance and turn of the system's own step from the pose (0, 0, 0)
    (zero for further states) over the corners of its control box (``control_bound`` per
    input); (0, 0) for a system of more than PROBE_INPUTS inputs or a ``BUNDLED`` one."""
    if any(t.is_subclass_of_instantiation(type(system)) for t in BUNDLED):
        return 0.0, 0.0
    key = (id(system), float(time_step))
    if key not in _PROBED:
        n_u = system.num_inputs()
        reach = turn = 0.0
        if n_u <= PROBE_INPUTS:
            x0 = np.zeros(state_size(system))
            h = None if system.is_discrete() else time_step
            bound = control_bound(system)
            for signs in itertools.product((-1.0, 1.0), repeat=n_u):
                x1 = step(system, x0, bound * np.array(signs), time_step=h)
                reach = max(reach, float(np.hypot(x1[0], x1[1])))
                turn = max(turn, abs(float(x1[2])))
        if len(_PROBED) >= PROBED_KEPT:
            del _PROBED[next(iter(_PROBED))]
        _PROBED[key] = (system, reach, turn)
    return _PROBED[key][1:]


def sample_gap(geometry, spacing: float, *, other: float) -> float:
    """How far the straight path between two robot samples ``spacing`` apart strays from the
    samples' shapes: for one centred disc, the sagitta of that chord; otherwise ``other``."""
    r = centred_disc_radius(geometry)
    return sagitta(r, spacing) if r is not None else other
