"""The robot-obstacle overlap metric V of the paper and its penalty, with exact gradients.

For a robot pose x and a movable obstacle o^i, the paper's overlap is

    md = phi(x, o^i)   when phi <= 0,   and 0 otherwise,

with phi the signed distance between the robot's and the obstacle's geometry (paper eq.
collcond, there for spheres: md = ||x' - o|| - (r^r + r^o)). Here phi is SceneGraph's signed
distance on the scene's real shapes. The planning phase penalises sum_i M_i * md_i^2 at every
knot of the horizon; with several shapes per robot or obstacle, every penetrating shape pair
contributes its own md^2 (which equals the paper's term for single shapes and stays C^1). For
an obstacle that can only rotate, md is divided by its lever arm about the pivot, so that the
penalty measures the rotation needed (radians) and steers the robot away from the pivot, where no
rotation clears the way.

SceneGraph's AutoDiff path covers only sphere pairs, so the gradient comes from the witness
points: with n the unit normal from the obstacle towards the robot (``nhat_BA_W`` when the robot
is geometry A) and r the robot's witness point relative to the robot's origin,

    d phi / d(x, y) = n,     d phi / d theta = n . (z x r) = n_y r_x - n_x r_y.
"""

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue

from mdmp_drake.scene import Disc, Scene
from mdmp_drake.world import OBSTACLE, ROBOT, World, shape_pose

#: Smallest lever arm (m) when a rotate obstacle's overlap is turned into a rotation.
MIN_LEVER = 1e-2


class OverlapPenalty:
    """sum over robot copies k and penetrating pairs (k, i) of M_i * phi^2, with its gradient.

    The world holds one robot copy per penalised knot (``robot_copies``), with robot-robot,
    obstacle-obstacle and robot-fixed pairs filtered out, so one SceneGraph query evaluates every
    knot of the horizon at once.

    Args:
        scene: the scene (gives M_i per obstacle).
        world: a World built with ``obstacle_pairs=False, robot_fixed_pairs=False``.
        scale: a multiplier on every M_i (the planner lowers it when the robot stalls).
    """

    def __init__(self, scene: Scene, world: World, *, scale: float = 1.0):
        self.scene = scene
        self.world = world
        self.scale = scale
        self.evaluations = 0
        self.knots = world.robot_copies
        # Per robot geometry: its copy, and its pose in the robot body frame.
        self._robot_index: dict = {}
        self._obstacle_index: dict = {}
        copies, rotations, offsets, discs = [], [], [], []
        for gid, owner in world.owners.items():
            if owner.kind == ROBOT:
                X_BG = shape_pose(scene.robot.geometry[owner.shape])
                self._robot_index[gid] = len(copies)
                copies.append(owner.index)
                rotations.append(X_BG.rotation().matrix()[:2, :2])
                offsets.append(X_BG.translation()[:2])
                discs.append(isinstance(scene.robot.geometry[owner.shape], Disc))
            elif owner.kind == OBSTACLE:
                self._obstacle_index[gid] = owner.index
        self._geo_copy = np.array(copies, int)
        self._geo_R = np.array(rotations).reshape(-1, 2, 2)
        self._geo_p = np.array(offsets).reshape(-1, 2)
        self._geo_disc = np.array(discs, bool)
        if self._robot_index and self._obstacle_index and (
                max(g.get_value() for g in self._robot_index)
                > min(g.get_value() for g in self._obstacle_index)):
            raise ValueError("the overlap world must register the robot before the obstacles")
        self._M = np.array([scene.overlap_weight(o) for o in scene.obstacles] or [0.0])
        self._rotate = np.array([o.mode == "rotate" for o in scene.obstacles] or [False])
        self._pivot = np.array([o.pose[:2] for o in scene.obstacles] or [[0.0, 0.0]], float)

    # --------------------------------------------------------------------------------------------
    def pairs(self, poses: np.ndarray):
        """Penetrating pairs for robot copies at ``poses`` (K x 3).

        Returns:
            (copy, obstacle, phi, n, r): arrays over pairs; n (P x 2) the unit normal from the
            obstacle towards the robot, r (P x 2) the robot witness point relative to the robot
            origin, in world axes.
        """
        world = self.world
        world.set_robot_poses(poses)
        results = world.query_object.ComputeSignedDistancePairwiseClosestPoints(0.0)
        # Robot geometries are registered before obstacles, so the robot is always geometry A
        # (SceneGraph orders each pair by id); checked at construction.
        rows = [(r.distance, r.id_A, r.id_B, r.nhat_BA_W, r.p_ACa) for r in results
                if r.distance < 0.0]
        if not rows:
            empty = np.zeros((0, 2))
            return (np.zeros(0, int), np.zeros(0, int), np.zeros(0), empty, empty)
        robot, obstacle = self._robot_index, self._obstacle_index
        phis = np.fromiter((row[0] for row in rows), float, len(rows))
        geo = np.fromiter((robot[row[1]] for row in rows), int, len(rows))
        obstacles = np.fromiter((obstacle[row[2]] for row in rows), int, len(rows))
        n = np.array([row[3] for row in rows])[:, :2]
        pa = np.array([row[4] for row in rows])[:, :2]
        copies = self._geo_copy[geo]
        # Witness point in the robot body frame, then rotated into world axes.
        w = np.einsum("pij,pj->pi", self._geo_R[geo], pa) + self._geo_p[geo]
        th = poses[copies, 2]
        c, s = np.cos(th), np.sin(th)
        r = np.stack([c * w[:, 0] - s * w[:, 1], s * w[:, 0] + c * w[:, 1]], axis=1)
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = n / np.where(norm > 0, norm, 1.0)
        # The point about which the robot's contact turns: a disc's centre (its contact point is
        # not fixed to the body), else the witness point itself (a vertex).
        po = self._geo_p[geo]
        centre = np.stack([c * po[:, 0] - s * po[:, 1], s * po[:, 0] + c * po[:, 1]], axis=1)
        self._arm = np.where(self._geo_disc[geo][:, None], centre, r)
        return copies, obstacles, phis, n, r

    def value_and_gradient(self, poses: np.ndarray) -> tuple[float, np.ndarray]:
        """Penalty and its gradient with respect to ``poses`` flattened (K * 3)."""
        self.evaluations += 1
        k, i, phi, n, r = self.pairs(poses)
        grad = np.zeros(poses.shape)
        if len(k) == 0:
            return 0.0, grad.reshape(-1)
        m = self.scale * self._M[i]
        value_terms = m * phi * phi
        # d phi / d pose: n in the plane, n . (z x r) for the heading.
        g_phi = np.stack([n[:, 0], n[:, 1], n[:, 1] * r[:, 0] - n[:, 0] * r[:, 1]], axis=1)
        g = (2.0 * m * phi)[:, None] * g_phi
        rot = self._rotate[i]
        if np.any(rot):
            # A rotate obstacle's overlap is measured as the rotation that clears it to first
            # order, md / lever (radians, like its displacement). The lever l = n . (z x a),
            # a the obstacle witness point about the pivot, changes as the robot slides along
            # the obstacle's face (the witness point follows it tangentially): dl/dp = sign(l) t
            # with t = (n_y, -n_x). This steers the robot away from the pivot, where no
            # rotation clears the way.
            p_b = poses[k, :2] + r - phi[:, None] * n
            arm = p_b - self._pivot[i]
            lever_signed = n[:, 1] * arm[:, 0] - n[:, 0] * arm[:, 1]
            lever = np.maximum(np.abs(lever_signed), MIN_LEVER)
            t = np.sign(lever_signed)[:, None] * np.stack([n[:, 1], -n[:, 0]], axis=1)
            t = np.where((np.abs(lever_signed) > MIN_LEVER)[:, None], t, 0.0)
            arm_r = self._arm
            g_lever = np.stack([t[:, 0], t[:, 1], t[:, 1] * arm_r[:, 0] - t[:, 0] * arm_r[:, 1]],
                               axis=1)
            g_rot = (2.0 * m * phi / lever**2)[:, None] * g_phi - (
                2.0 * m * phi * phi / lever**3)[:, None] * g_lever
            value_terms = np.where(rot, value_terms / lever**2, value_terms)
            g = np.where(rot[:, None], g_rot, g)
        value = float(np.sum(value_terms))
        for j in range(3):
            np.add.at(grad[:, j], k, g[:, j])
        return value, grad.reshape(-1)

    def __call__(self, z):
        """MathematicalProgram cost over the flattened knot poses (float or AutoDiffXd)."""
        if z.dtype == object:
            value, grad = self.value_and_gradient(ExtractValue(z).reshape(-1, 3))
            return AutoDiffXd(value, grad @ ExtractGradient(z))
        return self.value_and_gradient(np.asarray(z, float).reshape(-1, 3))[0]
