"""Ellipsoid obstacle models for the MPC baselines (geometry, sources, constraints)."""

from planners.ellipsoid.geometry import Ellipsoid, Inflation, bounding_ellipsoid
from planners.ellipsoid.sources import EllipsoidSource, LidarClustering, SourceKind

__all__ = [
    "Ellipsoid",
    "EllipsoidSource",
    "Inflation",
    "LidarClustering",
    "SourceKind",
    "bounding_ellipsoid",
]
