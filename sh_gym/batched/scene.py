"""The obstacles of N worlds as padded arrays, and their motion (numba).

`Scene(num_worlds)` holds, for world i and obstacle slot m < n_obs[i] (world frame,
metres, seconds): `okind` (a `collision.KINDS` code), `oc0` the centre at t = 0, `oc`
the centre now, `orot` the rotation (9,) row-major (boxes: yaw about z; cylinders and
capsules: local z is the axis), `osz` the size (see `collision`), `obr` the radius of
the bounding ball about the centre, and the motion: `omk` (0 static, 1 linear, 2
bounce), `omv` velocity (m/s), `omext` bounce extent (m). Slots are added as scenarios
with more obstacles arrive.

Which primitive types the batched backend can simulate, and how each is packed, is the
table `PACKERS` (one entry per primitive type; a type without one raises
`UnsupportedPrimitiveError`).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numba import njit

from sh_gym.batched.collision import KINDS
from sh_gym.scenarios.geometry import bounding_radius
from sh_gym.scenarios.types import Box, Cylinder, Obstacle, PathKind, ScenarioSpec, Sphere

STATIC, LINEAR, BOUNCE = 0, 1, 2
_MOTION = {PathKind.LINEAR: LINEAR, PathKind.BOUNCE: BOUNCE}


class UnsupportedPrimitiveError(ValueError):
    """An obstacle type has no batched kernel; the message lists the supported types."""


def _yaw_rot(yaw: float) -> tuple[float, ...]:
    c, s = math.cos(yaw), math.sin(yaw)
    return (c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)


_IDENTITY = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)


def _pack_box(o: Box):
    return KINDS["box"], _yaw_rot(o.yaw), tuple(o.half_extents)


def _pack_cylinder(o: Cylinder):
    return KINDS["cylinder"], _IDENTITY, (o.radius, 0.5 * o.height, 0.0)


def _pack_sphere(o: Sphere):
    return KINDS["sphere"], _IDENTITY, (o.radius, 0.0, 0.0)


# primitive type -> (kind code, rotation (9,), size (3,))
PACKERS: dict[type, Callable] = {Box: _pack_box, Cylinder: _pack_cylinder, Sphere: _pack_sphere}


def pack_obstacle(o: Obstacle):
    """(kind, rotation (9,), size (3,)) of one obstacle for the batched kernels."""
    packer = PACKERS.get(type(o))
    if packer is None:
        names = sorted(t.__name__ for t in PACKERS)
        raise UnsupportedPrimitiveError(
            f"obstacle type {type(o).__name__!r} has no batched kernel; supported: {names}"
        )
    return packer(o)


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

    def set_world(self, i: int, spec: ScenarioSpec) -> None:
        """Load world i's obstacles from `spec` (poses at t = 0)."""
        obs = spec.obstacles
        if len(obs) > self.capacity:
            self._alloc(len(obs))
        self.n_obs[i] = len(obs)
        self.okind[i] = -1
        for m, o in enumerate(obs):
            kind, rot, size = pack_obstacle(o)
            self.okind[i, m] = kind
            self.oc0[i, m] = o.center
            self.oc[i, m] = o.center
            self.orot[i, m] = rot
            self.osz[i, m] = size
            self.obr[i, m] = bounding_radius(o)
            if o.motion is None:
                self.omk[i, m] = STATIC
            else:
                self.omk[i, m] = _MOTION[o.motion.kind]
                self.omv[i, m] = o.motion.velocity
                self.omext[i, m] = o.motion.extent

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
