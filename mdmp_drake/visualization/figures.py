"""Matplotlib figures of a plan: the top-down plan view and the overlap profiles.

Everything here draws on ``matplotlib.figure.Figure`` objects created directly (never through
pyplot's global state), so the module is safe under the Agg backend and in threads; nothing is
ever shown on screen. ``save_figure`` writes a PNG atomically.

Shapes are drawn from the scene geometry: a disc as a circle, a box or polygon as a polygon, each
placed by its ``offset`` in the body frame and then by the body's pose in the world.
"""

import math
from collections.abc import Iterable, Sequence
from io import BytesIO
from pathlib import Path

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Rectangle
from matplotlib.patches import Polygon as PolygonPatch

from mdmp_drake.result import FEASIBLE, ObstacleResult, Result, write_atomic
from mdmp_drake.scene import Disc, Obstacle, Scene, Shape
from mdmp_drake.world import displaced_pose, shape_vertices

# Colours of the plan view (RGB in [0, 1]).
FIXED_COLOR = (0.2, 0.2, 0.25)
BOUNDARY_COLOR = (0.15, 0.15, 0.15)
ORIGINAL_EDGE = (0.45, 0.45, 0.45)
ORIGINAL_FACE = (0.88, 0.88, 0.88)
DISPLACED_FACE = (0.0, 0.8, 0.92)
DISPLACED_EDGE = (0.0, 0.45, 0.55)
PATH_COLOR = (0.85, 0.33, 0.0)
FOOTPRINT_COLOR = (1.0, 0.68, 0.35)
START_COLOR = (0.1, 0.65, 0.2)
GOAL_COLOR = (0.85, 0.1, 0.1)

#: Largest size of the plan-view axes, in inches (width, height); the workspace keeps its aspect.
PLAN_AXES_MAX_IN = (8.5, 6.0)
#: The legend below the plan may take this fraction of the figure's width (the rest is margin).
LEGEND_WIDTH_FRACTION = 0.96


# ------------------------------------------------------------------------------------------------
# Geometry helpers
# ------------------------------------------------------------------------------------------------


def _compose(pose: Sequence[float], offset: Sequence[float]) -> tuple[float, float, float]:
    """World pose of a frame at ``offset`` in a body at ``pose`` (both x, y, theta)."""
    x, y, th = (float(v) for v in pose)
    ox, oy, oth = (float(v) for v in offset)
    c, s = math.cos(th), math.sin(th)
    return x + c * ox - s * oy, y + s * ox + c * oy, th + oth


def shape_patch(shape: Shape, pose: Sequence[float], **kwargs):
    """A matplotlib patch of ``shape`` in a body at world ``pose`` (x, y, theta)."""
    x, y, th = _compose(pose, shape.offset)
    if isinstance(shape, Disc):
        return Circle((x, y), shape.radius, **kwargs)
    v = shape_vertices(shape)
    c, s = math.cos(th), math.sin(th)
    pts = v @ np.array([[c, s], [-s, c]]) + [x, y]
    return PolygonPatch(pts, closed=True, **kwargs)


def _add_body(ax: Axes, shapes: Iterable[Shape], pose: Sequence[float], **kwargs) -> None:
    for shape in shapes:
        ax.add_patch(shape_patch(shape, pose, **kwargs))


def is_moved(obstacle: ObstacleResult) -> bool:
    """Whether a result moved an obstacle (|d| > 0)."""
    return obstacle.d > 0 or any(v != 0 for v in obstacle.displacement)


def matched_obstacles(scene: Scene, result: Result) -> list[tuple[int, Obstacle, ObstacleResult]]:
    """(scene index, scene obstacle, its result) for each obstacle of ``result``.

    Raises:
        ValueError: the result names an obstacle the scene does not have.
    """
    index = {ob.name: i for i, ob in enumerate(scene.obstacles)}
    out = []
    for ores in result.obstacles:
        i = index.get(ores.name)
        if i is None:
            raise ValueError(f"result obstacle {ores.name!r} is not in scene {scene.name!r}")
        out.append((i, scene.obstacles[i], ores))
    return out


def result_pose(ob: Obstacle, ores: ObstacleResult) -> np.ndarray:
    """Displaced world pose of an obstacle: the result's pose, else computed from the
    displacement."""
    if len(ores.pose) == 3:
        return np.asarray(ores.pose, float)
    if ores.displacement:
        return displaced_pose(ob, ores.displacement)
    return np.asarray(ob.pose, float)


def _plan_title(scene: Scene, result: Result) -> str:
    title = (f"{scene.name} — Σy = {result.sum_y:.3f}, Σd = {result.sum_d:.3f}, "
             f"moved = {result.moved}")
    if result.status != FEASIBLE:
        title += f" ({result.status})"
    return title


def _plan_figsize(scene: Scene) -> tuple[float, float]:
    xmin, xmax, ymin, ymax = scene.workspace
    w, h = xmax - xmin, ymax - ymin
    scale = min(PLAN_AXES_MAX_IN[0] / w, PLAN_AXES_MAX_IN[1] / h)
    # Room for the title, the axis labels and the legend row below the axes.
    width = max(w * scale + 1.2, 6.5)
    height = max(h * scale + 1.9, 3.5)
    return round(width, 2), round(height, 2)


# ------------------------------------------------------------------------------------------------
# Plan view
# ------------------------------------------------------------------------------------------------


def plot_plan(scene: Scene, result: Result, *, ax: Axes | None = None, footprint_every: int = 5,
              title: str | None = None) -> Figure:
    """Top-down view of a plan.

    Draws the workspace boundary, the fixed geometry (dark, filled), every movable obstacle at its
    original pose (grey outline, light fill) and, when the result moved it, at its displaced pose
    (cyan, filled; the original outline dashed above it), the path with the robot's footprint
    every ``footprint_every`` states (and at the last one), and the start (green) and goal (red).
    The legend below the axes takes as many rows as the figure's width needs, whatever the
    workspace's aspect.

    Args:
        scene: the scene that was solved.
        result: its result.
        ax: draw into these axes instead of a new figure.
        footprint_every: states between two drawn robot footprints; 0 draws none.
        title: the axes title; None gives "name — Σy = …, Σd = …, moved = N" (and the status when
            the result is not feasible), "" none.

    Returns:
        The figure holding the axes.
    """
    own_figure = ax is None
    if own_figure:
        fig = Figure(figsize=_plan_figsize(scene), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    moved_any = _draw_obstacles(ax, scene, result)
    traj = np.asarray(result.trajectory, float).reshape(-1, 3)
    footprints = bool(footprint_every and footprint_every > 0)
    _draw_path(ax, scene, traj, int(footprint_every) if footprints else 0)
    _draw_markers(ax, scene)
    _frame_axes(ax, scene, _plan_title(scene, result) if title is None else title)
    handles = _legend_handles(scene, moved_any=moved_any, path=len(traj) > 0,
                              footprints=footprints)
    if own_figure:
        fit_legend(fig, handles)
    else:
        ax.legend(handles=handles, loc="best", fontsize=8)
    return fig


def _draw_obstacles(ax: Axes, scene: Scene, result: Result) -> bool:
    """The boundary, fixed geometry, original and displaced obstacles; whether any moved."""
    matched = {ob.name: (ob, ores) for _, ob, ores in matched_obstacles(scene, result)}
    xmin, xmax, ymin, ymax = scene.workspace
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False,
                           edgecolor=BOUNDARY_COLOR, linewidth=2.0, zorder=6))
    moved_any = False
    for ob in scene.obstacles:
        if ob.mode == "fixed":
            _add_body(ax, ob.geometry, ob.pose, facecolor=FIXED_COLOR, edgecolor=FIXED_COLOR,
                      linewidth=1.0, zorder=2)
            continue
        _add_body(ax, ob.geometry, ob.pose, facecolor=ORIGINAL_FACE, edgecolor=ORIGINAL_EDGE,
                  linewidth=1.2, zorder=2)
        entry = matched.get(ob.name)
        if entry is None or not is_moved(entry[1]):
            continue
        moved_any = True
        pose = result_pose(ob, entry[1])
        _add_body(ax, ob.geometry, pose, facecolor=DISPLACED_FACE, edgecolor=DISPLACED_EDGE,
                  linewidth=1.2, alpha=0.85, zorder=3)
        # The original outline again, dashed, above the displaced pose where they overlap.
        _add_body(ax, ob.geometry, ob.pose, fill=False, edgecolor=ORIGINAL_EDGE,
                  linewidth=0.9, linestyle=(0, (3, 2)), zorder=3.5)
    return moved_any


def _draw_path(ax: Axes, scene: Scene, traj: np.ndarray, footprint_every: int) -> None:
    """The path, with the robot's footprint every ``footprint_every`` states and at the end."""
    if footprint_every > 0 and len(traj):
        ks = list(range(0, len(traj), footprint_every))
        if ks[-1] != len(traj) - 1:
            ks.append(len(traj) - 1)
        for k in ks:
            _add_body(ax, scene.robot.geometry, traj[k], fill=False, edgecolor=FOOTPRINT_COLOR,
                      linewidth=0.9, zorder=4)
    if len(traj):
        ax.plot(traj[:, 0], traj[:, 1], color=PATH_COLOR, linewidth=2.0, zorder=5,
                solid_capstyle="round")


def _draw_markers(ax: Axes, scene: Scene) -> None:
    for state, color, marker in ((scene.start, START_COLOR, "o"), (scene.goal, GOAL_COLOR, "X")):
        ax.plot([state[0]], [state[1]], marker=marker, markersize=10, color=color,
                markeredgecolor="black", markeredgewidth=0.8, linestyle="none", zorder=7)


def _frame_axes(ax: Axes, scene: Scene, title: str) -> None:
    xmin, xmax, ymin, ymax = scene.workspace
    margin = 0.03 * max(xmax - xmin, ymax - ymin)
    ax.set_xlim(xmin - margin, xmax + margin)
    ax.set_ylim(ymin - margin, ymax + margin)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(title, fontsize=11)


def _legend_handles(scene: Scene, *, moved_any: bool, path: bool, footprints: bool) -> list:
    handles = []
    if any(ob.mode == "fixed" for ob in scene.obstacles):
        handles.append(Patch(facecolor=FIXED_COLOR, edgecolor=FIXED_COLOR, label="fixed"))
    if scene.movable():
        handles.append(Patch(facecolor=ORIGINAL_FACE, edgecolor=ORIGINAL_EDGE,
                             label="original pose"))
    if moved_any:
        handles.append(Patch(facecolor=DISPLACED_FACE, edgecolor=DISPLACED_EDGE,
                             label="displaced pose"))
    if path:
        handles.append(Line2D([], [], color=PATH_COLOR, linewidth=2.0, label="path"))
        if footprints:
            handles.append(Patch(fill=False, edgecolor=FOOTPRINT_COLOR, label="robot"))
    handles.append(Line2D([], [], marker="o", color=START_COLOR, markeredgecolor="black",
                          linestyle="none", markersize=8, label="start"))
    handles.append(Line2D([], [], marker="X", color=GOAL_COLOR, markeredgecolor="black",
                          linestyle="none", markersize=8, label="goal"))
    return handles


def fit_legend(fig: Figure, handles: list, *, fontsize: float = 9):
    """A legend below the axes in the fewest rows whose width fits the figure; the figure grows
    by the height of the extra rows so that the axes keep their size.

    Returns:
        The legend.
    """
    renderer = FigureCanvasAgg(fig).get_renderer()
    usable = LEGEND_WIDTH_FRACTION * fig.bbox.width
    for ncol in range(len(handles), 0, -1):
        legend = fig.legend(handles=handles, loc="outside lower center", ncol=ncol,
                            frameon=False, fontsize=fontsize)
        box = legend.get_window_extent(renderer)
        if box.width <= usable or ncol == 1:
            break
        legend.remove()
    rows = math.ceil(len(handles) / ncol)
    if rows > 1:
        w, h = fig.get_size_inches()
        fig.set_size_inches(w, h + (rows - 1) * box.height / rows / fig.dpi)
    return legend


# ------------------------------------------------------------------------------------------------
# Overlap profiles
# ------------------------------------------------------------------------------------------------


def _profile_line(profile: Sequence[Sequence[float]]) -> tuple[np.ndarray, np.ndarray]:
    """The profile sorted by s, with NaN breaks where the robot leaves the obstacle (a gap of
    more than one state between samples)."""
    p = np.asarray(profile, float).reshape(-1, 2)
    p = p[np.argsort(p[:, 0], kind="stable")]
    s, md = p[:, 0], p[:, 1]
    if len(s) < 2:
        return s, md
    breaks = np.nonzero(np.diff(s) > 1.0 + 1e-9)[0] + 1
    return np.insert(s, breaks, np.nan), np.insert(md, breaks, np.nan)


def plot_overlaps(scene: Scene, result: Result) -> Figure:
    """The overlap md_i (<= 0) along the path for each obstacle the robot touches.

    One line per obstacle with a non-empty ``profile``, labelled by name, against the state index
    s; the text "no overlaps" when the robot touches nothing.
    """
    fig = Figure(figsize=(8.0, 4.0), layout="constrained")
    ax = fig.add_subplot()
    touched = [ores for _, _, ores in matched_obstacles(scene, result) if ores.profile]
    colors = _distinct_colors(len(touched))
    for ores, color in zip(touched, colors, strict=True):
        s, md = _profile_line(ores.profile)
        marker = "o" if len(s) < 40 else None
        ax.plot(s, md, color=color, linewidth=1.8, marker=marker, markersize=3,
                label=ores.name)
    n_states = len(result.trajectory)
    if n_states > 1:
        ax.set_xlim(0, n_states - 1)
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xlabel("state index s")
    ax.set_ylabel("overlap md$_i$ [m]")
    ax.set_title(f"{scene.name} — overlap along the path", fontsize=11)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    if touched:
        fig.legend(loc="outside right upper", fontsize=8, frameon=False,
                   ncol=max(1, math.ceil(len(touched) / 16)))
        lo = min(float(np.nanmin(np.asarray(o.profile, float)[:, 1])) for o in touched)
        ax.set_ylim(min(lo, 0.0) * 1.1 - 1e-3, max(0.1 * abs(lo), 1e-3))
    else:
        ax.set_ylim(-1.0, 0.1)
        ax.text(0.5, 0.5, "no overlaps", transform=ax.transAxes, ha="center", va="center",
                fontsize=14, color="0.3")
    return fig


def _distinct_colors(n: int) -> list:
    from matplotlib import colormaps

    if n <= 10:
        cmap = colormaps["tab10"]
        return [cmap(i) for i in range(n)]
    cmap = colormaps["turbo"]
    return [cmap(0.05 + 0.9 * i / max(n - 1, 1)) for i in range(n)]


# ------------------------------------------------------------------------------------------------
# Saving
# ------------------------------------------------------------------------------------------------


def save_figure(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Write ``fig`` as a PNG at ``dpi`` atomically; the image is ``fig.get_size_inches() * dpi``
    pixels."""
    buf = BytesIO()
    fig.savefig(buf, format="png", dpi=dpi)
    return write_atomic(path, buf.getvalue())


__all__ = [
    "fit_legend",
    "is_moved",
    "matched_obstacles",
    "plot_overlaps",
    "plot_plan",
    "result_pose",
    "save_figure",
    "shape_patch",
]
