"""Tests for the batched exact plane distances of ``mdmp_drake.plane_distances``."""

import importlib
import math

import numpy as np

mut = importlib.import_module("mdmp_drake.plane_distances")

# The distances are closed forms of ~1 m coordinates: exact to a few ulps.
ATOL_EXACT = 1e-12


def polygon(vertices):
    """(vertices, edges, normals, offsets) of a counter-clockwise convex polygon."""
    v = np.asarray(vertices, float)
    e = np.roll(v, -1, axis=0) - v
    n = np.stack([e[:, 1], -e[:, 0]], axis=1) / np.linalg.norm(e, axis=1, keepdims=True)
    return v, e, n, (n * v).sum(axis=1)


SQUARE = polygon([[-1, -1], [1, -1], [1, 1], [-1, 1]])  # side 2, centred
TRIANGLE = polygon([[0, 0], [2, 0], [0, 2]])  # right angle at the origin


def test_discs_against_a_padded_table_of_a_triangle_and_a_square():
    table = mut.Polygons.stack([TRIANGLE, SQUARE])
    assert table.starts.shape == (2, 4, 2)  # the triangle padded with its first edge
    centres = np.array([[-3.0, 0.0], [3.0, 0.0], [0.5, 0.5], [0.0, 0.2]])
    radii = np.array([0.5, 0.5, 0.1, 0.0])
    rows = np.array([0, 1, 0, 1])
    got = mut.disc_polygon(centres, radii, table.take(rows))
    # Left of the triangle's vertical edge; right of the square's face; inside the triangle,
    # 0.5 from its two legs; inside the square, 0.8 from its top face.
    np.testing.assert_allclose(got, [2.5, 1.5, -0.6, -0.8], rtol=0, atol=ATOL_EXACT)


def test_polygon_pairs_apart_overlapping_and_contained():
    square = mut.Polygons.stack([SQUARE])
    rot = mut.rotations(np.array([0.0, 0.0, math.pi / 4]))
    shift = np.array([[3.0, 3.0], [1.7, 0.5], [0.0, 0.0]])
    moved = square.moved(rot, shift)
    got = mut.polygon_polygon(mut.Polygons(*(np.repeat(a, 3, axis=0) for a in (
        square.starts, square.edges, square.normals, square.offsets))), moved)
    # Corner to corner along the diagonal; a 0.3 face overlap; the turned copy inside, its
    # corners sqrt 2 out, pushed apart along a face normal by 1 + sqrt 2.
    np.testing.assert_allclose(got, [math.sqrt(2), -0.3, -(1 + math.sqrt(2))], rtol=0,
                               atol=ATOL_EXACT)


def test_moved_is_the_rigid_motion_of_the_vertices():
    rng = np.random.default_rng(0)
    theta, shift = rng.uniform(-3, 3, 5), rng.normal(size=(5, 2))
    moved = mut.Polygons.stack([TRIANGLE]).moved(mut.rotations(theta), shift)
    for k in range(5):
        c, s = math.cos(theta[k]), math.sin(theta[k])
        expected = polygon(TRIANGLE[0] @ np.array([[c, s], [-s, c]]) + shift[k])
        for got, want in zip((moved.starts[k, :3], moved.edges[k, :3], moved.normals[k, :3],
                              moved.offsets[k, :3]), expected, strict=True):
            np.testing.assert_allclose(got, want, rtol=0, atol=ATOL_EXACT)


def _random_pairs(rng, k):
    """k random convex polygons (3 to 8 vertices, padded) against k random others, placed
    from overlapping to 3 m apart."""
    def table():
        polys = []
        for _ in range(k):
            n = int(rng.integers(3, 9))
            angles = np.sort(rng.uniform(0, 2 * math.pi, n))
            polys.append(polygon(np.column_stack([np.cos(angles), np.sin(angles)])
                                 * rng.uniform(0.2, 1.0)))
        return mut.Polygons.stack(polys)
    a, b = table(), table()
    shift = rng.uniform(-3.0, 3.0, (k, 2))
    return a, b.moved(mut.rotations(rng.uniform(-3, 3, k)), shift)


def test_axis_gap_is_einsums_to_the_last_bit():
    # The projections are the two products summed in einsum's order: callers' sums, and so
    # the planner's and the refinement's results, stay bit for bit those of the einsum form.
    a, b = _random_pairs(np.random.default_rng(1), 400)
    proj = np.einsum("kmj,knj->kmn", a.normals, b.starts)
    want = (proj.min(axis=2) - a.offsets).max(axis=1)
    np.testing.assert_array_equal(mut._axis_gap(a, b), want)


def test_clear_above_keeps_every_near_distance_exact_and_bounds_the_rest():
    a, b = _random_pairs(np.random.default_rng(2), 600)
    exact = mut.polygon_polygon(a, b)
    clear_above = np.full(len(exact), 0.4)
    got = mut.polygon_polygon(a, b, clear_above)
    near = exact <= 0.4
    assert 50 < near.sum() < len(exact) - 50  # both kinds of pair occur
    # Every pair not shown clear gets the very same value; the others a lower bound above
    # the threshold (their separating-axis gap).
    shown = got > clear_above
    np.testing.assert_array_equal(got[~shown], exact[~shown])
    assert np.all(exact[shown] >= got[shown] - ATOL_EXACT)
    assert not np.any(shown & near)
