"""The obstacle primitives, one module each, and their registry.

Each module (`box`, `cylinder`, `sphere`, `capsule`) holds one frozen dataclass that
meets the `Primitive` protocol: its schema and validation, file-format fields, exact
signed distance, exact ray intersection (vectorised, used by
`sh_gym.scenarios.raycast`, the env's lidar), PyBullet shape description, bounding
ball, box and ellipsoid, and plot outline. Code elsewhere asks the obstacle or this
registry, never its class. A new primitive is a new module plus one entry below.

Units: metres, radians. Frame: world, z up. Nothing here imports PyBullet.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from sh_gym.scenarios.motion import Motion, ScenarioError
from sh_gym.scenarios.primitives._base import (
    BodyShape,
    EllipsoidAxes,
    FieldKind,
    JsonField,
    Primitive,
    RayBatch,
    ShapeKind,
)
from sh_gym.scenarios.primitives.box import Box
from sh_gym.scenarios.primitives.capsule import Capsule
from sh_gym.scenarios.primitives.cylinder import Cylinder
from sh_gym.scenarios.primitives.sphere import Sphere

# the registry: file-format type name -> primitive class (one line per primitive)
PRIMITIVES: dict[str, type[Primitive]] = {cls.TYPE: cls for cls in (Box, Cylinder, Sphere, Capsule)}


def primitive_class(type_name: str) -> type[Primitive]:
    """The primitive class registered as `type_name`; `ScenarioError` listing the valid ones."""
    try:
        return PRIMITIVES[type_name]
    except (KeyError, TypeError):
        raise ScenarioError(
            f"unknown obstacle type {type_name!r}; valid: {sorted(PRIMITIVES)}"
        ) from None


def check_primitive(obstacle: Any) -> type[Primitive]:
    """The registered class of `obstacle`; `TypeError` if it is not a registered primitive."""
    cls = type(obstacle)
    if PRIMITIVES.get(getattr(cls, "TYPE", None)) is not cls:
        raise TypeError(f"unknown obstacle type {cls.__name__}; registered: {sorted(PRIMITIVES)}")
    return cls


def obstacle_record(obstacle: Primitive) -> dict[str, Any]:
    """The obstacle as a JSON-able dict of its dataclass fields plus `"type"` (motion a
    nested dict or None); the inverse of `obstacle_from_record`."""
    check_primitive(obstacle)
    d = dataclasses.asdict(obstacle)
    d["type"] = obstacle.TYPE
    return d


def obstacle_from_record(record: dict[str, Any]) -> Primitive:
    """Rebuild an obstacle from `obstacle_record`'s dict (e.g. a saved trajectory's)."""
    rec = dict(record)
    cls = primitive_class(rec.pop("type", None))
    motion = rec.pop("motion", None)
    if motion is not None:
        m = dict(motion)
        motion = Motion(tuple(m["velocity"]), m.get("kind", "linear"), m.get("extent", 1.0))
    names = {f.name for f in dataclasses.fields(cls)} - {"motion"}
    unknown = sorted(set(rec) - names)
    if unknown:
        raise ScenarioError(f"{cls.TYPE}: unknown field(s) {unknown}; valid: {sorted(names)}")
    missing = sorted(f.name for f in cls.FIELDS if f.default is None and f.name not in rec)
    if missing:
        raise ScenarioError(f"{cls.TYPE}: missing field(s) {missing}")
    return cls(**rec, motion=motion)


__all__ = [
    "PRIMITIVES",
    "BodyShape",
    "Box",
    "Capsule",
    "Cylinder",
    "EllipsoidAxes",
    "FieldKind",
    "JsonField",
    "Primitive",
    "RayBatch",
    "ShapeKind",
    "Sphere",
    "check_primitive",
    "obstacle_from_record",
    "obstacle_record",
    "primitive_class",
]
