"""Exact signed distances in the plane between convex pieces, batched over many pairs at once.

A piece is a disc (centre, radius) or a convex polygon with counter-clockwise vertices, given by
its edges: start vertex a_i, edge vector e_i = a_{i+1} - a_i, outward unit normal n_i and offset
o_i = n_i . a_i. Polygons with different vertex counts share one padded table of ``m`` edges:
a polygon with fewer is padded by repeating its first edge (start, vector, normal and offset),
which changes none of the maxima and minima taken below (the padded vertices repeat a vertex,
the padded edges repeat an edge).

The formulas are those of the verifier's one-pair distances, evaluated elementwise over K pairs:

- disc (c, r) and polygon: s = max_i (n_i . c - o_i); when s <= 0 the centre is inside and the
  distance is s - r (the nearest edge line), else the distance from c to the boundary minus r;
  a NaN anywhere (a normal of a degenerate edge) gives NaN, never a distance that looks clear;
- two polygons: separating axes, gap = max over both polygons' edge normals of the smallest
  projection of the other polygon's vertices minus the edge's offset; for convex polygons a gap
  <= 0 is minus the penetration depth, and a positive gap is replaced by the exact distance, the
  smallest vertex-to-edge distance either way round.

Every array argument broadcasts over its leading (pair) axis, so one polygon can be paired with
many of another table (a leading axis of length 1).
"""

import dataclasses as dc

import numpy as np


@dc.dataclass
class Polygons:
    """K convex polygons in a padded edge table (see the module docstring); lengths in meters.

    Attributes:
        starts: (K, m, 2) edge start vertices (the polygon's vertices, padded).
        edges: (K, m, 2) edge vectors.
        normals: (K, m, 2) outward unit normals.
        offsets: (K, m) normals . starts.
    """

    starts: np.ndarray
    edges: np.ndarray
    normals: np.ndarray
    offsets: np.ndarray

    @classmethod
    def stack(cls, polygons: list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]
              ) -> "Polygons":
        """A table of polygons, each given as (vertices (n, 2), edges (n, 2), normals (n, 2),
        offsets (n,)); at least one."""
        m = max(len(v) for v, _, _, _ in polygons)

        def pad(a: np.ndarray) -> np.ndarray:
            return np.concatenate([a, np.repeat(a[:1], m - len(a), axis=0)])

        return cls(*(np.stack([pad(np.asarray(p[j], float)) for p in polygons])
                     for j in range(4)))

    def take(self, rows: np.ndarray) -> "Polygons":
        """The polygons of the given rows (a pair list's gather)."""
        return Polygons(self.starts[rows], self.edges[rows], self.normals[rows],
                        self.offsets[rows])

    def moved(self, rot: np.ndarray, shift: np.ndarray) -> "Polygons":
        """Each polygon moved rigidly: rotated by ``rot`` (K, 2, 2), then shifted by ``shift``
        (K, 2)."""
        normals = np.einsum("kij,kmj->kmi", rot, np.broadcast_to(
            self.normals, (len(rot), *self.normals.shape[1:])))
        starts = np.einsum("kij,kmj->kmi", rot, np.broadcast_to(
            self.starts, (len(rot), *self.starts.shape[1:]))) + shift[:, None, :]
        edges = np.einsum("kij,kmj->kmi", rot, np.broadcast_to(
            self.edges, (len(rot), *self.edges.shape[1:])))
        offsets = self.offsets + (normals * shift[:, None, :]).sum(-1)
        return Polygons(starts, edges, normals, offsets)


def rotations(theta: np.ndarray) -> np.ndarray:
    """(K, 2, 2) rotation matrices by the angles ``theta`` (K,) in radians."""
    c, s = np.cos(theta), np.sin(theta)
    return np.stack([np.stack([c, -s], -1), np.stack([s, c], -1)], -2)


def points_to_boundary(points: np.ndarray, poly: Polygons) -> np.ndarray:
    """(K,) smallest distance from any of ``points`` (K, q, 2) to the boundary of polygon k."""
    diff = points[:, :, None, :] - poly.starts[:, None, :, :]
    edges = poly.edges[:, None, :, :]
    t = np.clip((diff * edges).sum(-1) / (edges * edges).sum(-1), 0.0, 1.0)
    rest = diff - t[..., None] * edges
    return np.sqrt((rest * rest).sum(-1).min(axis=(1, 2)))


def disc_polygon(centres: np.ndarray, radii: np.ndarray, poly: Polygons) -> np.ndarray:
    """(K,) signed distance of disc k (centres (K, 2), radii (K,)) to polygon k."""
    s = ((poly.normals * centres[:, None, :]).sum(-1) - poly.offsets).max(axis=1)
    boundary = points_to_boundary(centres[:, None, :], poly)
    return np.where(s > 0.0, boundary, s) - radii  # a NaN s stays NaN (never "outside")


def _axis_gap(a: Polygons, b: Polygons) -> np.ndarray:
    """(K,) largest separation of b from a along a's edge normals."""
    n, v = a.normals, b.starts  # n_i . v_j, the two products summed in order as einsum does
    proj = n[:, :, None, 0] * v[:, None, :, 0] + n[:, :, None, 1] * v[:, None, :, 1]
    return (proj.min(axis=2) - a.offsets).max(axis=1)


def polygon_polygon(a: Polygons, b: Polygons, clear_above: np.ndarray | None = None
                    ) -> np.ndarray:
    """(K,) signed distance between polygons a_k and b_k (equal leading lengths).

    With ``clear_above`` (K,), a pair whose separating-axis gap along a's normals already
    exceeds it keeps that gap, a lower bound on its distance, and one whose gap along both
    polygons' normals does keeps the larger, instead of the exact distance (for callers that
    only ask whether a pair comes closer than a bound below ``clear_above``)."""
    if clear_above is None:
        gap = np.maximum(_axis_gap(a, b), _axis_gap(b, a))
        return _exact_apart(a, b, gap, gap > 0.0)
    gap = _axis_gap(a, b)
    rest = np.flatnonzero(gap <= clear_above)
    if len(rest):
        gap[rest] = np.maximum(gap[rest], _axis_gap(b.take(rest), a.take(rest)))
    return _exact_apart(a, b, gap, (gap > 0.0) & (gap <= clear_above))


def _exact_apart(a: Polygons, b: Polygons, gap: np.ndarray, apart: np.ndarray) -> np.ndarray:
    """``gap``, with the exact distance (the smallest vertex-to-edge distance either way
    round) where ``apart``."""
    out = gap.copy()
    apart = np.flatnonzero(apart)
    if len(apart):
        pa, pb = a.take(apart), b.take(apart)
        out[apart] = np.minimum(points_to_boundary(pa.starts, pb),
                                points_to_boundary(pb.starts, pa))
    return out


def segment_points(a: np.ndarray, b: np.ndarray, points: np.ndarray) -> np.ndarray:
    """(K,) distance from point k to the segment a_k b_k (all (K, 2)); a segment with a_k = b_k
    is its point."""
    ab = b - a
    rel = points - a
    den = (ab * ab).sum(-1)
    t = np.clip(np.divide((rel * ab).sum(-1), den, out=np.zeros(len(den)), where=den > 0.0),
                0.0, 1.0)
    rest = rel - t[:, None] * ab
    return np.hypot(rest[:, 0], rest[:, 1])


def segment_polygon(a: np.ndarray, b: np.ndarray, poly: Polygons) -> np.ndarray:
    """(K,) distance (>= 0; 0 where they meet) between the segment a_k b_k ((K, 2) each) and
    polygon k: separating axes (the polygon's edge normals and the segment's normal) decide
    whether they meet; apart, the distance is the smaller of the segment's ends' distance to
    the polygon's boundary and the polygon's vertices' distance to the segment."""
    ends = np.stack([a, b], axis=1)  # (K, 2, 2)
    side = (poly.normals[:, None, :, :] * ends[:, :, None, :]).sum(-1) - poly.offsets[:, None, :]
    apart = side.min(axis=1).max(axis=1) > 0.0  # both ends beyond one edge's line
    e = b - a
    n = np.stack([-e[:, 1], e[:, 0]], axis=1)
    proj = ((poly.starts - a[:, None, :]) * n[:, None, :]).sum(-1)
    apart |= (proj.min(axis=1) > 0.0) | (proj.max(axis=1) < 0.0)  # beyond the segment's line
    out = np.zeros(len(a))
    rows = np.flatnonzero(apart)
    if len(rows):
        p = poly.take(rows)
        verts = p.starts.reshape(-1, 2)
        m = p.starts.shape[1]
        to_seg = segment_points(np.repeat(a[rows], m, axis=0), np.repeat(b[rows], m, axis=0),
                                verts).reshape(len(rows), m).min(axis=1)
        out[rows] = np.minimum(points_to_boundary(ends[rows], p), to_seg)
    nan = ~np.isfinite(side).all(axis=(1, 2)) | ~np.isfinite(proj).all(axis=1)
    out[nan] = np.nan  # never "apart" on numbers that are not numbers
    return out


__all__ = ["Polygons", "disc_polygon", "points_to_boundary", "polygon_polygon", "rotations",
           "segment_points", "segment_polygon"]
