"""The robot-obstacle overlap metric V of the paper and its penalty, with exact gradients.

For a robot pose x and a movable obstacle o^i, the paper's overlap is

    md = phi(x, o^i)   when phi <= 0,   and 0 otherwise,

with phi the signed distance between the robot's and the obstacle's geometry (paper eq.
collcond, there for spheres: md = ||x' - o|| - (r^r + r^o)). Here phi is SceneGraph's signed
distance on the scene's real shapes. The planning phase penalises sum_i M_i * md_i^2 at every
knot of the horizon; with several shapes per robot or obstacle, every penetrating shape pair
contributes its own md^2 (which equals the paper's term for single shapes and stays C^1).

SceneGraph's AutoDiff path covers only sphere pairs, so the gradient comes from the witness
points: with n the unit normal from the obstacle towards the robot (``nhat_BA_W`` when the robot
is geometry A) and r the robot's witness point relative to the robot's origin,

    d phi / d(x, y) = n,     d phi / d theta = n . (z x r) = n_y r_x - n_x r_y.
"""

import numpy as np
from pydrake.autodiffutils import AutoDiffXd, ExtractGradient, ExtractValue

from mdmp_drake.scene import Scene
from mdmp_drake.world import OBSTACLE, ROBOT, World, shape_pose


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
        self._robot: dict = {}
        self._obstacle: dict = {}
        for gid, owner in world.owners.items():
            if owner.kind == ROBOT:
                X_BG = shape_pose(scene.robot.geometry[owner.shape])
                R = X_BG.rotation().matrix()[:2, :2]
                p = X_BG.translation()[:2]
                self._robot[gid] = (owner.index, R, p)
            elif owner.kind == OBSTACLE:
                ob = scene.obstacles[owner.index]
                self._obstacle[gid] = (owner.index, scene.overlap_weight(ob))
        self._M = np.array([scene.overlap_weight(o) for o in scene.obstacles] or [0.0])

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
        copies, obstacles, phis, normals, witness = [], [], [], [], []
        robot, obstacle = self._robot, self._obstacle
        for res in results:
            phi = res.distance
            if phi >= 0.0:
                continue
            ida, idb = res.id_A, res.id_B
            if ida in robot:
                k, R, p = robot[ida]
                i = obstacle[idb][0]
                n = res.nhat_BA_W
                pa = res.p_ACa
            else:
                k, R, p = robot[idb]
                i = obstacle[ida][0]
                n = -res.nhat_BA_W
                pa = res.p_BCb
            copies.append(k)
            obstacles.append(i)
            phis.append(phi)
            normals.append((n[0], n[1]))
            witness.append((R[0, 0] * pa[0] + R[0, 1] * pa[1] + p[0],
                            R[1, 0] * pa[0] + R[1, 1] * pa[1] + p[1]))
        if not copies:
            empty = np.zeros((0, 2))
            return (np.zeros(0, int), np.zeros(0, int), np.zeros(0), empty, empty)
        copies = np.asarray(copies)
        th = poses[copies, 2]
        c, s = np.cos(th), np.sin(th)
        w = np.asarray(witness)
        r = np.stack([c * w[:, 0] - s * w[:, 1], s * w[:, 0] + c * w[:, 1]], axis=1)
        n = np.asarray(normals)
        norm = np.linalg.norm(n, axis=1, keepdims=True)
        n = n / np.where(norm > 0, norm, 1.0)
        return copies, np.asarray(obstacles), np.asarray(phis), n, r

    def value_and_gradient(self, poses: np.ndarray) -> tuple[float, np.ndarray]:
        """Penalty and its gradient with respect to ``poses`` flattened (K * 3)."""
        self.evaluations += 1
        k, i, phi, n, r = self.pairs(poses)
        grad = np.zeros(poses.shape)
        if len(k) == 0:
            return 0.0, grad.reshape(-1)
        m = self.scale * self._M[i]
        value = float(np.sum(m * phi * phi))
        coef = 2.0 * m * phi
        dtheta = n[:, 1] * r[:, 0] - n[:, 0] * r[:, 1]
        np.add.at(grad[:, 0], k, coef * n[:, 0])
        np.add.at(grad[:, 1], k, coef * n[:, 1])
        np.add.at(grad[:, 2], k, coef * dtheta)
        return value, grad.reshape(-1)

    def __call__(self, z):
        """MathematicalProgram cost over the flattened knot poses (float or AutoDiffXd)."""
        if z.dtype == object:
            value, grad = self.value_and_gradient(ExtractValue(z).reshape(-1, 3))
            return AutoDiffXd(value, grad @ ExtractGradient(z))
        return self.value_and_gradient(np.asarray(z, float).reshape(-1, 3))[0]
