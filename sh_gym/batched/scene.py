"""The obstacles of N worlds as padded arrays, and their motion (numba).

`Scene(num_worlds)` holds, for world i and obstacle slot m < n_obs[i] (world frame,
metres, seconds): `okind` (a `collision` kernel code), `oc0` the centre at t = 0, `oc`
the centre now, `orot` the rotation (9,) row-major (boxes: yaw about z; cylinders and
capsules: local z is the axis), `osz` the size (see `collision`), `obr` the radius of
the bounding ball about the centre, and the motion: `omk` (0 static, 1 linear, 2
bounce), `omv` velocity (m/s), `omext` bounce extent (m). Slots are added as scenarios
with more obstacles arrive.

The batched kernels dispatch on an integer code per shape. A registered primitive
(`sh_gym.scenarios.primitives.PRIMITIVES`) is packed from what it tells every simulator:
its `body_shape()` (the geometry PyBullet's bodies are built from: kind, half extents,
radius, length), its `orientation()` and its `bounding_radius()`. `BATCHED_KERNELS` maps
each `ShapeKind` to its kernel code and size vector; a primitive whose shape kind has no
batched kernel raises `UnsupportedPrimitiveError` naming it and listing those that have one.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from sh_gym.batched.collision import BOX, CAPSULE, CYLINDER, SPHERE
from sh_gym.scenarios.motion import PathKind
from sh_gym.scenarios.primitives import PRIMITIVES, ShapeKind, check_primitive
from sh_gym.scenarios.types import Obstacle, ScenarioSpec

STATIC, LINEAR, BOUNCE = 0, 1, 2
_MOTION = {PathKind.LINEAR: LINEAR, PathKind.BOUNCE: BOUNCE}
_IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
_IDENTITY_Q = (0.0, 0.0, 0.0, 1.0)


class UnsupportedPrimitiveError(ValueError):
    """An obstacle type has no batched kernel; the message lists the supported types."""


# shape kind -> (kernel code, size (3,) from the BodyShape, for `collision` and `raycast`)
BATCHED_KERNELS: dict[ShapeKind, tuple[int, Callable]] = {
    ShapeKind.BOX: (BOX, lambda b: tuple(b.half_extents)),
    ShapeKind.CYLINDER: (CYLINDER, lambda b: (b.radius, 0.5 * b.length, 0.0)),
    ShapeKind.SPHERE: (SPHERE, lambda b: (b.radius, 0.0, 0.0)),
    ShapeKind.CAPSULE: (CAPSULE, lambda b: (b.radius, 0.5 * b.length, 0.0)),
}


def _matrix(q) -> tuple[float, ...]:
    """Row-major rotation (9,) of a unit quaternion (x, y, z, w)."""
    x, y, z, w = (float(v) for v in q)
    return (
        1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
        2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
        2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y),
    )  # fmt: skip


def pack_obstacle(o: Obstacle):
    """(kind, rotation (9,), size (3,)) of one obstacle for the batched kernels."""
    cls = type(o)
    if PRIMITIVES.get(getattr(cls, "TYPE", None)) is not cls:  # `check_primitive`, inlined
        try:
            check_primitive(o)
        except TypeError as exc:
            raise UnsupportedPrimitiveError(
                f"{exc}; batched kernels exist for {sorted(BATCHED_KERNELS)}"
            ) from None
    shape = o.body_shape()
    entry = BATCHED_KERNELS.get(shape.kind)
    if entry is None:
        raise UnsupportedPrimitiveError(
            f"primitive {cls.TYPE!r} has no batched kernel for shape {shape.kind.value!r}; "
            f"supported shapes: {sorted(k.value for k in BATCHED_KERNELS)} (registered primitives: "
            f"{sorted(PRIMITIVES)})"
        )
    kind, size = entry
    q = tuple(o.orientation())
    rot = _IDENTITY if q == _IDENTITY_Q else _matrix(q)
    return kind, rot, tuple(map(float, size(shape)))


class PackedSpec(NamedTuple):
    """A scenario's obstacles as `Scene` rows: `rows` (n, 17) float, per obstacle its kernel
    code, rotation (9,), size (3,), centre at t = 0 (3,, m) and bounding radius (m); `moving`
    (slot, motion code, velocity (m/s), bounce extent (m)) for each moving obstacle."""

    rows: np.ndarray
    moving: tuple[tuple[int, int, tuple[float, float, float], float], ...]


def pack_spec(spec: ScenarioSpec) -> PackedSpec:
    """`spec`'s obstacles packed for `Scene.set_world` (pure: reads only the spec, so it may
    run beside kernels that step other worlds)."""
    rows, moving = [], []
    for m, o in enumerate(spec.obstacles):
        kind, rot, size = pack_obstacle(o)
        rows.append((kind, *rot, *size, *o.center, o.bounding_radius()))
        if o.motion is not None:
            moving.append((m, _MOTION[o.motion.kind], o.motion.velocity, o.motion.extent))
    return PackedSpec(np.array(rows, dtype=float).reshape(len(rows), 17), tuple(moving))


class Scene:
    """Padded obstacle arrays of `num_worlds` worlds (see the module docstring)."""

    def __init__(self, num_worlds: int, capacity: int = 1) -> None:
        self.num_worlds = int(num_worlds)
        self.n_obs = np.zeros(self.num_worlds, dtype=np.int64)
        self._alloc(max(1, int(capacity)))

    def _alloc(self, cap: int) -> None:
        n, old = self.num_worlds, getattr(self, "okind", None)
        new = {
            "okind": np.full((n, cap), -1, dtype=np.int64),
            "oc0": np.zeros((n, cap, 3)),
            "oc": np.zeros((n, cap, 3)),
            "orot": np.tile(np.array(_IDENTITY), (n, cap, 1)),
            "osz": np.zeros((n, cap, 3)),
            "obr": np.zeros((n, cap)),
            "omk": np.zeros((n, cap), dtype=np.int64),
            "omv": np.zeros((n, cap, 3)),
            "omext": np.ones((n, cap)),
        }
        if old is not None:
            k = old.shape[1]
            for name, arr in new.items():
                arr[:, :k] = getattr(self, name)
        for name, arr in new.items():
            setattr(self, name, arr)
        self.capacity = cap

    def set_world(self, i: int, spec: ScenarioSpec, packed: PackedSpec | None = None) -> None:
        """Load world i's obstacles from `spec` (poses at t = 0); `packed`: `pack_spec(spec)`
        when the caller has it already."""
        p = packed if packed is not None else pack_spec(spec)
        n = len(p.rows)
        if n > self.capacity:
            self._alloc(n)
        self.n_obs[i] = n
        self.okind[i] = -1
        if n == 0:
            return
        rows = p.rows
        self.okind[i, :n] = rows[:, 0]
        self.orot[i, :n] = rows[:, 1:10]
        self.osz[i, :n] = rows[:, 10:13]
        self.oc0[i, :n] = rows[:, 13:16]
        self.oc[i, :n] = rows[:, 13:16]
        self.obr[i, :n] = rows[:, 16]
        self.omk[i, :n] = STATIC
        for m, kind, velocity, extent in p.moving:
            self.omk[i, m] = kind
            self.omv[i, m] = velocity
            self.omext[i, m] = extent

    def arrays(self) -> tuple:
        """(n_obs, okind, oc0, oc, orot, osz, obr, omk, omv, omext) for the kernels."""
        return (
            self.n_obs, self.okind, self.oc0, self.oc, self.orot,
            self.osz, self.obr, self.omk, self.omv, self.omext,
        )  # fmt: skip


@njit(cache=True)
def motion_offset(kind, v, extent, t):
    """Displacement (m) of a moving centre at time t (s): `types.Motion._offset`."""
    vx, vy, vz = v[0], v[1], v[2]
    if kind == LINEAR:
        return vx * t, vy * t, vz * t
    speed = math.sqrt(vx * vx + vy * vy + vz * vz)
    if speed == 0.0:
        return 0.0, 0.0, 0.0
    e = extent
    phase = (t % (4.0 * e / speed)) * speed
    if phase < e:
        s = phase
    elif phase < 3 * e:
        s = 2 * e - phase
    else:
        s = phase - 4 * e
    k = s / speed
    return vx * k, vy * k, vz * k


@njit(cache=True)
def update_centres(n_obs, oc0, omk, omv, omext, t, oc):
    """Move one world's moving obstacles to their centres at time t (s)."""
    for m in range(n_obs):
        if omk[m] != STATIC:
            dx, dy, dz = motion_offset(omk[m], omv[m], omext[m], t)
            oc[m, 0] = oc0[m, 0] + dx
            oc[m, 1] = oc0[m, 1] + dy
            oc[m, 2] = oc0[m, 2] + dz
