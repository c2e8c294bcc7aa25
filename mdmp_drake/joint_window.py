"""The joint polish's window: the steps of the path it optimises, the rest held at the seed.

The joint polish moves the path where a displaced ("free") obstacle is near it; elsewhere the
optimum leaves the path where it is (ias_lshape_heavy: the path moves under 1 mm in 130 of its
235 steps), but every step still costs SNOPT its variables (state, controls, interpolated
poses) and its clearance samples. The window is the set of steps the program optimises:

1. near: the steps k whose seed knots (the robot at x_k^0 or x_{k+1}^0) come within
   m_k / 2 + OBSTACLE_MARGIN + WINDOW_REACH of a free obstacle at its seed displacement, with
   m_k = |dt_k^0| + R |dtheta_k^0| the largest motion of a robot point over the seed's step
   (R the robot's extent about its origin);
2. grown by WINDOW_PAD steps on each side, so that the path has room to bend and rejoin;
3. each run of window steps that ends inside the path is grown until the knot it ends on (held
   at the seed, ``pinned``) is clear of everything by the program's largest clearance plus
   WINDOW_CLEAR at the seed: that knot keeps its clearance constraint, which it must be able
   to satisfy; a held run of fewer than HOLD_LEAST steps joins the window;
4. after a solve, the held runs next to a pinned knot whose multiplier shows that it binds (the
   path wants to move there: doorway's whole path shifts by 0.2 m to pass the door) join the
   window, and the program is solved again (``mdmp_drake.joint``).

Soundness. A step outside the window is the seed's, at the seed's poses: it was clear of every
obstacle that does not move (the seed is a verified plan, and those obstacles are where they
were). A free obstacle may move towards it. Over a step interpolated linearly in (x, y, theta)
a robot point at radius rho <= R moves at most m_k along a path of that length, so every point
the robot sweeps lies within m_k / 2 of its shape at one of the two knots
(``mdmp_drake.swept_clearance``). A free obstacle whose displaced shape is at least
m_k / 2 + c from the robot at both knots of the step is therefore at least c from everything
the robot sweeps over it. ``steps_needed`` finds the steps outside the window that a result's
displacements bring closer than m_k / 2 + OBSTACLE_MARGIN + POLISH_SLACK; the joint polish solves
again with them in the window (as for its plants), so that a kept result never relies on a
step no constraint saw.
"""

import dataclasses as dc
import math

import numpy as np

from mdmp_drake.polish_program import OBSTACLE_MARGIN, POLISH_SLACK
from mdmp_drake.scene import scaled
from mdmp_drake.world import OBSTACLE, ROBOT, World, geometry_extent

#: Distance (m) beyond the seed step's own reach within which a free obstacle brings the step
#: into the window.
WINDOW_REACH = 0.05
#: Steps added on each side of the near steps.
WINDOW_PAD = 4
#: Clearance (m) beyond the program's largest that a pinned knot must have at the seed.
WINDOW_CLEAR = 0.01
#: Held runs of fewer steps join the window: they save little, and their pins bind more often
#: than not (ias_dct_few, sofa: 2-3 steps at the start or the goal).
HOLD_LEAST = 5
#: Distance (m) beyond the largest it looks for that a knot's distance query reaches, so that a
#: distance just past the threshold is not read as the cap.
CAP_PAD = 1e-3


def step_motion(X: np.ndarray, extent: float) -> np.ndarray:
    """Per step of the path X (T + 1 states), the largest motion m_k of a robot point within
    ``extent`` of the robot's origin: |dt_k| + extent |dtheta_k|."""
    X = np.asarray(X, float)
    return np.hypot(*np.diff(X[:, :2], axis=0).T) + extent * np.abs(np.diff(X[:, 2]))


def knot_distances(world: World, X: np.ndarray, d: dict[int, np.ndarray], cap: float,
                   only: set[int]) -> tuple[np.ndarray, np.ndarray]:
    """Per knot of X, the smallest distance from the robot of ``world`` (one copy) to the
    obstacles in ``only`` and to all the geometry it sees, with the obstacles at displacements
    ``d`` (by index), from one query per knot. Distances are capped at ``cap`` (nothing
    closer)."""
    world.reset_displacements()
    world.set_displacements({i: v for i, v in d.items() if i in world.obstacle_indices})
    to_only, to_any = np.full(len(X), float(cap)), np.full(len(X), float(cap))
    for k, pose in enumerate(np.asarray(X, float)):
        world.set_robot_pose(pose)
        for a, b, dist in world.pair_distances(cap):
            if a.kind != ROBOT:
                continue
            to_any[k] = min(to_any[k], dist)
            if b.kind == OBSTACLE and b.index in only:
                to_only[k] = min(to_only[k], dist)
    return to_only, to_any


def near_steps(free_dist: np.ndarray, motion: np.ndarray, reach: float, *,
               margin: float = OBSTACLE_MARGIN) -> set[int]:
    """The steps k with a knot closer than m_k / 2 + ``margin`` + ``reach`` to a free
    obstacle (``free_dist``: per knot, ``motion``: m_k per step; ``margin`` the polish's
    OBSTACLE_MARGIN at the robot's scale)."""
    knot = np.minimum(free_dist[:-1], free_dist[1:])
    return {int(k) for k in np.flatnonzero(knot < motion / 2 + margin + reach)}


def grow_window(steps: set[int], T: int, any_dist: np.ndarray, clear: float) -> set[int]:
    """``steps`` grown by WINDOW_PAD on each side, then each run grown until the knots it ends
    on inside the path (pinned) are at least ``clear`` from everything (``any_dist``)."""
    window = np.zeros(T, bool)
    for k in steps:
        window[max(0, k - WINDOW_PAD):min(T, k + WINDOW_PAD + 1)] = True
    changed = True
    while changed:
        changed = False
        for j in pinned_knots(window):
            if any_dist[j] < clear:
                if j > 0 and not window[j - 1]:
                    window[j - 1] = True
                if j < T and not window[j]:
                    window[j] = True
                changed = True
    steps = {int(k) for k in np.flatnonzero(window)}
    held = [k for k in range(T) if k not in steps]
    return steps | {k for k in held if len(held_runs({k}, steps, T)) < HOLD_LEAST}


def pinned_knots(window: np.ndarray) -> list[int]:
    """The knots held at the seed that end a run of window steps (``window``: per step),
    other than the start (x_0 is fixed anyway) and the goal knot x_T (its goal region)."""
    T = len(window)
    return [j for j in range(1, T) if window[j - 1] != window[j]]


def runs(steps: set[int]) -> list[tuple[int, int]]:
    """The window's runs of consecutive steps as knot ranges (a, b): steps a .. b - 1."""
    out: list[tuple[int, int]] = []
    for k in sorted(steps):
        if out and out[-1][1] == k:
            out[-1] = (out[-1][0], k + 1)
        else:
            out.append((k, k + 1))
    return out


def held_runs(knots: set[int], window: set[int], T: int) -> set[int]:
    """The held steps of the runs that end on the given pinned ``knots`` (outside
    ``window``)."""
    out: set[int] = set()
    for j in knots:
        for k, step in ((j - 1, -1), (j, 1)):
            while 0 <= k < T and k not in window:
                out.add(k)
                k += step
    return out


def steps_needed(world: World, X0: np.ndarray, d: dict[int, np.ndarray], window: set[int],
                 free: set[int], extent: float, *, scale: float = math.inf) -> set[int]:
    """The steps outside ``window`` (at the seed path X0) that a free obstacle at ``d`` comes
    closer to than m_k / 2 + OBSTACLE_MARGIN + POLISH_SLACK (see the module docstring), those
    lengths at the robot's ``scale`` (m, ``mdmp_drake.scale``; the default keeps them)."""
    motion = step_motion(X0, extent)
    outside = [k for k in range(len(motion)) if k not in window]
    if not outside:
        return set()
    margin, slack = scaled(OBSTACLE_MARGIN, scale), scaled(POLISH_SLACK, scale)
    cap = float(motion.max()) / 2 + margin + slack + scaled(CAP_PAD, scale)
    dist, _ = knot_distances(world, X0, d, cap, free)
    need = np.minimum(dist[:-1], dist[1:]) < motion / 2 + margin + slack
    return {k for k in outside if need[k]}


@dc.dataclass(frozen=True)
class SeedKnots:
    """What the seed's window is made of (``seed_knots``): per step the motion m_k, per knot
    the distances to the free obstacles and to everything, and the clearance a pinned knot
    needs."""

    motion: np.ndarray
    free_dist: np.ndarray
    any_dist: np.ndarray
    clear: float
    #: OBSTACLE_MARGIN and WINDOW_REACH (m) at the robot's scale.
    margin: float = OBSTACLE_MARGIN
    reach: float = WINDOW_REACH

    def window(self, also: set[int] = frozenset()) -> set[int]:
        """The window of the seed, with the steps ``also`` (see the module docstring)."""
        near = near_steps(self.free_dist, self.motion, self.reach,
                          margin=self.margin) | set(also)
        return grow_window(near, len(self.motion), self.any_dist, self.clear)


def seed_knots(world: World, X0: np.ndarray, seed_d: dict[int, np.ndarray], extent: float,
               clearance: float, *, scale: float = math.inf) -> SeedKnots:
    """The seed's (path X0, displacements ``seed_d`` by index; ``clearance`` the program's
    largest) ``SeedKnots``, from one distance query per knot; WINDOW_CLEAR, OBSTACLE_MARGIN and
    WINDOW_REACH at the robot's ``scale`` (m, ``mdmp_drake.scale``; the default keeps them)."""
    motion = step_motion(X0, extent)
    margin, reach = scaled(OBSTACLE_MARGIN, scale), scaled(WINDOW_REACH, scale)
    clear = clearance + scaled(WINDOW_CLEAR, scale)
    cap = max(float(motion.max()) / 2 + margin + reach, clear) + scaled(CAP_PAD, scale)
    free_dist, any_dist = knot_distances(world, X0, seed_d, cap, set(seed_d))
    return SeedKnots(motion, free_dist, any_dist, clear, margin, reach)


def robot_extent(scene) -> float:
    """R: the robot's extent about its origin."""
    return geometry_extent(scene.robot.geometry)
