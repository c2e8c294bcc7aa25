"""Planar geometry helpers shared by the planner, the refinement and the disc covers."""

import math

import numpy as np
from pydrake.math import RotationMatrix, wrap_to


def wrap_angle(angle: float) -> float:
    """``angle`` (rad) wrapped into [-pi, pi)."""
    return float(wrap_to(float(angle), -math.pi, math.pi))


def rotation_2d(theta: float) -> np.ndarray:
    """The 2 x 2 rotation by ``theta`` (rad) about z."""
    return RotationMatrix.MakeZRotation(float(theta)).matrix()[:2, :2]


def sagitta(radius: float, chord: float) -> float:
    """Largest distance between a chord of length ``chord`` of a disc of ``radius`` and the
    disc's boundary arc, r - sqrt(r^2 - (c/2)^2), in meters; ``radius`` for a chord as long as
    the diameter or longer."""
    half = chord / 2
    return radius - math.sqrt(max(radius * radius - half * half, 0.0))


def polygon_distance(poly: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Distance (m) from each point (n x 2) to a convex counter-clockwise polygon (m x 2), 0
    inside (vectorised over the points: many points against one polygon)."""
    px, py = pts[:, 0], pts[:, 1]
    dist = np.full(len(pts), np.inf)
    inside = np.ones(len(pts), bool)
    n = len(poly)
    for k in range(n):
        (ax, ay), (bx, by) = poly[k], poly[(k + 1) % n]
        ex, ey, wx, wy = bx - ax, by - ay, px - ax, py - ay
        t = np.clip((wx * ex + wy * ey) / (ex * ex + ey * ey), 0.0, 1.0)
        dist = np.minimum(dist, np.hypot(wx - t * ex, wy - t * ey))
        inside &= ex * wy - ey * wx >= 0
    return np.where(inside, 0.0, dist)


def zero_displacement(mode: str) -> list[float]:
    """The displacement of an obstacle left in place: [0, 0] (m) to translate, [0] (rad) to
    rotate, [] for a fixed one."""
    return {"translate": [0.0, 0.0], "rotate": [0.0]}.get(mode, [])


def segment_distances(points: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance (m) from each point (n x 2) to each segment a_k b_k (a, b: m x 2); m x n.
    A segment with a_k = b_k is its point."""
    ab = b - a
    rel = points[None, :, :] - a[:, None, :]
    den = np.maximum((ab * ab).sum(-1), 1e-300)[:, None]
    t = np.clip((rel * ab[:, None, :]).sum(-1) / den, 0.0, 1.0)
    return np.hypot(*(rel - t[..., None] * ab[:, None, :]).transpose(2, 0, 1))
