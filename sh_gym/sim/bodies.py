"""PyBullet bodies for the scenario primitives and the floor.

Every obstacle becomes a static (mass 0) multibody with a collision and a visual shape
of the same geometry, so contacts, `getClosestPoints` and `rayTestBatch` see exactly
the shapes the numpy ray caster (`sh_gym.scenarios.raycast`) uses. Each primitive
describes its shape as plain data (`Primitive.body_shape`, `Primitive.orientation`);
this module, the one that imports PyBullet, turns that into bodies. `center` is the
body's base position. Moving obstacles are kinematic: the env
calls `move_obstacle_bodies` with their poses at the current time (`types.at_time`).

`client` is a `pybullet_utils.bullet_client.BulletClient` (any object with PyBullet's
module functions bound to one physics server works).
"""

from __future__ import annotations

from collections.abc import Sequence

import pybullet as p

from sh_gym.scenarios.primitives import PRIMITIVES, BodyShape, ShapeKind, check_primitive
from sh_gym.scenarios.types import Obstacle

# RGBA per obstacle class (each primitive's COLOR); moving obstacles are drawn in orange
COLORS = {cls: cls.COLOR for cls in PRIMITIVES.values()}
MOVING_COLOR = (0.95, 0.55, 0.15, 1.0)
FLOOR_COLOR = (0.85, 0.85, 0.82, 1.0)
FLOOR_HALF_SIZE = 100.0  # m, half the side of the visual floor tile

# PyBullet geometry per shape kind; its collision and visual calls name the length
# differently ("height" vs "length"), hence the two keyword maps
_GEOM = {
    ShapeKind.BOX: p.GEOM_BOX,
    ShapeKind.CYLINDER: p.GEOM_CYLINDER,
    ShapeKind.SPHERE: p.GEOM_SPHERE,
    ShapeKind.CAPSULE: p.GEOM_CAPSULE,
}


def _shape_kwargs(shape: BodyShape, length_key: str) -> dict:
    kw: dict = {"shapeType": _GEOM[shape.kind]}
    if shape.half_extents is not None:
        kw["halfExtents"] = list(shape.half_extents)
    if shape.radius is not None:
        kw["radius"] = shape.radius
    if shape.length is not None:
        kw[length_key] = shape.length
    return kw


def _shapes(client, ob: Obstacle, color, visual: bool = True) -> tuple[int, int]:
    """Collision and visual shape ids; visual -1 when `visual` is False."""
    check_primitive(ob)
    shape = ob.body_shape()
    col = client.createCollisionShape(**_shape_kwargs(shape, "height"))
    vis = (
        client.createVisualShape(**_shape_kwargs(shape, "length"), rgbaColor=color)
        if visual
        else -1
    )
    return col, vis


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
                baseOrientation=ob.orientation(),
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
            reset(bid, ob.center, ob.orientation())
