"""Safe flight corridors (Liu et al., RA-L 2017) from the lidar cloud, via pydecomp (DecompUtil).

Frame: world frame, metres. Needs the `sfc` extra (``pip install 'sh-gym[sfc]'``); importing
this package does not import pydecomp, building a polytope does.

>>> poly = safe_polytope(hits, position, seed_end, inflation=0.25, radius=4.2)
>>> poly.A, poly.b, poly.contains(p), poly.status
"""

from planners.sfc.polytope import (
    DecompStatus,
    SafePolytope,
    clip_normals,
    decompose,
    excluded_distance,
    safe_polytope,
)

__all__ = [
    "DecompStatus",
    "SafePolytope",
    "clip_normals",
    "decompose",
    "excluded_distance",
    "safe_polytope",
]
