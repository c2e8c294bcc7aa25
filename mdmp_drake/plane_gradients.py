"""Exact signed distances in the plane between rounded convex pieces, with their gradients with
respect to each piece's body pose, batched over many pairs at once.

A piece is a convex core grown by a radius r >= 0 (the Minkowski sum of the core and a disc): a
disc is a point core, a capsule a segment core, a box or convex polygon a polygon core with
r = 0. Cores are padded tables of ``m`` vertices (counter-clockwise for polygons): a core of n < m
vertices repeats its first vertex, so its edges are the n real edges (for a segment: a -> b and
b -> a) followed by zero edges, which no maximum or minimum below can pick up wrongly.

Signed distance. The signed distance of two rounded pieces is that of their cores minus
r_a + r_b (growing a convex set by r moves every boundary point by r along its normal, inside
and out). For the cores:

- when their Minkowski difference has area (one core is a polygon, or both are segments that
  are not parallel) the separating-axis value
  h = max over the valid edge normals n_i of either core of (min_j n_i . v_j - n_i . a_i),
  v_j the other core's vertices, is the signed distance whenever h <= 0 (the edge normals of
  both cores are the edge normals of that difference);
- otherwise (h > 0, or a point with a point or a segment, or parallel segments, which only
  touch, never overlap with positive depth) the distance is the smallest distance between a
  vertex of one core and an edge of the other, exact for separated convex cores.

Gradients. Every distance comes with a unit normal n (from piece a towards piece b) and a
contact point p on the line of the witnesses. Moving body b by t and turning it by w about its
origin o_b moves b's witness by t + w J (p - o_b) (J the quarter turn), so

    d sd / d(x_b, y_b, theta_b) = (n, n . J (p - o_b)),
    d sd / d(x_a, y_a, theta_a) = (-n, -n . J (p - o_a)),

for both branches: separated, the witnesses differ by a multiple of n and n . J n = 0, so any
point of the witness segment gives the same value; overlapping, the separating axis is an edge
normal of one core that turns with it, and the derivative works out to the same formula with p
the other core's deepest vertex. The distance is differentiable wherever the witness pair is
unique; where it switches (two vertices equally near) these are one-sided derivatives.
"""

import dataclasses as dc

import numpy as np

#: Squared edge length (m^2) below which an edge counts as a zero (padding) edge.
ZERO_EDGE = 1e-24
#: |sin| of the angle below which two segment cores count as parallel.
PARALLEL = 1e-12


@dc.dataclass
class Pieces:
    """K rounded convex pieces in one frame (see the module docstring); lengths in meters.

    Attributes:
        vertices: (K, m, 2) core vertices, padded by repeating the first.
        count: (K,) number of real core vertices (1 a point, 2 a segment, 3 or more a polygon).
        radius: (K,) radius the core is grown by.
    """

    vertices: np.ndarray
    count: np.ndarray
    radius: np.ndarray

    @classmethod
    def stack(cls, cores: list[tuple[np.ndarray, float]]) -> "Pieces":
        """A table from (core vertices (n, 2), radius) pairs, at least one; polygon cores
        counter-clockwise."""
        m = max(len(v) for v, _ in cores)
        rows = []
        for v, _ in cores:
            v = np.asarray(v, float).reshape(-1, 2)
            rows.append(np.concatenate([v, np.repeat(v[:1], m - len(v), axis=0)]))
        return cls(np.stack(rows), np.array([len(v) for v, _ in cores], int),
                   np.array([float(r) for _, r in cores], float))

    def __len__(self) -> int:
        return len(self.count)

    def take(self, rows: np.ndarray) -> "Pieces":
        """The pieces of the given rows."""
        return Pieces(self.vertices[rows], self.count[rows], self.radius[rows])

    def placed(self, poses: np.ndarray) -> "Pieces":
        """Each piece, given in its body frame, with its body at pose (x, y, theta) (K, 3)."""
        poses = np.asarray(poses, float).reshape(-1, 3)
        c, s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        x, y = self.vertices[..., 0], self.vertices[..., 1]
        v = np.stack([c[:, None] * x - s[:, None] * y + poses[:, :1],
                      s[:, None] * x + c[:, None] * y + poses[:, 1:2]], axis=-1)
        return Pieces(v, self.count, self.radius)


@dc.dataclass
class Distances:
    """Signed distances of K pairs of pieces (a_k, b_k) with their witnesses.

    Attributes:
        distance: (K,) signed distance (m; negative: penetration depth).
        normal: (K, 2) unit normal from a towards b (moving b along it increases the distance).
        point: (K, 2) a point on the line of the witnesses (world frame).
    """

    distance: np.ndarray
    normal: np.ndarray
    point: np.ndarray

    def gradient_b(self, origins: np.ndarray) -> np.ndarray:
        """(K, 3) derivatives with respect to body b's pose (x, y, theta), b turning about
        ``origins`` (K, 2): (n, n . J (p - o_b))."""
        return _pose_gradient(self.normal, self.point, origins)

    def gradient_a(self, origins: np.ndarray) -> np.ndarray:
        """(K, 3) derivatives with respect to body a's pose (x, y, theta), a turning about
        ``origins`` (K, 2): (-n, -n . J (p - o_a))."""
        return -_pose_gradient(self.normal, self.point, origins)


def _pose_gradient(normal: np.ndarray, point: np.ndarray, origins: np.ndarray) -> np.ndarray:
    arm = point - np.asarray(origins, float).reshape(-1, 2)
    turn = normal[:, 0] * -arm[:, 1] + normal[:, 1] * arm[:, 0]  # n . J arm
    return np.column_stack([normal, turn])


def _edges(v: np.ndarray, count: np.ndarray):
    """Edge vectors (K, m, 2), outward unit normals (K, m, 2) and validity (K, m) of padded
    cores: zero edges and every edge of a point core are invalid."""
    e = np.concatenate([v[:, 1:], v[:, :1]], axis=1) - v
    length2 = e[..., 0] * e[..., 0] + e[..., 1] * e[..., 1]
    valid = (length2 > ZERO_EDGE) & (count[:, None] >= 2)
    norm = np.sqrt(np.where(valid, length2, 1.0))
    normals = np.stack([e[..., 1], -e[..., 0]], axis=-1) / norm[..., None]
    return e, normals, valid


def _axis_gaps(va, normals, valid, vb):
    """(K,) largest separation of core b from core a along a's valid edge normals, its edge
    and b's deepest vertex along it (-inf with no valid edge)."""
    # n_i . b_j, the two products summed in order as einsum does (bit for bit), for less.
    proj = (normals[:, :, None, 0] * vb[:, None, :, 0]
            + normals[:, :, None, 1] * vb[:, None, :, 1])
    deepest = proj.argmin(axis=2)  # (K, m)
    offsets = normals[..., 0] * va[..., 0] + normals[..., 1] * va[..., 1]
    gaps = np.take_along_axis(proj, deepest[..., None], axis=2)[..., 0] - offsets
    gaps = np.where(valid, gaps, -np.inf)
    edge = gaps.argmax(axis=1)
    rows = np.arange(len(va))
    return gaps[rows, edge], edge, deepest[rows, edge]


def _vertex_edge(points, starts, edges):
    """For each k, the smallest distance from points[k, j] to segment starts[k, i] + [0, 1]
    edges[k, i]: (distance (K,), the vertex (K, 2), the nearest point on the edge (K, 2))."""
    dx = points[:, :, None, 0] - starts[:, None, :, 0]  # (K, points, edges)
    dy = points[:, :, None, 1] - starts[:, None, :, 1]
    ex, ey = edges[:, None, :, 0], edges[:, None, :, 1]
    t = np.clip((dx * ex + dy * ey) / np.maximum(ex * ex + ey * ey, ZERO_EDGE), 0.0, 1.0)
    rx, ry = dx - t * ex, dy - t * ey
    d2 = (rx * rx + ry * ry).reshape(len(points), -1)
    best = d2.argmin(axis=1)
    rows = np.arange(len(points))
    j, i = np.divmod(best, starts.shape[1])
    vertex = points[rows, j]
    near = starts[rows, i] + t.reshape(len(points), -1)[rows, best][:, None] * edges[rows, i]
    return np.sqrt(d2[rows, best]), vertex, near


def _has_area(count_a, na, count_b, nb) -> np.ndarray:
    """(K,) whether the Minkowski difference of the two cores has area: one core is a
    polygon, or both are segments that are not parallel."""
    cross = np.abs(na[:, 0, 0] * nb[:, 0, 1] - na[:, 0, 1] * nb[:, 0, 0])
    return (count_a >= 3) | (count_b >= 3) | ((count_a == 2) & (count_b == 2)
                                              & (cross > PARALLEL))


def signed_distances(a: Pieces, b: Pieces) -> Distances:
    """Signed distances of pieces a_k and b_k (equal lengths, one frame) with their normals and
    contact points (see the module docstring)."""
    va, vb = a.vertices, b.vertices
    ea, na, ok_a = _edges(va, a.count)
    eb, nb, ok_b = _edges(vb, b.count)
    gap_a, edge_a, deep_b = _axis_gaps(va, na, ok_a, vb)
    gap_b, edge_b, deep_a = _axis_gaps(vb, nb, ok_b, va)
    rows = np.arange(len(va))
    h = np.maximum(gap_a, gap_b)
    overlap = (h <= 0.0) & _has_area(a.count, na, b.count, nb)
    # Overlapping cores: the separating axis and the other core's deepest vertex.
    from_a = gap_a >= gap_b
    n_pen = np.where(from_a[:, None], na[rows, edge_a], -nb[rows, edge_b])
    p_pen = np.where(from_a[:, None], vb[rows, deep_b], va[rows, deep_a])
    # Separated cores: the nearest vertex-edge pair either way round.
    d_ab, v_ab, q_ab = _vertex_edge(va, vb, eb)  # a's vertices to b's edges
    d_ba, v_ba, q_ba = _vertex_edge(vb, va, ea)  # b's vertices to a's edges
    a_side = d_ab <= d_ba
    d_sep = np.where(a_side, d_ab, d_ba)
    towards = np.where(a_side[:, None], q_ab - v_ab, v_ba - q_ba)
    length = np.hypot(towards[:, 0], towards[:, 1])
    apart = length > 0.0
    n_sep = np.where(apart[:, None], towards / np.where(apart, length, 1.0)[:, None], n_pen)
    p_sep = np.where(a_side[:, None], v_ab, q_ba)
    core = np.where(overlap, h, d_sep)
    return Distances(core - a.radius - b.radius,
                     np.where(overlap[:, None], n_pen, n_sep),
                     np.where(overlap[:, None], p_pen, p_sep))


__all__ = ["PARALLEL", "ZERO_EDGE", "Distances", "Pieces", "signed_distances"]
