"""PyBullet bodies for the scenario primitives and the floor.

Every obstacle becomes a static (mass 0) multibody with a collision and a visual shape
of the same geometry, so contacts, `getClosestPoints` and `rayTestBatch` see exactly
the shapes the numpy ray caster (`sh_gym.sim.raycast`) uses. Boxes are rotated by their
yaw about world z; cylinders are vertical (PyBullet's cylinder axis is the local z
axis); `center` is the body's base position. Moving obstacles are kinematic: the env
calls `move_obstacle_bodies` with their poses at the current time (`types.at_time`).

`client` is a `pybullet_utils.bullet_client.BulletClient` (any object with PyBullet's
module functions bound to one physics server works).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import pybullet as p

from sh_gym.scenarios.types import Box, Cylinder, Obstacle, Sphere

# RGBA per obstacle kind; moving obstacles are drawn in orange
COLORS = {
    Box: (0.55, 0.57, 0.62, 1.0),
    Cylinder: (0.40, 0.30, 0.20, 1.0),
    Sphere: (0.35, 0.45, 0.70, 1.0),
}
MOVING_COLOR = (0.95, 0.55, 0.15, 1.0)
FLOOR_COLOR = (0.85, 0.85, 0.82, 1.0)
FLOOR_HALF_SIZE = 100.0  # m, half the side of the visual floor tile


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (0.0, 0.0, float(np.sin(yaw / 2)), float(np.cos(yaw / 2)))


def _shapes(client, ob: Obstacle, color, visual: bool = True) -> tuple[int, int]:
    """Collision and visual shape ids; visual -1 when `visual` is False."""
    if isinstance(ob, Box):
        kw = {"shapeType": p.GEOM_BOX, "halfExtents": list(ob.half_extents)}
        col = client.createCollisionShape(**kw)
        vis_kw = {**kw}
    elif isinstance(ob, Cylinder):
        col = client.createCollisionShape(p.GEOM_CYLINDER, radius=ob.radius, height=ob.height)
        vis_kw = {"shapeType": p.GEOM_CYLINDER, "radius": ob.radius, "length": ob.height}
    elif isinstance(ob, Sphere):
        col = client.createCollisionShape(p.GEOM_SPHERE, radius=ob.radius)
        vis_kw = {"shapeType": p.GEOM_SPHERE, "radius": ob.radius}
    else:
        raise TypeError(f"unknown obstacle type {type(ob).__name__}")
    vis = client.createVisualShape(**vis_kw, rgbaColor=color) if visual else -1
    return col, vis


_IDENTITY = (0.0, 0.0, 0.0, 1.0)


def _orientation(ob: Obstacle) -> tuple[float, float, float, float]:
    return _yaw_quat(ob.yaw) if isinstance(ob, Box) and ob.yaw != 0.0 else _IDENTITY


def create_obstacle_bodies(client, obstacles: Sequence[Obstacle], visual: bool = True) -> list[int]:
    """Create one static multibody per obstacle; returns their body ids, in order.

    visual=False skips the visual shapes (about 40 % of the creation cost): only
    camera images need them, ray casts and contacts use the collision shapes.
    """
    ids = []
    for ob in obstacles:
        color = MOVING_COLOR if ob.motion is not None else COLORS[type(ob)]
        col, vis = _shapes(client, ob, color, visual)
        ids.append(
            client.createMultiBody(
                baseMass=0.0,
                baseCollisionShapeIndex=col,
                baseVisualShapeIndex=vis,
                basePosition=list(ob.center),
                baseOrientation=_orientation(ob),
            )
        )
    return ids


def create_floor(client) -> int:
    """The floor: an infinite collision plane at z = 0 (normal +z) with a large visual tile."""
    col = client.createCollisionShape(p.GEOM_PLANE, planeNormal=[0, 0, 1])
    vis = client.createVisualShape(
        p.GEOM_BOX,
        halfExtents=[FLOOR_HALF_SIZE, FLOOR_HALF_SIZE, 0.005],
        visualFramePosition=[0, 0, -0.005],
        rgbaColor=FLOOR_COLOR,
    )
    return client.createMultiBody(
        baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis, basePosition=[0, 0, 0]
    )


def move_obstacle_bodies(client, body_ids: Sequence[int], obstacles: Sequence[Obstacle]) -> None:
    """Set the pose of each moving obstacle's body (`obstacles` at their current poses).

    Static obstacles (`motion is None`) are skipped; `body_ids[i]` belongs to `obstacles[i]`.
    """
    if len(body_ids) != len(obstacles):
        raise ValueError(f"{len(body_ids)} body ids for {len(obstacles)} obstacles")
    reset = client.resetBasePositionAndOrientation
    for bid, ob in zip(body_ids, obstacles, strict=True):
        if ob.motion is not None:
            reset(bid, ob.center, _orientation(ob))
