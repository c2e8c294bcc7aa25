"""Matplotlib figures of a plan: the top-down plan view and the overlap profiles.

Everything here draws on ``matplotlib.figure.Figure`` objects created directly (never through
pyplot's global state), so the module is safe under the Agg backend and in threads; nothing is
ever shown on screen. ``save_figure`` writes a PNG atomically.

Shapes are drawn from the scene geometry: a disc as a circle, a box or polygon as a polygon, each
placed by its ``offset`` in the body frame and then by the body's pose in the world.

The plan view marks each obstacle the plan moves by at least ``MOVED_TOL``: its name (or a number
keyed by name beside the axes), an arrow from its original to its displaced position, and for a
turn the pivot and an arc with the angle in degrees and radians.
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
from matplotlib.patches import Circle, FancyArrowPatch, Patch, Rectangle
from matplotlib.patches import Polygon as PolygonPatch
from matplotlib.path import Path as MplPath

from mdmp_drake.geometry import displacement_parts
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
MOVE_COLOR = (0.05, 0.1, 0.3)
PIVOT_COLOR = (0.6, 0.0, 0.45)

#: |d_i| (m, or rad for a rotate obstacle) from which the plan view counts an obstacle as moved,
#: names it and draws its move: ``mdmp_drake.pipeline.SNAP_TOL`` (equal, tested; not imported,
#: so that drawing never loads the planner). The snap drops smaller displacements when the plan
#: stays verified without them, and the fewest-moved objective counts only larger ones;
#: ``Result.moved`` counts every d_i > 0, so the view's count can be lower than it.
MOVED_TOL = 1e-3
#: At most this many moved obstacles are named on the plan itself; more get numbers (in order
#: along the path) keyed by name beside the axes.
NAMES_ON_PLAN = 6
#: Size of an arrow's head (points); a shorter arrow gets a head of this fraction of its length.
ARROW_HEAD_PT = 9.0
ARROW_HEAD_FRACTION = 0.6
#: Points of room an angle label needs beyond its arc inside the workspace, else it goes
#: inside the arc.
LABEL_ROOM_PT = 24.0
#: Points of a turned body this close (m) to its farthest one from the pivot count as as far
#: (a bar's two ends); of those the arc is drawn at the one farthest from the path.
FAR_TIE = 1e-3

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
    """Whether a result moved an obstacle at all (|d| > 0, as ``Result.moved`` counts)."""
    return obstacle.d > 0 or any(v != 0 for v in obstacle.displacement)


def is_moved_visibly(obstacle: ObstacleResult) -> bool:
    """Whether a result moved an obstacle by at least ``MOVED_TOL`` (see there)."""
    return obstacle.d >= MOVED_TOL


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


def moved_obstacles(scene: Scene, result: Result) -> list[tuple[Obstacle, ObstacleResult]]:
    """The obstacles the plan moves by at least ``MOVED_TOL``, in the order the path passes them
    (the state nearest to each one's original position, then the scene's order).

    Raises:
        ValueError: the result names an obstacle the scene does not have.
    """
    traj = np.asarray(result.trajectory, float).reshape(-1, 3)
    found = []
    for i, ob, ores in matched_obstacles(scene, result):
        if ob.mode == "fixed" or not is_moved_visibly(ores):
            continue
        centre = body_centroid(ob.geometry, ob.pose)
        k = int(np.argmin(np.hypot(*(traj[:, :2] - centre).T))) if len(traj) else 0
        found.append((k, i, ob, ores))
    found.sort(key=lambda item: item[:2])
    return [(ob, ores) for _, _, ob, ores in found]


def body_centroid(shapes: Iterable[Shape], pose: Sequence[float]) -> np.ndarray:
    """Area-weighted centroid (x, y) of a body's shapes at world ``pose``."""
    import shapely

    total, acc = 0.0, np.zeros(2)
    for shape in shapes:
        patch = shape_patch(shape, pose)
        if isinstance(shape, Disc):
            area, c = math.pi * shape.radius ** 2, np.asarray(patch.center, float)
        else:
            poly = shapely.Polygon(patch.get_xy())
            area, c = poly.area, np.array([poly.centroid.x, poly.centroid.y])
        total += area
        acc += area * c
    return acc / total if total > 0 else np.asarray(pose[:2], float)


def _plan_title(scene: Scene, result: Result) -> str:
    shown = sum(1 for o in result.obstacles if is_moved_visibly(o))
    small = sum(1 for o in result.obstacles if is_moved(o) and not is_moved_visibly(o))
    title = (f"{scene.name} — Σy = {result.sum_y:.3f}, Σd = {result.sum_d:.3f}, "
             f"moved = {shown}")
    if small:
        title += f" (+{small} by |d| < {MOVED_TOL:g})"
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
    original pose (grey outline, light fill) and, when the result moved it by at least
    ``MOVED_TOL``, at its displaced pose (cyan, filled; the original outline dashed above it)
    with an arrow from its original centroid to its displaced one, its name on the plan (up to
    ``NAMES_ON_PLAN`` moved obstacles, else a number keyed by name and |d| beside the axes)
    and, for a turn, its pivot and the arc its farthest point sweeps, labelled with the angle in
    degrees and radians; then the path with the robot's footprint every ``footprint_every``
    states (and at the last one), and the start (green) and goal (red). A move below
    ``MOVED_TOL`` is drawn as no move and not counted (the title says how many there are). The
    legend below the axes takes as many rows as the figure's width needs, whatever the
    workspace's aspect.

    Args:
        scene: the scene that was solved.
        result: its result.
        ax: draw into these axes instead of a new figure.
        footprint_every: states between two drawn robot footprints; 0 draws none.
        title: the axes title; None gives "name — Σy = …, Σd = …, moved = N" (N the obstacles
            moved by at least ``MOVED_TOL``, then "(+K by |d| < 0.001)" for smaller moves, and
            the status when the result is not feasible), "" none.

    Returns:
        The figure holding the axes.
    """
    own_figure = ax is None
    if own_figure:
        fig = Figure(figsize=_plan_figsize(scene), layout="constrained")
        ax = fig.add_subplot()
    else:
        fig = ax.figure
    moved = moved_obstacles(scene, result)
    _draw_obstacles(ax, scene, moved)
    traj = np.asarray(result.trajectory, float).reshape(-1, 3)
    footprints = bool(footprint_every and footprint_every > 0)
    _draw_path(ax, scene, traj, int(footprint_every) if footprints else 0)
    _draw_markers(ax, scene)
    _frame_axes(ax, scene, _plan_title(scene, result) if title is None else title)
    key = _draw_moves(ax, moved, numbered=len(moved) > NAMES_ON_PLAN, path=traj[:, :2],
                      workspace=scene.workspace)
    parts = [displacement_parts(ob.mode, ores.displacement or [0.0] * 3) for ob, ores in moved]
    handles = _legend_handles(scene, moved_any=bool(moved), path=len(traj) > 0,
                              footprints=footprints,
                              shifts=any(s and any(s) for s, _ in parts),
                              turns=any(r and any(r) for _, r in parts))
    if own_figure:
        fit_legend(fig, handles)
        if key:
            fit_key(fig, key)
    else:
        ax.legend(handles=handles, loc="best", fontsize=8)
    return fig


def _draw_obstacles(ax: Axes, scene: Scene, moved: list[tuple[Obstacle, ObstacleResult]]
                    ) -> None:
    """The boundary, fixed geometry, original obstacles and the displaced ones of ``moved``."""
    xmin, xmax, ymin, ymax = scene.workspace
    ax.add_patch(Rectangle((xmin, ymin), xmax - xmin, ymax - ymin, fill=False,
                           edgecolor=BOUNDARY_COLOR, linewidth=2.0, zorder=6))
    for ob in scene.obstacles:
        if ob.mode == "fixed":
            _add_body(ax, ob.geometry, ob.pose, facecolor=FIXED_COLOR, edgecolor=FIXED_COLOR,
                      linewidth=1.0, zorder=2)
        else:
            _add_body(ax, ob.geometry, ob.pose, facecolor=ORIGINAL_FACE, edgecolor=ORIGINAL_EDGE,
                      linewidth=1.2, zorder=2)
    for ob, ores in moved:
        pose = result_pose(ob, ores)
        _add_body(ax, ob.geometry, pose, facecolor=DISPLACED_FACE, edgecolor=DISPLACED_EDGE,
                  linewidth=1.2, alpha=0.85, zorder=3)
        # The original outline again, dashed, above the displaced pose where they overlap.
        _add_body(ax, ob.geometry, ob.pose, fill=False, edgecolor=ORIGINAL_EDGE,
                  linewidth=0.9, linestyle=(0, (3, 2)), zorder=3.5)


def move_text(ob: Obstacle, ores: ObstacleResult) -> str:
    """The size of a move in words: "0.412 m", "+36.7° (+0.640 rad)" or both for planar."""
    shift, turn = displacement_parts(ob.mode, ores.displacement or [0.0] * 3)
    parts = []
    if shift:
        parts.append(f"{math.hypot(*shift):.3f} m")
    if turn and (ob.mode == "rotate" or abs(turn[0]) > 0):
        parts.append(angle_text(float(turn[0])))
    return ", ".join(parts)


def angle_text(dtheta: float) -> str:
    """An angle in degrees and radians: "+36.7° (+0.640 rad)"."""
    return f"{math.degrees(dtheta):+.1f}° ({dtheta:+.3f} rad)"


def _points_per_meter(ax: Axes) -> float:
    """Points per data meter along x, at the axes' present size."""
    x0, x1 = ax.get_xlim()
    width_in = ax.get_position().width * ax.figure.get_size_inches()[0]
    return 72.0 * width_in / max(x1 - x0, 1e-12)


def _arrow(ax: Axes, path_xy: np.ndarray, ppm: float, **kwargs) -> FancyArrowPatch:
    """An arrow along the points ``path_xy`` (n x 2, data), its head at the last point, sized
    to the arrow's length."""
    length_pt = float(np.hypot(*np.diff(path_xy, axis=0).T).sum()) * ppm
    head = min(ARROW_HEAD_PT, ARROW_HEAD_FRACTION * length_pt)
    if len(path_xy) == 2:
        arrow = FancyArrowPatch(tuple(path_xy[0]), tuple(path_xy[1]), arrowstyle="-|>",
                                mutation_scale=head, shrinkA=0, shrinkB=0, **kwargs)
    else:
        arrow = FancyArrowPatch(path=MplPath(path_xy), arrowstyle="-|>", mutation_scale=head,
                                **kwargs)
    ax.add_patch(arrow)
    return arrow


def _far_point(ob: Obstacle, path: np.ndarray) -> np.ndarray:
    """The point of an obstacle's geometry at its original pose farthest from its pivot (of
    points as far within 1 mm, the one farthest from the path's states)."""
    pivot = np.asarray(ob.pose[:2], float)
    candidates: list[tuple[float, np.ndarray]] = []
    for shape in ob.geometry:
        patch = shape_patch(shape, ob.pose)
        if isinstance(shape, Disc):
            c = np.asarray(patch.center, float)
            u = c - pivot
            n = float(np.hypot(*u))
            pts = [c + shape.radius * (u / n if n > 0 else np.array([1.0, 0.0]))]
        else:
            pts = list(np.asarray(patch.get_xy(), float))
        candidates += [(float(np.hypot(*(q - pivot))), np.asarray(q, float)) for q in pts]
    if not candidates:
        return pivot
    reach = max(r for r, _ in candidates)
    ties = [q for r, q in candidates if r >= reach - FAR_TIE]
    if not len(path):
        return ties[0]
    return max(ties, key=lambda q: float(np.hypot(*(path - q).T).min()))


def _draw_moves(ax: Axes, moved: list[tuple[Obstacle, ObstacleResult]], *, numbered: bool,
                path: np.ndarray, workspace: Sequence[float]) -> list:
    """Arrows, pivots, angle arcs and labels of the moved obstacles; the key's handles (one per
    obstacle when ``numbered``, else none: the names are on the plan)."""
    ppm = _points_per_meter(ax)
    key = []
    for k, (ob, ores) in enumerate(moved, start=1):
        shift, turn = displacement_parts(ob.mode, ores.displacement or [0.0] * 3)
        pose = result_pose(ob, ores)
        dtheta = float(turn[0]) if turn else 0.0
        if dtheta != 0.0:
            _draw_turn(ax, ob, dtheta, ppm, path, workspace)
        # The translation: from the centroid after the turn alone to the displaced centroid.
        turned = [ob.pose[0], ob.pose[1], ob.pose[2] + dtheta]
        a, b = body_centroid(ob.geometry, turned), body_centroid(ob.geometry, pose)
        if shift and math.hypot(*shift) > 0:
            _arrow(ax, np.array([a, b]), ppm, color=MOVE_COLOR, linewidth=1.3, zorder=6.5,
                   gid=f"move:{ob.name}")
        u = b - a
        n = float(np.hypot(*u))
        # The label just beyond the arrow's head (or up and right of a turned body's centroid).
        off = 9.0 * u / n if n > 0 else np.array([6.0, 6.0])
        label = str(k) if numbered else ob.name
        ax.annotate(label, xy=tuple(b), xytext=tuple(off), textcoords="offset points",
                    ha="center" if n > 0 else "left", va="center" if n > 0 else "bottom",
                    fontsize=7.5 if numbered else 8.5, color=MOVE_COLOR, zorder=8,
                    fontweight="bold", gid=f"name:{ob.name}",
                    bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.8,
                          "edgecolor": "none"})
        if numbered:
            key.append(Line2D([], [], linestyle="none",
                              label=f"{k}  {ob.name}: {move_text(ob, ores)}"))
    return key


def _draw_turn(ax: Axes, ob: Obstacle, dtheta: float, ppm: float, path: np.ndarray,
               workspace: Sequence[float]) -> None:
    """The pivot, and the arc its farthest point sweeps, labelled with the angle."""
    pivot = np.asarray(ob.pose[:2], float)
    far = _far_point(ob, path)
    radius = float(np.hypot(*(far - pivot)))
    a0 = math.atan2(far[1] - pivot[1], far[0] - pivot[0])
    angles = np.linspace(a0, a0 + dtheta, max(8, int(abs(dtheta) / 0.02)))
    arc = pivot + radius * np.column_stack([np.cos(angles), np.sin(angles)])
    for end in (arc[0], arc[-1]):  # the rays from the pivot to the swept point, before and after
        ax.plot([pivot[0], end[0]], [pivot[1], end[1]], color=PIVOT_COLOR, linewidth=0.8,
                linestyle=(0, (2, 2)), zorder=6.4, gid=f"ray:{ob.name}")
    _arrow(ax, arc, ppm, color=PIVOT_COLOR, linewidth=1.3, zorder=6.5, gid=f"turn:{ob.name}")
    ax.plot([pivot[0]], [pivot[1]], marker="o", markersize=5, color=PIVOT_COLOR,
            markeredgecolor="white", markeredgewidth=0.8, linestyle="none", zorder=7,
            gid=f"pivot:{ob.name}")
    mid = a0 + dtheta / 2
    direction = np.array([math.cos(mid), math.sin(mid)])
    at = pivot + radius * direction
    xmin, xmax, ymin, ymax = workspace
    ahead = at + LABEL_ROOM_PT / ppm * direction
    if not (xmin <= ahead[0] <= xmax and ymin <= ahead[1] <= ymax):
        direction = -direction  # no room outside the arc: the label inside it
    ax.annotate(angle_text(dtheta), xy=tuple(at), xytext=tuple(10.0 * direction),
                textcoords="offset points", ha="left" if direction[0] >= 0 else "right",
                va="bottom" if direction[1] >= 0 else "top", fontsize=8, color=PIVOT_COLOR,
                zorder=8, gid=f"angle:{ob.name}",
                bbox={"boxstyle": "round,pad=0.15", "facecolor": "white", "alpha": 0.85,
                      "edgecolor": "none"})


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


def _legend_handles(scene: Scene, *, moved_any: bool, path: bool, footprints: bool,
                    shifts: bool = False, turns: bool = False) -> list:
    handles = []
    if any(ob.mode == "fixed" for ob in scene.obstacles):
        handles.append(Patch(facecolor=FIXED_COLOR, edgecolor=FIXED_COLOR, label="fixed"))
    if scene.movable():
        handles.append(Patch(facecolor=ORIGINAL_FACE, edgecolor=ORIGINAL_EDGE,
                             label="original pose"))
    if moved_any:
        handles.append(Patch(facecolor=DISPLACED_FACE, edgecolor=DISPLACED_EDGE,
                             label=f"displaced pose (|d| ≥ {MOVED_TOL:g})"))
    if shifts:
        handles.append(Line2D([], [], color=MOVE_COLOR, linewidth=1.3, marker=">",
                              markersize=5, label="move"))
    if turns:
        handles.append(Line2D([], [], color=PIVOT_COLOR, linewidth=1.3, marker="o",
                              markersize=4, label="pivot, turn"))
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


def fit_key(fig: Figure, handles: list, *, fontsize: float = 8, rows: int = 24):
    """The key of the numbered moved obstacles beside the axes, in columns of at most ``rows``;
    the figure grows by the key's width so that the axes keep their size.

    Returns:
        The key's legend.
    """
    renderer = FigureCanvasAgg(fig).get_renderer()
    key = fig.legend(handles=handles, loc="outside right upper", frameon=False,
                     fontsize=fontsize, ncol=math.ceil(len(handles) / rows),
                     title=f"moved (|d| ≥ {MOVED_TOL:g})", title_fontsize=fontsize + 0.5,
                     handlelength=0, handletextpad=0, columnspacing=1.5,
                     alignment="left")
    w, h = fig.get_size_inches()
    fig.set_size_inches(w + key.get_window_extent(renderer).width / fig.dpi + 0.3, h)
    return key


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


def final_overlaps(scene: Scene, result: Result, *, displaced: bool
                   ) -> dict[str, list[tuple[float, float]]]:
    """The overlap md_i (<= 0) along the final path (``result.trajectory``) with each movable
    obstacle, at its displaced pose (``displaced``) or its original one: {name: [(s, md)]}, s
    the final path's state index, only the obstacles it touches (``mdmp_drake.path.
    path_overlaps``, the planner's own overlap of the planning path, on a scene copy with the
    obstacles moved)."""
    import dataclasses

    from mdmp_drake.path import path_overlaps  # the overlap code, loaded only to draw this

    traj = np.asarray(result.trajectory, float).reshape(-1, 3)
    if len(traj) < 2:
        return {}
    if displaced:
        poses = {ob.name: result_pose(ob, ores) for _, ob, ores in matched_obstacles(scene, result)
                 if ob.mode != "fixed"}
        scene = dataclasses.replace(scene, obstacles=[
            dataclasses.replace(ob, pose=[float(v) for v in poses[ob.name]])
            if ob.name in poses else ob for ob in scene.obstacles])
    return {name: list(ov.profile) for name, ov in path_overlaps(scene, traj).items()}


def plot_overlaps(scene: Scene, result: Result, *, final: bool = True) -> Figure:
    """The overlap md_i (<= 0) along the paths, one line per obstacle the robot touches.

    The upper panel is the planning path (the planning phase's executed path, which the
    refinement cleared) against the obstacles at their original poses: the ``profile`` of each
    obstacle, against the planning path's state index s. The lower panel (``final``) is the
    final path (``result.trajectory``, the joint polish's when it was kept) against the obstacles
    at their displaced poses (solid; a verified plan has none) and at their original poses
    (dashed), computed here (``final_overlaps``). Each panel says "no overlaps" when its path
    touches nothing; an obstacle has the same colour in both.
    """
    fig = Figure(figsize=(8.0, 6.4 if final else 4.0), layout="constrained")
    axes = fig.subplots(2 if final else 1, 1, squeeze=False)[:, 0]
    planning = {ores.name: ores.profile for _, _, ores in matched_obstacles(scene, result)
                if ores.profile}
    moved_final = final_overlaps(scene, result, displaced=True) if final else {}
    original_final = final_overlaps(scene, result, displaced=False) if final else {}
    order = {ob.name: i for i, ob in enumerate(scene.obstacles)}
    names = sorted({*planning, *moved_final, *original_final}, key=order.__getitem__)
    colors = dict(zip(names, _distinct_colors(len(names)), strict=True))
    steps = max([len(result.steps), *(float(s) for p in planning.values() for s, _ in p)],
                default=0)
    _profile_panel(axes[0], {n: (planning[n], "-") for n in planning}, colors, steps,
                   f"{scene.name} — planning path (planning phase), obstacles at original poses",
                   "planning path state index s")
    if final:
        lines = {f"{n} (original pose)": (p, "--", n) for n, p in original_final.items()}
        lines.update({n: (p, "-", n) for n, p in moved_final.items()})
        clear = "no overlaps with" if not moved_final else "solid:"
        title = f"final path (result.trajectory) — {clear} obstacles at displaced poses"
        if original_final:
            title += "; dashed: at original poses"
        _profile_panel(axes[1], lines, colors, len(result.trajectory) - 1, title,
                       "final path state index s")
    handles = [Line2D([], [], color=colors[n], linewidth=1.8, label=n) for n in names]
    if handles:
        fig.legend(handles=handles, loc="outside right upper", fontsize=8, frameon=False,
                   ncol=max(1, math.ceil(len(handles) / 24)))
    return fig


def _profile_panel(ax: Axes, lines: dict, colors: dict, last_s: float, title: str, xlabel: str,
                   *, empty: str = "no overlaps") -> None:
    """One panel of overlap profiles: {label: (profile, linestyle[, colour name])}."""
    lows = []
    for label, spec in lines.items():
        profile, style = spec[0], spec[1]
        s, md = _profile_line(profile)
        marker = "o" if len(s) < 40 and style == "-" else None
        ax.plot(s, md, color=colors[spec[2] if len(spec) > 2 else label], linewidth=1.8,
                linestyle=style, marker=marker, markersize=3, label=label)
        lows.append(float(np.nanmin(md)) if len(md) else 0.0)
    if last_s > 0:
        ax.set_xlim(0, last_s)
    ax.axhline(0.0, color="black", linewidth=0.8)
    ax.set_xlabel(xlabel)
    ax.set_ylabel("overlap md$_i$ [m]")
    ax.set_title(title, fontsize=10)
    ax.grid(True, linewidth=0.4, alpha=0.5)
    if lows:
        lo = min(lows)
        ax.set_ylim(min(lo, 0.0) * 1.1 - 1e-3, max(0.1 * abs(lo), 1e-3))
    else:
        ax.set_ylim(-1.0, 0.1)
    if not lines:
        ax.text(0.5, 0.5, empty, transform=ax.transAxes, ha="center", va="center", fontsize=14,
                color="0.3")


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
    "MOVED_TOL",
    "angle_text",
    "body_centroid",
    "fit_key",
    "fit_legend",
    "is_moved",
    "is_moved_visibly",
    "matched_obstacles",
    "move_text",
    "moved_obstacles",
    "plot_overlaps",
    "plot_plan",
    "result_pose",
    "save_figure",
    "shape_patch",
]
