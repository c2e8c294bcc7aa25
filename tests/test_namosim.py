"""The namosim SVG importer (``mdmp import namosim``) and the bundled converted maps.

The test map is written here, in namosim's conventions (centimetres, y down, a ``<namo_config>``
naming the robot and its goal), so every expected value below follows from its numbers: a 3 m x
2 m room, a crate of 20 cm in the robot's way, an L-shaped wall, an L-shaped movable and a box
turned by 30 degrees out of the way.
"""

import math

import numpy as np
import pytest
import shapely
from shapely.geometry import Polygon as ShapelyPolygon

import mdmp_drake.importers.namosim as mut
from mdmp_drake import cli, scenes
from mdmp_drake.loader import load_scene
from mdmp_drake.pipeline import solve
from mdmp_drake.scene import Box, Disc, Polygon, SceneError
from mdmp_drake.testing import comb_path
from mdmp_drake.verify import verify
from mdmp_drake.world import shape_vertices


def circle(cx: float, cy: float, r: float) -> str:
    """A circle as four cubic Bezier arcs, as Inkscape draws namosim's robots and goals."""
    k = 0.5523 * r
    return (f"M {cx + r},{cy} C {cx + r},{cy + k} {cx + k},{cy + r} {cx},{cy + r} "
            f"C {cx - k},{cy + r} {cx - r},{cy + k} {cx - r},{cy} "
            f"C {cx - r},{cy - k} {cx - k},{cy - r} {cx},{cy - r} "
            f"C {cx + k},{cy - r} {cx + r},{cy - k} {cx + r},{cy} Z")


def rotated_square(cx: float, cy: float, side: float, degrees: float) -> str:
    c, s = math.cos(math.radians(degrees)), math.sin(math.radians(degrees))
    h = side / 2
    corners = ((-h, -h), (h, -h), (h, h), (-h, h))
    pts = [(cx + c * x - s * y, cy + s * x + c * y) for x, y in corners]
    return "M " + " L ".join(f"{x},{y}" for x, y in pts) + " Z"


ROBOT_CM = (40.0, 60.0, 10.0)
GOAL_CM = (260.0, 60.0)
SVG = f"""<?xml version="1.0" encoding="UTF-8"?>
<svg xmlns="http://www.w3.org/2000/svg" viewBox="0 0 300 200" width="300cm" height="200cm">
  <namo_config cell_size_cm="5">
    <agent agent_id="robot_0"><goal goal_id="goal_0"/></agent>
  </namo_config>
  <path id="wall_top" type="wall" d="M 0,0 H 300 V 10 H 0 Z"/>
  <path id="wall_l" type="wall" d="M 20,140 H 120 V 190 H 20 V 140 M 70,140 V 140"/>
  <path id="wall_ell" type="wall" d="M 160,190 H 280 V 140 H 260 V 170 H 160 Z"/>
  <path id="crate" type="movable" d="m 140,50 h 20 v 20 h -20 z"/>
  <path id="ell" type="movable" d="M 200,110 H 240 V 120 H 210 V 135 H 200 Z"/>
  <path id="tilted" type="movable" d="{rotated_square(60.0, 110.0, 20.0, -30.0)}"/>
  <path id="robot_0" type="shape" angle="90" d="{circle(*ROBOT_CM)}"/>
  <path id="goal_0" d="{circle(*GOAL_CM, 8.0)}"/>
</svg>
"""
#: Height of the map, in metres (the y flip: y_m = H - y_cm / 100).
H = 2.0
#: The robot's outline is four Bezier arcs: within 3e-4 of its radius of the true circle.
RADIUS_ATOL = 3e-4 * ROBOT_CM[2] / 100
#: Areas of the convex pieces add up to the outline's area to rounding (m^2).
AREA_ATOL = 1e-9


def world_polygon(obstacle) -> ShapelyPolygon:
    """Union of an obstacle's shapes in the world (poses of converted obstacles have theta 0)."""
    pieces = []
    for shape in obstacle.geometry:
        v = shape_vertices(shape)
        x, y, th = shape.offset
        c, s = math.cos(th), math.sin(th)
        pts = v @ np.array([[c, s], [-s, c]]) + [x + obstacle.pose[0], y + obstacle.pose[1]]
        pieces.append(ShapelyPolygon(pts))
    return shapely.union_all(pieces)


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    path = tmp_path_factory.mktemp("namosim") / "test_map.svg"
    path.write_text(SVG)
    out = path.with_suffix(".yaml")
    assert cli.main(["import", "namosim", str(path), "--out", str(out), "--quiet"]) == 0
    return load_scene(out)


def test_units_axes_and_poses(converted):
    s = converted
    assert s.name == "test_map"
    assert s.workspace == [0.0, 3.0, 0.0, 2.0]
    np.testing.assert_allclose(s.start, [0.4, H - 0.6, math.pi / 2], atol=1e-6)
    np.testing.assert_allclose(s.goal[:2], [2.6, H - 0.6], atol=1e-6)
    assert s.planner.goal_angle_tolerance == pytest.approx(math.pi)  # the goal has no angle
    (disc,) = s.robot.geometry
    assert isinstance(disc, Disc)
    assert disc.radius == pytest.approx(0.1, abs=RADIUS_ATOL)
    # Limits scaled from the 0.2 m reference robot: half of 0.1 m and 0.05 m a step.
    np.testing.assert_allclose(s.robot.limits.upper, [0.05, 0.025, 0.3], rtol=RADIUS_ATOL * 10)


def test_walls_are_convex_pieces(converted):
    walls = {o.name: o for o in converted.obstacles if o.mode == "fixed"}
    assert set(walls) == {"wall_top", "wall_l", "wall_ell"}
    top = world_polygon(walls["wall_top"])
    assert top.area == pytest.approx(3.0 * 0.1, abs=AREA_ATOL)
    ell = walls["wall_ell"]
    assert len(ell.geometry) == 2 and all(isinstance(g, Polygon) for g in ell.geometry)
    # 1.2 x 0.2 m plus 0.2 x 0.3 m, less their 0.2 x 0.2 m overlap.
    expected = 1.2 * 0.2 + 0.2 * 0.5 - 0.2 * 0.2
    assert sum(ShapelyPolygon(g.vertices).area for g in ell.geometry) == pytest.approx(
        expected, abs=AREA_ATOL)
    assert world_polygon(ell).area == pytest.approx(expected, abs=AREA_ATOL)
    # The world y of the L's long arm: SVG y 170..190 cm is y 0.1..0.3 m.
    assert world_polygon(ell).bounds == pytest.approx((1.6, 0.1, 2.8, 0.6), abs=1e-9)


def test_movables(converted):
    movables = {o.name: o for o in converted.obstacles if o.mode == "translate"}
    assert set(movables) == {"crate", "ell", "tilted"}
    crate = movables["crate"]
    assert crate.pose == pytest.approx([1.5, H - 0.6, 0.0])
    (box,) = crate.geometry
    assert isinstance(box, Box) and box.size == pytest.approx([0.2, 0.2])
    (tilted,) = movables["tilted"].geometry
    assert isinstance(tilted, Box) and tilted.size == pytest.approx([0.2, 0.2])
    # -30 degrees in SVG's y-down frame is +30 degrees with y up.
    assert tilted.offset[2] == pytest.approx(math.radians(30.0))
    ell = movables["ell"]
    assert len(ell.geometry) == 2
    assert world_polygon(ell).area == pytest.approx(0.4 * 0.1 + 0.1 * 0.15, abs=AREA_ATOL)
    # The pose is the centroid of the outline (namosim's pose of a movable).
    outline = ShapelyPolygon([(2.0, H - 1.1), (2.4, H - 1.1), (2.4, H - 1.2), (2.1, H - 1.2),
                              (2.1, H - 1.35), (2.0, H - 1.35)])
    assert ell.pose[:2] == pytest.approx([outline.centroid.x, outline.centroid.y])


def test_converted_map_solves(converted):
    result = solve(converted)
    assert result.status == "feasible", result.message
    assert verify(converted, result.trajectory, result.displacements()).feasible


@pytest.mark.parametrize(("svg", "message"), [
    (SVG.replace('viewBox="0 0 300 200"', ""), "no viewBox"),
    (SVG.replace('viewBox="0 0 300 200"', 'viewBox="10 0 300 200"'), "start at 0 0"),
    (SVG.replace("namo_config", "config"), "no <namo_config>"),
    (SVG.replace('<path id="goal_0"', '<path id="goal_9"'), "no <path id='goal_0'>"),
    (SVG.replace('angle="90"', 'angle="right"'), "angle 'right' is not a number"),
    (SVG.replace('d="m 140,50 h 20 v 20 h -20 z"', 'd="m 140,50 h 20"'), "encloses no area"),
    (SVG[:200], "not valid XML"),
    ('<!DOCTYPE svg [<!ENTITY a "aaaa">]><svg viewBox="0 0 1 1"/>', "entity"),
    ("<html/>", "not <svg>"),
])
def test_bad_maps(tmp_path, capsys, svg, message):
    path = tmp_path / "bad.svg"
    path.write_text(svg)
    with pytest.raises(mut.NamosimError) as info:
        mut.convert_file(path)
    assert message in str(info.value)
    assert cli.main(["import", "namosim", str(path), "--out", str(tmp_path / "s.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(path) in err[0]
    assert not (tmp_path / "s.yaml").exists()


def test_robot_in_a_wall_is_reported(tmp_path):
    path = tmp_path / "blocked.svg"
    path.write_text(SVG.replace(circle(*ROBOT_CM), circle(40.0, 5.0, 4.0)))
    with pytest.raises(mut.NamosimError, match="start"):
        mut.convert_file(path)


def test_bundled_namosim_maps():
    names = scenes.names("namosim")
    assert names == ["namosim/1_robot_2_obstacles", "namosim/intersections_base",
                     "namosim/minimal_stilman_2005"]
    assert not set(names) & set(scenes.names())
    licence = scenes.path(names[0]).with_name("LICENSE").read_text()
    assert "MIT License" in licence and "BROWN David" in licence
    for name in names:
        text = scenes.path(name).read_text()
        assert "LICENSE beside this file" in text.split("\nname:")[0]
        assert scenes.load(name).name == name.split("/")[1]


def test_bundled_minimal_stilman_solves():
    scene = scenes.load("namosim/minimal_stilman_2005")
    result = solve(scene)
    assert result.status == "feasible", result.message


@pytest.mark.parametrize("name", ["namosim/nope", "../namosim/minimal_stilman_2005", "namosim/"])
def test_unknown_namosim_name(name):
    with pytest.raises(SceneError, match="no bundled scene") as info:
        scenes.load(name)
    assert "namosim/minimal_stilman_2005" in str(info.value)
    with pytest.raises(SceneError, match="no bundled scene folder"):
        scenes.names("..")


# ------------------------------------------------------------------------------------------------
# Guarded reading, bounded work, transforms, coordinates, the nudge
# ------------------------------------------------------------------------------------------------

#: A comb of this many teeth: the triangle merge it replaces grew with the cube of the teeth
#: (a 36 KB comb took over 120 s); the merge by diagonals keeps one piece per tooth and one
#: per gap of the spine.
TEETH = 300


def _write(tmp_path, svg: str | bytes, name: str = "map.svg"):
    path = tmp_path / name
    if isinstance(svg, bytes):
        path.write_bytes(svg)
    else:
        path.write_text(svg)
    return path


def test_comb_wall_is_bounded_work(tmp_path):
    svg = SVG.replace('viewBox="0 0 300 200"', f'viewBox="0 0 {20 + 4 * TEETH} 200"').replace(
        '<path id="wall_l" type="wall" d="M 20,140 H 120 V 190 H 20 V 140 M 70,140 V 140"/>',
        f'<path id="wall_l" type="wall" d="{comb_path(TEETH)}"/>').replace(
        '<path id="wall_ell" type="wall" d="M 160,190 H 280 V 140 H 260 V 170 H 160 Z"/>', "")
    path = _write(tmp_path, svg)
    scene = mut.convert_file(path).scene
    (wall,) = [o for o in scene.obstacles if o.name == "wall_l"]
    # Every tooth is a piece of its own; the spine splits at most once per tooth.
    assert TEETH < len(wall.geometry) <= 4 * TEETH
    area = 4 * TEETH / 100 * 0.2 + TEETH * 0.02 * 0.3
    assert world_polygon(wall).area == pytest.approx(area, rel=1e-9)


def test_convex_pieces_pass_the_loader_and_cover_the_outline():
    from mdmp_drake.scene import polygon_defect

    # A star with 40 points and a square hole: reflex vertices everywhere.
    angles = np.linspace(0, 2 * math.pi, 80, endpoint=False)
    radii = np.where(np.arange(80) % 2 == 0, 1.0, 0.45)
    star = ShapelyPolygon(np.column_stack([radii * np.cos(angles), radii * np.sin(angles)]),
                          holes=[[(-0.1, -0.1), (0.1, -0.1), (0.1, 0.1), (-0.1, 0.1)]])
    pieces = mut.convex_pieces(star)
    assert all(polygon_defect(list(p.exterior.coords)[:-1]) is None for p in pieces)
    assert shapely.union_all(pieces).symmetric_difference(star).area < AREA_ATOL
    assert sum(p.area for p in pieces) == pytest.approx(star.area, abs=AREA_ATOL)


def test_many_subpaths(tmp_path):
    squares = " ".join(f"M {x},{y} h 1 v 1 h -1 z" for x in range(0, 200, 4)
                       for y in range(100, 116, 4))
    ok = _write(tmp_path, SVG.replace('d="m 140,50 h 20 v 20 h -20 z"', f'd="{squares}"'))
    crate = next(o for o in mut.convert_file(ok).scene.obstacles if o.name == "crate")
    assert len(crate.geometry) == 50 * 4
    too_many = " ".join(f"M {x % 300},{100 + x // 300} h 0.5 v 0.5 h -0.5 z"
                        for x in range(mut.MAX_SUBPATHS + 1))
    bad = _write(tmp_path, SVG.replace('d="m 140,50 h 20 v 20 h -20 z"', f'd="{too_many}"'),
                 "bad.svg")
    with pytest.raises(mut.NamosimError, match=f"more than {mut.MAX_SUBPATHS}"):
        mut.convert_file(bad)


def test_transform_is_applied(tmp_path):
    moved = SVG.replace('<path id="crate" type="movable" d="m 140,50 h 20 v 20 h -20 z"/>',
                        '<g transform="translate(10 0)"><path id="crate" type="movable" '
                        'transform="translate(0 20)" d="m 140,50 h 20 v 20 h -20 z"/></g>')
    scene = mut.convert_file(_write(tmp_path, moved)).scene
    crate = next(o for o in scene.obstacles if o.name == "crate")
    assert crate.pose == pytest.approx([1.6, H - 0.8, 0.0])
    turned = SVG.replace('d="m 140,50 h 20 v 20 h -20 z"',
                         'transform="rotate(30 150 60)" d="m 140,50 h 20 v 20 h -20 z"')
    crate = next(o for o in mut.convert_file(_write(tmp_path, turned, "t.svg")).scene.obstacles
                 if o.name == "crate")
    assert crate.pose == pytest.approx([1.5, H - 0.6, 0.0])
    assert crate.geometry[0].offset[2] == pytest.approx(-math.radians(30.0))


@pytest.mark.parametrize(("edit", "message"), [
    (lambda s: s.replace('d="m 140,50 h 20 v 20 h -20 z"', 'd="m 140,50 h 1e308 v 20 h -20 z"'),
     "crate'"),
    (lambda s: s.replace('d="m 140,50 h 20 v 20 h -20 z"', 'd="m 140,50 h nan v 20 h -20 z"'),
     "crate'"),
    (lambda s: s.replace('viewBox="0 0 300 200"', 'viewBox="0 0 inf inf"'), "must be finite"),
    (lambda s: s.replace('viewBox="0 0 300 200"', 'viewBox="0 0 1e300 200"'), "must be finite"),
    (lambda s: s.replace('d="m 140,50 h 20 v 20 h -20 z"',
                         'transform="scale(" d="m 140,50 h 20 v 20 h -20 z"'), "transform"),
])
def test_bad_coordinates_name_the_element(tmp_path, capsys, edit, message):
    path = _write(tmp_path, edit(SVG))
    assert cli.main(["import", "namosim", str(path), "--out", str(tmp_path / "s.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(path) in err[0], err
    reason = err[0].rsplit(":", 1)[-1].strip()
    assert reason  # never an empty reason


_WALL = '<path id="wall_top" type="wall" d="M 0,0 H 300 V 10 H 0 Z"/>'


@pytest.mark.parametrize(("edit", "message"), [
    # A second wall under the first one's id was dropped unsaid (a dict keyed by id).
    (lambda s: s.replace(_WALL, _WALL + _WALL.replace("V 10", "V 20")),
     "two <path> elements have id 'wall_top'"),
    (lambda s: s.replace('<path id="goal_0"', '<path id="robot_0" d="M 0,0 h 1 v 1 z"/>'
                                              '<path id="goal_0"'), "id 'robot_0'"),
    # Obstacles that are not paths (a rect, a <use> of a wall) vanished from the scene.
    (lambda s: s.replace(_WALL, _WALL + '<rect id="box" type="movable" x="140" y="90" '
                                        'width="20" height="20"/>'), "element <rect> 'box'"),
    (lambda s: s.replace(_WALL, _WALL + '<use href="#wall_top" transform="translate(0 150)"/>'),
     "element <use> None"),
    # A wall without an id, a type namosim does not know, a wall that is never drawn: each was
    # skipped without a word.
    (lambda s: s.replace(_WALL, _WALL + '<path type="wall" d="M 130,80 H 170 V 120 H 130 Z"/>'),
     "a <path> without an id has type 'wall': give it an id"),
    (lambda s: s.replace('type="movable"', 'type="Movable"', 1),
     "has type 'Movable'; namosim's path types are wall, movable, shape, orientation"),
    (lambda s: s.replace(_WALL, _WALL + '<defs><path id="hidden" type="wall" '
                                        'd="M 130,80 H 170 V 120 H 130 Z"/></defs>'),
     "<path> 'hidden' of type 'wall' lies inside <defs>"),
])
def test_every_obstacle_is_converted_or_refused(tmp_path, capsys, edit, message):
    path = _write(tmp_path, edit(SVG))
    assert cli.main(["import", "namosim", str(path), "--out", str(tmp_path / "s.yaml")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0] and str(path) in err[0], err
    assert not (tmp_path / "s.yaml").exists()


def test_out_with_a_trailing_slash_is_a_folder(tmp_path, capsys):
    path = _write(tmp_path, SVG)
    out = f"{tmp_path}/new/"
    assert cli.main(["import", "namosim", str(path), "--out", out]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"mdmp: error: --out {out}: is a folder; give the scene file to write"]
    assert not (tmp_path / "new").exists()


def test_out_that_is_a_fifo_is_not_replaced(tmp_path, capsys):
    import os

    path = _write(tmp_path, SVG)
    out = tmp_path / "s.yaml"
    os.mkfifo(out)
    assert cli.main(["import", "namosim", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"mdmp: error: --out {out}: cannot write: ")
    assert "not a regular file" in err[0] and out.is_fifo()


@pytest.mark.parametrize("what", ["fifo", "dev_zero", "empty", "utf16", "proc_out"])
def test_import_guards(tmp_path, capsys, what):
    import os

    path = tmp_path / "map.svg"
    out = tmp_path / "s.yaml"
    if what == "fifo":
        os.mkfifo(path)
    elif what == "dev_zero":
        path.symlink_to("/dev/zero")
    elif what == "empty":
        path.write_text("")
    elif what == "utf16":
        path.write_bytes(SVG.replace("UTF-8", "UTF-16").encode("utf-16"))
    else:
        path.write_text(SVG)
        out = "/proc/no_such_folder/s.yaml"
    expected = {"fifo": "a FIFO", "dev_zero": "a character device", "empty": "not valid XML",
                "utf16": "UTF-16", "proc_out": "--out"}[what]
    assert cli.main(["import", "namosim", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0], err


def test_start_just_inside_a_wall_is_nudged(tmp_path, capsys):
    # The robot (radius 10 cm) 4 mm into the top wall (10 cm thick): moved out by 4.1 mm (its
    # outline of Bezier arcs is 0.03 mm short of the radius; 0.1 mm of clearance).
    inside = SVG.replace(circle(*ROBOT_CM), circle(40.0, 19.6, 10.0))
    path = _write(tmp_path, inside)
    out = tmp_path / "s.yaml"
    assert cli.main(["import", "namosim", str(path), "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "note: the start overlapped a wall" in printed and "moved 4.1 mm" in printed
    scene = load_scene(out)
    assert "# the start overlapped a wall" in out.read_text()
    assert scene.start[1] == pytest.approx(H - 0.1 - scene.robot.geometry[0].radius
                                           - mut.NUDGE_CLEARANCE_M, abs=2e-4)
    # Deeper than NUDGE_RATIO of the radius: refused as before.
    deep = _write(tmp_path, SVG.replace(circle(*ROBOT_CM), circle(40.0, 14.0, 10.0)), "d.svg")
    with pytest.raises(mut.NamosimError, match="start"):
        mut.convert_file(deep)


def test_rectangular_robot_keeps_its_shape(tmp_path):
    rect = SVG.replace(f'd="{circle(*ROBOT_CM)}"', 'd="M 20,55 H 60 V 65 H 20 Z"')
    scene = mut.convert_file(_write(tmp_path, rect)).scene
    (box,) = scene.robot.geometry
    # The robot frame turns with the start heading (90 degrees): the 40 cm side along the
    # world's x lies along the robot's y.
    assert isinstance(box, Box) and box.size == pytest.approx([0.1, 0.4])
    assert box.offset == pytest.approx([0.0, 0.0, 0.0])


def test_robot_and_goal_as_groups(tmp_path):
    """namosim's newer maps draw the robot and the goal as groups: a ``shape`` path and an
    ``orientation`` line from the centre (here pointing up the page: +90 degrees with y up)."""
    grouped = SVG.replace(
        f'<path id="robot_0" type="shape" angle="90" d="{circle(*ROBOT_CM)}"/>',
        f'<g id="robot_0"><path id="r_shape" type="shape" d="{circle(*ROBOT_CM)}"/>'
        '<path id="r_dir" type="orientation" d="m 40,60 v -10"/></g>').replace(
        f'<path id="goal_0" d="{circle(*GOAL_CM, 8.0)}"/>',
        f'<g id="goal_0"><path id="g_shape" type="shape" d="{circle(*GOAL_CM, 8.0)}"/>'
        '<path id="g_dir" type="orientation" d="m 260,60 h -8"/></g>')
    assert 'g id="robot_0"' in grouped and 'g id="goal_0"' in grouped
    scene = mut.convert_file(_write(tmp_path, grouped)).scene
    np.testing.assert_allclose(scene.start, [0.4, H - 0.6, math.pi / 2], atol=1e-6)
    np.testing.assert_allclose(scene.goal[:2], [2.6, H - 0.6], atol=1e-6)
    assert abs(scene.goal[2]) == pytest.approx(math.pi)  # pointing left: +-pi
    assert scene.planner.goal_angle_tolerance == pytest.approx(0.2)


def arc_circle(cx: float, cy: float, r: float) -> str:
    """A circle as two SVG arcs: an exact circle (each half sampled at CURVE_POINTS points)."""
    return (f"M {cx + r},{cy} A {r},{r} 0 0 1 {cx - r},{cy} "
            f"A {r},{r} 0 0 1 {cx + r},{cy} Z")


#: Vertices of shapely's circle of many segments, scaled to lie outside the true circle, so
#: that containing it means containing the circle; 1 nm off for the rounding of the test's own
#: polygon operations.
CONTAIN_TOL_M = 1e-9
#: Most the converted outline may lie beyond the true circle (m): a half circle as one arc is
#: sampled every 11.25 degrees, chords up to 0.48 mm inside a 10 cm circle; the outline is
#: grown by CURVE_MARGIN times that plus CURVE_PAD_M (0.51 mm); 0.6 mm, far below the 0.1 m
#: radius.
MAX_GROWTH_M = 0.6e-3


@pytest.mark.parametrize("draw", [arc_circle, circle], ids=["arcs", "bezier"])
def test_curved_walls_and_movables_contain_the_curve(tmp_path, draw):
    """A curved wall or movable is converted to an outline that contains the curve (the
    sampled polygon alone is inscribed in it: up to 0.48 mm inside a 10 cm circle), and
    straight-edged obstacles beside it are converted exactly as before."""
    r_cm, wall_cm, crate_cm = 10.0, (150.0, 115.0), (100.0, 30.0)
    curved = SVG.replace(
        '<path id="robot_0"',
        f'<path id="pillar" type="wall" d="{draw(*wall_cm, r_cm)}"/>\n'
        f'  <path id="drum" type="movable" d="{draw(*crate_cm, r_cm)}"/>\n  <path id="robot_0"')
    assert 'id="pillar"' in curved and 'id="drum"' in curved
    plain = mut.convert_file(_write(tmp_path, SVG)).scene
    scene = mut.convert_file(_write(tmp_path, curved)).scene
    by_name = {o.name: o for o in scene.obstacles}
    r = r_cm / 100
    quad_segs = 1024
    outside = r / math.cos(math.pi / (4 * quad_segs))  # the polygon's edges touch the circle
    for name, (cx, cy) in (("pillar", wall_cm), ("drum", crate_cm)):
        centre = shapely.Point(cx / 100, H - cy / 100)
        exact = centre.buffer(outside, quad_segs=quad_segs)
        outline = world_polygon(by_name[name])
        assert exact.buffer(-CONTAIN_TOL_M).within(outline), name
        assert outline.within(centre.buffer(r + MAX_GROWTH_M, quad_segs=quad_segs)), name
    assert by_name["drum"].mode == "translate"
    others = [o for o in scene.obstacles if o.name not in ("pillar", "drum")]
    assert others == plain.obstacles  # dataclasses: every coordinate equal, bit for bit
