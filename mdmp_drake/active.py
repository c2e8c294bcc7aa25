"""The active set: the obstacles that can matter to the plan being refined.

After planning, Sample-Displacement, the polish and the joint polish move only the obstacles the
executed path runs into and those they in turn run into. Their Drake programs hold only the
active set: everything else in the scene can never become one of their conflicts, so loading it
would only cost time.

Every obstacle i is bounded by its circle: centre at its (displaced) pose origin, radius rho_i =
``geometry_extent`` of its shapes about that origin, which holds the obstacle at every rotation
about it. The robot is bounded along a segment of the piecewise-linear path by the points within
R (the robot's extent) of the segment's chord in (x, y); the refinement's ghosts (dense copies,
capsules or ``swept_hulls``) lie in that region grown by at most ``HULL_GROWTH`` R. With
``clearance`` the largest clearance a program requires (from the ghosts, between obstacles,
from fixed geometry and walls), the set holds

1. the obstacles whose circle comes within R (1 + HULL_GROWTH) + rho_i + clearance + margin of
   some segment's chord (the path's swept area);
2. the obstacles already too close where they stand: circle within clearance of another
   obstacle's circle or of the workspace boundary (Definition 1 needs them apart too);
3. grown by chains: every obstacle whose circle comes within clearance + margin of the circle
   of a member at its current displacement (``grow``), or of the region a member's next
   candidates can reach (``grow_around``).

Invariant. Obstacles outside the set stand at their original poses, so their circles are farther
than clearance from the path's ghosts (by 1), from each other, from fixed geometry and from the
walls (by 2), and from every member at its current displacement (by 3, kept by calling ``grow``
whenever a displacement changes): no pair with an outside obstacle is ever closer than the
clearance a program requires, so none can be a conflict of the plan being refined.
``margin`` adds slack so that a displacement triggers a re-growth only after moving that far.
"""

import numpy as np
import shapely

from mdmp_drake.geometry import TRANSLATING, displacement_parts, segment_distances
from mdmp_drake.scene import Scene
from mdmp_drake.world import HULL_MAX_TURN, HULL_ROUND_SIDES, geometry_extent

#: Slack (m) added to the reach of the path and of displaced members (see the module docstring):
#: a member re-grows the set only after its displacement brings it this much closer to an
#: outside obstacle.
ACTIVE_MARGIN = 0.25
#: Slack (m) on the spatial index's pair radius in ``ActiveSet._crowded``, far above the rounding
#: of the centres' distances, so that no pair the exact test keeps is missed.
PAIR_SLACK = 1e-6
#: When the set would hold more than this fraction of the scene's obstacles it takes them all:
#: one program over the whole scene costs less than rebuilding it as the set grows.
FULL_FRACTION = 0.5
#: Largest growth of the refinement's swept hulls beyond the robot's R-region, as a fraction of
#: R: the rotation bound R turn^2 / 8 at ``HULL_MAX_TURN``, over the cosine of the rounding
#: polygon's half-angle (``mdmp_drake.world.swept_hulls``); 3.4e-4.
HULL_GROWTH = HULL_MAX_TURN**2 / 8.0 / np.cos(np.pi / HULL_ROUND_SIDES)


def _chord_distances(centres: np.ndarray, traj: np.ndarray) -> np.ndarray:
    """Distance (m) from each centre (n x 2) to the nearest chord of the path (N x 3, N >= 1)."""
    a = traj[:-1, :2] if len(traj) > 1 else traj[:, :2]
    b = traj[1:, :2] if len(traj) > 1 else traj[:, :2]
    best = np.full(len(centres), np.inf)
    for s in range(0, len(a), 64):
        dist = segment_distances(centres, a[s:s + 64], b[s:s + 64])
        best = np.minimum(best, dist.min(axis=0))
    return best


def near_path(scene: Scene, trajectory: np.ndarray, displacements: dict[int, np.ndarray],
              reach: float) -> set[int]:
    """Indices of the obstacles whose bounding circle, at ``displacements`` (by index; the
    others where they stand), comes within R + ``reach`` of a chord of the path (N x 3): the
    only ones a robot pose on those chords can come within ``reach`` of (R the robot's extent
    about its origin, which holds it at every heading)."""
    obs = scene.obstacles
    if not obs:
        return set()
    centres = np.array([ob.pose[:2] for ob in obs], float)
    for i, d in displacements.items():
        shift, _ = displacement_parts(obs[i].mode, d)
        if shift:
            centres[i] = centres[i] + np.asarray(shift, float)
    radii = np.array([geometry_extent(ob.geometry) for ob in obs], float)
    dist = _chord_distances(centres, np.asarray(trajectory, float).reshape(-1, 3))
    near = dist <= geometry_extent(scene.robot.geometry) + radii + reach
    return {int(i) for i in np.flatnonzero(near)}


class ActiveSet:
    """The obstacles a refinement program must hold (see the module docstring).

    Args:
        scene: the scene.
        trajectory: the executed path (N x 3), piecewise linear in (x, y, theta).
        clearance: the largest clearance (m) the program requires of any pair.
        margin: slack (m) of the reach of the path and of displaced members.
        full_fraction: hold every obstacle once the set would hold more than this fraction.

    Attributes:
        members: indices into ``scene.obstacles`` (movable and fixed) of the obstacles held.
    """

    def __init__(self, scene: Scene, trajectory: np.ndarray, *, clearance: float,
                 margin: float = ACTIVE_MARGIN, full_fraction: float = FULL_FRACTION):
        self.scene = scene
        self.full_fraction = float(full_fraction)
        self.clearance = float(clearance)
        self.margin = float(margin)
        obs = scene.obstacles
        self.centres = np.array([ob.pose[:2] for ob in obs], float).reshape(-1, 2)
        self.radii = np.array([geometry_extent(ob.geometry) for ob in obs], float)
        self.movable = np.array([ob.mode != "fixed" for ob in obs], bool)
        self.translates = np.array([ob.mode in TRANSLATING for ob in obs], bool)
        traj = np.asarray(trajectory, float).reshape(-1, 3)
        extent = geometry_extent(scene.robot.geometry) * (1.0 + HULL_GROWTH)
        near_path = (_chord_distances(self.centres, traj)
                     <= extent + self.radii + self.clearance + self.margin)
        # Obstacle -> (centre, allowance): every outside circle was farther than clearance +
        # margin from the disc of radius rho_i + allowance about that centre when it was set.
        self._anchor: dict[int, tuple[np.ndarray, float]] = {}
        self.inside = np.zeros(len(obs), bool)
        self.inside[near_path] = True
        self.inside[self._crowded()] = True
        self._settle()

    def _settle(self) -> None:
        if self.inside.sum() > self.full_fraction * len(self.inside):
            self.inside[:] = True

    @property
    def members(self) -> set[int]:
        return {int(i) for i in np.flatnonzero(self.inside)}

    def _crowded(self) -> np.ndarray:
        """Indices of the obstacles whose circles come within the clearance of another circle
        (a pair with a movable one) or of the workspace boundary, where they stand."""
        xmin, xmax, ymin, ymax = self.scene.workspace
        c, r = self.centres, self.radii
        room = np.minimum.reduce([c[:, 0] - xmin, xmax - c[:, 0], c[:, 1] - ymin,
                                  ymax - c[:, 1]]) - r if len(c) else np.zeros(0)
        out = set(np.flatnonzero(self.movable & (room <= self.clearance)).tolist())
        if len(c) > 1:
            # Only centres closer than the clearance and two of the largest radii can be that
            # close: those pairs from a spatial index, then each gap as seen from each movable
            # end.
            pts = shapely.points(c)
            a, b = shapely.STRtree(pts).query(pts, predicate="dwithin", distance=(
                self.clearance + 2.0 * r.max() + PAIR_SLACK))
            a, b = a[a < b], b[a < b]
            dist = np.hypot(*(c[a] - c[b]).T)
            close = ((self.movable[a] & (dist - r[a] - r[b] <= self.clearance))
                     | (self.movable[b] & (dist - r[b] - r[a] <= self.clearance)))
            out |= set(a[close].tolist()) | set(b[close].tolist())
        return np.array(sorted(out), int)

    def _reach(self, centre: np.ndarray, radius: float) -> np.ndarray:
        """Outside obstacles whose circle comes within clearance + margin of the disc (centre,
        radius)."""
        gap = np.hypot(*(self.centres - centre).T) - self.radii - radius
        return np.flatnonzero(~self.inside & (gap <= self.clearance + self.margin))

    def covers(self, i: int, d) -> bool:
        """Whether obstacle ``i`` at displacement ``d`` keeps every outside obstacle farther
        than the clearance (no re-growth needed). Within ``margin`` of where the set was last
        grown around it this holds by construction; elsewhere it is checked."""
        centre = self._centre(i, d)
        anchor = self._anchor.get(i)
        if anchor is not None and np.hypot(*(centre - anchor[0])) <= anchor[1] + self.margin:
            return True
        gap = np.hypot(*(self.centres - centre).T) - self.radii - self.radii[i]
        return not bool((~self.inside & (gap <= self.clearance)).any())

    def _centre(self, i: int, d) -> np.ndarray:
        if not self.translates[i]:
            return self.centres[i]  # a rotation turns about the pose origin
        return self.centres[i] + np.atleast_1d(np.asarray(d, float))[:2]

    def grow(self, displacements: dict[int, np.ndarray]) -> set[int]:
        """Add every obstacle within reach of a member at its displacement in
        ``displacements`` (members missing from it stand at their original pose); returns the
        obstacles added."""
        added: set[int] = set()
        for i, d in displacements.items():
            self._anchor[i] = (self._centre(i, d), 0.0)
            new = self._reach(self._centre(i, d), self.radii[i])
            self.inside[new] = True
            added |= set(new.tolist())
        if added:
            before = self.inside.copy()
            self._settle()
            added |= set(np.flatnonzero(self.inside & ~before).tolist())
        return added

    def grow_around(self, i: int, distance: float) -> set[int]:
        """Add every obstacle within reach of obstacle ``i`` displaced by up to ``distance``
        (m; for a rotation any angle): the region its next candidates can take."""
        shift = distance if self.translates[i] else 0.0
        self._anchor[i] = (self.centres[i], shift)
        new = self._reach(self.centres[i], self.radii[i] + shift)
        self.inside[new] = True
        if len(new):
            before = self.inside.copy()
            self._settle()
            return set(new.tolist()) | set(np.flatnonzero(self.inside & ~before).tolist())
        return set(new.tolist())


__all__ = ["ACTIVE_MARGIN", "FULL_FRACTION", "HULL_GROWTH", "ActiveSet", "near_path"]
