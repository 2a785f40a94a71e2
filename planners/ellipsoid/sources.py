"""Where the ellipsoids come from each step: the env's obstacle list or the lidar cloud.

- `oracle`: every obstacle in `StepContext.interface.obstacles` (the env's plain
  data, at their current poses) replaced by its inflated bounding ellipsoid. The
  setting of the compared papers.
- `lidar`: the same world-aligned cloud the SH-MPC sees, floor returns and no-hit
  rays dropped, split into Euclidean clusters (connected components of the graph
  linking points closer than `cluster_radius`, via scipy's cKDTree), each
  replaced by the inflated ellipsoid of its fitted yawed box. Fair sensing: only
  what the drone sees, and only its visible side.

Both keep the `max_obstacles` nearest (by the distance from the drone to the
ellipsoid surface along the ray from the centre) and return them as fixed-size
arrays for the MPC parameters; unused slots are flagged inactive.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from planners.config import knob, section
from planners.ellipsoid.geometry import Ellipsoid, Inflation, bounding_ellipsoid, box_ellipsoid


class SourceKind(str, enum.Enum):
    ORACLE = "oracle"
    LIDAR = "lidar"


@dataclass(frozen=True)
class LidarClustering:
    """Clustering of the lidar cloud.

    cluster_radius, spacing_factor: two points share a cluster when closer than
    max(cluster_radius, spacing_factor * angular ray spacing * the nearer range) (m), so
    neighbouring returns on a far surface still link (keep both below what the
    narrowest gap that should stay apart allows). min_points: smaller
    clusters are dropped as noise. floor_height: world-z (m) below which returns
    count as floor (the floor is known, z = 0). min_half_extent: thickness (m) given
    to flat clusters. assumed_half_depth (m): a lidar sees only an obstacle's near faces,
    so a cluster's horizontal half-extent across its major axis is raised to
    min(its half-extent along the major axis, assumed_half_depth), growing away from the
    drone (the seen face stays put): a box seen face-on is taken as roughly as deep as it
    is wide, up to that cap. 0 keeps the seen extent only (thin clusters, whose ellipsoids
    cover the seen face but not the obstacle behind it).
    """

    cluster_radius: float = knob(0.3, "m", "points closer than this share a cluster")
    spacing_factor: float = knob(
        1.3, "", "or closer than this x the angular ray spacing x the nearer range"
    )
    min_points: int = knob(3, "", "smaller clusters are dropped as noise")
    floor_height: float = knob(0.05, "m", "world z below which returns count as floor")
    min_half_extent: float = knob(0.05, "m", "half-thickness given to flat clusters")
    assumed_half_depth: float = knob(
        0.5, "m", "cap of the depth assumed behind a cluster's seen face (0 = seen only)"
    )

    def __post_init__(self) -> None:
        if not (np.isfinite(self.cluster_radius) and self.cluster_radius > 0):
            raise ValueError(f"cluster_radius must be > 0 m, got {self.cluster_radius!r}")
        if int(self.min_points) != self.min_points or self.min_points < 1:
            raise ValueError(f"min_points must be a positive integer, got {self.min_points!r}")
        if not np.isfinite(self.floor_height):
            raise ValueError(f"floor_height must be finite, got {self.floor_height!r}")
        if not (np.isfinite(self.spacing_factor) and self.spacing_factor >= 0):
            raise ValueError(f"spacing_factor must be >= 0, got {self.spacing_factor!r}")
        if not (np.isfinite(self.min_half_extent) and self.min_half_extent > 0):
            raise ValueError(f"min_half_extent must be > 0 m, got {self.min_half_extent!r}")
        if not (np.isfinite(self.assumed_half_depth) and self.assumed_half_depth >= 0):
            raise ValueError(f"assumed_half_depth must be >= 0 m, got {self.assumed_half_depth!r}")


def euclidean_clusters(points: np.ndarray, radius, min_points: int = 1) -> list[np.ndarray]:
    """Index arrays of the connected components of the neighbour graph.

    `radius`: a scalar (m) or one linking radius per point (n,); two points link when
    closer than the smaller of their radii. Components with fewer than `min_points`
    points are dropped. Sorted by size, largest first.
    """
    pts = np.asarray(points, dtype=float).reshape(-1, 3)
    n = len(pts)
    if n == 0:
        return []
    radii = np.broadcast_to(np.asarray(radius, dtype=float), (n,))
    pairs = cKDTree(pts).query_pairs(float(radii.max()), output_type="ndarray")
    if len(pairs):
        d = np.linalg.norm(pts[pairs[:, 0]] - pts[pairs[:, 1]], axis=1)
        pairs = pairs[d < np.minimum(radii[pairs[:, 0]], radii[pairs[:, 1]])]
    graph = coo_matrix((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(n, n))
    n_comp, labels = connected_components(graph, directed=False)
    order = np.argsort(labels, kind="stable")
    bounds = np.searchsorted(labels[order], np.arange(n_comp + 1))
    groups = [order[bounds[i] : bounds[i + 1]] for i in range(n_comp)]
    groups = [g for g in groups if len(g) >= min_points]
    return sorted(groups, key=len, reverse=True)


def oracle_ellipsoids(obstacles, agent_radius: float, inflation="axes") -> list[Ellipsoid]:
    """Inflated bounding ellipsoids of the env's obstacles (as given, current poses)."""
    return [bounding_ellipsoid(ob, agent_radius, inflation) for ob in obstacles]


def lidar_ellipsoids(
    points: np.ndarray,
    hits: np.ndarray,
    position: np.ndarray,
    agent_radius: float,
    clustering: LidarClustering,
    inflation="axes",
    spacing: float = 0.0,
) -> list[Ellipsoid]:
    """Inflated ellipsoids of the clusters of the hit points (n, 3), drone-centred.

    `spacing` (rad): the lidar's angular ray spacing (`ray_spacing`).

    `position` (3,) is the drone's world position: it turns the drone-centred,
    world-aligned points into world points and tells floor returns apart.
    """
    from planners.ellipsoid.geometry import fit_box

    rel = np.asarray(points, dtype=float).reshape(-1, 3)[np.asarray(hits, bool).reshape(-1)]
    pts = rel + np.asarray(position, float)
    keep = pts[:, 2] > clustering.floor_height
    pts, ranges = pts[keep], np.linalg.norm(rel[keep], axis=1)
    link = np.maximum(clustering.cluster_radius, clustering.spacing_factor * spacing * ranges)
    out = []
    drone = np.asarray(position, float).reshape(3)
    for idx in euclidean_clusters(pts, link, clustering.min_points):
        c, h, yaw = fit_box(pts[idx], clustering.min_half_extent)
        c, h = _assume_depth(c, h, yaw, drone, clustering.assumed_half_depth)
        out.append(box_ellipsoid(c, h, yaw, agent_radius, inflation))
    return out


def _assume_depth(center, half, yaw: float, drone: np.ndarray, cap: float):
    """Deepen a fitted box across its major horizontal axis, away from the drone: half
    extent there at least min(major half extent, cap) (m); the near face stays put."""
    from planners.ellipsoid.geometry import yaw_matrix

    center, half = np.array(center, dtype=float), np.array(half, dtype=float)
    target = min(float(half[0]), float(cap))  # fit_box's axis 0 is the major one
    grow = target - float(half[1])
    if grow <= 0.0:
        return center, half
    across = yaw_matrix(yaw)[:, 1]  # world direction of the box's minor horizontal axis
    if np.dot(center - drone, across) < 0.0:
        across = -across  # grow away from the drone
    return center + grow * across, np.array([half[0], target, half[2]])


def ray_spacing(directions: np.ndarray) -> float:
    """Median angle (rad) between each lidar direction (n, 3) and its nearest neighbour."""
    d = np.asarray(directions, dtype=float).reshape(-1, 3)
    if len(d) < 2:
        return 0.0
    chord = cKDTree(d).query(d, k=2)[0][:, 1]
    return float(np.median(2.0 * np.arcsin(np.clip(chord / 2.0, 0.0, 1.0))))


def nearest(ellipsoids: list[Ellipsoid], position: np.ndarray, k: int) -> list[Ellipsoid]:
    """The `k` ellipsoids nearest to `position` (3,), nearest first."""
    if not ellipsoids:
        return []
    p = np.asarray(position, dtype=float).reshape(1, 3)
    d = np.array([e.radial_distance(p)[0] for e in ellipsoids])
    return [ellipsoids[i] for i in np.argsort(d, kind="stable")[:k]]


@dataclass(frozen=True)
class EllipsoidSource:
    """Turns a `StepContext` into at most `max_obstacles` inflated ellipsoids, nearest first.

    kind: `SourceKind`. inflation: `Inflation` of the agent radius (default MINKOWSKI, a
    true outer bound of obstacle-ellipsoid + ball, so the clearance is kept in every
    direction; AXES, the papers' a + r, falls up to about 3 cm short on these scenes).
    clustering: the lidar settings (ignored by the oracle). `ellipsoids(context,
    clearance)` inflates by the agent radius plus `clearance` (m): the planner passes its
    `margins`, so every MPC planner keeps the same clearance (see `EllipsoidPlanner`).
    """

    kind: SourceKind = knob(
        SourceKind.ORACLE, "-", "'oracle' (env obstacles, current poses) or 'lidar' (clusters)"
    )
    max_obstacles: int = knob(8, "", "K nearest ellipsoids constrained per step")
    inflation: Inflation = knob(
        Inflation.MINKOWSKI, "-", "'minkowski' (outer bound) or 'axes' (semi-axes + r, the papers')"
    )
    clustering: LidarClustering = section(LidarClustering, "lidar clustering (source 'lidar')")

    def __post_init__(self) -> None:
        object.__setattr__(self, "kind", SourceKind(self.kind))
        object.__setattr__(self, "inflation", Inflation(self.inflation))
        if int(self.max_obstacles) != self.max_obstacles or self.max_obstacles < 1:
            raise ValueError(
                f"max_obstacles must be a positive integer, got {self.max_obstacles!r}"
            )

    def ellipsoids(self, context, clearance: float = 0.0) -> list[Ellipsoid]:
        """The step's ellipsoids, each grown by the agent radius plus `clearance` (m)."""
        it = context.interface
        r = float(it.agent_radius) + float(clearance)
        x = np.asarray(context.x0, dtype=float)[0:3]
        if self.kind is SourceKind.ORACLE:
            all_e = oracle_ellipsoids(it.obstacles, r, self.inflation)
        else:
            spacing = ray_spacing(it.lidar.directions)
            all_e = lidar_ellipsoids(
                context.points, context.hits, x, r, self.clustering, self.inflation, spacing
            )
        return nearest(all_e, x, self.max_obstacles)
