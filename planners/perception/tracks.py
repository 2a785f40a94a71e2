"""Tracks of obstacles from the lidar alone: cluster, associate, filter, classify.

`TrackerPart` ("tracks") runs once per step on the world-frame cloud (the drone-centred,
world-aligned hits plus the drone's position, m):

1. crop to `crop_radius` around the drone and drop the floor (z < floor_height), then
   cluster by DBSCAN (`eps`, `min_samples`; `cluster_cloud`);
2. associate clusters with the tracks' predicted positions by the assignment that
   minimises the total distance (scipy's `linear_sum_assignment`), gated at `gate` m;
   unmatched clusters start tracks, tracks unmatched for more than `max_missed` scans end;
3. filter each track's cluster centroid with a constant-velocity Kalman filter
   (`planners.perception.kalman`), measurement noise growing with range (ray spacing)
   and, per axis, with the change of the cluster's extent since the previous scan (a
   merge, a split, a piece coming into view: the centroid jumps, nothing moved);
4. decide static or moving by a test on the horizontal velocity estimate and its
   covariance: v' P_v^-1 v above the chi-square quantile `confidence` (2 dof), *and*
   |v| above `min_speed` plus the apparent speed a static object's centroid can reach
   when the drone's view of it turns (half its horizontal extent times the drone's
   horizontal speed over the range: the box-edge artefact, where a new face comes into
   view and the centroid slides), for `confirm_scans` scans in a row;
   a moving track turns static after `release_scans` scans in a row with its speed
   estimate below `min_speed`. A cluster
   wider than `max_extent` or touching the crop sphere (structure cut off by the crop:
   its centroid moves with the drone) never passes, and a static track's filter restarts
   at its measurement on each such scan and on the first object-sized scan after one:
   neither the velocity learnt while its centroid slid nor the jump when the cluster
   shrinks to object size is evidence of motion (Corridor walls past a jog read as
   moving at the drone's speed before).

Only horizontal velocity is tested: the centroid of a floor-standing object moves up and
down with how much of it is in view, and the scenarios' obstacles move horizontally.

The output, `percept.parts["tracks"]`, is a `TrackSet`: every `Track` (centroid, extent,
velocity, covariance, age, moving flag) and the step time. `TruthTracksPart` builds the
same output from the env's obstacle list (true positions and velocities, by finite
differences of the current poses): the upper bound the lidar tracker is compared with.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass, field

import numpy as np

from planners.config import knob
from planners.mpc.constraints import StepContext
from planners.perception import cluster_kernels, track_kernels
from planners.perception.kalman import ConstantVelocityKF

SOURCES = ("lidar", "truth")
# the phases of a tracker step, timed in thread CPU time (`TrackerPart.last_cpu_ms`, ms):
# crop the cloud; cluster it; centres, filter prediction and association; filter
# updates, classification, new tracks and the output
PHASES = ("crop", "cluster", "associate", "update")
# a new track's velocity: 0, unknown within this std (m/s), faster than anything the
# scenarios move
BIRTH_VEL_STD = 1.5


@dataclass(frozen=True)
class TrackerConfig:
    """Lidar tracks and the moving-obstacle constraint (a section of `SHMPCConfig`)."""

    enabled: bool = knob(True, "-", "track obstacles and constrain plans by their predictions")
    source: str = knob("lidar", "-", "lidar (clusters, this tracker) or truth (env obstacles)")
    crop_radius: float = knob(6.0, "m", "cluster hits within this distance of the drone")
    floor_height: float = knob(0.1, "m", "drop hits below this height (the floor)")
    eps: float = knob(0.5, "m", "DBSCAN neighbourhood radius")
    min_samples: int = knob(2, "", "DBSCAN points for a core point")
    gate: float = knob(1.0, "m", "largest distance from a track's prediction to its cluster")
    max_missed: int = knob(3, "", "scans a track may go unmatched before it ends")
    accel_std: float = knob(0.5, "m/s^2", "filter process noise (white acceleration)")
    meas_std: float = knob(0.05, "m", "centroid noise at zero range")
    meas_angular: float = knob(0.1, "rad", "centroid noise per metre of range, / sqrt(points)")
    confidence: float = knob(0.99, "", "chi-square quantile of the moving test (2 dof)")
    min_speed: float = knob(0.15, "m/s", "slowest speed classified as moving")
    viewpoint_factor: float = knob(0.25, "", "x the apparent speed from the turning view")
    confirm_scans: int = knob(3, "", "passes in a row to become moving")
    urgent_range: float = knob(
        2.5, "m", "a pass within this range, closing faster than min_speed, is moving at once"
    )
    release_scans: int = knob(5, "", "scans in a row below min_speed to become static")
    max_extent: float = knob(4.0, "m", "wider clusters are structure (never moving)")
    extent_noise: float = knob(
        0.5, "", "x the change of a cluster's extent, added to its centroid noise per axis"
    )
    aperture_length: float = knob(
        1.5, "m", "longer, flat clusters: only the velocity across their long axis is tested"
    )
    aperture_ratio: float = knob(
        3.0, "", "flat: long-axis spread over short-axis spread above this"
    )
    view_offset: float = knob(
        0.4, "", "x the seen width across the line of sight: centre behind the seen surface"
    )
    view_offset_max: float = knob(0.25, "m", "largest such shift (walls are thin)")
    slots: int = knob(8, "", "moving tracks the MPC constrains against (nearest first)")
    kappa: float = knob(2.0, "", "covariance margin in standard deviations")
    margin: float = knob(0.1, "m", "clearance from a predicted track beyond the agent radius")
    relax: bool = knob(True, "-", "shrink a track's margin when the drone is already inside it")

    def __post_init__(self) -> None:
        if self.source not in SOURCES:
            raise ValueError(f"tracks.source must be one of {SOURCES}, got {self.source!r}")
        positive = ("crop_radius", "eps", "gate", "accel_std", "meas_std", "max_extent")
        for name in positive:
            v = getattr(self, name)
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"tracks.{name} must be > 0, got {v!r}")
        nonneg = (
            "meas_angular",
            "min_speed",
            "viewpoint_factor",
            "kappa",
            "margin",
            "view_offset",
            "view_offset_max",
            "urgent_range",
            "aperture_length",
            "extent_noise",
        )
        for name in nonneg:
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"tracks.{name} must be >= 0, got {v!r}")
        if not (np.isfinite(self.floor_height)):
            raise ValueError(f"tracks.floor_height must be finite, got {self.floor_height!r}")
        if not (np.isfinite(self.aperture_ratio) and self.aperture_ratio >= 1.0):
            raise ValueError(f"tracks.aperture_ratio must be >= 1, got {self.aperture_ratio!r}")
        if not 0.5 < self.confidence < 1.0:
            raise ValueError(f"tracks.confidence must be in (0.5, 1), got {self.confidence!r}")
        for name in ("min_samples", "max_missed", "confirm_scans", "release_scans", "slots"):
            v = getattr(self, name)
            lo = 0 if name == "max_missed" else 1
            if int(v) != v or v < lo:
                raise ValueError(f"tracks.{name} must be an integer >= {lo}, got {v!r}")


@dataclass(frozen=True)
class Track:
    """One tracked obstacle, world frame.

    id: unique within the episode. centroid (3,) m: the filtered position. extent (3,) m:
    the axis-aligned size of its latest cluster (what the lidar saw; one-sided). velocity
    (3,) m/s: the filtered velocity. covariance (6, 6): of [position, velocity] (m, m/s).
    age: scans since it started; missed: scans since its last cluster. moving: the
    static/moving decision. n_points: points in its latest cluster. shift (m): how far
    its latest measurement was moved behind the seen surface (`TrackerConfig.view_offset`).
    """

    id: int
    centroid: np.ndarray
    extent: np.ndarray
    velocity: np.ndarray
    covariance: np.ndarray
    age: int
    missed: int
    moving: bool
    n_points: int = 0
    shift: float = 0.0

    @property
    def radius_xy(self) -> float:
        """Half the horizontal diagonal of the extent plus the view shift (m): a circle
        around the seen part, centred on the shifted centroid."""
        return 0.5 * float(np.hypot(self.extent[0], self.extent[1])) + self.shift

    def predict(self, t: float) -> np.ndarray:
        """Centroid (3,) m predicted t s ahead at constant velocity."""
        return self.centroid + t * self.velocity

    def position_std(self, t: float) -> float:
        """Horizontal position standard deviation (m, the larger axis) t s ahead."""
        p = self.covariance
        pp, pv, vv = p[0:2, 0:2], p[0:2, 3:5], p[3:5, 3:5]
        c = pp + t * (pv + pv.T) + t * t * vv
        return float(np.sqrt(max(np.linalg.eigvalsh(c)[-1], 0.0)))


@dataclass(frozen=True)
class TrackSet:
    """A step's tracks (`tracks`, all of them) at time `time` (s), and `moving()`."""

    tracks: tuple[Track, ...] = ()
    time: float = 0.0

    def moving(self, origin=None, limit: int | None = None) -> list[Track]:
        """The moving tracks, nearest to `origin` (3,) first if given, at most `limit`."""
        out = [t for t in self.tracks if t.moving]
        if origin is not None:
            o = np.asarray(origin, dtype=float)
            out.sort(key=lambda t: float(np.linalg.norm(t.centroid - o)))
        return out if limit is None else out[:limit]


@dataclass
class _TrackState:
    id: int
    kf: ConstantVelocityKF
    extent: np.ndarray
    n_points: int
    shift: float = 0.0
    age: int = 1
    missed: int = 0
    moving: bool = False
    structure: bool = False  # its latest cluster was structure (`TrackerPart._structure`)
    streak: int = 0  # scans in a row towards the other class
    history: list = field(default_factory=list)

    def snapshot(self) -> Track:
        return Track(
            id=self.id,
            centroid=self.kf.position.copy(),
            extent=self.extent.copy(),
            velocity=self.kf.velocity.copy(),
            covariance=self.kf.P.copy(),
            age=self.age,
            missed=self.missed,
            moving=self.moving,
            n_points=self.n_points,
            shift=self.shift,
        )


def cluster_cloud(
    points: np.ndarray, eps: float, min_samples: int, backend: str = "auto"
) -> list[np.ndarray]:
    """DBSCAN clusters of an (n, 3) cloud (m): a list of (k, 3) arrays, noise dropped.

    With min_samples <= 2 every point with a neighbour within eps is a core point and
    there are no border points, so DBSCAN's clusters are exactly the connected components
    of the eps-neighbour graph with more than one point, in the order of their lowest
    point index: computed by the numba kernel of `planners.perception.cluster_kernels`
    (backend "auto" where numba is installed, or "numba"), else with scipy's KD-tree and
    csgraph ("scipy"; about 0.5 ms for 400 points here, where scikit-learn's DBSCAN takes
    8-10 ms, mostly input validation and its thread pool). `tests/perception/test_tracks.py`
    checks the partitions equal scikit-learn's. Larger min_samples use scikit-learn.
    """
    if backend not in ("auto", "numba", "scipy"):
        raise ValueError(f"backend must be 'auto', 'numba' or 'scipy', got {backend!r}")
    p = np.asarray(points, dtype=float).reshape(-1, 3)
    n = p.shape[0]
    if n < max(min_samples, 2):
        return []
    if min_samples > 2:
        from sklearn.cluster import DBSCAN

        labels = DBSCAN(eps=eps, min_samples=min_samples, algorithm="kd_tree").fit_predict(p)
        return [p[labels == k] for k in range(int(labels.max()) + 1)]
    if backend == "numba" or (backend == "auto" and cluster_kernels.KERNEL.available()):
        order, starts = cluster_kernels.groups(p, eps)
        return [p[order[starts[k] : starts[k + 1]]] for k in range(starts.size - 1)]
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(p).query_pairs(eps, output_type="ndarray")
    if pairs.shape[0] == 0:
        return []
    graph = coo_matrix((np.ones(pairs.shape[0]), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    sizes = np.bincount(labels)
    keep = np.flatnonzero(sizes >= 2)
    if keep.size == 0:
        return []
    # one stable sort instead of a mask per cluster: each cluster keeps index order
    order = np.argsort(labels, kind="stable")
    starts = np.concatenate([[0], np.cumsum(sizes)])
    return [p[order[starts[k] : starts[k + 1]]] for k in keep]


class TrackerPart:
    """Perception part "tracks" (see the module docstring); `reset()` drops every track.

    `last_cpu_ms` holds the last step's thread CPU time (ms) per phase (`PHASES`).
    """

    def __init__(self, config: TrackerConfig | None = None, name: str = "tracks") -> None:
        from scipy.stats import chi2

        self.name = name
        self.config = TrackerConfig() if config is None else config
        self._threshold = float(chi2.ppf(self.config.confidence, 2))
        self._threshold_1 = float(chi2.ppf(self.config.confidence, 1))
        self.reset()

    def reset(self) -> None:
        self._tracks: list[_TrackState] = []
        self._next_id = 0
        self.last_cpu_ms: dict[str, float] = {}
        self._time: float | None = None

    def _world_cloud(self, percept: StepContext) -> np.ndarray:
        cfg = self.config
        if track_kernels.compiled():
            p0 = np.asarray(percept.x0, dtype=float)[0:3]
            return track_kernels.crop_world(
                percept.points, percept.hits, p0, cfg.crop_radius, cfg.floor_height
            )
        rel = np.asarray(percept.points, dtype=float)[np.asarray(percept.hits, dtype=bool)]
        rel = rel[np.linalg.norm(rel, axis=1) <= cfg.crop_radius]
        world = rel + np.asarray(percept.x0, dtype=float)[None, 0:3]
        return world[world[:, 2] >= cfg.floor_height]

    def __call__(self, percept: StepContext) -> TrackSet:
        cfg = self.config
        now = float(percept.time)
        dt = float(percept.interface.decision_dt) if self._time is None else now - self._time
        if dt <= 0:  # a repeated time (e.g. a planner rebuilt mid-episode): one period
            dt = float(percept.interface.decision_dt)
        self._time = now
        p0 = np.asarray(percept.x0, dtype=float)[0:3]
        v0 = np.asarray(percept.x0, dtype=float)[3:6]
        marks = [time.thread_time()]
        cloud = self._world_cloud(percept)
        marks.append(time.thread_time())
        clusters, sizes, feats = self._clusters(cloud, p0)
        marks.append(time.thread_time())
        cents, shifts, exts, fars, flats, acrosses = feats
        ranges = np.linalg.norm(cents - p0[None, :], axis=1)
        for tr in self._tracks:
            tr.kf.predict(dt)
        match = self._associate(cents)
        marks.append(time.thread_time())
        matched = set()
        for ti, ci in match:
            tr, n_pts = self._tracks[ti], int(sizes[ci])
            matched.add(ci)
            rng = float(ranges[ci])
            ext = exts[ci]
            structure = self._structure(ext, fars[ci])
            std = self._meas_std(rng, n_pts)
            reborn = not tr.moving and (structure or tr.structure)
            if reborn:
                # the centroid of a cut-off or too-wide cluster slides with the view, and
                # jumps when the cluster turns object-sized: a static track restarts at
                # its measurement until two object-sized scans in a row give evidence
                # (else a wall piece leaving the crop carries the drone's speed)
                tr.kf = ConstantVelocityKF(cents[ci], std, BIRTH_VEL_STD, cfg.accel_std)
                tr.streak = 0
            else:
                # a cluster whose extent jumps (two obstacles merging into one cluster or
                # parting, a piece coming into or out of view) has a centroid that moved by
                # up to half the change without any object moving: that much more noise,
                # per axis, so a merge does not drag a track's velocity towards the pair's
                tr.kf.update(cents[ci], std + cfg.extent_noise * np.abs(ext - tr.extent))
            tr.structure = structure
            tr.extent = ext
            tr.n_points = int(n_pts)
            tr.shift = float(shifts[ci])
            tr.age += 1
            tr.missed = 0
            if not reborn:
                if flats is None:  # numpy path: the aperture axis only where it is read
                    across = functools.partial(self._aperture_axis, clusters[ci])
                else:
                    across = _constant(acrosses[ci] if flats[ci] else None)
                self._classify(tr, across, p0, v0)
        for ti in set(range(len(self._tracks))) - {t for t, _ in match}:
            self._tracks[ti].missed += 1
            self._tracks[ti].age += 1
        self._tracks = [t for t in self._tracks if t.missed <= cfg.max_missed]
        for ci in sorted(set(range(len(sizes))) - matched):
            n_pts = int(sizes[ci])
            rng = float(ranges[ci])
            kf = ConstantVelocityKF(
                cents[ci], self._meas_std(rng, n_pts), BIRTH_VEL_STD, cfg.accel_std
            )
            ext = exts[ci]
            born = _TrackState(self._next_id, kf, ext, int(n_pts), float(shifts[ci]))
            born.structure = self._structure(ext, fars[ci])
            self._tracks.append(born)
            self._next_id += 1
        out = TrackSet(tuple(t.snapshot() for t in self._tracks), now)
        marks.append(time.thread_time())
        self.last_cpu_ms = {
            name: 1e3 * (b - a) for name, a, b in zip(PHASES, marks[:-1], marks[1:], strict=True)
        }
        return out

    def _clusters(self, cloud: np.ndarray, p0: np.ndarray) -> tuple:
        """(clusters, sizes (K,), features) of a world cloud (n, 3) m seen from p0 (3,) m.

        Compiled (numba, min_samples <= 2): one clustering call that returns the clusters
        as groups of one array and one features pass over them; clusters is then None (no
        list of arrays is built). Else `cluster_cloud` and `_features`."""
        cfg = self.config
        if track_kernels.compiled() and cfg.min_samples <= 2 and cluster_kernels.KERNEL.available():
            if cloud.shape[0] < 2:
                order, starts = np.zeros(0, dtype=np.int64), np.zeros(1, dtype=np.int64)
            else:
                order, starts = cluster_kernels.groups(cloud, cfg.eps)
            feats = track_kernels.grouped_features(
                cloud[order],
                starts,
                p0,
                cfg.view_offset,
                cfg.view_offset_max,
                cfg.aperture_length,
                cfg.aperture_ratio,
            )
            return None, np.diff(starts), feats
        clusters = cluster_cloud(cloud, cfg.eps, cfg.min_samples)
        sizes = np.array([c.shape[0] for c in clusters], dtype=np.int64)
        return clusters, sizes, self._features(clusters, p0)

    def _features(self, clusters: list[np.ndarray], p0: np.ndarray) -> tuple:
        """Per cluster (K clusters, seen from p0 (3,) m): measured centre (K, 3) m, its
        view shift (K,) m, extent (K, 3) m, farthest point's distance from p0 (K,) m,
        flat (K,) bool and the unit vector across a flat cluster (K, 2): one compiled pass
        (`planners.perception.track_kernels`), else `_centre` per cluster (numpy; flat
        and across None: `_aperture_axis` computes them where the moving test reads them)."""
        cfg = self.config
        if track_kernels.compiled():
            return track_kernels.cluster_features(
                clusters,
                p0,
                cfg.view_offset,
                cfg.view_offset_max,
                cfg.aperture_length,
                cfg.aperture_ratio,
            )
        k = len(clusters)
        cents, shifts = np.zeros((k, 3)), np.zeros(k)
        exts, fars = np.zeros((k, 3)), np.zeros(k)
        for j, pts in enumerate(clusters):
            cents[j], shifts[j] = self._centre(pts, p0)
            exts[j] = pts.max(axis=0) - pts.min(axis=0)
            fars[j] = np.max(np.linalg.norm(pts - p0[None, :], axis=1))
        return cents, shifts, exts, fars, None, None  # flat: `_aperture_axis` where read

    def _centre(self, pts: np.ndarray, p0: np.ndarray) -> tuple[np.ndarray, float]:
        """(The measured centre (3,) m, the shift m) of a cluster (k, 3) seen from p0 (3,):
        its centroid, moved horizontally away from the drone by `view_offset` x the
        cluster's width across the line of sight, at most `view_offset_max`.

        The lidar sees only the near side, whose centroid lies in front of the object's
        centre (2/3 of the radius for a sphere, half the depth for a box seen face-on)
        and turns with the line of sight as the drone flies past: an apparent velocity
        of a static object. The shift puts the measurement near the centre of a round or
        square object, so it no longer turns with the view; the cap keeps a wall's
        centre near its face. The track's radius grows by the shift, so its circle still
        covers the seen surface.
        """
        c = pts.mean(axis=0)
        k = self.config.view_offset
        los = c[0:2] - p0[0:2]
        r = float(np.hypot(los[0], los[1]))
        if k == 0.0 or r < 1e-6:
            return c, 0.0
        u = los / r
        across = pts[:, 0:2] @ np.array([-u[1], u[0]])
        shift = min(k * float(across.max() - across.min()), self.config.view_offset_max)
        c[0:2] += shift * u
        return c, shift

    def _meas_std(self, rng: float, n: int) -> float:
        """Centroid noise (m) of an n-point cluster at range rng (m): the ray spacing grows
        with range, and averaging n points shrinks it."""
        return self.config.meas_std + self.config.meas_angular * rng / np.sqrt(max(n, 1))

    def _associate(self, cents: np.ndarray) -> list[tuple[int, int]]:
        if not self._tracks or cents.shape[0] == 0:
            return []
        from scipy.optimize import linear_sum_assignment

        pred = np.array([t.kf.position for t in self._tracks])
        cost = np.linalg.norm(pred[:, None, :] - cents[None, :, :], axis=2)
        big = 1e6
        rows, cols = linear_sum_assignment(np.where(cost <= self.config.gate, cost, big))
        return [
            (int(r), int(c))
            for r, c in zip(rows, cols, strict=True)
            if cost[r, c] <= self.config.gate
        ]

    def _classify(self, tr: _TrackState, across, p0: np.ndarray, v0: np.ndarray) -> None:
        """One step of the static/moving decision (see the module docstring): a static
        track turns moving after `confirm_scans` passes of the test in a row; a moving
        track turns static after `release_scans` scans in a row with its speed estimate
        below `min_speed` (evidence of rest, not a failed test: near the drone the
        viewpoint term alone would fail it). across: a callable giving the unit vector
        (2,) across the track's cluster where it is long and flat (`_aperture_axis`),
        else None."""
        cfg = self.config
        if not tr.moving:
            passed = self._passes(tr, across, p0, v0)
            tr.streak = tr.streak + 1 if passed else 0
            if tr.streak >= cfg.confirm_scans or (passed and self._closing(tr, p0)):
                tr.moving, tr.streak = True, 0
            return
        slow = math.hypot(tr.kf.x[3], tr.kf.x[4]) < cfg.min_speed
        tr.streak = tr.streak + 1 if slow else 0
        if tr.streak >= cfg.release_scans:
            tr.moving, tr.streak = False, 0

    def _closing(self, tr: _TrackState, p0: np.ndarray) -> bool:
        """Within `urgent_range` (horizontally) and moving towards the drone faster than
        `min_speed` (m/s)."""
        rel = p0[0:2] - tr.kf.position[0:2]
        dist = float(np.hypot(rel[0], rel[1]))
        if dist > self.config.urgent_range or dist < 1e-9:
            return False
        return float(tr.kf.velocity[0:2] @ rel) / dist > self.config.min_speed

    def _aperture_axis(self, pts: np.ndarray) -> np.ndarray | None:
        """The horizontal unit vector (2,) across a long flat cluster (k, 3), or None: a
        cluster is long and flat when its extent along its principal horizontal axis
        exceeds `aperture_length` and its spread along that axis is `aperture_ratio` times
        its spread across it."""
        cfg = self.config
        xy = pts[:, 0:2]
        if xy.shape[0] < 3:
            return None
        evals, evecs = np.linalg.eigh(np.cov(xy, rowvar=False))
        major = evecs[:, 1]
        length = float(np.ptp(xy @ major))
        if length <= cfg.aperture_length:
            return None
        if evals[1] < cfg.aperture_ratio**2 * max(evals[0], 0.0):
            return None
        return evecs[:, 0]

    def _structure(self, extent: np.ndarray, far: float) -> bool:
        """Whether a cluster of extent (3,) m whose farthest point is `far` m from the
        drone is structure, never an object: wider than `max_extent` horizontally, or cut
        off by the crop sphere (its centroid slides with the drone)."""
        cfg = self.config
        if float(np.hypot(extent[0], extent[1])) > cfg.max_extent:
            return True
        return bool(far > cfg.crop_radius - cfg.eps)

    def _passes(self, tr: _TrackState, across, p0: np.ndarray, v0: np.ndarray) -> bool:
        cfg = self.config
        ext_h = float(np.hypot(tr.extent[0], tr.extent[1]))
        if tr.structure:
            return False
        v = tr.kf.velocity[0:2]
        pv = tr.kf.P[3:5, 3:5]
        across = across()
        if across is not None:
            # a long flat surface (a wall): as the view of it changes, its centroid slides
            # along it whether or not it moves, so only the velocity across it is evidence
            v = (across @ v) * across
            var = float(across @ pv @ across)
            if not (v @ v > self._threshold_1 * var):
                return False
        else:
            # v' pv^-1 v of the 2 x 2 covariance, in closed form
            a, b, d = float(pv[0, 0]), float(pv[0, 1]), float(pv[1, 1])
            det = a * d - b * b
            stat = (d * v[0] * v[0] - 2.0 * b * v[0] * v[1] + a * v[1] * v[1]) / det
            if not stat > self._threshold:
                return False
        rng = max(math.hypot(tr.kf.x[0] - p0[0], tr.kf.x[1] - p0[1]), 0.5)
        # the drone's whole horizontal speed, not only across the line of sight: moving
        # towards or away from a box also turns which of its faces are in view
        apparent = cfg.viewpoint_factor * 0.5 * ext_h * math.hypot(v0[0], v0[1]) / rng
        return math.hypot(v[0], v[1]) > cfg.min_speed + apparent


def _constant(value):
    """A callable returning `value` (the compiled path's across axis, already computed)."""
    return lambda: value


class TruthTracksPart:
    """Perception part "tracks" from the env's obstacles (the upper bound, not the lidar).

    Every obstacle with a motion is a moving track at its current centre, with its
    velocity by the finite difference of its centre since the previous step (0 on the
    first), its axis-aligned bounding-box size as extent and zero covariance.
    """

    def __init__(self, name: str = "tracks") -> None:
        self.name = name
        self.reset()

    def reset(self) -> None:
        self._last: dict[int, np.ndarray] = {}
        self._time: float | None = None

    def __call__(self, percept: StepContext) -> TrackSet:
        from sh_gym.scenarios import geometry

        now = float(percept.time)
        dt = None if self._time is None or now <= self._time else now - self._time
        self._time = now
        out = []
        last, self._last = self._last, {}
        for i, ob in enumerate(percept.interface.obstacles):
            if getattr(ob, "motion", None) is None:
                continue
            c = np.asarray(ob.center, dtype=float)
            self._last[i] = c
            v = (c - last[i]) / dt if (dt is not None and i in last) else np.zeros(3)
            lo, hi = geometry.aabb(ob)
            ext = np.asarray(hi, dtype=float) - np.asarray(lo, dtype=float)
            out.append(Track(i, c, ext, v, np.zeros((6, 6)), 1, 0, True, 0))
        return TrackSet(tuple(out), now)
