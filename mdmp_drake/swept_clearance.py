"""Per-step sample clearances of the joint polish for a robot that is not one centred disc.

Between two robot samples of a step the robot sweeps an area the samples do not see. With
samples s apart along a step whose translation is dt and rotation dtheta (poses interpolated
linearly in (x, y, theta), as the verifier reads the path), a robot point at radius rho moves
at most m = (|dt| + rho |dtheta|) / S between neighbouring samples (S samples per step), along
a path of that length: at the fraction a of the way it is within a m of where it was at the
first sample and (1 - a) m of where it is at the second, so every point the robot sweeps lies
within m / 2 of one of the two sample shapes. A robot whose samples are m / 2 + c clear of an
obstacle is c clear of it over the whole gap.

A disc shape (radius r, centre at c from the robot origin) gets a tighter gap. Take the first
sample's heading as 0 and let phi be the turn between the samples. The point of the disc at
c + u (|u| <= r) lies on the chord between its two sample positions up to
|e^{i a phi} - (1 - a) - a e^{i phi}| |c + u| <= (|c| + r) phi^2 / 8 (a function vanishing
at both ends whose second derivative is at most phi^2 in size), and the chord points of the
disc at the fraction a form a disc of radius at most r (the map (1 - a) R_0 + a R_phi scales by
at most 1) centred on the segment between the two sample centres, which are at most
l = m_t + |c| phi apart (m_t the translation between the samples). Every point within r of
that segment is within sqrt((l / 2)^2 + r^2) - r of one of the two sample discs (the farthest
is at the middle of the segment, r to the side), so the disc's gap is that plus
(|c| + r) phi^2 / 8, which for the disc covers of the L-shaped robot is a fraction of m / 2.

A bound from the largest step the system can take (``transcription.step_reach``,
``step_turn``) is 4.5 cm for the paper's L-shaped robot at two samples per step, although its
seed paths move far less in most steps (ias_lshape_heavy: median 1 cm and 0.007 rad). The joint
polish therefore bounds each step's motion near the seed's (a trust region, linear in the
states): |dt_k| <= rho_k (an octagon inside that disc) and |dtheta_k| <= tau_k, with
rho_k = |dt_k^0| / cos(pi / 8) + TRUST_SHIFT and tau_k = |dtheta_k^0| + TRUST_TURN, both capped
at the system's own step bounds; the step's sample clearance m_k / 2 then holds for every path
the program can return. The direction of each step stays free, so the path can still bend
around an obstacle. Clearances are rounded up to LEVEL so that steps share constraint objects.
"""

import math

import numpy as np
from pydrake.solvers import MathematicalProgram

from mdmp_drake.geometry import shape_extent
from mdmp_drake.scene import Disc, scaled

#: Slack (m) of a step's translation bound beyond the seed's. Tighter regions give smaller
#: clearances but hold the path nearer its seed: with (0.01 m, 0.02 rad) the final sum d of
#: ias_lshape_short was 2.537 (main: 2.402), with (0.01, 0.1) 2.295, with (0.05, 0.1) 2.220;
#: ias_lshape_heavy 2.058, 2.042 and 1.962 (main: 2.689), the last for 25 s more CPU.
TRUST_SHIFT = 0.05
#: Slack (rad) of a step's rotation bound beyond the seed's.
TRUST_TURN = 0.1
#: A step's motion within this (m or rad) of its trust bound binds there (``bound_steps``):
#: far above SNOPT's feasibility tolerance (1e-6), far below the slack TRUST_SHIFT, TRUST_TURN.
BOUND_TOL = 1e-4
#: Sample clearances are rounded up to a multiple of this (m).
LEVEL = 5e-4
#: Directions of the octagon that bounds a step's translation.
_OCTAGON = np.array([[math.cos(j * math.pi / 4), math.sin(j * math.pi / 4)] for j in range(4)])


def step_bounds(X0: np.ndarray, reach: float, turn: float, *,
                scale: float = math.inf) -> tuple[np.ndarray, np.ndarray]:
    """Per step of the seed path X0 (T + 1 states), the translation bound rho_k (m) and the
    rotation bound tau_k (rad) of the trust region (see the module docstring), capped at the
    system's ``reach`` and ``turn`` when those are finite; TRUST_SHIFT at the robot's
    ``scale`` (m, ``mdmp_drake.scale``; the default keeps it absolute)."""
    X0 = np.asarray(X0, float)
    dt = np.hypot(*np.diff(X0[:, :2], axis=0).T)
    dth = np.abs(np.diff(X0[:, 2]))
    rho = dt / math.cos(math.pi / 8) + scaled(TRUST_SHIFT, scale)
    tau = dth + TRUST_TURN
    if math.isfinite(reach):
        rho = np.minimum(rho, reach)
    if math.isfinite(turn):
        tau = np.minimum(tau, turn)
    return rho, tau


def bound_steps(X: np.ndarray, rho: np.ndarray, tau: np.ndarray, reach: float,
                turn: float, *, scale: float = math.inf) -> np.ndarray:
    """The steps of the path X (T + 1 states) whose motion reaches its trust bound
    (``add_step_bounds``: the octagon of rho_k, or tau_k) within BOUND_TOL (m at the robot's
    ``scale`` for the octagon, rad for tau_k), where that bound is tighter than the system's
    own (``reach``, ``turn``): a result bounded there could go further from a region centred
    on it."""
    X = np.asarray(X, float)
    dxy, dth = np.diff(X[:, :2], axis=0), np.abs(np.diff(X[:, 2]))
    face = np.abs(dxy @ _OCTAGON.T).max(axis=1)
    rho, tau = np.asarray(rho, float), np.asarray(tau, float)
    shift = (rho < reach) & (face >= rho * math.cos(math.pi / 8) - scaled(BOUND_TOL, scale))
    rotation = (tau < turn) & (dth >= tau - BOUND_TOL)
    return np.flatnonzero(shift | rotation)


def piece_gaps(geometry, rho: np.ndarray, tau: np.ndarray, samples) -> np.ndarray:
    """Per step, the gap between neighbouring samples (``samples`` per step, a number or one per
    step): the largest distance from a point the robot sweeps to the two samples' shapes (see
    the module docstring), the largest over the robot's shapes."""
    samples = np.broadcast_to(np.asarray(samples), np.shape(rho))
    if np.any(samples < 1):
        raise ValueError(f"samples per step must be at least 1, got {samples.min()}")
    shift, turn = np.asarray(rho, float) / samples, np.asarray(tau, float) / samples
    gaps = []
    for shape in geometry:
        if isinstance(shape, Disc):
            centre = math.hypot(shape.offset[0], shape.offset[1])
            chord = shift + centre * turn  # how far the disc's centre moves
            bow = (centre + shape.radius) * turn**2 / 8
            gaps.append(np.hypot(chord / 2, shape.radius) - shape.radius + bow)
        else:
            gaps.append((shift + shape_extent(shape) * turn) / 2)
    return np.max(gaps, axis=0)


def step_samples(geometry, rho: np.ndarray, tau: np.ndarray, gap: float, least: int,
                 most: int) -> np.ndarray:
    """Per step, the fewest samples in [least, most] whose gap (``piece_gaps``) is at most
    ``gap`` (``most`` where none is)."""
    if not 1 <= least <= most:
        raise ValueError(f"samples per step must satisfy 1 <= least <= most, got {least}, {most}")
    counts = np.full(np.shape(rho), most)
    for n in range(most - 1, least - 1, -1):
        counts[piece_gaps(geometry, rho, tau, n) <= gap] = n
    return counts


def sample_clearances(geometry, rho: np.ndarray, tau: np.ndarray, samples,
                      margin: float, *, scale: float = math.inf) -> np.ndarray:
    """Per step, the robot's clearance at its samples: the gap between them
    (``piece_gaps``) plus ``margin``, rounded up to LEVEL at the robot's ``scale`` (m; the
    default keeps it absolute: 0.5 mm would be a 1 mm robot's radius)."""
    gap = piece_gaps(geometry, rho, tau, samples) + margin
    level = scaled(LEVEL, scale)
    return np.ceil(gap / level) * level


def add_step_bounds(prog: MathematicalProgram, X: np.ndarray, rho: np.ndarray,
                    tau: np.ndarray, reach: float) -> list[list]:
    """|(x, y)_{k+1} - (x, y)_k| <= rho_k (an octagon inscribed in that disc: its faces at
    rho_k cos(pi / 8)) where rho_k < ``reach`` (the system's step bounds the others), and
    |theta_{k+1} - theta_k| <= tau_k, for every step k; the bindings of each step."""
    A = np.hstack([-_OCTAGON, _OCTAGON])  # rows n_j . ((x, y)_{k+1} - (x, y)_k)
    out = []
    for k in range(len(rho)):
        step = [prog.AddLinearConstraint(np.array([[-1.0, 1.0]]), [-tau[k]], [tau[k]],
                                         np.array([X[k, 2], X[k + 1, 2]]))]
        if rho[k] < reach:
            c = rho[k] * math.cos(math.pi / 8)
            step.append(prog.AddLinearConstraint(A, np.full(4, -c), np.full(4, c),
                                                 np.concatenate([X[k, :2], X[k + 1, :2]])))
        out.append(step)
    return out
