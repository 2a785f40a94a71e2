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

Parameters: `slots` blocks of [c (3), v (3), r_xy, h_z, sigma_p, sigma_v, active, lam]
(pad = r_agent + margin, a constant of the build); an unused slot has active = 0, which
makes its rows 0 >= 0. lam in [0, 1] scales the margin part (pad + kappa sigma):

    a(t) = r_xy + lam (pad + kappa sigma(t)),   b(t) = h_z + lam (pad + kappa sigma(t))

lam = 1 unless `relax` is on and the drone is already inside a track's shape at t = 0
(the track came closer than its margin): then lam is the largest value that puts the
drone's current position at normalised distance `RELAX_AT` (>= 1, just outside), so the
problem stays feasible and the plan is asked not to go deeper, rather than failing
the solve and handing the step to the fallback. lam = 0 (no margin at all) if even
that leaves the drone inside the seen body. The factory keeps no state: its numbers
come from `context.parts[part]`, a `planners.perception.tracks.TrackSet`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from planners.mpc.constraints import ConstraintBlock, StepContext

_SLOT = 12  # parameters per slot
RELAX_AT = 1.05  # normalised distance of the drone's position after a relaxation


def track_clearance(d_xy2, d_z, a, b):
    """The normalised clearance g (see the module docstring), numpy or CasADi."""
    inner = (d_xy2 / a**2) ** 2 + (d_z / b) ** 4 + 1e-12
    return inner**0.25 - 1.0


class TrackConstraint:
    """Keep every sample clear of each moving track's prediction at that sample's time.

    slots: how many moving tracks (nearest to the drone first) are constrained. agent_radius,
    margin (m): the pad added to each track's size. kappa: standard deviations of the
    prediction added to the size. part: the perception part holding the `TrackSet`.
    relax: shrink a track's margin when the drone is already inside it (module docstring).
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
        relax: bool = False,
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
        self.relax = bool(relax)
        self.n_parameters = _SLOT * self.slots

    def build(self, positions, times, params) -> ConstraintBlock:
        m = positions.shape[1]
        t = np.asarray(times, dtype=float).reshape(1, m)
        rows = []
        for k in range(self.slots):
            th = params[_SLOT * k : _SLOT * (k + 1)]
            c, v = th[0:3], th[3:6]
            r0, h0, sp, sv, active, lam = th[6], th[7], th[8], th[9], th[10], th[11]
            centre = ca.repmat(c, 1, m) + ca.mtimes(v, ca.DM(t))
            d = positions - centre
            sigma = ca.sqrt(sp**2 + ca.DM(t**2) * sv**2 + 1e-12)
            a = r0 + lam * (self.pad + self.kappa * sigma)
            b = h0 + lam * (self.pad + self.kappa * sigma)
            g = track_clearance(d[0, :] ** 2 + d[1, :] ** 2, d[2, :], a, b)
            rows.append(active * g.T)
        g = ca.vertcat(*rows)
        n = self.slots * m
        return ConstraintBlock(g, np.zeros(n), np.full(n, np.inf))

    def vacuous(self, params: np.ndarray) -> bool:
        """True when no slot of these parameters (n_parameters,) is active: every row is
        then 0 >= 0 with zero gradient, and the planner may solve without them."""
        return not np.any(np.asarray(params, dtype=float)[10::_SLOT])

    def numeric_parameters(self, context: StepContext) -> np.ndarray:
        # unused slots: unit sizes (no division by zero), active = 0
        out = np.tile(np.array([0.0] * 6 + [1.0, 1.0, 0.0, 0.0, 0.0, 1.0]), self.slots)
        tracks = context.parts.get(self.part)
        if tracks is None:
            return out
        # the factory's samples are timed from now; the tracks are as of this step's scan
        for k, tr in enumerate(tracks.moving(context.x0[0:3], self.slots)):
            p = tr.covariance
            sp = float(np.sqrt(max(np.linalg.eigvalsh(p[0:2, 0:2])[-1], 0.0)))
            sv = float(np.sqrt(max(np.linalg.eigvalsh(p[3:5, 3:5])[-1], 0.0)))
            r0, h0 = tr.radius_xy, 0.5 * float(tr.extent[2])
            lam = self._lam(tr.centroid - context.x0[0:3], r0, h0, sp) if self.relax else 1.0
            out[_SLOT * k : _SLOT * (k + 1)] = np.concatenate(
                [tr.centroid, tr.velocity, [r0, h0, sp, sv, 1.0, lam]]
            )
        return out

    def _lam(self, d: np.ndarray, r0: float, h0: float, sp: float) -> float:
        """The margin scale (see the module docstring) for a drone at offset -d (3,) m
        from a track's centre at t = 0: 1 if it is at RELAX_AT or farther, else the
        largest lam in [0, 1] that puts it there (bisection: clearance grows as lam
        shrinks)."""
        margin = self.pad + self.kappa * sp
        dxy2, dz = float(d[0] ** 2 + d[1] ** 2), float(d[2])

        def rho(lam: float) -> float:
            return 1.0 + float(track_clearance(dxy2, dz, r0 + lam * margin, h0 + lam * margin))

        if rho(1.0) >= RELAX_AT:
            return 1.0
        if rho(0.0) < RELAX_AT:
            return 0.0
        lo, hi = 0.0, 1.0  # rho(lo) >= RELAX_AT > rho(hi)
        for _ in range(30):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if rho(mid) >= RELAX_AT else (lo, mid)
        return lo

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
