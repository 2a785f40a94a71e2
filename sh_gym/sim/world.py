"""The PyBullet world of one env: a physics client, the floor, the obstacles and the drone.

Each `World` owns its own `BulletClient` (DIRECT, or GUI for `render_mode="human"`),
so many envs in one process do not interfere. Units: SI; world frame z up.

The drone is a single-body multibody built from primitive collision shapes (no
URDF): a central box plus four thin rotor-disk cylinders, all inside the ball of
radius `QuadrotorParams.agent_radius` around the centre of mass. Its mass and
principal inertia are set explicitly from `QuadrotorParams` (PyBullet would
otherwise derive an inertia from the collision shapes). Every physics step the
four rotor thrusts (at the rotor hubs, along body z), the yaw reaction torque
and a linear body-frame drag force are applied in the body (LINK) frame; gravity
is PyBullet's. PyBullet clears external forces after each step.
"""

from __future__ import annotations

import functools
import math
import os
import sys
from collections.abc import Sequence

import numpy as np
import pybullet as p
from pybullet_utils.bullet_client import BulletClient

from sh_gym.scenarios.types import Obstacle
from sh_gym.sim.quadrotor import GRAVITY, QuadrotorParams

GOAL_RGBA = (0.1, 0.8, 0.2, 0.45)  # the goal marker's colour in frames


class DisplayError(RuntimeError):
    """`render_mode="human"` was asked for on a machine with no display to open a window on."""


def require_display() -> None:
    """Raise `DisplayError` unless a GUI window can be opened.

    PyBullet's GUI client ends the whole process (no Python exception) when it cannot
    connect to an X server, so on Linux the check must come before connecting. macOS and
    Windows always have a window server for a logged-in user.
    """
    if sys.platform.startswith("linux") and not (
        os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
    ):
        raise DisplayError(
            'render_mode="human" needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is '
            'set; use render_mode="rgb_array" (headless frames, e.g. for RecordVideo), or run '
            "under a virtual display such as xvfb-run"
        )


class World:
    """Physics world with one drone; see the module docstring.

    Args:
        params: airframe parameters.
        physics_hz: physics rate (Hz); one `step()` advances 1 / physics_hz seconds.
        gui: open the PyBullet GUI instead of a headless DIRECT client.
        visual: give the drone a visual shape (needed for camera images; implied by gui).
    """

    def __init__(
        self, params: QuadrotorParams, physics_hz: float, gui: bool = False, visual: bool = True
    ) -> None:
        if not physics_hz > 0:
            raise ValueError(f"physics_hz must be positive, got {physics_hz}")
        self.params = params
        self.dt = 1.0 / physics_hz
        self.gui = gui
        self.visual = visual or gui
        if gui:
            require_display()
        self._client: BulletClient | None = BulletClient(connection_mode=p.GUI if gui else p.DIRECT)
        # BulletClient.__getattr__ builds a functools.partial on every call; the
        # per-physics-step calls are bound once here instead (about 1 us each saved).
        cid = self._client._client
        self._f_step = functools.partial(p.stepSimulation, physicsClientId=cid)
        self._f_pose = functools.partial(p.getBasePositionAndOrientation, physicsClientId=cid)
        self._f_vel = functools.partial(p.getBaseVelocity, physicsClientId=cid)
        self._f_force = functools.partial(p.applyExternalForce, physicsClientId=cid)
        self._f_torque = functools.partial(p.applyExternalTorque, physicsClientId=cid)
        self._f_contacts = functools.partial(p.getContactPoints, physicsClientId=cid)
        self._f_reset_pose = functools.partial(
            p.resetBasePositionAndOrientation, physicsClientId=cid
        )
        self._obstacle_quats: list = []
        self.matrix_from_quaternion = p.getMatrixFromQuaternion  # row-major 9-tuple
        self.drone = -1
        self.floor = -1
        self.obstacle_ids: list[int] = []
        self.goal_marker = -1  # visual-only body at the goal, -1 when not rendering
        self._rotor_pos = [(x, y, params.rotor_disk_height()) for x, y in params.rotor_positions]
        self._drag = tuple(-d for d in params.drag_coeff)
        self._centers = np.zeros((0, 3))
        self._radii = np.zeros(0)

    @property
    def client(self) -> BulletClient:
        if self._client is None:
            raise RuntimeError("the World is closed")
        return self._client

    # ----------------------------------------------------------------- scene
    def reset(
        self,
        obstacles: Sequence[Obstacle],
        position: Sequence[float],
        yaw: float,
        goal: Sequence[float] | None = None,
        goal_radius: float = 0.3,
    ) -> None:
        """Rebuild the scene: floor, obstacles (at their given poses) and the drone at rest.

        goal (m, world), goal_radius (m): when the world is visual, a translucent green ball
        marks the goal in camera frames. It has no collision shape, so neither contacts nor
        the (exact, numpy) lidar see it.
        """
        c = self.client
        c.resetSimulation()
        c.setGravity(0.0, 0.0, -GRAVITY)
        c.setTimeStep(self.dt)
        if self.gui:
            c.configureDebugVisualizer(p.COV_ENABLE_GUI, 0)
        from sh_gym.sim import bodies

        self.floor = bodies.create_floor(c)
        self.obstacle_ids = list(bodies.create_obstacle_bodies(c, obstacles, visual=self.visual))
        self._obstacle_quats = [c.getBasePositionAndOrientation(i)[1] for i in self.obstacle_ids]
        self.drone = self._create_drone(position, yaw)
        self._set_bounding_balls(obstacles)
        self.goal_marker = -1
        if self.visual and goal is not None:
            self.goal_marker = self._create_goal_marker(goal, goal_radius)

    def _create_goal_marker(self, goal: Sequence[float], radius: float) -> int:
        c = self.client
        vis = c.createVisualShape(p.GEOM_SPHERE, radius=float(radius), rgbaColor=GOAL_RGBA)
        return c.createMultiBody(
            baseMass=0.0,
            baseCollisionShapeIndex=-1,
            baseVisualShapeIndex=vis,
            basePosition=[float(x) for x in goal],
        )

    def move_obstacles(self, obstacles: Sequence[Obstacle]) -> None:
        """Teleport the obstacle bodies to the poses in `obstacles` (same order as at reset)."""
        from sh_gym.sim import bodies

        bodies.move_obstacle_bodies(self.client, self.obstacle_ids, obstacles)
        self._set_bounding_balls(obstacles)

    def set_obstacle_centres(
        self, indices: Sequence[int], centres: Sequence[Sequence[float]]
    ) -> None:
        """Teleport obstacles `indices` (reset order) to new centres (m), keeping orientation.

        The per-physics-step path for moving obstacles (translation only, as
        `Motion` defines): one bound `resetBasePositionAndOrientation` per body.
        """
        reset, ids, quats = self._f_reset_pose, self.obstacle_ids, self._obstacle_quats
        for i, c in zip(indices, centres, strict=True):
            reset(ids[i], c, quats[i])
            self._centers[i] = c

    def _set_bounding_balls(self, obstacles: Sequence[Obstacle]) -> None:
        from sh_gym.scenarios.geometry import bounding_radius

        self._centers = np.array([o.center for o in obstacles], dtype=float).reshape(-1, 3)
        self._radii = np.array([bounding_radius(o) for o in obstacles], dtype=float)

    def _create_drone(self, position: Sequence[float], yaw: float) -> int:
        c, prm = self.client, self.params
        hx, hy, hz = prm.body_half_extents
        h = prm.rotor_disk_height()
        n = 1 + len(prm.rotor_positions)
        frames = [[0.0, 0.0, 0.0]] + [[x, y, h] for x, y in prm.rotor_positions]
        kw = dict(
            shapeTypes=[p.GEOM_BOX] + [p.GEOM_CYLINDER] * (n - 1),
            halfExtents=[[hx, hy, hz]] + [[0.0, 0.0, 0.0]] * (n - 1),
            radii=[0.0] + [prm.prop_radius] * (n - 1),
            lengths=[0.0] + [0.01] * (n - 1),
        )
        col = c.createCollisionShapeArray(collisionFramePositions=frames, **kw)
        vis = -1  # a visual shape costs about 1 ms per reset; only made when rendering
        if self.visual:
            vis = c.createVisualShapeArray(
                visualFramePositions=frames,
                rgbaColors=[[0.15, 0.15, 0.15, 1.0]]
                + [[0.9, 0.2, 0.2, 1.0], [0.2, 0.2, 0.9, 1.0]] * ((n - 1) // 2),
                **kw,
            )
        quat = c.getQuaternionFromEuler((0.0, 0.0, yaw))
        body = c.createMultiBody(prm.mass, col, vis, list(position), quat)
        c.changeDynamics(
            body,
            -1,
            localInertiaDiagonal=list(prm.inertia),
            linearDamping=0.0,
            angularDamping=0.0,
        )
        return body

    # --------------------------------------------------------------- dynamics
    def drone_state(self) -> tuple[tuple, tuple, tuple, tuple]:
        """(position, quaternion xyzw, linear velocity, angular velocity), world frame."""
        pos, quat = self._f_pose(self.drone)
        vel, ang = self._f_vel(self.drone)
        return pos, quat, vel, ang

    def apply_rotor_forces(
        self, thrusts: np.ndarray, yaw_torque: float, vel_body: np.ndarray
    ) -> None:
        """Apply rotor thrusts (N), yaw reaction torque (N m) and linear drag for one step.

        `vel_body` is the drone's velocity in the body frame (m/s), for the drag force.
        """
        d, force = self.drone, self._f_force
        frame = p.LINK_FRAME
        for i, pos in enumerate(self._rotor_pos):
            force(d, -1, (0.0, 0.0, float(thrusts[i])), pos, frame)
        kx, ky, kz = self._drag
        drag = (kx * float(vel_body[0]), ky * float(vel_body[1]), kz * float(vel_body[2]))
        force(d, -1, drag, (0.0, 0.0, 0.0), frame)
        self._f_torque(d, -1, (0.0, 0.0, float(yaw_torque)), frame)

    def step(self) -> None:
        """Advance the physics by one step of `dt` seconds."""
        self._f_step()

    def in_contact(self) -> bool:
        """Whether the drone's collision shape touches anything (an obstacle or the floor)."""
        return len(self._f_contacts(bodyA=self.drone)) > 0

    def clearance(self, position: Sequence[float]) -> float:
        """True distance (m) from the drone's collision shape to the nearest obstacle.

        The floor is excluded. Negative when penetrating; `inf` with no obstacles.
        Exact: a bounding-ball bound prunes the obstacles, PyBullet's
        `getClosestPoints` measures the rest.
        """
        if len(self.obstacle_ids) == 0:
            return math.inf
        centre_dist = np.linalg.norm(self._centers - np.asarray(position), axis=1)
        upper = float(centre_dist.min())  # both centres lie inside their shapes
        lower = centre_dist - self._radii - self.params.agent_radius
        best = upper
        c = self.client
        for i in np.flatnonzero(lower <= upper):
            for pt in c.getClosestPoints(self.drone, self.obstacle_ids[i], best):
                best = min(best, pt[8])
        return float(best)

    # -------------------------------------------------------------- rendering
    def render(
        self,
        width: int,
        height: int,
        eye: Sequence[float],
        target: Sequence[float],
        up: Sequence[float] = (0.0, 0.0, 1.0),
        fov: float = 60.0,
    ) -> np.ndarray:
        """An RGB image (height, width, 3) uint8 from TinyRenderer (headless)."""
        c = self.client
        view = c.computeViewMatrix(list(eye), list(target), list(up))
        proj = c.computeProjectionMatrixFOV(fov, width / height, 0.05, 100.0)
        img = c.getCameraImage(width, height, view, proj, renderer=p.ER_TINY_RENDERER, shadow=0)
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(height, width, 4)
        return np.ascontiguousarray(rgba[:, :, :3])

    def close(self) -> None:
        """Disconnect the client; safe to call more than once (and from `__del__`)."""
        client, self._client = self._client, None
        if client is None:
            return
        try:
            client.disconnect()
        except Exception:  # already gone, or pybullet half torn down at interpreter exit
            pass
        # BulletClient.__del__ would disconnect again and, at interpreter exit, fail
        # noisily ("catching classes that do not inherit from BaseException")
        client._client = -1

    def __del__(self) -> None:
        self.close()
