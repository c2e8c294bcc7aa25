"""Meshcat views of a plan: a static view, an animation, the refinement samples, and HTML export.

``PlanView`` builds one Diagram holding two Worlds of the scene, each with its own MultibodyPlant,
SceneGraph and MeshcatVisualizer:

- the *original* World (``/drake/original``): the robot, which drives along the path, the fixed
  geometry and walls, and every movable obstacle at its original pose, translucent grey;
- the *displaced* World (``/drake/displaced``): the movable obstacles only (no robot, no fixed
  geometry), cyan, at their displaced poses; an obstacle the result did not move is hidden there,
  so that it is drawn once, grey.

The colours are set on the geometries' illustration properties before the Diagram is built, so
they are part of every message the visualizers send and of ``Meshcat.StaticHtml``.

Other paths of the tree: ``/plan`` (the path as a line, start and goal markers) and
``/refinement_samples/<obstacle>/{accepted,rejected}/<k>`` (the refinement's candidate poses);
each can be hidden from the meshcat control panel.

Library functions take a ``meshcat`` argument and never create one; ``make_meshcat`` creates one
bound to localhost.
"""

import gc
import logging
import math
from pathlib import Path

import numpy as np
from pydrake.geometry import (
    IllustrationProperties,
    Meshcat,
    MeshcatAnimation,
    MeshcatParams,
    MeshcatVisualizer,
    MeshcatVisualizerParams,
    Rgba,
    Role,
    RoleAssign,
    Sphere,
)
from pydrake.math import RigidTransform
from pydrake.systems.framework import DiagramBuilder

from mdmp_drake.geometry import ROTATING
from mdmp_drake.result import Result, write_atomic
from mdmp_drake.scene import Obstacle, Scene
from mdmp_drake.world import (
    ILLUSTRATION_HEIGHT,
    OBSTACLE,
    World,
    geometry_extent,
    internal_name,
)

from .figures import is_moved, matched_obstacles

#: MeshcatVisualizer prefixes (the paths are ``/drake/<prefix>``).
ORIGINAL_PREFIX = "original"
DISPLACED_PREFIX = "displaced"
ORIGINAL_PATH = f"/drake/{ORIGINAL_PREFIX}"
DISPLACED_PATH = f"/drake/{DISPLACED_PREFIX}"
#: The path line and the start and goal markers.
PLAN_PATH = "/plan"
#: The refinement's candidate poses.
SAMPLES_PATH = "/refinement_samples"

ORIGINAL_OBSTACLE_RGBA = Rgba(0.6, 0.6, 0.6, 0.5)
DISPLACED_OBSTACLE_RGBA = Rgba(0.0, 0.8, 0.92, 1.0)
PATH_RGBA = Rgba(0.85, 0.33, 0.0, 1.0)
START_RGBA = Rgba(0.1, 0.65, 0.2, 1.0)
GOAL_RGBA = Rgba(0.85, 0.1, 0.1, 1.0)
ACCEPTED_RGBA = Rgba(0.1, 0.75, 0.2, 1.0)
REJECTED_RGBA = Rgba(0.5, 0.5, 0.5, 0.6)

#: States over which a displaced obstacle slides to its displaced pose in the animation.
SLIDE_STATES = 10
#: Margin added to the robot and obstacle extents to decide when the robot comes near an
#: obstacle, in meters.
NEAR_MARGIN = 0.2
#: Height of the path line and the markers above the plane z = 0, in meters (above the
#: illustration prisms, whose tops are at ILLUSTRATION_HEIGHT / 2).
PLAN_Z = ILLUSTRATION_HEIGHT / 2 + 0.005
SAMPLE_Z = ILLUSTRATION_HEIGHT / 2 + 0.03
#: Lift of the displaced world above the original one, so that a cyan obstacle that has not yet
#: moved is drawn above its grey original rather than in the same plane.
DISPLACED_LIFT = 0.002


def make_meshcat(host: str = "localhost", port: int | None = None) -> Meshcat:
    """A Meshcat server bound to ``host`` (localhost unless given; Drake's own default listens
    on every interface) on ``port`` (None: the first free port from 7000)."""
    return Meshcat(MeshcatParams(host=host, port=port))


def obstacle_path(name: str, *, displaced: bool = True) -> str:
    """Meshcat path of an obstacle's body in the displaced (or original) World."""
    return f"{DISPLACED_PATH if displaced else ORIGINAL_PATH}/obstacle_{internal_name(name)}"


def _path_name(name: str) -> str:
    """A name made safe as one meshcat path element (distinct names stay distinct)."""
    return internal_name(name) or "_"


def _smoothstep(a: float) -> float:
    a = min(max(a, 0.0), 1.0)
    return a * a * (3.0 - 2.0 * a)


def slide_windows(scene: Scene, result: Result, *, lead: int = SLIDE_STATES
                  ) -> dict[str, tuple[float, float]]:
    """For each moved obstacle, the states (s0, s1) between which the animation slides it from
    its original to its displaced pose.

    s1 is when the robot first comes near the obstacle: the first state whose position is within
    the robot's extent + the obstacle's extent + ``NEAR_MARGIN`` of the obstacle's original pose,
    or the first sample of its overlap profile, whichever comes first; s0 = max(0, s1 - lead).
    An obstacle the robot never comes near slides over the first ``lead`` states.
    """
    traj = np.asarray(result.trajectory, float).reshape(-1, 3)
    n = len(traj)
    robot_extent = geometry_extent(scene.robot.geometry)
    out = {}
    for _, ob, ores in matched_obstacles(scene, result):
        if ob.mode == "fixed" or not is_moved(ores):
            continue
        candidates = []
        if n:
            dist = np.hypot(traj[:, 0] - ob.pose[0], traj[:, 1] - ob.pose[1])
            near = np.nonzero(dist <= robot_extent + geometry_extent(ob.geometry) + NEAR_MARGIN)[0]
            if len(near):
                candidates.append(float(near[0]))
        if ores.profile:
            candidates.append(float(min(p[0] for p in ores.profile)))
        if candidates:
            s1 = max(0.0, min(candidates))
        else:
            s1 = float(min(lead, max(n - 1, 0)))
        out[ores.name] = (max(0.0, s1 - lead), s1)
    return out


def _interpolate(traj: np.ndarray, s: float) -> np.ndarray:
    """The state at fractional index ``s`` (linear between states)."""
    k = min(math.floor(s), len(traj) - 1)
    if k >= len(traj) - 1:
        return traj[-1].copy()
    a = s - k
    return (1.0 - a) * traj[k] + a * traj[k + 1]


class PlanView:
    """A meshcat view of a scene and the results solved on it.

    Args:
        scene: the scene.
        meshcat: the Meshcat to draw into. Whatever an earlier PlanView drew there (``/drake/
            original``, ``/drake/displaced``, ``/plan``, ``/refinement_samples``, the recording)
            is deleted.
        set_camera: point the camera at the workspace from above and to the -y side.

    Attributes:
        original, displaced: the two Worlds.
        diagram, context: the Diagram holding both and its root context.
    """

    def __init__(self, scene: Scene, meshcat: Meshcat, *, set_camera: bool = True):
        self.scene = scene
        self.meshcat = meshcat
        builder = DiagramBuilder()
        self.original = World(scene, robot_copies=1, obstacle_pairs=False,
                              robot_fixed_pairs=False, builder=builder)
        self.displaced = World(scene, robot_copies=0, obstacle_pairs=False,
                               robot_fixed_pairs=False, builder=builder)
        for world, prefix in ((self.original, ORIGINAL_PREFIX),
                              (self.displaced, DISPLACED_PREFIX)):
            world.plant.set_name(f"{prefix}_plant")
            world.scene_graph.set_name(f"{prefix}_scene_graph")
        self._recolor(self.original, ORIGINAL_OBSTACLE_RGBA)
        self._recolor(self.displaced, DISPLACED_OBSTACLE_RGBA)
        # Fixed geometry and walls are drawn by the original world only.
        sg = self.displaced.scene_graph
        sg.RemoveRole(self.displaced.source_id, sg.model_inspector().world_frame_id(),
                      Role.kIllustration)
        self.visualizers = {
            prefix: MeshcatVisualizer.AddToBuilder(
                builder, world.scene_graph, meshcat,
                MeshcatVisualizerParams(prefix=prefix, role=Role.kIllustration))
            for world, prefix in ((self.original, ORIGINAL_PREFIX),
                                  (self.displaced, DISPLACED_PREFIX))
        }
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.original.attach_context(self.diagram, self.context)
        self.displaced.attach_context(self.diagram, self.context)
        self._index = {ob.name: i for i, ob in enumerate(scene.obstacles)}

        for vis in self.visualizers.values():
            vis.Delete()
        meshcat.Delete(PLAN_PATH)
        meshcat.Delete(SAMPLES_PATH)
        meshcat.DeleteRecording()
        self._draw_markers()
        if set_camera:
            xmin, xmax, ymin, ymax = scene.workspace
            cx, cy = (xmin + xmax) / 2, (ymin + ymax) / 2
            span = max(xmax - xmin, ymax - ymin)
            meshcat.SetCameraPose(np.array([cx, cy - 0.5 * span, 0.8 * span]),
                                  np.array([cx, cy, 0.0]))
        self.diagram.ForcedPublish(self.context)
        meshcat.SetTransform(DISPLACED_PATH, RigidTransform([0.0, 0.0, DISPLACED_LIFT]))

    # --------------------------------------------------------------------------------------------
    @staticmethod
    def _recolor(world: World, rgba: Rgba) -> None:
        """Give every movable obstacle of ``world`` the illustration colour ``rgba``."""
        sg = world.scene_graph
        inspector = sg.model_inspector()
        for i, ob in enumerate(world.scene.obstacles):
            if ob.mode == "fixed":
                continue
            frames = {inspector.GetFrameId(g) for g in world.geometry_ids(OBSTACLE, i)}
            for frame in frames:
                for gid in inspector.GetGeometries(frame, Role.kIllustration):
                    props = IllustrationProperties(inspector.GetIllustrationProperties(gid))
                    props.UpdateProperty("phong", "diffuse", rgba)
                    # Remove and assign anew: replacing illustration properties in place makes
                    # SceneGraph warn about visualizers that may already be initialised.
                    sg.RemoveRole(world.source_id, gid, Role.kIllustration)
                    sg.AssignRole(world.source_id, gid, props, RoleAssign.kNew)

    def _draw_markers(self) -> None:
        for key, state, rgba in (("start", self.scene.start, START_RGBA),
                                 ("goal", self.scene.goal, GOAL_RGBA)):
            x, y, th = (float(v) for v in state)
            path = f"{PLAN_PATH}/{key}"
            self.meshcat.SetObject(f"{path}/marker", Sphere(0.05), rgba)
            self.meshcat.SetTransform(f"{path}/marker", RigidTransform([x, y, PLAN_Z + 0.03]))
            heading = np.array([[x, x + 0.25 * math.cos(th)], [y, y + 0.25 * math.sin(th)],
                                [PLAN_Z + 0.03, PLAN_Z + 0.03]])
            self.meshcat.SetLine(f"{path}/heading", np.asfortranarray(heading), 3.0, rgba)

    def _draw_path(self, result: Result) -> None:
        traj = np.asarray(result.trajectory, float).reshape(-1, 3)
        self.meshcat.Delete(f"{PLAN_PATH}/path")
        if len(traj) < 2:
            return
        pts = np.vstack([traj[:, 0], traj[:, 1], np.full(len(traj), PLAN_Z)])
        self.meshcat.SetLine(f"{PLAN_PATH}/path", np.asfortranarray(pts), 3.0, PATH_RGBA)

    def _moved(self, result: Result) -> dict[int, np.ndarray]:
        """Scene index -> displacement of each obstacle the result moved; shows those in the
        displaced world and hides the others there."""
        moved = {}
        for i, ob, ores in matched_obstacles(self.scene, result):
            if ob.mode != "fixed" and is_moved(ores) and ores.displacement:
                moved[i] = np.asarray(ores.displacement, float)
        for i, ob in enumerate(self.scene.obstacles):
            if ob.mode != "fixed":
                self.meshcat.SetProperty(obstacle_path(ob.name), "visible", i in moved)
        return moved

    def _publish(self, robot_pose, displacements: dict[int, np.ndarray], time: float) -> None:
        self.original.set_robot_pose(robot_pose)
        self.displaced.reset_displacements()
        if displacements:
            self.displaced.set_displacements(displacements)
        self.context.SetTime(time)
        self.diagram.ForcedPublish(self.context)

    # --------------------------------------------------------------------------------------------
    def show(self, result: Result) -> None:
        """Static view at the end state: obstacles at their original (grey) and displaced (cyan)
        poses, the robot at the last state of the path (the goal when the path is empty)."""
        traj = np.asarray(result.trajectory, float).reshape(-1, 3)
        moved = self._moved(result)
        self._draw_path(result)
        end = traj[-1] if len(traj) else np.asarray(self.scene.goal, float)
        self._publish(end, moved, max(len(traj) - 1, 0) * self.scene.robot.time_step)

    def animate(self, result: Result, *, frames_per_state: int = 1) -> None:
        """Record the plan as a meshcat animation and publish it.

        The robot drives along the trajectory (state k at time k * robot.time_step) and each
        displaced obstacle slides from its original to its displaced pose during the
        ``SLIDE_STATES`` states before the robot first comes near it (see ``slide_windows``).
        ``frames_per_state`` frames are recorded per state, interpolating linearly between them.
        The live view is left at the end state, as ``show`` draws it.
        """
        traj = np.asarray(result.trajectory, float).reshape(-1, 3)
        if len(traj) == 0:
            self.show(result)
            return
        f = max(1, int(frames_per_state))
        dt = self.scene.robot.time_step
        fps = f / dt
        moved = self._moved(result)
        self._draw_path(result)
        names = {i: self.scene.obstacles[i].name for i in moved}
        windows = slide_windows(self.scene, result)

        meshcat = self.meshcat
        meshcat.DeleteRecording()
        meshcat.StartRecording(frames_per_second=fps, set_visualizations_while_recording=False)
        for j in range(f * (len(traj) - 1) + 1):
            s = j / f
            displacements = {}
            for i, d in moved.items():
                s0, s1 = windows[names[i]]
                a = 1.0 if s >= s1 else (_smoothstep((s - s0) / (s1 - s0)) if s1 > s0 else 0.0)
                displacements[i] = a * d
            # A quarter frame past the frame's start: MeshcatAnimation floors time * fps.
            self._publish(_interpolate(traj, s), displacements, (j + 0.25) / fps)
        meshcat.StopRecording()
        recording = meshcat.get_mutable_recording()
        recording.set_autoplay(True)
        recording.set_loop_mode(MeshcatAnimation.LoopMode.kLoopOnce)
        recording.set_clamp_when_finished(True)
        meshcat.PublishRecording()
        # Leave the live view (and the tree StaticHtml saves) at the end state.
        self._publish(traj[-1], moved, (len(traj) - 1) * dt)

    def show_samples(self, result: Result, *, max_per_obstacle: int = 200,
                     visible: bool = True) -> int:
        """Draw the refinement's candidate poses as small spheres under ``/refinement_samples``.

        Accepted candidates are green and larger, rejected ones grey. A translate obstacle's
        candidate is drawn at its position; a rotate or planar obstacle's on the circle of the
        obstacle's extent about its position, in the direction of its heading. At most
        ``max_per_obstacle`` spheres are drawn per obstacle (accepted ones first; evenly thinned).

        Returns:
            The number of spheres drawn.
        """
        meshcat = self.meshcat
        meshcat.Delete(SAMPLES_PATH)
        samples = result.refinement.samples if result.refinement else {}
        count = 0
        for name, rows in samples.items():
            i = self._index.get(name)
            if i is None:
                raise ValueError(f"refinement samples for {name!r}, which is not in scene "
                                 f"{self.scene.name!r}")
            ob = self.scene.obstacles[i]
            rows = [list(r) for r in rows if len(r) >= 3]
            accepted = [r for r in rows if len(r) >= 4 and r[3]]
            rejected = [r for r in rows if not (len(r) >= 4 and r[3])]
            accepted = _thin(accepted, max_per_obstacle)
            rejected = _thin(rejected, max_per_obstacle - len(accepted))
            base = f"{SAMPLES_PATH}/{_path_name(name)}"
            for group, group_rows, radius, rgba in (("rejected", rejected, 0.02, REJECTED_RGBA),
                                                   ("accepted", accepted, 0.035, ACCEPTED_RGBA)):
                for k, row in enumerate(group_rows):
                    x, y = _sample_point(ob, row)
                    path = f"{base}/{group}/{k}"
                    meshcat.SetObject(path, Sphere(radius), rgba)
                    meshcat.SetTransform(path, RigidTransform([x, y, SAMPLE_Z]))
                    count += 1
        meshcat.SetProperty(SAMPLES_PATH, "visible", bool(visible))
        return count


def _thin(rows: list, limit: int) -> list:
    """At most ``limit`` rows, evenly spaced, keeping the last."""
    limit = max(int(limit), 0)
    if len(rows) <= limit:
        return rows
    if limit == 0:
        return []
    idx = np.unique(np.round(np.linspace(0, len(rows) - 1, limit)).astype(int))
    return [rows[k] for k in idx]


def _sample_point(ob: Obstacle, row) -> tuple[float, float]:
    x, y, th = float(row[0]), float(row[1]), float(row[2])
    if ob.mode in ROTATING:  # its heading shows the turn (all of a rotate one's share x, y)
        r = geometry_extent(ob.geometry)
        return x + r * math.cos(th), y + r * math.sin(th)
    return x, y


def save_plan_html(scene: Scene, result: Result, path: str | Path, *, meshcat: Meshcat) -> Path:
    """Draw the plan into ``meshcat`` (PlanView, animate, show_samples) and write
    ``meshcat.StaticHtml()`` to ``path`` atomically: one self-contained HTML file that plays the
    animation offline."""
    view = PlanView(scene, meshcat)
    view.animate(result)
    view.show_samples(result)
    return write_atomic(path, meshcat.StaticHtml())


def write_plan_html(scene: Scene, result: Result, path: str | Path, *, host: str = "localhost"
                    ) -> Path:
    """``save_plan_html`` without a server left behind: Drake's Meshcat always serves, so this
    one listens on an ephemeral port of ``host`` only while the HTML is drawn, is shut down
    before returning, and keeps its "Meshcat listening" line out of the log."""
    drake_log = logging.getLogger("drake")
    level = drake_log.level
    drake_log.setLevel(logging.WARNING)
    try:
        meshcat = make_meshcat(host=host, port=0)
    finally:
        drake_log.setLevel(level)
    try:
        return save_plan_html(scene, result, path, meshcat=meshcat)
    finally:
        del meshcat
        gc.collect()  # the server thread stops when the last reference goes


__all__ = [
    "DISPLACED_PATH",
    "ORIGINAL_PATH",
    "PLAN_PATH",
    "SAMPLES_PATH",
    "PlanView",
    "make_meshcat",
    "obstacle_path",
    "save_plan_html",
    "slide_windows",
    "write_plan_html",
]
