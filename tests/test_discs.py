"""Tests for ``mdmp_drake.discs``: bounding-disc covers of boxes and polygons.

The central property is containment: every point of a shape lies in some disc of its cover. It is
checked on points sampled inside the shape and on its boundary (the corners included, where the
discs are tightest), for boxes and polygons with offsets in their body frame.
"""

import itertools
import math

import numpy as np
import pytest

from mdmp_drake import scenes
from mdmp_drake.discs import (
    DEFAULT_MAX_ERROR,
    MAX_DISCS,
    cover_error,
    cover_with_discs,
    minimum_enclosing_circle,
    scene_with_disc_covers,
    shape_polygon,
)
from mdmp_drake.loader import load_scene_string
from mdmp_drake.scene import Box, Disc, Obstacle, Polygon, Scene, SceneError
from mdmp_drake.world import OBSTACLE, World, displaced_pose

# Shapes of the bundled scenes and a few more: thin bars, squares, a triangle and a hexagon,
# with and without offsets (x, y, theta) in the body frame.
SHAPES = {
    "bar": Box(size=[0.9, 0.1]),
    "square": Box(size=[0.4, 0.4]),
    "l_leg": Box(size=[0.15, 0.4], offset=[-0.225, 0.125, 0.0]),
    "rotated_box": Box(size=[0.6, 0.15], offset=[0.3, -0.2, 0.5]),
    "triangle": Polygon(vertices=[[0.282, -0.075], [-0.193, 0.218], [-0.163, -0.241]]),
    "hexagon": Polygon(vertices=[[0.257, 0.02], [0.068, 0.249], [-0.121, 0.228],
                                 [-0.248, -0.07], [-0.129, -0.223], [0.119, -0.229]],
                       offset=[1.0, -0.5, 2.0]),
    "sliver": Polygon(vertices=[[0.0, 0.0], [1.2, 0.0], [1.2, 0.03]], offset=[0.0, 0.0, -0.7]),
}


def sample_shape(shape, n: int = 4000, seed: int = 0) -> np.ndarray:
    """Points (body frame) inside the shape and on its boundary, vertices included."""
    rng = np.random.default_rng(seed)
    v = shape_polygon(shape)
    # Inside: random convex combinations of a fan of triangles from vertex 0.
    tris = [(v[0], v[k], v[k + 1]) for k in range(1, len(v) - 1)]
    areas = np.array([abs((b - a)[0] * (c - a)[1] - (b - a)[1] * (c - a)[0]) for a, b, c in tris])
    pick = rng.choice(len(tris), size=n, p=areas / areas.sum())
    r1, r2 = rng.random(n), rng.random(n)
    s = np.sqrt(r1)
    inside = np.array([(1 - s[k]) * tris[t][0] + s[k] * (1 - r2[k]) * tris[t][1]
                       + s[k] * r2[k] * tris[t][2] for k, t in enumerate(pick)])
    # Boundary: points along every edge, the vertices themselves included.
    edge = [v[k] + t * (v[(k + 1) % len(v)] - v[k])
            for k in range(len(v)) for t in np.linspace(0.0, 1.0, 200)]
    return np.vstack([inside, np.array(edge), v])


def covered(discs, pts: np.ndarray) -> np.ndarray:
    """Whether each point lies in some disc (exactly: no tolerance)."""
    c = np.array([d.offset[:2] for d in discs])
    r = np.array([d.radius for d in discs])
    dist = np.linalg.norm(pts[:, None, :] - c[None, :, :], axis=2)
    return (dist <= r[None, :]).any(axis=1)


# ------------------------------------------------------------------------------------------------
# Containment
# ------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(SHAPES))
@pytest.mark.parametrize("count", [1, 2, 3, 4, 6])
def test_cover_with_count_contains_the_shape(name, count):
    shape = SHAPES[name]
    discs = cover_with_discs(shape, count=count)
    assert len(discs) == count
    pts = sample_shape(shape)
    assert covered(discs, pts).all()


@pytest.mark.parametrize("name", sorted(SHAPES))
@pytest.mark.parametrize("max_error", [0.2, DEFAULT_MAX_ERROR, 0.02])
def test_cover_with_max_error_contains_the_shape_and_meets_the_bound(name, max_error):
    shape = SHAPES[name]
    discs = cover_with_discs(shape, max_error=max_error)
    assert 1 <= len(discs) <= MAX_DISCS
    assert covered(discs, sample_shape(shape)).all()
    assert cover_error(shape, discs) <= max_error


def test_default_is_max_error():
    shape = SHAPES["bar"]
    assert cover_with_discs(shape) == cover_with_discs(shape, max_error=DEFAULT_MAX_ERROR)


def test_discs_are_in_the_body_frame():
    """A shape's offset moves and turns its cover rigidly (up to the grid's own choices)."""
    plain = Box(size=[0.6, 0.15])
    moved = Box(size=[0.6, 0.15], offset=[1.0, 2.0, math.pi / 2])
    a, b = cover_with_discs(plain, count=3), cover_with_discs(moved, count=3)
    assert sorted(d.radius for d in a) == pytest.approx(sorted(d.radius for d in b))
    ca = np.array([d.offset[:2] for d in a])
    cb = np.array([d.offset[:2] for d in b])
    R = np.array([[0.0, -1.0], [1.0, 0.0]])
    expected = ca @ R.T + [1.0, 2.0]
    gaps = np.linalg.norm(expected[:, None, :] - cb[None, :, :], axis=2).min(axis=1)
    assert gaps == pytest.approx(np.zeros(3), abs=1e-12)
    for d in b:
        assert d.offset[2] == 0.0
        assert 0.5 <= d.offset[0] <= 1.5 and 1.6 <= d.offset[1] <= 2.4


def test_a_disc_stays_a_disc():
    disc = Disc(radius=0.3, offset=[0.1, 0.2, 0.0])
    out = cover_with_discs(disc)
    assert out == [disc] and out[0] is not disc


# ------------------------------------------------------------------------------------------------
# Count and error behaviour
# ------------------------------------------------------------------------------------------------


def test_one_disc_of_a_box_is_its_circumcircle():
    (d,) = cover_with_discs(Box(size=[0.6, 0.8], offset=[0.5, -0.5, 0.3]), count=1)
    assert d.radius == pytest.approx(0.5, rel=1e-8)
    assert d.offset[:2] == pytest.approx([0.5, -0.5], abs=1e-12)


def test_one_disc_of_a_triangle_is_its_minimum_enclosing_circle():
    # An obtuse triangle: the smallest circle spans its longest side, not its circumcircle.
    tri = Polygon(vertices=[[-1.0, 0.0], [1.0, 0.0], [0.0, 0.2]])
    (d,) = cover_with_discs(tri, count=1)
    assert d.radius == pytest.approx(1.0, rel=1e-8)
    assert d.offset[:2] == pytest.approx([0.0, 0.0], abs=1e-12)


def test_more_discs_fit_a_thin_bar_tighter():
    bar = SHAPES["bar"]
    errors = [cover_error(bar, cover_with_discs(bar, count=n)) for n in range(1, 10)]
    assert all(b < a for a, b in itertools.pairwise(errors))
    # Strips of a 0.9 x 0.1 bar: n circles through the corners of 0.9/n x 0.1 cells.
    for n, err in enumerate(errors, start=1):
        w, h = 0.9 / n, 0.1
        r = math.hypot(w, h) / 2
        assert err == pytest.approx(r - min(w, h) / 2, rel=1e-6)


def test_tighter_bound_needs_more_discs():
    for shape in SHAPES.values():
        counts = [len(cover_with_discs(shape, max_error=e)) for e in (0.2, 0.05, 0.02)]
        assert counts == sorted(counts)


def test_cover_error_is_zero_for_discs_inside():
    box = Box(size=[1.0, 1.0])
    assert cover_error(box, [Disc(radius=0.1, offset=[0.2, 0.2, 0.0])]) == 0.0
    assert cover_error(box, [Disc(radius=0.6)]) == pytest.approx(0.1, abs=1e-9)


def test_minimum_enclosing_circle():
    rng = np.random.default_rng(3)
    for _ in range(50):
        pts = rng.normal(size=(int(rng.integers(1, 12)), 2))
        c, r = minimum_enclosing_circle(pts)
        assert (np.linalg.norm(pts - c, axis=1) <= r * (1 + 1e-9) + 1e-12).all()
        # Minimal: two or three of the points lie on the circle.
        on = np.isclose(np.linalg.norm(pts - c, axis=1), r, rtol=1e-7, atol=1e-12)
        assert on.sum() >= min(2, len(pts))
    c, r = minimum_enclosing_circle(np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]]))
    assert c == pytest.approx([1.0, 0.0]) and r == pytest.approx(1.0)


@pytest.mark.parametrize("count", [0, -1, 1.5, True, MAX_DISCS + 1])
def test_bad_count(count):
    with pytest.raises(ValueError, match="count"):
        cover_with_discs(SHAPES["bar"], count=count)


@pytest.mark.parametrize("max_error", [0.0, -0.1, math.inf, math.nan])
def test_bad_max_error(max_error):
    with pytest.raises(ValueError, match="max_error"):
        cover_with_discs(SHAPES["bar"], max_error=max_error)


def test_unreachable_max_error():
    with pytest.raises(ValueError, match=f"at most {MAX_DISCS} discs"):
        cover_with_discs(Box(size=[1.0, 1.0]), max_error=1e-4)


def test_bad_shape():
    with pytest.raises(TypeError):
        cover_with_discs("box")


# ------------------------------------------------------------------------------------------------
# The scene transform
# ------------------------------------------------------------------------------------------------


def _two_blocks() -> Scene:
    scene = scenes.load("rotate_bar")
    scene.obstacles.append(Obstacle(name="pillar", mode="fixed", pose=[1.0, 0.3, 0.0],
                                    geometry=[Box(size=[0.1, 0.1])]))
    scene.obstacles.append(Obstacle(name="bin", mode="translate", pose=[-1.0, 0.3, 0.0],
                                    geometry=[Disc(radius=0.1)]))
    return scene


def test_scene_with_disc_covers_replaces_movable_shapes():
    scene = _two_blocks()
    before = scene.to_yaml()
    out = scene_with_disc_covers(scene, count=4)
    assert scene.to_yaml() == before  # the input is not modified
    bar, pillar, binn = out.obstacles
    assert len(bar.geometry) == 4 and all(isinstance(s, Disc) for s in bar.geometry)
    assert bar.mode == "rotate" and bar.pose == scene.obstacles[0].pose
    assert pillar.geometry == scene.obstacles[1].geometry  # fixed: kept
    assert binn.geometry == scene.obstacles[2].geometry  # already a disc
    assert out.robot == scene.robot and out.weights == scene.weights
    # The cover holds the bar in the world too: points of the bar are inside the covered body.
    world = World(out, robot_copies=1, obstacle_pairs=False, robot_fixed_pairs=False)
    pose = displaced_pose(out.obstacles[0], [0.0])
    c, s = math.cos(pose[2]), math.sin(pose[2])
    for p in sample_shape(scene.obstacles[0].geometry[0], n=200)[::7]:
        q = [pose[0] + c * p[0] - s * p[1], pose[1] + s * p[0] + c * p[1], 0.0]
        world.set_robot_pose(q)
        assert any(k.distance < 0 for k in world.robot_contacts(0.0)
                   if k.b.kind == OBSTACLE and k.b.index == 0)


def test_scene_with_disc_covers_names():
    scene = _two_blocks()
    out = scene_with_disc_covers(scene, names=["pillar"], count=2)
    assert out.obstacles[0].geometry == scene.obstacles[0].geometry
    assert len(out.obstacles[1].geometry) == 2
    with pytest.raises(SceneError, match="no obstacle named 'nope'"):
        scene_with_disc_covers(scene, names=["nope"])


def test_scene_with_disc_covers_round_trips():
    out = scene_with_disc_covers(scenes.load("ias"))
    assert all(isinstance(s, Disc) for o in out.obstacles for s in o.geometry)
    assert load_scene_string(out.to_yaml()) == out
