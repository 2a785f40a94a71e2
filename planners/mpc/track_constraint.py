"""Clearance from every moving track's predicted position, at each sample's own time.

For a plan sample p (world, m) t s after the scan and a moving track with centroid c (m),
velocity v (m/s), horizontal radius r_xy and half height h_z (m, of what the lidar saw):

    d = p - (c + v t)
    a(t) = r_xy + r_agent + margin + kappa * sigma(t)
    b(t) = h_z + r_agent + margin + kappa * sigma(t)
    g = ((|d_xy|^2 / a^2)^2 + (d_z / b)^4)^(1/4) - 1 >= 0

a superellipsoid (a rounded vertical cylinder of radius a and half height b) around the
predicted centroid, grown by the prediction's standard deviation sigma(t)^2 = sigma_p^2 +
t^2 sigma_v^2 (the largest horizontal eigenvalues of the track's position and velocity
covariance). `g` is a normalised distance (1 at the surface, linear far away), so far
tracks do not blow up the constraint's scale. Static structure is left to the SH region.

Parameters: `slots` blocks of [c (3), v (3), r_xy + pad, h_z + pad, sigma_p, sigma_v,
active] (pad = r_agent + margin); an unused slot has active = 0, which makes its rows
0 >= 0. The factory keeps no state: its numbers come from `context.parts[part]`, a
`planners.perception.tracks.TrackSet`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planners.mpc.constraints import ConstraintBlock, StepContext

_SLOT = 11  # parameters per slot


def track_clearance(d_xy2, d_z, a, b):
    """The normalised clearance g (see the module docstring), numpy or CasADi."""
    inner = (d_xy2 / a**2) ** 2 + (d_z / b) ** 4 + 1e-12
    return inner**0.25 - 1.0


class TrackConstraint:
    """Keep every sample clear of each moving track's prediction at that sample's time.

    slots: how many moving tracks (nearest to the drone first) are constrained. agent_radius,
    margin (m): the pad added to each track's size. kappa: standard deviations of the
    prediction added to the size. part: the perception part holding the `TrackSet`.
    """

    name = "tracks"

    def __init__(
        self,
        slots: int,
        agent_radius: float,
        *,
        margin: float = 0.1,
        kappa: float = 2.0,
        part: str = "tracks",
    ) -> None:
        if int(slots) != slots or slots < 1:
            raise ValueError(f"slots must be a positive integer, got {slots!r}")
        for name, value in (("agent_radius", agent_radius), ("margin", margin), ("kappa", kappa)):
            if not (np.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be >= 0, got {value!r}")
        self.slots = int(slots)
        self.pad = float(agent_radius) + float(margin)
        self.kappa = float(kappa)
        self.part = str(part)
        self.n_parameters = _SLOT * self.slots

    def build(self, positions, times, params) -> ConstraintBlock:
        m = positions.shape[1]
        t = np.asarray(times, dtype=float).reshape(1, m)
        rows = []
        for k in range(self.slots):
            th = params[_SLOT * k : _SLOT * (k + 1)]
            c, v = th[0:3], th[3:6]
            a0, b0, sp, sv, active = th[6], th[7], th[8], th[9], th[10]
            centre = ca.repmat(c, 1, m) + ca.mtimes(v, ca.DM(t))
            d = positions - centre
            sigma = ca.sqrt(sp**2 + ca.DM(t**2) * sv**2 + 1e-12)
            a = a0 + self.kappa * sigma
            b = b0 + self.kappa * sigma
            g = track_clearance(d[0, :] ** 2 + d[1, :] ** 2, d[2, :], a, b)
            rows.append(active * g.T)
        g = ca.vertcat(*rows)
        n = self.slots * m
        return ConstraintBlock(g, np.zeros(n), np.full(n, np.inf))

    def numeric_parameters(self, context: StepContext) -> np.ndarray:
        # unused slots: unit sizes (no division by zero), active = 0
        out = np.tile(np.array([0.0] * 6 + [1.0, 1.0, 0.0, 0.0, 0.0]), self.slots)
        tracks = context.parts.get(self.part)
        if tracks is None:
            return out
        # the factory's samples are timed from now; the tracks are as of this step's scan
        for k, tr in enumerate(tracks.moving(context.x0[0:3], self.slots)):
            p = tr.covariance
            sp = float(np.sqrt(max(np.linalg.eigvalsh(p[0:2, 0:2])[-1], 0.0)))
            sv = float(np.sqrt(max(np.linalg.eigvalsh(p[3:5, 3:5])[-1], 0.0)))
            out[_SLOT * k : _SLOT * (k + 1)] = np.concatenate(
                [
                    tr.centroid,
                    tr.velocity,
                    [tr.radius_xy + self.pad, 0.5 * float(tr.extent[2]) + self.pad, sp, sv, 1.0],
                ]
            )
        return out

    def describe(self, context: StepContext) -> dict:
        tracks = context.parts.get(self.part)
        if tracks is None:
            return {}
        return {
            "tracks_n": len(tracks.tracks),
            "tracks_moving": len(tracks.moving()),
        }

    def clearance(self, tracks, positions: np.ndarray, times: np.ndarray) -> np.ndarray:
        """g (k, M) for the first k constrained tracks at positions (M, 3) and times (M,) s
        (numpy; the escape uses it to score directions)."""
        pos = np.asarray(positions, dtype=float)
        t = np.asarray(times, dtype=float)
        rows = []
        for tr in tracks:
            p = tr.covariance
            sp2 = max(np.linalg.eigvalsh(p[0:2, 0:2])[-1], 0.0)
            sv2 = max(np.linalg.eigvalsh(p[3:5, 3:5])[-1], 0.0)
            sig = np.sqrt(sp2 + t**2 * sv2)
            a = tr.radius_xy + self.pad + self.kappa * sig
            b = 0.5 * float(tr.extent[2]) + self.pad + self.kappa * sig
            d = pos - (tr.centroid[None, :] + t[:, None] * tr.velocity[None, :])
            rows.append(track_clearance(d[:, 0] ** 2 + d[:, 1] ** 2, d[:, 2], a, b))
        return np.array(rows).reshape(len(rows), pos.shape[0])
