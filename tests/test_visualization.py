"""Tests for ``mdmp_drake.visualization``: the PNG figures and the meshcat view and HTML export."""

import base64
import dataclasses
import math
import re
import subprocess
import sys

import msgpack
import numpy as np
import psutil
import pytest
from matplotlib.figure import Figure
from matplotlib.image import imread

from mdmp_drake.loader import load_scene_string
from mdmp_drake.result import ObstacleResult, Result
from mdmp_drake.visualization import (
    PlanView,
    make_meshcat,
    plot_overlaps,
    plot_plan,
    save_figure,
    save_plan_html,
    slide_windows,
)
from mdmp_drake.visualization.meshcat_view import SLIDE_STATES, obstacle_path

SCENE_YAML = """
name: tiny
robot:
  model: dct
  geometry:
    - !Disc {radius: 0.15}
  time_step: 0.1
start: [-1.2, 0.0, 0.0]
goal: [1.2, 0.0, 0.0]
workspace: [-1.5, 1.5, -0.6, 0.6]
obstacles:
  - name: crate
    mode: translate
    pose: [0.0, 0.0, 0.0]
    geometry:
      - !Box {size: [0.3, 0.3]}
  - name: door
    mode: rotate
    pose: [0.8, 0.45, 0.0]
    geometry:
      - !Box {size: [0.3, 0.06], offset: [0.15, 0.0, 0.0]}
  - name: pillar
    mode: fixed
    pose: [-0.6, -0.45, 0.0]
    geometry:
      - !Disc {radius: 0.1}
"""

N_STATES = 30
CRATE_DISPLACEMENT = [0.0, 0.32]
#: The robot touches the crate from this state on (its first profile sample).
FIRST_CONTACT = 10.0
#: Pixels with a colour within this distance (RGB in [0, 1]) of the cyan fill count as cyan; the
#: fill is drawn with alpha 0.85 over white or grey, which stays well within it.
CYAN_TOL = 0.25
CYAN = np.array([0.0, 0.8, 0.92])


@pytest.fixture(scope="module")
def scene():
    return load_scene_string(SCENE_YAML)


def make_result(*, profile: bool = True, status: str = "feasible") -> Result:
    xs = np.linspace(-1.2, 1.2, N_STATES)
    trajectory = [[float(x), 0.0, 0.0] for x in xs]
    prof = ([[FIRST_CONTACT + 0.5 * j, -0.15 * math.sin(math.pi * j / 16)] for j in range(17)]
            if profile else [])
    crate = ObstacleResult(
        name="crate", mode="translate", y=0.15, d=float(np.hypot(*CRATE_DISPLACEMENT)),
        displacement=list(CRATE_DISPLACEMENT), pose=[0.0, CRATE_DISPLACEMENT[1], 0.0],
        direction=[0.0, 1.0], profile=prof)
    door = ObstacleResult(name="door", mode="rotate", pose=[0.8, 0.45, 0.0], displacement=[0.0])
    samples = {
        "crate": [[0.0, 0.02 * k, 0.0, int(k >= 14)] for k in range(20)],
        "door": [[0.8, 0.45, 0.1 * k, 0] for k in range(5)],
    }
    return Result(status=status, feasible=status == "feasible", sum_y=0.15,
                  sum_d=crate.d, moved=1, touched=1, reached_goal=True, trajectory=trajectory,
                  obstacles=[crate, door], refinement={"samples": samples})


@pytest.fixture(scope="module")
def meshcat():
    return make_meshcat()


# ------------------------------------------------------------------------------------------------
# Figures
# ------------------------------------------------------------------------------------------------


def read_png(fig: Figure, path, dpi: int) -> np.ndarray:
    save_figure(fig, path, dpi=dpi)
    img = imread(path)
    w, h = fig.get_size_inches() * dpi
    assert abs(img.shape[1] - w) <= 1 and abs(img.shape[0] - h) <= 1, (img.shape, w, h)
    return img[..., :3]


def pixel(fig: Figure, img: np.ndarray, x: float, y: float) -> np.ndarray:
    """The colour of the image at data point (x, y) of the figure's first axes."""
    px, py = fig.axes[0].transData.transform((x, y))
    return img[round(float(img.shape[0] - py)), round(float(px))]


def is_cyan(rgb: np.ndarray) -> np.ndarray:
    return np.linalg.norm(rgb - CYAN, axis=-1) < CYAN_TOL


def test_plot_plan_png(scene, tmp_path):
    result = make_result()
    fig = plot_plan(scene, result)
    dpi = int(fig.dpi)  # save at the figure's own dpi so that transData maps to image pixels
    img = read_png(fig, tmp_path / "plan.png", dpi)
    assert img.std() > 0.1
    cyan = is_cyan(img)
    assert cyan.sum() > 100
    # The displaced crate is cyan (a point of it off the path and the footprints' outlines); the
    # crate's original pose, where the displaced one does not reach, is not.
    assert is_cyan(pixel(fig, img, 0.1, CRATE_DISPLACEMENT[1] + 0.1))
    assert not is_cyan(pixel(fig, img, 0.1, -0.1))
    # The fixed pillar is drawn dark.
    assert pixel(fig, img, -0.6, -0.45).max() < 0.35
    title = fig.axes[0].get_title()
    assert title.startswith("tiny — Σy = 0.150, Σd = 0.320, moved = 1")
    labels = [t.get_text() for t in fig.legends[0].get_texts()]
    assert {"fixed", "original pose", "displaced pose (|d| ≥ 0.001)", "path", "start",
            "goal"} <= set(labels)


@pytest.mark.parametrize("workspace", [[-0.4, 0.4, -2.5, 2.5], [-1.5, 1.5, -1.5, 1.5],
                                       [-6.0, 6.0, -0.5, 0.5]], ids=["portrait", "square", "wide"])
def test_plot_plan_legend_fits_any_aspect(scene, workspace, tmp_path):
    """Every legend entry lies inside the canvas, whatever the workspace's aspect."""
    reshaped = dataclasses.replace(scene, workspace=workspace, start=[0.0, workspace[2] + 0.2, 0.0],
                                   goal=[0.0, workspace[3] - 0.2, 0.0])
    fig = plot_plan(reshaped, make_result())
    read_png(fig, tmp_path / "plan.png", int(fig.dpi))  # draws with the final layout
    legend = fig.legends[0]  # below the axes (the crate is named on the plan: no key beside)
    labels = [t.get_text() for t in legend.get_texts()]
    assert labels == ["fixed", "original pose", "displaced pose (|d| ≥ 0.001)", "move", "path",
                      "robot", "start", "goal"]
    canvas = fig.bbox
    for text in legend.get_texts():
        box = text.get_window_extent()
        assert canvas.x0 <= box.x0 and box.x1 <= canvas.x1, (text.get_text(), box, canvas)
        assert canvas.y0 <= box.y0 and box.y1 <= canvas.y1, (text.get_text(), box, canvas)


def test_plot_plan_status_title_and_given_axes(scene):
    fig = Figure()
    ax = fig.add_subplot()
    out = plot_plan(scene, make_result(status="infeasible"), ax=ax, footprint_every=0)
    assert out is fig
    assert ax.get_title().endswith("(infeasible)")
    assert plot_plan(scene, make_result(), title="custom").axes[0].get_title() == "custom"


def test_plot_plan_rejects_foreign_result(scene):
    result = make_result()
    result.obstacles[0].name = "nonexistent"
    with pytest.raises(ValueError, match="nonexistent"):
        plot_plan(scene, result)


def test_plot_overlaps_png(scene, tmp_path):
    fig = plot_overlaps(scene, make_result())
    img = read_png(fig, tmp_path / "overlaps.png", 100)
    assert img.std() > 0.05
    lines = [ln for ln in fig.axes[0].get_lines() if ln.get_label() == "crate"]
    assert len(lines) == 1
    assert np.nanmin(lines[0].get_ydata()) == pytest.approx(-0.15)
    assert not fig.axes[0].texts


def test_plot_overlaps_none(scene, tmp_path):
    fig = plot_overlaps(scene, make_result(profile=False))
    read_png(fig, tmp_path / "none.png", 80)
    assert [t.get_text() for t in fig.axes[0].texts] == ["no overlaps"]


def test_save_figure_is_atomic(scene, tmp_path):
    path = tmp_path / "out" / "plan.png"
    path.parent.mkdir()
    path.write_bytes(b"old")
    save_figure(plot_overlaps(scene, make_result()), path, dpi=50)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert [p.name for p in path.parent.iterdir()] == ["plan.png"]


def test_library_imports_no_pyplot_nor_planner():
    code = ("import sys, mdmp_drake.visualization; "
            "print('matplotlib.pyplot' in sys.modules); "
            "print(sorted(m for m in sys.modules if m.startswith('mdmp_drake')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    assert out[0] == "False"
    # The package imports its verifier and bundled scenes (the public API), the loader (with its
    # guarded file reader and the suspect-scene warnings), and the scene its robot models' names
    # and limits (systems), and the counts in words of their messages (wording, no imports);
    # none of them is the planner.
    allowed = {"mdmp_drake", "mdmp_drake.loader", "mdmp_drake.scene", "mdmp_drake.world",
               "mdmp_drake.wording",
               "mdmp_drake.reading", "mdmp_drake.scene_warnings",
               "mdmp_drake.geometry", "mdmp_drake.result",
               "mdmp_drake.verify", "mdmp_drake.plane_distances", "mdmp_drake.scenes",
               "mdmp_drake.systems",
               "mdmp_drake.systems.robots",
               "mdmp_drake.visualization", "mdmp_drake.visualization.figures",
               "mdmp_drake.visualization.meshcat_view"}
    assert set(eval(out[1])) <= allowed


# ------------------------------------------------------------------------------------------------
# Meshcat
# ------------------------------------------------------------------------------------------------


def html_commands(html: str) -> list[dict]:
    """The meshcat commands embedded in a StaticHtml page."""
    blobs = re.findall(r"data:application/octet-binary;base64,([A-Za-z0-9+/=]+)", html)
    # Extension types (meshcat's typed arrays) are kept as their raw bytes.
    return [msgpack.unpackb(base64.b64decode(blob), raw=False,
                            ext_hook=lambda code, data: data, strict_map_key=False)
            for blob in blobs]


def test_make_meshcat_binds_localhost_only(meshcat):
    listening = [c for c in psutil.Process().net_connections(kind="inet")
                 if c.status == psutil.CONN_LISTEN and c.laddr.port == meshcat.port()]
    assert listening, "no socket listens on the meshcat port"
    assert {c.laddr.ip for c in listening} == {"127.0.0.1"}
    assert meshcat.web_url().startswith("http://localhost:")


def test_save_plan_html(scene, meshcat, tmp_path):
    result = make_result()
    path = save_plan_html(scene, result, tmp_path / "plan.html", meshcat=meshcat)
    html = path.read_text(encoding="utf-8")
    assert not re.search(r"<script[^>]*\bsrc\s*=\s*[\"']?https?:", html, re.IGNORECASE)
    commands = html_commands(html)
    by_type: dict[str, list[dict]] = {}
    for c in commands:
        by_type.setdefault(c["type"], []).append(c)
    objects = {c["path"]: c["object"] for c in by_type["set_object"]}
    crate = obstacle_path("crate")
    displaced_geometry = [p for p in objects if p.startswith(crate + "/")]
    assert displaced_geometry
    # One robot (the original world's), the fixed pillar drawn once.
    assert not any(p.startswith("/drake/displaced/robot") for p in objects)
    assert any(p.startswith("/drake/original/robot_0/") for p in objects)
    assert sum("pillar" in p for p in objects) == 1
    # Colours: the displaced crate cyan and opaque, its original translucent grey.
    material = objects[displaced_geometry[0]]["materials"][0]
    rgb = np.array([(material["color"] >> s) & 0xFF for s in (16, 8, 0)]) / 255
    assert np.linalg.norm(rgb - CYAN) < 0.05 and material["opacity"] == 1.0
    original = next(o for p, o in objects.items() if p.startswith(obstacle_path(
        "crate", displaced=False) + "/"))
    assert original["materials"][0]["opacity"] < 1.0
    # The unmoved door is hidden in the displaced world.
    visible = {(c["path"], c["property"]): c["value"] for c in by_type["set_property"]}
    assert visible[(obstacle_path("door"), "visible")] is False
    assert visible[(crate, "visible")] is True
    assert "/plan/path" in objects and "/plan/start/marker" in objects
    # Refinement samples: 6 accepted (larger, green) and 14 rejected for the crate.
    assert sum(p.startswith("/refinement_samples/crate/accepted/") for p in objects) == 6
    assert sum(p.startswith("/refinement_samples/crate/rejected/") for p in objects) == 14
    assert visible[("/refinement_samples", "visible")] is True
    # The recording: the robot drives, the crate slides.
    (animation,) = by_type["set_animation"]
    clips = {a["path"]: a["clip"] for a in animation["animations"]}
    assert animation["options"]["play"] is True
    robot = next(v for p, v in clips.items() if p.startswith("/drake/original/robot_0"))
    assert robot["fps"] == pytest.approx(1 / scene.robot.time_step)
    positions = next(t for t in robot["tracks"] if t["name"] == ".position")["keys"]
    assert [k["time"] for k in positions] == list(range(N_STATES))
    assert positions[0]["value"][0] == pytest.approx(-1.2)
    assert positions[-1]["value"][0] == pytest.approx(1.2)


def test_animation_slides_before_contact(scene, meshcat):
    result = make_result()
    windows = slide_windows(scene, result)
    assert set(windows) == {"crate"}
    s0, s1 = windows["crate"]
    assert s1 <= FIRST_CONTACT and s0 == max(0.0, s1 - SLIDE_STATES)
    view = PlanView(scene, meshcat)
    view.animate(result, frames_per_state=2)
    commands = html_commands(meshcat.StaticHtml())
    (animation,) = [c for c in commands if c["type"] == "set_animation"]
    clip = next(a["clip"] for a in animation["animations"] if a["path"] == obstacle_path("crate"))
    assert clip["fps"] == pytest.approx(2 / scene.robot.time_step)
    keys = next(t for t in clip["tracks"] if t["name"] == ".position")["keys"]
    assert len(keys) == 2 * (N_STATES - 1) + 1
    dy = {k["time"] / 2: k["value"][1] for k in keys}  # state index -> crate's dy
    assert dy[0] == pytest.approx(0.0)
    assert 0.0 < dy[(s0 + s1) / 2] < CRATE_DISPLACEMENT[1]
    assert all(dy[s] == pytest.approx(CRATE_DISPLACEMENT[1]) for s in dy if s >= s1)
    assert all(dy[s] == pytest.approx(0.0) for s in dy if s <= s0)
    # The live view is left at the end state.
    np.testing.assert_allclose(view.original.robot_pose_in_world(), [1.2, 0.0, 0.0])
    np.testing.assert_allclose(view.displaced.obstacle_pose(0), [0.0, CRATE_DISPLACEMENT[1], 0.0])


def test_show_and_samples(scene, meshcat):
    result = make_result()
    view = PlanView(scene, meshcat)
    view.show(result)
    np.testing.assert_allclose(view.original.robot_pose_in_world(), result.trajectory[-1])
    np.testing.assert_allclose(view.original.obstacle_pose(0), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(view.displaced.obstacle_pose(0), [0.0, CRATE_DISPLACEMENT[1], 0.0])
    assert view.show_samples(result) == 25
    # Thinned: the accepted ones are kept first.
    assert view.show_samples(result, max_per_obstacle=8, visible=False) == 8 + 5
    assert meshcat.HasPath("/refinement_samples/crate/accepted/5")
    assert not meshcat.HasPath("/refinement_samples/crate/rejected/2")
    result.refinement = {}
    assert view.show_samples(result) == 0


def test_shapes_match_world(scene):
    """The figures place each shape where the Drake World does, offsets and rotations included."""
    from matplotlib.patches import Circle

    from mdmp_drake.visualization.figures import shape_patch
    from mdmp_drake.world import OBSTACLE, World, displaced_pose, shape_vertices

    world = World(scene)
    world.set_displacements({0: CRATE_DISPLACEMENT, 1: [0.7]})
    for i in (0, 1):
        ob = scene.obstacles[i]
        d = CRATE_DISPLACEMENT if i == 0 else [0.7]
        (shape,), (gid,) = ob.geometry, world.geometry_ids(OBSTACLE, i)
        X_WG = world.query_object.GetPoseInWorld(gid)
        v = shape_vertices(shape)
        expected = (X_WG @ np.vstack([v.T, np.zeros(len(v))]))[:2].T
        patch = shape_patch(shape, displaced_pose(ob, d))
        np.testing.assert_allclose(patch.get_xy()[:len(v)], expected, atol=1e-12)
    pillar = scene.obstacles[2]
    patch = shape_patch(pillar.geometry[0], pillar.pose)
    assert isinstance(patch, Circle)
    assert patch.center == pytest.approx((-0.6, -0.45)) and patch.radius == 0.1


def test_empty_result(scene, meshcat, tmp_path):
    """A failed solve without a path still draws the scene."""
    result = Result(status="failed")
    fig = plot_plan(scene, result)
    assert fig.axes[0].get_title().endswith("(failed)")
    read_png(fig, tmp_path / "plan.png", 60)
    assert [t.get_text() for t in plot_overlaps(scene, result).axes[0].texts] == ["no overlaps"]
    html = save_plan_html(scene, result, tmp_path / "plan.html", meshcat=meshcat).read_text()
    objects = {c["path"] for c in html_commands(html) if c["type"] == "set_object"}
    assert any(p.startswith("/drake/original/robot_0/") for p in objects)
    assert "/plan/path" not in objects
