"""The per-step observation pass over N worlds: lidar, its float32 observation, clearance (numba).

One parallel loop over chunks of worlds (`raycast.n_chunks`), so both threads share the
lidar cast, the GJK clearance and the float32 conversion of every world, and nothing of
size worlds x rays is built in Python.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

from sh_gym.batched.collision import drone_clearance
from sh_gym.batched.quat import quat_to_matrix
from sh_gym.batched.raycast import cast_world, chunk_bounds, n_chunks, scratch


@njit(cache=True, parallel=True, nogil=True)
def observe_worlds(pos, quat, dirs, bins, max_range, min_range, cast, prm, rotors,
                   n_obs, okind, oc, orot, osz, obr, ranges, lidar, clearance):  # fmt: skip
    """Scan and measure the worlds in `cast` (N,) bool; convert every world's ranges.

    For world i with cast[i]: ranges[i] (n_rays,) float64 ray distances (m, world frame,
    `inf` beyond `max_range`; `raycast.cast_world`) and clearance[i] (m, the drone's
    collision shape to the nearest obstacle, `collision.drone_clearance`). For every
    world: lidar[i] (n_rays,) float32, the observation `sh_gym.sim.lidar.Lidar.scan`
    makes without noise: a hit clipped to [min_range, max_range], a miss max_range.
    `pos` (N, 3) m, `quat` (N, 4) x, y, z, w body->world; `dirs`, `bins` as `scan_worlds`.
    """
    n, nr = pos.shape[0], dirs.shape[0]
    nch = n_chunks(n)
    top = np.float32(max_range)
    zero = np.float32(0.0)
    for c in prange(nch):
        work = scratch(nr, okind.shape[1])
        R = np.empty(9)
        i0, i1 = chunk_bounds(c, nch, n)
        for i in range(i0, i1):
            if cast[i]:
                quat_to_matrix(quat[i], R)
                cast_world(pos[i], R, bins, max_range, n_obs[i], okind[i], oc[i], orot[i],
                           osz[i], obr[i], ranges[i], work)  # fmt: skip
                clearance[i] = drone_clearance(pos[i], R, prm, rotors, n_obs[i], okind[i],
                                               oc[i], orot[i], osz[i], obr[i])  # fmt: skip
            for j in range(nr):
                v = ranges[i, j]
                v = min(max(v, min_range), max_range) if v <= max_range else max_range
                lidar[i, j] = min(max(np.float32(v), zero), top)
