"""Load users' scenarios from JSON files (or equivalent dicts) and write them back.

Format (metres, radians, seconds; world frame, z up; a floor at z = 0 is always present)::

    {
      "name": "two_boxes",
      "bounds": {"min": [-2, -6, 0], "max": [14, 6, 6]},
      "start": {"position": [0, -1.0, 1.5], "yaw": 0.0},
      "goal": {"position": [12, -1.0, 1.5], "tolerance": 0.3},
      "time_limit": 40.0,
      "obstacles": [
        {"type": "box", "center": [6, -1.6, 1.5], "half_extents": [0.5, 0.5, 1.5], "yaw": 0.0},
        {"type": "cylinder", "center": [3, 2, 2.0], "radius": 0.3, "height": 4.0},
        {"type": "sphere", "center": [9, 1, 1.5], "radius": 0.5},
        {"type": "capsule", "center": [4, -3, 1.0], "radius": 0.2, "half_length": 0.8,
         "yaw": 0.0, "tilt": 1.5708},
        {"type": "box", "center": [8, 0, 1.5], "half_extents": [0.2, 0.2, 0.2],
         "velocity": [0, 0.5, 0], "path": "bounce", "extent": 2.0}
      ]
    }

Required: `name` (non-empty string), `start.position`, `goal.position`, `obstacles` (a list,
may be empty). Optional fields and their defaults:

- `bounds` (`min`, `max`, both required if `bounds` is given): default is the bounding box
  of start, goal and every obstacle (a bouncing one over its whole path), padded by 2 m on
  every side except below, where it starts at z = 0.
- `start.yaw`: 0.0 rad. `goal.tolerance`: 0.3 m (> 0). `time_limit`: 40.0 s (> 0).
- `description`: a free-text string, kept in `ScenarioSpec.metadata`.
- Per obstacle: its type's fields, each primitive's `FIELDS` (`sh_gym.scenarios.primitives`,
  one module per type: box, cylinder, sphere, capsule), e.g. `yaw` (boxes): 0.0 rad.
  `velocity`: none (static). `path`: "linear" (needs `velocity`; or "bounce").
  `extent`: 1.0 m (> 0; only with `path: "bounce"`). Cylinders are vertical; `height`
  is their full height and `center` their middle. Capsules: `center`, `radius`,
  `half_length` (of the axis segment), `yaw` and `tilt` (axis direction, both 0.0 rad
  by default: upright); see `sh_gym/scenarios/primitives/capsule.py`.

Checks, each raising `ScenarioError` (a `ValueError`) naming the file and the field path
(e.g. `obstacles[2].radius`): file unreadable, not UTF-8, not JSON, duplicate keys, NaN,
infinity or a magnitude above 1e6, a value of the wrong type, an unknown key or obstacle
type, a missing required field, sizes not > 0, `bounds.min` not below `bounds.max`, start
or goal outside the bounds or not above the floor, and start or goal inside an obstacle
or closer to it than `clearance` (default 0.2 m, the drone's radius; a touching start is
a collision at reset). Moving obstacles are checked at t = 0.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any

import numpy as np

from sh_gym.scenarios import geometry
from sh_gym.scenarios.primitives import PRIMITIVES, FieldKind, check_primitive
from sh_gym.scenarios.types import (
    Motion,
    Obstacle,
    PathKind,
    ScenarioError,
    ScenarioSpec,
)

DEFAULT_CLEARANCE = 0.2  # m
DEFAULT_YAW = 0.0
DEFAULT_TOLERANCE = 0.3
DEFAULT_TIME_LIMIT = 40.0
DEFAULT_EXTENT = 1.0
BOUNDS_PADDING = 2.0
MAX_ABS = 1e6  # largest magnitude accepted for any number (m, rad, s): keeps the maths finite

_TOP_KEYS = {"name", "bounds", "start", "goal", "time_limit", "obstacles", "description"}
_MOTION_KEYS = {"velocity", "path", "extent"}


class _Reader:
    """Validates a parsed document, naming `label` (the file) in every error."""

    def __init__(self, label: str) -> None:
        self.label = label

    def err(self, path: str, msg: str) -> ScenarioError:
        return ScenarioError(f"{self.label}: {path}: {msg}")

    def obj(self, v: Any, path: str, required: set[str], allowed: set[str]) -> dict:
        if not isinstance(v, dict):
            raise self.err(path or "document", f"must be an object, got {type(v).__name__}")
        for k in v:
            if not isinstance(k, str) or k not in allowed:
                raise self.err(
                    f"{path}.{k}" if path else str(k), f"unknown key; allowed: {sorted(allowed)}"
                )
        for k in sorted(required):
            if k not in v:
                raise self.err(f"{path}.{k}" if path else k, "missing required field")
        return v

    def number(self, v: Any, path: str, positive: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise self.err(path, f"must be a number, got {type(v).__name__}")
        try:
            x = float(v)
        except OverflowError:
            raise self.err(path, "number out of range") from None
        if not math.isfinite(x):
            raise self.err(path, f"must be finite, got {x}")
        if abs(x) > MAX_ABS:
            raise self.err(path, f"must be within +-{MAX_ABS:g}, got {x:g}")
        if positive and not x > 0:
            raise self.err(path, f"must be > 0, got {x}")
        return x

    def vec3(self, v: Any, path: str, positive: bool = False) -> tuple[float, float, float]:
        if not isinstance(v, list) or len(v) != 3:
            raise self.err(path, f"must be a list of 3 numbers, got {_short(v)}")
        x, y, z = (self.number(e, f"{path}[{i}]", positive) for i, e in enumerate(v))
        return (x, y, z)

    def obstacle(self, v: Any, path: str) -> Obstacle:
        """One obstacle, read by its primitive's `FIELDS` (see `sh_gym.scenarios.primitives`)."""
        if not isinstance(v, dict):
            raise self.err(path, f"must be an object, got {type(v).__name__}")
        kind = v.get("type")
        if not isinstance(kind, str) or kind not in PRIMITIVES:
            raise self.err(
                f"{path}.type", f"must be one of {sorted(PRIMITIVES)}, got {_short(kind)}"
            )
        cls = PRIMITIVES[kind]
        fields = cls.FIELDS
        self.obj(
            v,
            path,
            {f.name for f in fields if f.default is None} | {"type"},
            {f.name for f in fields} | _MOTION_KEYS | {"type"},
        )
        values = {"center": self.vec3(v["center"], f"{path}.center")}
        motion = self.motion(v, path)
        for f in fields:
            if f.name in values:
                continue
            raw, where = v.get(f.name, f.default), f"{path}.{f.name}"
            if f.kind in (FieldKind.VEC3, FieldKind.POSITIVE_VEC3):
                values[f.name] = self.vec3(raw, where, f.kind is FieldKind.POSITIVE_VEC3)
            else:
                values[f.name] = self.number(raw, where, f.kind is FieldKind.POSITIVE)
        try:
            return cls(**values, motion=motion)
        except ScenarioError as e:  # the dataclass's own checks name the field
            raise self.err(path, str(e)) from None

    def motion(self, v: dict, path: str) -> Motion | None:
        if "velocity" not in v:
            for k in ("path", "extent"):
                if k in v:
                    raise self.err(f"{path}.{k}", "needs a velocity")
            return None
        vel = self.vec3(v["velocity"], f"{path}.velocity")
        kind = v.get("path", PathKind.LINEAR.value)
        if kind not in [k.value for k in PathKind]:
            raise self.err(f"{path}.path", f"must be 'linear' or 'bounce', got {_short(kind)}")
        if kind == PathKind.LINEAR.value and "extent" in v:
            raise self.err(f"{path}.extent", "is only used with path 'bounce'")
        extent = self.number(v.get("extent", DEFAULT_EXTENT), f"{path}.extent", positive=True)
        return Motion(vel, PathKind(kind), extent)


def _short(v: Any) -> str:
    s = repr(v)
    return s if len(s) <= 60 else s[:57] + "..."


def _no_constants(name: str):
    raise ValueError(f"{name} is not allowed (numbers must be finite)")


def _no_duplicates(pairs: list) -> dict:
    out: dict = {}
    for k, v in pairs:
        if k in out:
            raise ValueError(f"duplicate key {k!r}")
        out[k] = v
    return out


def loads_scenario(data: str | bytes, label: str = "<string>", **kwargs) -> ScenarioSpec:
    """Parse a scenario from JSON text or UTF-8 bytes (see the module docstring)."""
    if isinstance(data, (bytes, bytearray)):
        try:
            data = bytes(data).decode("utf-8")
        except UnicodeDecodeError as e:
            raise ScenarioError(f"{label}: not UTF-8 text ({e})") from None
    try:
        doc = json.loads(data, parse_constant=_no_constants, object_pairs_hook=_no_duplicates)
    except RecursionError:
        raise ScenarioError(f"{label}: JSON nested too deeply") from None
    except ValueError as e:  # JSONDecodeError is a ValueError
        raise ScenarioError(f"{label}: not valid JSON: {e}") from None
    return scenario_from_dict(doc, label=label, **kwargs)


def load_scenario(
    source: str | os.PathLike | dict, *, clearance: float = DEFAULT_CLEARANCE
) -> ScenarioSpec:
    """A `ScenarioSpec` from a JSON file path or an equivalent dict (see the module docstring)."""
    if isinstance(source, dict):
        return scenario_from_dict(source, label="<dict>", clearance=clearance)
    if not isinstance(source, (str, os.PathLike)):
        raise ScenarioError(f"scenario must be a path or a dict, got {type(source).__name__}")
    path = Path(source)
    try:
        raw = path.read_bytes()
    except (OSError, ValueError) as e:  # ValueError: e.g. a NUL byte in the path
        raise ScenarioError(f"{path}: cannot read scenario file: {e}") from None
    return loads_scenario(raw, label=str(path), clearance=clearance)


def _default_bounds(start, goal, obstacles) -> tuple[np.ndarray, np.ndarray]:
    pts = [np.asarray(start), np.asarray(goal)]
    for ob in obstacles:
        lo, hi = geometry.aabb(ob)
        off = geometry.path_offsets(ob, horizon=0.0)  # a bounce's whole segment
        pts.extend([lo + off.min(axis=0), hi + off.max(axis=0)])
    pts = np.array(pts)
    lo, hi = pts.min(axis=0) - BOUNDS_PADDING, pts.max(axis=0) + BOUNDS_PADDING
    lo[2] = 0.0
    return lo, hi


def scenario_from_dict(
    doc: Any, label: str = "<dict>", clearance: float = DEFAULT_CLEARANCE
) -> ScenarioSpec:
    """Validate a parsed document and build the spec; errors name `label` and the field."""
    r = _Reader(label)
    r.obj(doc, "", {"name", "start", "goal", "obstacles"}, _TOP_KEYS)
    name = doc["name"]
    if not isinstance(name, str) or not name.strip():
        raise r.err("name", f"must be a non-empty string, got {_short(name)}")
    description = doc.get("description", "")
    if not isinstance(description, str):
        raise r.err("description", "must be a string")
    start = r.obj(doc["start"], "start", {"position"}, {"position", "yaw"})
    goal = r.obj(doc["goal"], "goal", {"position"}, {"position", "tolerance"})
    start_pos = r.vec3(start["position"], "start.position")
    start_yaw = r.number(start.get("yaw", DEFAULT_YAW), "start.yaw")
    goal_pos = r.vec3(goal["position"], "goal.position")
    tol = r.number(goal.get("tolerance", DEFAULT_TOLERANCE), "goal.tolerance", positive=True)
    time_limit = r.number(doc.get("time_limit", DEFAULT_TIME_LIMIT), "time_limit", positive=True)
    if not isinstance(doc["obstacles"], list):
        raise r.err("obstacles", f"must be a list, got {type(doc['obstacles']).__name__}")
    obstacles = tuple(r.obstacle(o, f"obstacles[{i}]") for i, o in enumerate(doc["obstacles"]))
    if "bounds" in doc:
        b = r.obj(doc["bounds"], "bounds", {"min", "max"}, {"min", "max"})
        lo, hi = np.array(r.vec3(b["min"], "bounds.min")), np.array(r.vec3(b["max"], "bounds.max"))
        if not np.all(lo < hi):
            raise r.err(
                "bounds", f"min {lo.tolist()} must be below max {hi.tolist()} on every axis"
            )
    else:
        lo, hi = _default_bounds(start_pos, goal_pos, obstacles)
    for key, p in (("start.position", start_pos), ("goal.position", goal_pos)):
        pa = np.asarray(p)
        if np.any(pa <= lo) or np.any(pa >= hi):
            raise r.err(key, f"{list(p)} is outside the bounds {lo.tolist()}..{hi.tolist()}")
        if pa[2] <= 0.0:
            raise r.err(key, f"{list(p)} is not above the floor (z = 0)")
        for i, ob in enumerate(obstacles):
            d = float(geometry.signed_distance(ob, pa)[0])
            if d < clearance or d <= 0.0:
                where = "inside" if d <= 0 else f"{d:.3f} m from (clearance {clearance} m)"
                raise r.err(key, f"{list(p)} is {where} obstacles[{i}]")
    return ScenarioSpec(
        name=name,
        start_position=start_pos,
        goal_position=goal_pos,
        obstacles=obstacles,
        start_yaw=start_yaw,
        goal_tolerance=tol,
        bounds_min=tuple(float(x) for x in lo),
        bounds_max=tuple(float(x) for x in hi),
        time_limit=time_limit,
        metadata={"source": label, "description": description}
        if description
        else {"source": label},
    )


def _obstacle_to_dict(ob: Obstacle) -> dict:
    cls = check_primitive(ob)
    d: dict = {"type": cls.TYPE}
    for f in cls.FIELDS:
        value = getattr(ob, f.name)
        d[f.name] = list(value) if isinstance(value, tuple) else value
    if ob.motion is not None:
        d["velocity"] = list(ob.motion.velocity)
        d["path"] = ob.motion.kind.value
        if ob.motion.kind is PathKind.BOUNCE:
            d["extent"] = ob.motion.extent
    return d


def scenario_to_dict(spec: ScenarioSpec) -> dict:
    """The spec in the file format, every optional field written out (JSON-serialisable)."""
    d = {
        "name": spec.name,
        "bounds": {"min": list(spec.bounds_min), "max": list(spec.bounds_max)},
        "start": {"position": list(spec.start_position), "yaw": spec.start_yaw},
        "goal": {"position": list(spec.goal_position), "tolerance": spec.goal_tolerance},
        "time_limit": spec.time_limit,
        "obstacles": [_obstacle_to_dict(o) for o in spec.obstacles],
    }
    if spec.metadata.get("description"):
        d["description"] = spec.metadata["description"]
    return d


FILES_DIR = Path(__file__).parent / "files"


def bundled_scenarios() -> dict[str, Path]:
    """The example scenario files shipped with the package, by file stem."""
    return {f.stem: f for f in sorted(FILES_DIR.glob("*.json"))}


def save_scenario(spec: ScenarioSpec, path: str | os.PathLike) -> None:
    """Write the spec as a JSON scenario file."""
    Path(path).write_text(json.dumps(scenario_to_dict(spec), indent=2) + "\n", encoding="utf-8")
