"""Terminal phase of the planning loop: an exact final turn in place.

A robot whose position is within ``planner.goal_tolerance`` of the goal but whose heading is
not within ``planner.goal_angle_tolerance`` has reached the goal's position: the overlap-
penalised receding-horizon cost weighs the heading lightly, and the robot can stop there. This
module finishes such a plan with a turn in place driven through the robot system's own step
(``mdmp_drake.systems.step``): the control that changes the heading alone (found by probing
the system, so any model that can turn in place qualifies), clipped to the control limits, and
every intermediate heading checked against fixed geometry and the walls. A model that cannot
turn in place (the point robot keeps its heading) gets an explicit cause instead.
"""

import dataclasses as dc
import math
from collections.abc import Callable

import numpy as np

from mdmp_drake.geometry import wrap_angle
from mdmp_drake.systems import step
from mdmp_drake.wording import counted

#: Size of the probing control (input units): small so that a nonlinear model stays in its
#: linear range, large enough that the heading change is well above rounding.
PROBE = 1e-3
#: Largest position change (m) of a probing step that still counts as a turn in place; a model
#: whose turn moves the robot by more is not turning in place.
IN_PLACE_TOL = 1e-12
#: Heading error (rad) at which the final turn stops: the system's step is linear in the turn
#: input for the bundled models, so the last step lands on the goal heading to rounding.
HEADING_TOL = 1e-9


@dc.dataclass(frozen=True)
class TurnInput:
    """The input that turns the robot in place: its index and the heading rate (rad per unit
    input per step)."""

    index: int
    rate: float


@dc.dataclass
class Turn:
    """A final turn in place: the states after each step (the start excluded), the controls,
    whether it reached the goal heading, and why not."""

    states: list[np.ndarray]
    controls: list[np.ndarray]
    ok: bool
    message: str


def turn_input(system, x: np.ndarray) -> TurnInput | None:
    """The input of ``system`` that changes the heading at x without moving the robot (all
    other inputs zero), or None when no input does so within the control limits."""
    lo, hi = system.control_lower(), system.control_upper()
    n = system.num_inputs()
    if np.any(lo > 0.0) or np.any(hi < 0.0):
        return None  # the other inputs cannot be held at zero
    for i in range(n):
        if lo[i] == 0.0 and hi[i] == 0.0:
            continue
        u = np.zeros(n)
        u[i] = PROBE
        nxt = step(system, x, u)
        moved = math.hypot(nxt[0] - x[0], nxt[1] - x[1])
        dtheta = float(nxt[2] - x[2])
        if moved <= IN_PLACE_TOL and abs(dtheta) > 0.0:
            return TurnInput(i, dtheta / PROBE)
    return None


def heading_fixed(system, x: np.ndarray) -> bool:
    """Whether no input of ``system`` changes the heading at x (each probed alone)."""
    n = system.num_inputs()
    for i in range(n):
        u = np.zeros(n)
        u[i] = PROBE
        if step(system, x, u)[2] != x[2]:
            return False
    return True


def turn_steps(system, x: np.ndarray, goal_heading: float) -> int | None:
    """Steps of the shorter turn in place from x to ``goal_heading`` at the turn input's limit,
    fixed geometry aside (``final_turn`` checks it); None when the model cannot turn in place."""
    ti = turn_input(system, x)
    if ti is None:
        return None
    err = wrap_angle(goal_heading - x[2])
    if abs(err) <= HEADING_TOL:
        return 0
    limit = system.control_upper()[ti.index] if err / ti.rate > 0 else \
        -system.control_lower()[ti.index]
    if limit <= 0.0:
        return None
    return math.ceil(abs(err) / (abs(ti.rate) * limit) - 1e-9)


def turn_sweep_clear(x: np.ndarray, heading: float, spacing: float,
                     clear: Callable[[np.ndarray], bool]) -> float | None:
    """Check the headings between x[2] and ``heading`` at most ``spacing`` rad apart with
    ``clear``; returns the first blocked heading, or None when the whole sweep is clear."""
    span = heading - float(x[2])
    n = max(1, math.ceil(abs(span) / spacing))
    for j in range(1, n + 1):
        pose = np.array([x[0], x[1], x[2] + span * j / n])
        if not clear(pose):
            return float(pose[2])
    return None


def final_turn(system, x: np.ndarray, goal_heading: float, *, max_steps: int, spacing: float,
               clear: Callable[[np.ndarray], bool]) -> Turn:
    """Turn the robot at x in place to ``goal_heading`` through the system's own step.

    The shorter way round is tried first, then the longer one when fixed geometry blocks it.
    Every step's control respects the system's limits; the headings swept between steps are
    checked with ``clear`` at most ``spacing`` rad apart.

    Args:
        system: the robot LeafSystem (float).
        x: the current state, at the goal's position.
        goal_heading: the goal's heading (rad).
        max_steps: the most steps the turn may take.
        spacing: the largest heading change (rad) between two checks of ``clear``.
        clear: whether the robot at a pose is clear of fixed geometry and the walls.
    """
    x = np.asarray(x, float)
    ti = turn_input(system, x)
    if ti is None:
        return Turn([], [], False, "the robot model cannot turn in place within its control "
                    "limits (no input changes the heading alone)")
    short = wrap_angle(goal_heading - x[2])
    blocked = []
    for delta in (short, short - math.copysign(2 * math.pi, short)):
        hit = turn_sweep_clear(x, float(x[2] + delta), spacing, clear)
        if hit is None:
            return _turn_steps(system, x, float(x[2] + delta), ti, max_steps)
        blocked.append(f"{hit:.3f}")
    return Turn([], [], False, "fixed geometry or the walls block the final turn in place "
                f"both ways (at headings {' and '.join(blocked)} rad)")


def _turn_steps(system, x: np.ndarray, target: float, ti: TurnInput, max_steps: int) -> Turn:
    """The steps of a clear turn from x to the (unwrapped) heading ``target``."""
    lo, hi = system.control_lower()[ti.index], system.control_upper()[ti.index]
    start = float(x[2])
    states, controls = [], []
    for _ in range(max_steps):
        err = target - x[2]
        if abs(err) <= HEADING_TOL:
            break
        u = np.zeros(system.num_inputs())
        u[ti.index] = float(np.clip(err / ti.rate, lo, hi))
        if u[ti.index] == 0.0:
            return Turn(states, controls, False, "the turn input's limits do not allow turning "
                        f"towards the goal heading ({err:+.3f} rad left)")
        x = np.asarray(step(system, x, u), float)
        states.append(x.copy())
        controls.append(u)
    left = target - x[2]
    if abs(left) > HEADING_TOL:
        return Turn(states, controls, False, f"the final turn in place needs more than the "
                    f"{counted(max_steps, 'step')} left under planner.max_steps "
                    f"({left:+.3f} rad left)")
    return Turn(states, controls, True, f"final turn in place of {target - start:+.3f} rad "
                f"in {counted(len(states), 'step')}")
