"""Parameter dataclasses of the built-in scenarios (one frozen dataclass per scenario).

Every field is a typed keyword with a default; `gym.make("ShGym/<Name>-v1", **kwargs)`
passes its kwargs here. Units: metres, seconds; densities per m^2 (Forest) or per m^3
(Clutter). Values are coerced to the annotated type (ints accepted for floats) and
validated in `__post_init__`; a bad value raises `ScenarioError` naming the parameter.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from sh_gym.scenarios.types import ScenarioError


class _Params:
    """Mixin: coerce fields to their annotated types and check them."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            optional = "None" in str(f.type)
            if v is None and optional:
                continue
            base = str(f.type).split("|")[0].strip()
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ScenarioError(f"{type(self).__name__}.{f.name} must be a number, got {v!r}")
            if base == "int":
                if float(v) != int(v):
                    raise ScenarioError(
                        f"{type(self).__name__}.{f.name} must be an integer, got {v!r}"
                    )
                v = int(v)
            else:
                v = float(v)
                if not math.isfinite(v):
                    raise ScenarioError(f"{type(self).__name__}.{f.name} must be finite, got {v!r}")
            object.__setattr__(self, f.name, v)
        self._check()

    def _check(self) -> None:  # overridden
        pass

    def _require(self, ok: bool, name: str, what: str) -> None:
        if not ok:
            raise ScenarioError(f"{type(self).__name__}.{name} {what}, got {getattr(self, name)!r}")

    def _positive(self, *names: str) -> None:
        for n in names:
            self._require(getattr(self, n) > 0, n, "must be > 0")


@dataclass(frozen=True)
class NarrowGapParams(_Params):
    """Two boxes side by side across +x with a gap; start in line with one box.

    gap_width: free lateral width between the boxes (m), exact. box_width: lateral and
    depth size of each box (m). box_height: None = up to `ceiling` (no way over).
    overhang: how far the boxes run on below the floor and, with box_height None, above
    the ceiling (m), outside the bounds. Pillars through floor and ceiling keep each
    box's bounding ellipsoid near its widest at every flight height; boxes that end at
    the floor and ceiling have ellipsoids that taper there and open a floor-level slit
    between them (below z ~ 0.34 m for the defaults and overhang 0).
    distance: start x to the boxes' centre x (m); goal_behind: boxes' centre x to goal x.
    altitude: start/goal height (m). jitter: start/goal jitter per seed (m, uniform).
    """

    gap_width: float = 0.9
    box_width: float = 1.0
    box_height: float | None = None
    overhang: float = 2.0
    distance: float = 6.0
    goal_behind: float = 6.0
    altitude: float = 1.5
    ceiling: float = 4.0
    jitter: float = 0.05
    time_limit: float = 30.0

    def _check(self) -> None:
        self._positive("gap_width", "box_width", "ceiling", "time_limit", "altitude")
        self._require(self.overhang >= 0, "overhang", "must be >= 0")
        if self.box_height is not None:
            self._require(
                0 < self.box_height <= self.ceiling, "box_height", "must be in (0, ceiling]"
            )
        self._require(
            self.distance > self.box_width / 2 + 1.0 + self.jitter,
            "distance",
            "must leave 1 m between start and boxes",
        )
        self._require(
            self.goal_behind > self.box_width / 2 + 1.0 + self.jitter,
            "goal_behind",
            "must leave 1 m between boxes and goal",
        )
        self._require(0 <= self.jitter < 0.5, "jitter", "must be in [0, 0.5)")
        self._require(self.altitude < self.ceiling, "altitude", "must be below ceiling")


@dataclass(frozen=True)
class CorridorParams(_Params):
    """A walled corridor along +x whose centre line jogs sideways `n_bends` times.

    width: free width across each straight (m). Each jog's offset is drawn per seed in
    [min_offset, max_offset] with a random sign. Walls reach `ceiling`.
    """

    width: float = 2.4
    length: float = 12.0
    n_bends: int = 2
    min_offset: float = 0.8
    max_offset: float = 2.0
    wall_thickness: float = 0.2
    altitude: float = 1.5
    ceiling: float = 3.0
    time_limit: float = 40.0

    def _check(self) -> None:
        self._positive("length", "wall_thickness", "ceiling", "time_limit", "altitude")
        self._require(self.width > 2.0, "width", "must be > 2 m (start/goal 1 m from walls)")
        self._require(self.n_bends >= 0, "n_bends", "must be >= 0")
        self._require(
            0 <= self.min_offset <= self.max_offset, "min_offset", "must be in [0, max_offset]"
        )
        self._require(
            self.length >= 2.0 * (2 * self.n_bends + 1), "length", "is too short for n_bends"
        )
        self._require(self.altitude < self.ceiling, "altitude", "must be below ceiling")


@dataclass(frozen=True)
class WindowParams(_Params):
    """A wall across +x, filling the bounds, with one rectangular opening.

    The opening's centre (y, z) is drawn per seed, keeping `margin` of wall around it.
    """

    opening_width: float = 1.0
    opening_height: float = 1.0
    distance: float = 6.0
    goal_behind: float = 6.0
    half_width: float = 3.0
    wall_thickness: float = 0.3
    margin: float = 0.2
    altitude: float = 1.5
    ceiling: float = 4.0
    time_limit: float = 30.0

    def _check(self) -> None:
        self._positive("opening_width", "opening_height", "wall_thickness", "margin", "time_limit")
        self._require(
            self.opening_width + 2 * self.margin < 2 * self.half_width,
            "opening_width",
            "must fit in the wall",
        )
        self._require(
            self.opening_height + 2 * self.margin < self.ceiling,
            "opening_height",
            "must fit under the ceiling",
        )
        for n in ("distance", "goal_behind"):
            self._require(
                getattr(self, n) > self.wall_thickness / 2 + 1.0, n, "must be > 1 m + t/2"
            )
        self._require(1.0 < self.altitude < self.ceiling, "altitude", "must be in (1, ceiling)")
        self._require(self.half_width > 1.0, "half_width", "must be > 1")


@dataclass(frozen=True)
class ForestParams(_Params):
    """Vertical cylinders (trees, floor to ceiling) between start and goal.

    density: trees per m^2 of the forest area (x in [forest_start, forest_start +
    forest_length], |y| <= half_width); trees keep `min_gap` (m) between trunks and
    1 m from start and goal (rejection sampling; fewer trees if it cannot fit them).
    """

    density: float = 0.3
    forest_start: float = 1.5
    forest_length: float = 10.0
    half_width: float = 5.0
    radius_min: float = 0.1
    radius_max: float = 0.3
    min_gap: float = 0.6
    goal_distance: float = 13.0
    altitude: float = 1.5
    ceiling: float = 4.0
    time_limit: float = 40.0

    def _check(self) -> None:
        self._require(self.density >= 0, "density", "must be >= 0")
        self._positive("forest_length", "half_width", "radius_min", "ceiling", "time_limit")
        self._require(self.radius_max >= self.radius_min, "radius_max", "must be >= radius_min")
        self._require(self.min_gap >= 0, "min_gap", "must be >= 0")
        self._require(self.goal_distance > 2.0, "goal_distance", "must be > 2")
        self._require(0 < self.altitude < self.ceiling, "altitude", "must be in (0, ceiling)")


@dataclass(frozen=True)
class ClutterParams(_Params):
    """Random yawed boxes and spheres floating in 3D between start and goal.

    density: obstacles per m^3 of the clutter volume (x in [clutter_start, clutter_start +
    clutter_length], |y| <= half_width, 0 <= z <= ceiling). Sizes (box half extents,
    sphere radii) uniform in [size_min, size_max]; bounding balls keep `min_gap` apart.
    """

    density: float = 0.08
    clutter_start: float = 2.0
    clutter_length: float = 9.0
    half_width: float = 3.0
    size_min: float = 0.2
    size_max: float = 0.6
    sphere_fraction: float = 0.5
    min_gap: float = 0.4
    goal_distance: float = 13.0
    altitude: float = 2.0
    ceiling: float = 4.0
    time_limit: float = 40.0

    def _check(self) -> None:
        self._require(self.density >= 0, "density", "must be >= 0")
        self._positive("clutter_length", "half_width", "size_min", "ceiling", "time_limit")
        self._require(self.size_max >= self.size_min, "size_max", "must be >= size_min")
        self._require(
            2 * self.size_max * 3**0.5 < min(self.ceiling, 2 * self.half_width),
            "size_max",
            "is too large for the volume",
        )
        self._require(0 <= self.sphere_fraction <= 1, "sphere_fraction", "must be in [0, 1]")
        self._require(self.min_gap >= 0, "min_gap", "must be >= 0")
        self._require(
            self.goal_distance > self.clutter_start, "goal_distance", "must be > clutter_start"
        )
        self._require(0 < self.altitude < self.ceiling, "altitude", "must be in (0, ceiling)")


@dataclass(frozen=True)
class BugTrapParams(_Params):
    """A U-shaped trap (floor to ceiling) whose mouth faces the start; goal behind it.

    trap_width: inside width (m); trap_depth: length of the arms (m); distance: start x to
    the back wall's x (m). The trap is shifted sideways by up to `jitter` per seed. The
    only way is around the outside, `half_width` of bounds leaves room for it.
    """

    trap_width: float = 4.0
    trap_depth: float = 3.0
    distance: float = 7.0
    goal_behind: float = 5.0
    wall_thickness: float = 0.3
    half_width: float = 6.0
    jitter: float = 0.3
    altitude: float = 1.5
    ceiling: float = 4.0
    time_limit: float = 40.0

    def _check(self) -> None:
        self._positive("trap_width", "trap_depth", "wall_thickness", "ceiling", "time_limit")
        self._require(
            self.distance - self.trap_depth > 1.0 + self.jitter,
            "distance",
            "must keep the start 1 m outside the trap",
        )
        self._require(
            self.goal_behind > 1.0 + self.wall_thickness, "goal_behind", "must be > 1 m + t"
        )
        self._require(0 <= self.jitter, "jitter", "must be >= 0")
        self._require(
            self.half_width > self.trap_width / 2 + self.wall_thickness + self.jitter + 1.0,
            "half_width",
            "must leave a way around the trap",
        )
        self._require(0 < self.altitude < self.ceiling, "altitude", "must be in (0, ceiling)")


@dataclass(frozen=True)
class DynamicParams(_Params):
    """Obstacles crossing the flight path sideways, at constant velocity or back and forth.

    n_obstacles spheres/boxes/cylinders with centres at x in [region_start, region_end];
    speeds uniform in [speed_min, speed_max] (m/s) along +-y; a fraction `bounce_fraction`
    bounce (PathKind.BOUNCE, extents in [1, 2.5] m, staying in bounds), the rest move on
    forever (LINEAR) and leave the bounds.
    """

    n_obstacles: int = 6
    region_start: float = 3.0
    region_end: float = 9.0
    half_width: float = 3.0
    speed_min: float = 0.3
    speed_max: float = 0.8
    bounce_fraction: float = 0.7
    size_min: float = 0.25
    size_max: float = 0.5
    goal_distance: float = 12.0
    altitude: float = 1.5
    ceiling: float = 4.0
    time_limit: float = 40.0

    def _check(self) -> None:
        self._require(self.n_obstacles >= 0, "n_obstacles", "must be >= 0")
        self._require(self.region_start > 2.0, "region_start", "must be > 2 (start clearance)")
        self._require(self.region_end >= self.region_start, "region_end", "must be >= region_start")
        self._require(
            self.goal_distance > self.region_end + 2.0, "goal_distance", "must be > region_end + 2"
        )
        self._require(
            0 < self.speed_min <= self.speed_max, "speed_min", "must be in (0, speed_max]"
        )
        self._require(0 <= self.bounce_fraction <= 1, "bounce_fraction", "must be in [0, 1]")
        self._require(
            0 < self.size_min <= self.size_max <= 0.6,
            "size_min",
            "must satisfy 0 < size_min <= size_max <= 0.6",
        )
        self._require(self.half_width > 2 * self.size_max + 1.2, "half_width", "is too small")
        self._require(0 < self.altitude < self.ceiling, "altitude", "must be in (0, ceiling)")
        self._require(self.ceiling > 3.2, "ceiling", "must be > 3.2")
