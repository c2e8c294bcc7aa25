"""The plan view names the moved obstacles and draws their moves; the overlaps figure says which
path it shows (``mdmp_drake.visualization.figures``).

The results are built by hand on a small scene (no solve): a shifted crate, a turned door, a
slid-and-turned planar block, and a cone moved by less than the snap tolerance.
"""

import math

import numpy as np
import pytest
from matplotlib.patches import FancyArrowPatch

from mdmp_drake import multistart, pipeline
from mdmp_drake.loader import load_scene_string
from mdmp_drake.result import ObstacleResult, Result
from mdmp_drake.visualization import figures
from mdmp_drake.visualization.figures import (
    MOVED_TOL,
    NAMES_ON_PLAN,
    moved_obstacles,
    plot_overlaps,
    plot_plan,
    save_figure,
)

SCENE_YAML = """
name: figures
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.15}
  time_step: 0.1
start: [-1.8, 0.0, 0.0]
goal: [1.8, 0.0, 0.0]
workspace: [-2.0, 2.0, -1.0, 1.0]
obstacles:
  - name: crate
    mode: translate
    pose: [-0.9, 0.0, 0.0]
    geometry:
      - !Box {size: [0.3, 0.3]}
  - name: door
    mode: rotate
    pose: [0.0, 0.5, 0.0]
    geometry:
      - !Box {size: [0.5, 0.06], offset: [0.0, -0.25, 1.5707963267948966]}
  - name: block
    mode: planar
    pose: [0.9, 0.0, 0.3]
    geometry:
      - !Box {size: [0.4, 0.2]}
  - name: cone
    mode: translate
    pose: [0.0, -0.7, 0.0]
    geometry:
      - !Disc {radius: 0.1}
"""

N_STATES = 40
CRATE_SHIFT = [0.0, 0.3]
DOOR_TURN = 1.2
BLOCK_MOVE = [0.0, -0.45, -0.3]
#: The cone moves by this much: below the snap tolerance, so it is neither drawn nor named.
CONE_SHIFT = [0.0, 0.4 * MOVED_TOL]
#: Pixel slack of a text's box when telling whether it lies inside the canvas (anti-aliasing).
CANVAS_SLACK_PX = 1.0


@pytest.fixture(scope="module")
def scene():
    return load_scene_string(SCENE_YAML)


def obstacle(scene, name: str, displacement: list[float], profile=()) -> ObstacleResult:
    from mdmp_drake.geometry import displaced_pose, displacement_size

    ob = next(o for o in scene.obstacles if o.name == name)
    return ObstacleResult(name=name, mode=ob.mode, d=displacement_size(ob, displacement),
                          displacement=list(displacement),
                          pose=[float(v) for v in displaced_pose(ob, displacement)],
                          profile=[list(p) for p in profile])


def make_result(scene) -> Result:
    xs = np.linspace(-1.8, 1.8, N_STATES)
    trajectory = [[float(x), 0.0, 0.0] for x in xs]
    crate_profile = [(s, -0.1 * math.sin(math.pi * (s - 6) / 6)) for s in range(6, 13)]
    obstacles = [obstacle(scene, "crate", CRATE_SHIFT, crate_profile),
                 obstacle(scene, "door", [DOOR_TURN]),
                 obstacle(scene, "block", BLOCK_MOVE),
                 obstacle(scene, "cone", CONE_SHIFT)]
    return Result(status="feasible", feasible=True, sum_y=0.1,
                  sum_d=sum(o.d for o in obstacles), moved=4, touched=1, reached_goal=True,
                  trajectory=trajectory, obstacles=obstacles)


def texts_by_gid(fig) -> dict[str, str]:
    return {t.get_gid(): t.get_text() for t in fig.axes[0].texts if t.get_gid()}


def arrows(fig) -> dict[str, FancyArrowPatch]:
    return {p.get_gid(): p for p in fig.axes[0].patches
            if isinstance(p, FancyArrowPatch) and p.get_gid()}


def test_moved_threshold_is_the_snap_tolerance():
    assert MOVED_TOL == pipeline.SNAP_TOL == multistart.TINY


def test_plan_names_and_arrows_the_moved_obstacles(scene, tmp_path):
    result = make_result(scene)
    fig = plot_plan(scene, result)
    save_figure(fig, tmp_path / "plan.png")
    texts = texts_by_gid(fig)
    names = {gid.removeprefix("name:"): text for gid, text in texts.items()
             if gid.startswith("name:")}
    assert names == {"crate": "crate", "door": "door", "block": "block"}
    drawn = arrows(fig)
    # One arrow per obstacle that shifts, one arc per obstacle that turns; none for the cone.
    assert {g for g in drawn if g.startswith("move:")} == {"move:crate", "move:block"}
    assert {g for g in drawn if g.startswith("turn:")} == {"turn:door", "turn:block"}
    # The crate's arrow runs from its original centroid to its displaced one.
    start, end = drawn["move:crate"]._posA_posB
    np.testing.assert_allclose(start, [-0.9, 0.0], atol=1e-12)
    np.testing.assert_allclose(end, [-0.9 + CRATE_SHIFT[0], CRATE_SHIFT[1]], atol=1e-12)
    # Each turn is labelled with its angle in degrees and radians, and its pivot is marked.
    assert texts["angle:door"] == f"+{math.degrees(DOOR_TURN):.1f}° (+{DOOR_TURN:.3f} rad)"
    assert texts["angle:block"] == (f"{math.degrees(BLOCK_MOVE[2]):+.1f}° "
                                    f"({BLOCK_MOVE[2]:+.3f} rad)")
    pivots = {ln.get_gid(): ln.get_xydata()[0] for ln in fig.axes[0].get_lines()
              if (ln.get_gid() or "").startswith("pivot:")}
    assert set(pivots) == {"pivot:door", "pivot:block"}
    np.testing.assert_allclose(pivots["pivot:door"], [0.0, 0.5])
    # The door's arc is the path of its farthest point, between the rays from the pivot to that
    # point before and after the turn: equal lengths, DOOR_TURN apart.
    rays = [ln.get_xydata() for ln in fig.axes[0].get_lines() if ln.get_gid() == "ray:door"]
    assert len(rays) == 2
    (p0, a), (p1, b) = rays
    np.testing.assert_allclose([p0, p1], [[0.0, 0.5]] * 2)
    assert np.hypot(*(a - p0)) == pytest.approx(np.hypot(*(b - p1)), rel=1e-12)
    assert np.hypot(*(a - p0)) == pytest.approx(math.hypot(0.5, 0.03), rel=1e-12)
    turn = math.atan2(b[1] - 0.5, b[0]) - math.atan2(a[1] - 0.5, a[0])
    assert turn == pytest.approx(DOOR_TURN, rel=1e-12)


def test_sub_threshold_move_is_not_counted_nor_labelled(scene):
    result = make_result(scene)
    fig = plot_plan(scene, result)
    assert not any("cone" in (g or "") for g in texts_by_gid(fig))
    assert "move:cone" not in arrows(fig)
    assert [ob.name for ob, _ in moved_obstacles(scene, result)] == ["crate", "door", "block"]
    # Result.moved (4) counts the cone; the title counts 3 and says that one more moved less.
    assert fig.axes[0].get_title().startswith(
        f"figures — Σy = 0.100, Σd = {result.sum_d:.3f}, moved = 3 (+1 by |d| < 0.001)")
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert "displaced pose (|d| ≥ 0.001)" in labels
    assert "pivot, turn" in labels


def test_many_moved_obstacles_are_numbered_with_a_key(scene, monkeypatch, tmp_path):
    """Beyond NAMES_ON_PLAN moved obstacles the plan shows numbers in path order, and the key
    beside the axes names each one with its move; every key entry lies inside the canvas."""
    monkeypatch.setattr(figures, "NAMES_ON_PLAN", 2)
    assert NAMES_ON_PLAN > 2
    fig = plot_plan(scene, make_result(scene))
    # Drawn at the figure's own dpi, so that the window extents are in its pixels.
    save_figure(fig, tmp_path / "plan.png", dpi=int(fig.dpi))
    names = {g.removeprefix("name:"): t for g, t in texts_by_gid(fig).items()
             if g.startswith("name:")}
    assert names == {"crate": "1", "door": "2", "block": "3"}  # as the path passes them
    key = fig.legends[1]
    assert key.get_title().get_text() == "moved (|d| ≥ 0.001)"
    entries = [t.get_text() for t in key.get_texts()]
    assert entries == ["1  crate: 0.300 m",
                       f"2  door: +{math.degrees(DOOR_TURN):.1f}° (+{DOOR_TURN:.3f} rad)",
                       f"3  block: 0.450 m, {math.degrees(BLOCK_MOVE[2]):+.1f}° "
                       f"({BLOCK_MOVE[2]:+.3f} rad)"]
    canvas = fig.bbox
    for text in [*key.get_texts(), key.get_title()]:
        box = text.get_window_extent()
        assert canvas.x0 - CANVAS_SLACK_PX <= box.x0 and box.x1 <= canvas.x1 + CANVAS_SLACK_PX


def test_overlaps_titles_name_the_paths(scene, tmp_path):
    result = make_result(scene)
    fig = plot_overlaps(scene, result)
    save_figure(fig, tmp_path / "overlaps.png")
    top, bottom = fig.axes
    assert "planning path" in top.get_title() and "original poses" in top.get_title()
    assert bottom.get_title().startswith("final path (result.trajectory)")
    # The final path crosses the original poses of all but the cone, and no displaced one.
    assert "no overlaps with obstacles at displaced poses" in bottom.get_title()
    final = {ln.get_label(): ln for ln in bottom.get_lines() if ln.get_label()[0] != "_"}
    assert set(final) == {"crate (original pose)", "door (original pose)", "block (original pose)"}
    assert all(ln.get_linestyle() == "--" for ln in final.values())
    # The crate is 0.3 m across on a path along y = 0 with a 0.15 m robot: 0.3 m deep.
    crate = np.asarray(final["crate (original pose)"].get_ydata(), float)
    assert np.nanmin(crate) == pytest.approx(-0.3, abs=0.01)
    planning = [ln for ln in top.get_lines() if ln.get_label() == "crate"]
    assert len(planning) == 1 and np.nanmin(planning[0].get_ydata()) == pytest.approx(-0.1)


def test_overlaps_final_path_against_displaced_obstacles(scene):
    """A final path that still crosses a displaced obstacle shows it as a solid line."""
    result = make_result(scene)
    result.obstacles[0] = obstacle(scene, "crate", [0.0, 0.1])
    fig = plot_overlaps(scene, result)
    bottom = fig.axes[1]
    assert "solid: obstacles at displaced poses" in bottom.get_title()
    solid = [ln for ln in bottom.get_lines() if ln.get_label() == "crate"]
    assert len(solid) == 1 and solid[0].get_linestyle() == "-"
    # Shifted 0.1 m of the 0.3 m it needed: 0.2 m deep.
    assert np.nanmin(solid[0].get_ydata()) == pytest.approx(-0.2, abs=0.01)
