"""The built-in scenario generators and their registry.

Each generator is a pure function of a `numpy.random.Generator` and a frozen parameter
dataclass (see `_params.py`), so a scenario is reproduced exactly by the env's
`reset(seed=...)`. World frame, z up, floor at z = 0; the flight direction is +x from a
start near x = 0. Bounds are explicit per scenario; leaving them ends an episode.

Every generated scenario has start and goal at least `CLEARANCE` (1.0 m) from every
obstacle (by `geometry.signed_distance`; for moving obstacles over their whole path),
and every obstacle's initial bounding box inside the bounds (NarrowGap's pillars alone may
run on below the floor and above the ceiling, `_finish(..., z_overhang=True)`; they still
cross the whole flight volume and stay inside its x and y range). A draw that breaks this is
drawn again from the same rng (deterministic); parameters that fail `MAX_ATTEMPTS`
draws raise `ScenarioError`. Forest and Clutter instead drop the offending candidates.

NarrowGap, the paper's case study (defaults: w = 1.0 m boxes, 0.9 m gap): the boxes sit
at y = +-(gap/2 + w/2), x = `distance`; the start is in line with the box at negative y,
the goal straight behind it. The lateral bounds touch the boxes' outer faces, so going
around the outside of the pair leaves the bounds, and the boxes reach the ceiling, so the
gap is the only way. A bounding-ellipsoid planner needs 2 r + w (sqrt(3) - 1) = 1.132 m
for r = 0.2 m, so the default gap is closed for it but open for the drone (2 r = 0.4 m).
The boxes are pillars through floor and ceiling (`overhang`, default 2 m beyond each): a
box that ended at the floor would have a bounding ellipsoid centred at mid-height that
tapers towards the floor, and the two ellipsoids would part below z ~ 0.34 m, leaving an
ellipsoid planner a floor-level slit the scenario does not mean to offer.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable
from dataclasses import dataclass
from itertools import chain

import numpy as np

from sh_gym.scenarios import geometry
from sh_gym.scenarios._accept import sequential_accept
from sh_gym.scenarios._params import (
    BugTrapParams,
    ClutterParams,
    CorridorParams,
    CrowdParams,
    DynamicParams,
    ForestParams,
    NarrowGapParams,
    WindowParams,
    _Params,
)
from sh_gym.scenarios.maze import Layout, MazeParams, maze_layout
from sh_gym.scenarios.primitives.box import ellipsoid_gap_width
from sh_gym.scenarios.rooms import RoomsParams, rooms_layout
from sh_gym.scenarios.types import (
    Box,
    Cylinder,
    Motion,
    Obstacle,
    PathKind,
    ScenarioError,
    ScenarioSpec,
    Sphere,
)

CLEARANCE = 1.0  # m, guaranteed free space around start and goal
MAX_ATTEMPTS = 20  # draws per scenario before giving up on the parameters


class _Retry(Exception):
    """A draw broke a guarantee; the generator draws again from the same rng stream."""


NOMINAL_AGENT_RADIUS = 0.2  # m, the drone's bounding radius assumed by the scenario design


def ellipsoid_required_width(box_width: float, agent_radius: float = NOMINAL_AGENT_RADIUS) -> float:
    """Gap (m) a bounding-ellipsoid planner needs between two boxes of width `box_width`
    (`primitives.box.ellipsoid_gap_width`, with the nominal agent radius by default)."""
    return ellipsoid_gap_width(box_width, agent_radius)


def _v(*xs: float) -> tuple[float, float, float]:
    return (float(xs[0]), float(xs[1]), float(xs[2]))


def _jitter(rng: np.random.Generator, j: float, n: int = 3) -> np.ndarray:
    return rng.uniform(-j, j, size=n) if j > 0 else np.zeros(n)


def _row_norm(a: np.ndarray) -> np.ndarray:
    """`np.linalg.norm(a, axis=1)` for (n, d) `a`, bit for bit (the squares summed in axis
    order, then `sqrt`), without numpy's slow reduction along a short axis."""
    s = a[:, 0] * a[:, 0]
    for j in range(1, a.shape[1]):
        s = s + a[:, j] * a[:, j]
    return np.sqrt(s)


def _sign(rng: np.random.Generator) -> float:
    """-1.0 or 1.0 with equal odds: `rng.choice([-1.0, 1.0])`'s draw (one `integers(0, 2)`)
    and value, without its 18 us of argument handling."""
    return (-1.0, 1.0)[int(rng.integers(0, 2))]


def _finish(
    name, params, start, goal, obstacles, bounds_min, bounds_max, *, z_overhang=False, **meta
) -> ScenarioSpec:
    """Assemble the spec and check the guarantees (a failure makes the caller draw again).

    Every obstacle's bounding box must lie inside the bounds; with `z_overhang` (the
    scenario's explicit allowance, recorded as metadata["z_overhang"]) it may extend
    beyond the bounds' z range but must still intersect it.
    """
    pts = np.array([start, goal], dtype=float)
    b_lo, b_hi = np.asarray(bounds_min, dtype=float), np.asarray(bounds_max, dtype=float)
    checked = slice(0, 2) if z_overhang else slice(0, 3)
    if not _guarantees_hold(obstacles, pts, b_lo, b_hi, checked):
        _raise_first_violation(obstacles, pts, b_lo, b_hi, checked)
    if z_overhang:
        meta["z_overhang"] = True
    return ScenarioSpec(
        name=name,
        start_position=_v(*start),
        goal_position=_v(*goal),
        obstacles=tuple(obstacles),
        bounds_min=_v(*bounds_min),
        bounds_max=_v(*bounds_max),
        time_limit=params.time_limit,
        metadata={"params": _params_dict(params), **meta},
    )


def _params_dict(params) -> dict:
    """`dataclasses.asdict(params)`, a fresh dict; cached for the built-in parameter classes,
    whose fields are all numbers or None (`_params._Params`), so a shallow copy is a deep one."""
    if isinstance(params, _Params):
        return dict(_params_record(params))
    return dataclasses.asdict(params)


def _guarantees_hold(obstacles, pts, b_lo, b_hi, checked) -> bool:
    """`_raise_first_violation`'s checks, vectorised over the obstacles: True iff it
    would pass.

    The bounding boxes are the same expressions (centre -+ half extents) on arrays. The
    clearance check is skipped for an obstacle whose bounding box, grown by the box of its
    path (`geometry.path_box`, the path the swept check samples), is at least
    CLEARANCE + 1e-6 from start and goal: a lower bound on its swept distance, with a
    margin far above rounding. The others get the exact swept signed distance, as before.
    """
    if not obstacles:
        return True
    n = len(obstacles)
    c = np.fromiter(chain.from_iterable(ob.center for ob in obstacles), float, 3 * n)
    half = np.concatenate([ob.aabb_half_extents() for ob in obstacles]).astype(float, copy=False)
    c, half = c.reshape(n, 3), half.reshape(n, 3)
    lo, hi = c - half, c + half
    if (lo[:, checked] < b_lo[checked] - 1e-6).any() or (
        hi[:, checked] > b_hi[checked] + 1e-6
    ).any():
        return False
    if not ((lo[:, 2] < b_hi[2]) & (hi[:, 2] > b_lo[2])).all():
        return False
    for i, ob in enumerate(obstacles):  # the bounds are checked: grow the boxes by the paths
        if ob.motion is not None:
            off_lo, off_hi = geometry.path_box(ob)
            lo[i] += off_lo
            hi[i] += off_hi
    near = np.zeros(n, dtype=bool)
    for p in pts:
        out = np.maximum(np.maximum(lo - p, p - hi), 0.0)
        near |= (out * out).sum(axis=1) < (CLEARANCE + 1e-6) ** 2
    for i in np.flatnonzero(near):
        if geometry.swept_signed_distance(obstacles[i], pts).min() < CLEARANCE - 1e-9:
            return False
    return True


def _raise_first_violation(obstacles, pts, b_lo, b_hi, checked) -> None:
    """Raise `_Retry` naming the first obstacle that breaks a guarantee (module docstring)."""
    for i, ob in enumerate(obstacles):
        d = geometry.swept_signed_distance(ob, pts)
        if d.min() < CLEARANCE - 1e-9:
            raise _Retry(f"obstacle {i} is {d.min():.3f} m from start/goal")
        lo, hi = geometry.aabb(ob)
        if np.any(lo[checked] < b_lo[checked] - 1e-6) or np.any(hi[checked] > b_hi[checked] + 1e-6):
            raise _Retry(f"obstacle {i} is outside the bounds")
        if not (lo[2] < b_hi[2] and hi[2] > b_lo[2]):
            raise _Retry(f"obstacle {i} misses the bounds' z range")
    raise AssertionError("_guarantees_hold and _raise_first_violation disagree")  # unreachable


def narrow_gap(rng: np.random.Generator, p: NarrowGapParams) -> ScenarioSpec:
    """Two boxes with an exact gap; start in line with one box (see module docstring)."""
    w, g = p.box_width, p.gap_width
    z_lo = -p.overhang
    z_hi = p.ceiling + p.overhang if p.box_height is None else p.box_height
    zc, hz = (z_lo + z_hi) / 2, (z_hi - z_lo) / 2
    y_box = g / 2 + w / 2
    boxes = [Box(_v(p.distance, s * y_box, zc), _v(w / 2, w / 2, hz)) for s in (-1.0, 1.0)]
    start = np.array([0.0, -y_box, p.altitude]) + _jitter(rng, p.jitter)
    goal = np.array([p.distance + p.goal_behind, -y_box, p.altitude]) + _jitter(rng, p.jitter)
    half = g / 2 + w
    return _finish(
        "NarrowGap",
        p,
        start,
        goal,
        boxes,
        (-2.0, -half, 0.0),
        (p.distance + p.goal_behind + 2.0, half, p.ceiling),
        z_overhang=p.overhang > 0,
        gap_width=g,
        ellipsoid_required_width=ellipsoid_required_width(w),
    )


def _offset_polyline(pts: np.ndarray, d: float) -> np.ndarray:
    """2D polyline offset by `d` to its left, with mitred joints."""
    seg = np.diff(pts, axis=0)
    seg /= np.linalg.norm(seg, axis=1, keepdims=True)
    nrm = np.stack([-seg[:, 1], seg[:, 0]], axis=1)
    out = np.empty_like(pts)
    out[0] = pts[0] + d * nrm[0]
    out[-1] = pts[-1] + d * nrm[-1]
    m = nrm[:-1] + nrm[1:]
    out[1:-1] = pts[1:-1] + d * m / (1.0 + np.sum(nrm[:-1] * nrm[1:], axis=1))[:, None]
    return out


def corridor(rng: np.random.Generator, p: CorridorParams) -> ScenarioSpec:
    """A floor-to-ceiling walled corridor with `n_bends` sideways jogs drawn per seed."""
    n_pts = 2 * p.n_bends + 2
    xs = np.linspace(0.0, p.length, n_pts)
    ys = [0.0, 0.0]
    for _ in range(p.n_bends):
        off = rng.uniform(p.min_offset, p.max_offset) * _sign(rng)
        ys += [ys[-1] + off] * 2
    centre = np.stack([xs, np.array(ys)], axis=1)
    t = p.wall_thickness
    walls: list[Obstacle] = []
    for side in (1.0, -1.0):
        q = _offset_polyline(centre, side * (p.width + t) / 2)
        for a, b in zip(q[:-1], q[1:], strict=True):
            mid, dv = (a + b) / 2, b - a
            length = float(np.linalg.norm(dv)) + t  # overlap t/2 at each end closes the joints
            walls.append(
                Box(
                    _v(mid[0], mid[1], p.ceiling / 2),
                    _v(length / 2, t / 2, p.ceiling / 2),
                    # libm's atan2, not numpy's: numpy dispatches arctan2 by CPU (SIMD kernels
                    # whose last bit differs), and scenarios must not depend on the CPU
                    yaw=math.atan2(float(dv[1]), float(dv[0])),
                )
            )
    lo = np.min([geometry.aabb(w)[0] for w in walls], axis=0)
    hi = np.max([geometry.aabb(w)[1] for w in walls], axis=0)
    # the bounds end at the walls' ends and outer faces: no way around the outside
    start = (1.0, 0.0, p.altitude)
    goal = (p.length - 1.0, ys[-1], p.altitude)
    return _finish(
        "Corridor", p, start, goal, walls, (lo[0], lo[1], 0.0), (hi[0], hi[1], p.ceiling)
    )


def _wall_with_opening(x, t, y_lo, y_hi, z_top, oy, oz, ow, oh) -> list[Obstacle]:
    """Four boxes forming a wall in the plane x = const with one rectangular hole."""
    pieces = [  # (y0, y1, z0, z1)
        (y_lo, oy - ow / 2, 0.0, z_top),
        (oy + ow / 2, y_hi, 0.0, z_top),
        (oy - ow / 2, oy + ow / 2, 0.0, oz - oh / 2),
        (oy - ow / 2, oy + ow / 2, oz + oh / 2, z_top),
    ]
    return [
        Box(_v(x, (y0 + y1) / 2, (z0 + z1) / 2), _v(t / 2, (y1 - y0) / 2, (z1 - z0) / 2))
        for y0, y1, z0, z1 in pieces
        if y1 - y0 > 1e-9 and z1 - z0 > 1e-9
    ]


def window(rng: np.random.Generator, p: WindowParams) -> ScenarioSpec:
    """A wall filling the bounds with one opening at a per-seed position."""
    ow, oh, m = p.opening_width, p.opening_height, p.margin
    oy = rng.uniform(-p.half_width + m + ow / 2, p.half_width - m - ow / 2)
    oz = rng.uniform(m + oh / 2, p.ceiling - m - oh / 2)
    walls = _wall_with_opening(
        p.distance, p.wall_thickness, -p.half_width, p.half_width, p.ceiling, oy, oz, ow, oh
    )
    start = (0.0, 0.0, p.altitude)
    goal = (p.distance + p.goal_behind, 0.0, p.altitude)
    return _finish(
        "Window",
        p,
        start,
        goal,
        walls,
        (-2.0, -p.half_width, 0.0),
        (goal[0] + 2.0, p.half_width, p.ceiling),
        opening_center=(float(oy), float(oz)),
    )


def forest(rng: np.random.Generator, p: ForestParams) -> ScenarioSpec:
    """Floor-to-ceiling trees drawn uniformly at `density` per m^2, kept `min_gap` apart."""
    area = p.forest_length * 2 * p.half_width
    n = int(round(p.density * area))
    start = np.array([0.0, 0.0, p.altitude])
    goal = np.array([p.goal_distance, 0.0, p.altitude])
    n_cand = 30 * n + 10
    xy = np.stack(
        [
            rng.uniform(p.forest_start, p.forest_start + p.forest_length, n_cand),
            rng.uniform(-p.half_width, p.half_width, n_cand),
        ],
        axis=1,
    )
    r = rng.uniform(p.radius_min, p.radius_max, n_cand)
    clear = np.minimum(_row_norm(xy - start[:2]), _row_norm(xy - goal[:2])) - r >= CLEARANCE + 1e-6
    idx = np.flatnonzero(clear)
    keep = idx[sequential_accept(xy[idx], r[idx], p.min_gap, n)]
    zc = p.ceiling / 2
    trees = [
        Cylinder((x, y, zc), ri, p.ceiling)
        for (x, y), ri in zip(xy[keep].tolist(), r[keep].tolist(), strict=True)
    ]
    hw = p.half_width + 1.0
    return _finish(
        "Forest",
        p,
        start,
        goal,
        trees,
        (-2.0, -hw, 0.0),
        (p.goal_distance + 2.0, hw, p.ceiling),
        n_requested=n,
    )


def clutter(rng: np.random.Generator, p: ClutterParams) -> ScenarioSpec:
    """Yawed boxes and spheres filling a volume at `density` per m^3."""
    vol = p.clutter_length * 2 * p.half_width * p.ceiling
    n = int(round(p.density * vol))
    start = np.array([0.0, 0.0, p.altitude])
    goal = np.array([p.goal_distance, 0.0, p.altitude])
    n_cand = 30 * n + 10
    is_sphere = rng.random(n_cand) < p.sphere_fraction
    half = rng.uniform(p.size_min, p.size_max, (n_cand, 3))
    yaw = rng.uniform(-np.pi, np.pi, n_cand)
    rho = np.where(is_sphere, half[:, 0], _row_norm(half))  # bounding radius
    u = rng.random((n_cand, 3))
    lo = np.array([p.clutter_start, -p.half_width, 0.0]) + rho[:, None]
    hi = np.array([p.clutter_start + p.clutter_length, p.half_width, p.ceiling]) - rho[:, None]
    c = lo + u * np.maximum(hi - lo, 0.0)
    clear = np.minimum(_row_norm(c - start), _row_norm(c - goal)) - rho >= CLEARANCE + 1e-6
    idx = np.flatnonzero(clear)
    keep = idx[sequential_accept(c[idx], rho[idx], p.min_gap, n)]
    obs: list[Obstacle] = [
        Sphere(tuple(ci), h[0]) if sph else Box(tuple(ci), tuple(h), yaw=yi)
        for ci, h, yi, sph in zip(
            c[keep].tolist(),
            half[keep].tolist(),
            yaw[keep].tolist(),
            is_sphere[keep].tolist(),
            strict=True,
        )
    ]
    hw = p.half_width + 1.0
    return _finish(
        "Clutter",
        p,
        start,
        goal,
        obs,
        (-2.0, -hw, 0.0),
        (p.goal_distance + 2.0, hw, p.ceiling),
        n_requested=n,
    )


def bug_trap(rng: np.random.Generator, p: BugTrapParams) -> ScenarioSpec:
    """A U-shaped trap, mouth towards the start, goal behind its back wall."""
    t, w, h = p.wall_thickness, p.trap_width, p.ceiling
    yc = float(rng.uniform(-p.jitter, p.jitter)) if p.jitter > 0 else 0.0
    xb = p.distance
    arm_len = p.trap_depth
    walls: list[Obstacle] = [
        Box(_v(xb, yc, h / 2), _v(t / 2, w / 2 + t, h / 2)),  # back wall
        Box(_v(xb - arm_len / 2, yc + w / 2 + t / 2, h / 2), _v(arm_len / 2, t / 2, h / 2)),
        Box(_v(xb - arm_len / 2, yc - w / 2 - t / 2, h / 2), _v(arm_len / 2, t / 2, h / 2)),
    ]
    start = (0.0, 0.0, p.altitude)
    goal = (xb + p.goal_behind, 0.0, p.altitude)
    return _finish(
        "BugTrap",
        p,
        start,
        goal,
        walls,
        (-2.0, -p.half_width, 0.0),
        (goal[0] + 2.0, p.half_width, p.ceiling),
        trap_center_y=yc,
    )


def dynamic(rng: np.random.Generator, p: DynamicParams) -> ScenarioSpec:
    """Spheres, boxes and cylinders crossing the path sideways (bounce or linear)."""
    obs: list[Obstacle] = []
    v_lo, v_hi = p.speed_range()
    for _ in range(p.n_obstacles):
        kind = int(rng.integers(3))  # 0 sphere, 1 box, 2 cylinder
        size = float(rng.uniform(p.size_min, p.size_max))
        x = float(rng.uniform(p.region_start, p.region_end))
        speed = float(rng.uniform(v_lo, v_hi))
        sign = _sign(rng)
        bounce = bool(rng.random() < p.bounce_fraction)
        lateral = size * math.sqrt(2.0) if kind == 1 else size  # max |y| half-size (any yaw)
        room = p.half_width - lateral
        if bounce:
            extent = float(rng.uniform(1.0, min(2.5, room - 0.1)))
            y = float(rng.uniform(-(room - extent), room - extent))
            motion = Motion(_v(0.0, sign * speed, 0.0), PathKind.BOUNCE, extent)
        else:
            y = float(rng.uniform(-room, room))
            motion = Motion(_v(0.0, sign * speed, 0.0), PathKind.LINEAR)
        if kind == 2:
            height = float(rng.uniform(2.0, 3.0))
            obs.append(Cylinder(_v(x, y, height / 2), size, height, motion=motion))
        else:
            z = float(rng.uniform(0.8, 2.5))
            if kind == 0:
                obs.append(Sphere(_v(x, y, z), size, motion=motion))
            else:
                yaw = float(rng.uniform(-np.pi, np.pi))
                obs.append(Box(_v(x, y, z), _v(size, size, size), yaw=yaw, motion=motion))
    start = (0.0, 0.0, p.altitude)
    goal = (p.goal_distance, 0.0, p.altitude)
    return _finish(
        "Dynamic",
        p,
        start,
        goal,
        obs,
        (-2.0, -p.half_width, 0.0),
        (p.goal_distance + 2.0, p.half_width, p.ceiling),
    )


def crowd(rng: np.random.Generator, p: CrowdParams) -> ScenarioSpec:
    """People (floor-standing cylinders) walking back and forth across the path (+-y)."""
    n = int(round(p.density * (p.region_end - p.region_start) * 2 * p.half_width))
    people: list[Obstacle] = []
    for _ in range(n):
        r = float(rng.uniform(p.radius_min, p.radius_max))
        h = float(rng.uniform(p.height_min, p.height_max))
        x = float(rng.uniform(p.region_start, p.region_end))
        speed = float(rng.uniform(p.speed_min, p.speed_max))
        sign = _sign(rng)
        room = p.half_width - r
        extent = float(rng.uniform(p.min_extent, room))
        y = float(rng.uniform(-(room - extent), room - extent))
        motion = Motion(_v(0.0, sign * speed, 0.0), PathKind.BOUNCE, extent)
        people.append(Cylinder(_v(x, y, h / 2), r, h, motion=motion))
    start = (0.0, 0.0, p.altitude)
    goal = (p.goal_distance, 0.0, p.altitude)
    return _finish(
        "Crowd",
        p,
        start,
        goal,
        people,
        (-2.0, -p.half_width, 0.0),
        (p.goal_distance + 2.0, p.half_width, p.ceiling),
        n_requested=n,
    )


def _from_layout(name: str, layout: Callable[[np.random.Generator, object], Layout]):
    """A generator from a layout function (scenario modules such as `maze`), with the checks."""

    def build(rng: np.random.Generator, p) -> ScenarioSpec:
        lay = layout(rng, p)
        return _finish(
            name, p, lay.start, lay.goal, lay.obstacles, lay.bounds_min, lay.bounds_max, **lay.meta
        )

    build.__doc__ = layout.__doc__
    return build


@dataclass(frozen=True)
class ScenarioGenerator:
    """A registered scenario: `gen(rng, **params) -> ScenarioSpec`."""

    name: str
    params_cls: type
    build: Callable[[np.random.Generator, object], ScenarioSpec]
    doc: str = ""

    @property
    def default_params(self):
        """The default parameter dataclass instance."""
        return self.params_cls()

    def param_names(self) -> list[str]:
        return [f.name for f in dataclasses.fields(self.params_cls)]

    def make_params(self, **params):
        unknown = sorted(set(params) - set(self.param_names()))
        if unknown:
            raise ScenarioError(
                f"{self.name}: unknown parameter(s) {unknown}; valid: {self.param_names()}"
            )
        if issubclass(self.params_cls, _Params):  # frozen, validated: built once per value
            key = tuple((k, type(v), v) for k, v in sorted(params.items()))
            try:
                return _cached_params(self.params_cls, key)
            except TypeError:  # an unhashable value: build it (its validation will speak)
                pass
        return self.params_cls(**params)

    def __call__(self, rng: np.random.Generator | int, **params) -> ScenarioSpec:
        if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
            rng = np.random.default_rng(int(rng))
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
        p = self.make_params(**params)
        for _ in range(MAX_ATTEMPTS):
            try:
                return self.build(rng, p)
            except _Retry as e:
                reason = str(e)
        raise ScenarioError(
            f"{self.name}: no valid scene in {MAX_ATTEMPTS} draws with {p} (last: {reason})"
        )


@functools.lru_cache(maxsize=256)
def _cached_params(params_cls: type, key: tuple):
    """`params_cls(**params)` for the (name, type, value) triples `key` (every autoreset of
    a scenario asks for the same frozen parameters)."""
    return params_cls(**{k: v for k, _, v in key})


@functools.lru_cache(maxsize=256)
def _params_record(params) -> dict:
    """`dataclasses.asdict(params)`, once per parameter value (callers copy it)."""
    return dataclasses.asdict(params)


def _gen(name, params_cls, build) -> ScenarioGenerator:
    return ScenarioGenerator(name, params_cls, build, (params_cls.__doc__ or "").strip())


SCENARIOS: dict[str, ScenarioGenerator] = {
    g.name: g
    for g in (
        _gen("NarrowGap", NarrowGapParams, narrow_gap),
        _gen("Corridor", CorridorParams, corridor),
        _gen("Window", WindowParams, window),
        _gen("Forest", ForestParams, forest),
        _gen("Clutter", ClutterParams, clutter),
        _gen("BugTrap", BugTrapParams, bug_trap),
        _gen("Dynamic", DynamicParams, dynamic),
        _gen("Maze", MazeParams, _from_layout("Maze", maze_layout)),
        _gen("Rooms", RoomsParams, _from_layout("Rooms", rooms_layout)),
        _gen("Crowd", CrowdParams, crowd),
    )
}


def scenario_names() -> list[str]:
    """Names of the built-in scenarios, in registry order."""
    return list(SCENARIOS)


def static_scenario_names() -> list[str]:
    """Built-in scenarios whose obstacles never move (judged from the scenario built at seed 0)."""
    return [
        name
        for name in SCENARIOS
        if all(o.motion is None for o in make_scenario(name, np.random.default_rng(0)).obstacles)
    ]


def get_generator(name: str) -> ScenarioGenerator:
    """The registered generator `name`; unknown names raise ScenarioError listing them."""
    try:
        return SCENARIOS[name]
    except (KeyError, TypeError):
        raise ScenarioError(f"unknown scenario {name!r}; valid: {scenario_names()}") from None


def make_scenario(name: str, rng: np.random.Generator, **params) -> ScenarioSpec:
    """Generate built-in scenario `name` from `rng` with parameter overrides `params`."""
    return get_generator(name)(rng, **params)


def default_params(name: str):
    """The default parameter dataclass of scenario `name`."""
    return get_generator(name).default_params
