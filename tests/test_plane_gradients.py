"""Signed distances of rounded convex pieces and their pose gradients (plane_gradients).

Expected distances come from outside the module: the support-function formula
sd = max over unit directions u of (min_{q in B} u.q - max_{p in A} u.p) - r_a - r_b (exact for
any two convex sets, overlapping or not), its maximum taken over a ring of directions together
with every edge normal and every vertex-to-vertex direction of the two cores, which hold the
maximiser (a face normal, or the direction between the two nearest vertices); and the
verifier's batched plane distances for polygons and discs. Gradients are
checked against central finite differences.
"""

import numpy as np
import pytest

import mdmp_drake.plane_gradients as mut
from mdmp_drake.plane_distances import Polygons, disc_polygon, polygon_polygon

#: Directions of the ring of the support-function reference (the exact candidates are added).
RING = 720
#: Agreement (m) with the support-function reference (rounding only).
REF_ATOL = 1e-12
#: Agreement (m) with the verifier's plane distances (same closed forms, rounding only).
PLANE_ATOL = 1e-12
#: Central-difference step (m or rad) and agreement of the gradients (step^2 truncation and
#: rounding of distances of order 1 m: 1e-12 / 1e-6).
FD_STEP = 1e-6
FD_ATOL = 1e-6


def _polygon(rng, n: int, size: float) -> np.ndarray:
    angles = np.sort(rng.uniform(0.0, 2 * np.pi, n))
    return size * np.column_stack([np.cos(angles), np.sin(angles)]) * rng.uniform(0.5, 1.0)


def _core(rng, kind: str):
    if kind == "disc":
        return np.zeros((1, 2)), rng.uniform(0.05, 0.3)
    if kind == "capsule":
        half = rng.uniform(0.05, 0.4)
        return np.array([[-half, 0.0], [half, 0.0]]), rng.uniform(0.05, 0.2)
    if kind == "box":
        a, b = rng.uniform(0.05, 0.3, 2)
        return np.array([[-a, -b], [a, -b], [a, b], [-a, b]]), 0.0
    return _polygon(rng, int(rng.integers(3, 8)), rng.uniform(0.1, 0.4)), 0.0


KINDS = ["disc", "capsule", "box", "polygon"]


def _random_pairs(seed: int, k: int, spread: float):
    rng = np.random.default_rng(seed)
    kinds = [(KINDS[i % 4], KINDS[(i // 4) % 4]) for i in range(k)]
    a = mut.Pieces.stack([_core(rng, ka) for ka, _ in kinds])
    b = mut.Pieces.stack([_core(rng, kb) for _, kb in kinds])
    pa = np.column_stack([rng.uniform(-spread, spread, (k, 2)), rng.uniform(-np.pi, np.pi, k)])
    pb = np.column_stack([rng.uniform(-spread, spread, (k, 2)), rng.uniform(-np.pi, np.pi, k)])
    return a, b, pa, pb, kinds


def _support_reference(a: mut.Pieces, b: mut.Pieces) -> np.ndarray:
    angles = np.linspace(0.0, 2 * np.pi, RING, endpoint=False)
    ring = np.column_stack([np.cos(angles), np.sin(angles)])
    out = []
    for k in range(len(a)):
        va, vb = a.vertices[k, :a.count[k]], b.vertices[k, :b.count[k]]
        cand = [ring, (vb[:, None, :] - va[None, :, :]).reshape(-1, 2)]
        for v in (va, vb):
            e = np.roll(v, -1, axis=0) - v
            cand += [np.column_stack([e[:, 1], -e[:, 0]]), np.column_stack([-e[:, 1], e[:, 0]])]
        u = np.vstack(cand)
        length = np.hypot(u[:, 0], u[:, 1])
        u = u[length > 0] / length[length > 0, None]
        gap = (vb @ u.T).min(axis=0) - (va @ u.T).max(axis=0)
        out.append(gap.max() - a.radius[k] - b.radius[k])
    return np.array(out)


@pytest.mark.parametrize("spread", [0.2, 0.6, 1.5])
def test_distances_match_the_support_function(spread):
    a, b, pa, pb, kinds = _random_pairs(1, 64, spread)
    got = mut.signed_distances(a.placed(pa), b.placed(pb)).distance
    want = _support_reference(a.placed(pa), b.placed(pb))
    bad = np.flatnonzero(np.abs(got - want) > REF_ATOL)
    assert not len(bad), [(kinds[k], got[k], want[k]) for k in bad]


def test_some_pairs_overlap_and_some_do_not():
    """The spreads above cover both branches."""
    a, b, pa, pb, _ = _random_pairs(1, 64, 0.2)
    d = mut.signed_distances(a.placed(pa), b.placed(pb)).distance
    assert (d < 0).sum() > 10
    a, b, pa, pb, _ = _random_pairs(1, 64, 1.5)
    d = mut.signed_distances(a.placed(pa), b.placed(pb)).distance
    assert (d > 0).sum() > 10


def _as_polygons(p: mut.Pieces) -> Polygons:
    rows = []
    for k in range(len(p)):
        v = p.vertices[k, :p.count[k]]
        e = np.roll(v, -1, axis=0) - v
        n = np.column_stack([e[:, 1], -e[:, 0]]) / np.hypot(e[:, 0], e[:, 1])[:, None]
        rows.append((v, e, n, (n * v).sum(1)))
    return Polygons.stack(rows)


def test_polygons_and_discs_match_the_verifier_plane_distances():
    rng = np.random.default_rng(7)
    k = 80
    polys = [(_polygon(rng, int(rng.integers(3, 8)), 0.3), 0.0) for _ in range(2 * k)]
    a, b = mut.Pieces.stack(polys[:k]), mut.Pieces.stack(polys[k:])
    pa, pb = rng.uniform(-0.5, 0.5, (k, 3)), rng.uniform(-0.5, 0.5, (k, 3))
    a, b = a.placed(pa), b.placed(pb)
    np.testing.assert_allclose(mut.signed_distances(a, b).distance,
                               polygon_polygon(_as_polygons(a), _as_polygons(b)),
                               rtol=0, atol=PLANE_ATOL)
    radii = rng.uniform(0.05, 0.3, k)
    discs = mut.Pieces.stack([(c[None, :], r) for c, r in zip(pa[:, :2], radii, strict=True)])
    np.testing.assert_allclose(mut.signed_distances(discs, b).distance,
                               disc_polygon(pa[:, :2], radii, _as_polygons(b)),
                               rtol=0, atol=PLANE_ATOL)


def _finite_differences(a, b, pa, pb, side: str) -> np.ndarray:
    out = np.zeros((len(pa), 3))
    for c in range(3):
        step = np.zeros(3)
        step[c] = FD_STEP
        if side == "a":
            hi = mut.signed_distances(a.placed(pa + step), b.placed(pb)).distance
            lo = mut.signed_distances(a.placed(pa - step), b.placed(pb)).distance
        else:
            hi = mut.signed_distances(a.placed(pa), b.placed(pb + step)).distance
            lo = mut.signed_distances(a.placed(pa), b.placed(pb - step)).distance
        out[:, c] = (hi - lo) / (2 * FD_STEP)
    return out


@pytest.mark.parametrize("spread", [0.2, 0.6, 1.5])
def test_pose_gradients_match_finite_differences(spread):
    a, b, pa, pb, kinds = _random_pairs(3, 64, spread)
    res = mut.signed_distances(a.placed(pa), b.placed(pb))
    for side, got in (("a", res.gradient_a(pa[:, :2])), ("b", res.gradient_b(pb[:, :2]))):
        want = _finite_differences(a, b, pa, pb, side)
        err = np.abs(got - want).max(axis=1)
        bad = np.flatnonzero(err > FD_ATOL)
        assert not len(bad), [(side, kinds[k], err[k]) for k in bad]


def test_normal_is_a_unit_vector_from_a_to_b():
    a = mut.Pieces.stack([(np.zeros((1, 2)), 0.1)])
    b = mut.Pieces.stack([(np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]), 0.0)])
    res = mut.signed_distances(a.placed(np.array([[0.0, 0.0, 0.0]])),
                               b.placed(np.array([[1.0, 0.0, 0.0]])))
    np.testing.assert_allclose(res.distance, [0.4], rtol=0, atol=PLANE_ATOL)
    np.testing.assert_allclose(res.normal, [[1.0, 0.0]], rtol=0, atol=PLANE_ATOL)


def test_axis_gaps_are_einsums_to_the_last_bit():
    # The projections are the two products summed in einsum's order, so the polish's
    # constraint values stay bit for bit those of the einsum form.
    a, b, pa, pb, _ = _random_pairs(3, 300, 2.0)
    a, b = a.placed(pa), b.placed(pb)
    _, normals, valid = mut._edges(a.vertices, a.count)
    proj = np.einsum("kmj,knj->kmn", normals, b.vertices)
    deepest = proj.argmin(axis=2)
    offsets = normals[..., 0] * a.vertices[..., 0] + normals[..., 1] * a.vertices[..., 1]
    gaps = np.take_along_axis(proj, deepest[..., None], axis=2)[..., 0] - offsets
    gaps = np.where(valid, gaps, -np.inf)
    edge = gaps.argmax(axis=1)
    rows = np.arange(len(gaps))
    got = mut._axis_gaps(a.vertices, normals, valid, b.vertices)
    np.testing.assert_array_equal(got[0], gaps[rows, edge])
    np.testing.assert_array_equal(got[1], edge)
    np.testing.assert_array_equal(got[2], deepest[rows, edge])
