"""The scaling benchmark's grid: which planners run where, at which levels of which axis.

Each axis varies one amount of work and holds the rest at the defaults:

- OBSTACLES: Forest and Clutter `density` levels (x = obstacle count of the scenario);
  every MPC planner variant (`Variant`, e.g. `ellipsoid-mpc@lidar`).
- RAYS: the lidar's Fibonacci ray count (`LidarConfig.n_rays`), SH planner.
- SH_ORDER: the SH degree L (planner config `sh.order`), SH planner.
- GAP: NarrowGap gap widths at each SH order (x = L; the smallest passable gap).
- HORIZON: MPC knots (`mpc.steps`) at a fixed horizon length (s) (`mpc.horizon`).

A `Cell` is one (axis, variant, level): one sweep directory under the output root,
`<out>/<axis>/<variant>/<level>/`, resumable like any sweep (`evaluation.sweep`). One
directory per level, because a sweep directory holds one config per planner name.
"""

from __future__ import annotations

import enum
import json
from dataclasses import dataclass, field
from typing import Any

from evaluation.gap_experiment import gap_label
from evaluation.results_io import safe_name
from evaluation.rollout import RolloutConfig, ScenarioRef, resolve_scenario
from evaluation.sweep import EpisodeSpec, episode_list


class ScalingError(ValueError):
    """A malformed scaling grid or variant (names the field and the valid values)."""


class Axis(str, enum.Enum):
    """What a cell's level varies (see the module docstring)."""

    OBSTACLES = "obstacles"
    RAYS = "rays"
    SH_ORDER = "sh_order"
    GAP = "gap"
    HORIZON = "horizon"


AXIS_NAMES = tuple(a.value for a in Axis)
# What the lidar-source suffix of a variant sets, per planner family.
SOURCE_SUFFIXES = ("oracle", "lidar")


@dataclass(frozen=True)
class Variant:
    """A planner run under its own label: a registered name plus keyword config.

    `parse_variant("ellipsoid-mpc@lidar")` is `ellipsoid-mpc` with
    `{"perception.kind": "lidar"}` (dotted planner-config keys, `planners.config`);
    a bare name is the registered planner with its defaults. `config` is JSON text, so the
    variant stays hashable and picklable.
    """

    label: str
    planner: str
    config_json: str = "{}"

    @property
    def config(self) -> dict[str, Any]:
        return json.loads(self.config_json)


def parse_variant(text: str) -> Variant:
    """ "name" or "name@source" (source in `SOURCE_SUFFIXES`: the ellipsoid planners'
    `perception.kind`)."""
    import planners

    name, sep, source = str(text).strip().partition("@")
    if name not in planners.registered():
        raise ScalingError(
            f"planner {name!r} in variant {text!r} is not registered; "
            f"registered: {', '.join(planners.registered())}"
        )
    if not sep:
        return Variant(name, name)
    if source not in SOURCE_SUFFIXES:
        raise ScalingError(
            f"variant {text!r}: source must be one of {', '.join(SOURCE_SUFFIXES)}, got {source!r}"
        )
    return Variant(f"{name}@{source}", name, json.dumps({"perception.kind": source}))


def _levels(name: str, values: Any, kind: type, minimum: float) -> tuple:
    out = tuple(kind(v) for v in values)
    if len(set(out)) != len(out) or any(not v >= minimum for v in out):
        raise ScalingError(f"ScalingGrid.{name} must be distinct values >= {minimum}, got {out}")
    return tuple(sorted(out))


@dataclass(frozen=True)
class ScalingGrid:
    """The levels of every axis (units: densities per m^2 (Forest) or m^3 (Clutter), rays,
    SH degree, knots, m for gaps, s for the horizon length), the seeds, the planners.

    obstacle_variants: variant texts (`parse_variant`) for the OBSTACLES axis: every
        registered MPC planner (`halfspace-mpc` is another name of `ellipsoid-tangent`;
        `sh-mpc-tracking-truth` reads the env's true obstacles, like the oracle source),
        each ellipsoid one with both obstacle sources. densities: scenario -> levels.
    sh_planner: the planner of the RAYS, SH_ORDER and GAP axes. horizon_variants: planners of
        the HORIZON axis. closed_loop_scenarios: where RAYS, SH_ORDER and HORIZON fly.
    gap_widths (m), gap_seeds: the GAP axis (NarrowGap, default box width).
    time_limit_s: cap on simulated time per episode (None: the scenario's own limit).
    env_steps, env_repeats: env-step timing (`evaluation.scaling.envstep`).
    env_backends: (backend, worlds per call) pairs timed on the env-step levels: the
        PyBullet env and the batched env (`sh_gym.batched`) at 1 and 64 worlds.
    """

    seeds: tuple[int, ...] = (0, 1, 2)
    obstacle_variants: tuple[str, ...] = (
        "sh-mpc",
        "sh-mpc-moving",
        "ellipsoid-mpc",
        "ellipsoid-mpc@lidar",
        "ellipsoid-disjunctive",
        "ellipsoid-disjunctive@lidar",
        "ellipsoid-tangent",
        "ellipsoid-tangent@lidar",
        "sfc-mpc",
        "sh-mpc-guided",
        "sh-mpc-static",
    )
    densities: tuple[tuple[str, tuple[float, ...]], ...] = (
        ("Forest", (0.05, 0.1, 0.2, 0.3, 0.45, 0.6)),
        ("Clutter", (0.02, 0.04, 0.08, 0.12, 0.18, 0.25)),
    )
    rays: tuple[int, ...] = (256, 512, 1024, 2048, 4096)
    sh_orders: tuple[int, ...] = (2, 3, 4, 6, 8, 10)
    horizon_steps: tuple[int, ...] = (4, 6, 8, 12, 16)
    horizon_s: float = 2.0
    sh_planner: str = "sh-mpc"
    horizon_variants: tuple[str, ...] = ("sh-mpc", "ellipsoid-mpc")
    closed_loop_scenarios: tuple[str, ...] = ("Forest", "NarrowGap")
    gap_widths: tuple[float, ...] = (0.5, 0.6, 0.7, 0.8, 0.9, 1.0)
    gap_seeds: tuple[int, ...] = (0, 1)
    time_limit_s: float | None = None
    env_steps: int = 200
    env_repeats: int = 3
    env_backends: tuple[tuple[str, int], ...] = (("pybullet", 1), ("batched", 1), ("batched", 64))

    def __post_init__(self) -> None:
        object.__setattr__(self, "seeds", _levels("seeds", self.seeds, int, 0))
        object.__setattr__(self, "gap_seeds", _levels("gap_seeds", self.gap_seeds, int, 0))
        object.__setattr__(self, "rays", _levels("rays", self.rays, int, 1))
        object.__setattr__(self, "sh_orders", _levels("sh_orders", self.sh_orders, int, 0))
        steps = _levels("horizon_steps", self.horizon_steps, int, 1)
        object.__setattr__(self, "horizon_steps", steps)
        object.__setattr__(self, "gap_widths", _levels("gap_widths", self.gap_widths, float, 1e-3))
        dens = tuple((str(s), _levels(f"densities[{s}]", v, float, 0.0)) for s, v in self.densities)
        object.__setattr__(self, "densities", dens)
        for name in ("obstacle_variants", "horizon_variants", "closed_loop_scenarios"):
            object.__setattr__(self, name, tuple(getattr(self, name)))
        for text in self.obstacle_variants + self.horizon_variants + (self.sh_planner,):
            parse_variant(text)  # raises ScalingError naming the planner
        if not self.horizon_s > 0:
            raise ScalingError(f"ScalingGrid.horizon_s must be > 0 s, got {self.horizon_s!r}")
        if self.time_limit_s is not None and not self.time_limit_s > 0:
            raise ScalingError(f"ScalingGrid.time_limit_s must be > 0 s, got {self.time_limit_s}")
        if self.env_steps < 1 or self.env_repeats < 1:
            raise ScalingError("ScalingGrid.env_steps and env_repeats must be >= 1")
        object.__setattr__(self, "env_backends", _env_backends(self.env_backends))


def _env_backends(pairs) -> tuple[tuple[str, int], ...]:
    from evaluation.scaling.envstep import EnvLevel

    out = []
    for pair in pairs:
        try:
            backend, worlds = pair
            EnvLevel("Forest", None, 1, str(backend), int(worlds))
        except (TypeError, ValueError) as exc:
            raise ScalingError(f"ScalingGrid.env_backends entry {pair!r}: {exc}") from None
        out.append((str(backend), int(worlds)))
    if len(set(out)) != len(out):
        raise ScalingError(f"ScalingGrid.env_backends has duplicates: {out}")
    return tuple(out)


def parse_env_backends(text: str) -> tuple[tuple[str, int], ...]:
    """ "pybullet,batched:1,batched:64" -> (("pybullet", 1), ("batched", 1), ("batched", 64))."""
    out = []
    for part in (p.strip() for p in str(text).split(",")):
        if not part:
            continue
        name, sep, worlds = part.partition(":")
        try:
            out.append((name, int(worlds) if sep else 1))
        except ValueError:
            raise ScalingError(
                f"--env-backends part {part!r} must be backend or backend:worlds"
            ) from None
    return _env_backends(out)


@dataclass(frozen=True)
class Cell:
    """One (axis, variant, level) of the grid: the episodes of one sweep directory.

    x: the level (density, rays, SH degree, knots); the OBSTACLES axis plots against the
    scenario's obstacle count instead, read from the trajectories. scenario: the scenario
    family ("Forest", ...), for grouping curves.
    """

    axis: Axis
    variant: Variant
    scenario: str
    x: float
    episodes: tuple[EpisodeSpec, ...] = field(repr=False)

    @property
    def directory(self) -> str:
        """Relative sweep directory: <axis>/<variant>/<scenario>_<level>."""
        level = f"{self.x:g}"
        return f"{self.axis.value}/{safe_name(self.variant.label)}/{self.scenario}_{level}"


def _config(grid: ScalingGrid, variant: Variant, extra: dict[str, Any]) -> RolloutConfig:
    return RolloutConfig(planner_config={**variant.config, **extra}, time_limit_s=grid.time_limit_s)


def _specs(variant: Variant, refs: list[ScenarioRef], seeds, cfg: RolloutConfig):
    return tuple(episode_list([variant.planner], refs, seeds, cfg))


def _lidar_ref(scenario: str, n_rays: int) -> ScenarioRef:
    from sh_gym.sim.lidar import LidarConfig

    base = resolve_scenario(scenario)
    kwargs = {**base.kwargs, "lidar": LidarConfig(n_rays=int(n_rays))}
    return ScenarioRef(base.label, base.env_id, kwargs)


def cells(grid: ScalingGrid, axes: tuple[Axis, ...] | None = None) -> list[Cell]:
    """Every cell of the grid on the chosen axes (all by default), axis by axis."""
    axes = tuple(Axis) if axes is None else tuple(Axis(a) for a in axes)
    out: list[Cell] = []
    sh = parse_variant(grid.sh_planner)
    for axis in axes:
        if axis is Axis.OBSTACLES:
            for text in grid.obstacle_variants:
                v = parse_variant(text)
                for scen, levels in grid.densities:
                    for d in levels:
                        ref = resolve_scenario(f"{scen}:density={d:g}")
                        specs = _specs(v, [ref], grid.seeds, _config(grid, v, {}))
                        out.append(Cell(axis, v, scen, d, specs))
        elif axis is Axis.RAYS:
            for scen in grid.closed_loop_scenarios:
                for n in grid.rays:
                    cfg = _config(grid, sh, {})
                    specs = _specs(sh, [_lidar_ref(scen, n)], grid.seeds, cfg)
                    out.append(Cell(axis, sh, scen, n, specs))
        elif axis is Axis.SH_ORDER:
            for scen in grid.closed_loop_scenarios:
                for order in grid.sh_orders:
                    cfg = _config(grid, sh, {"sh.order": order})
                    specs = _specs(sh, [resolve_scenario(scen)], grid.seeds, cfg)
                    out.append(Cell(axis, sh, scen, order, specs))
        elif axis is Axis.GAP:
            for order in grid.sh_orders:
                refs = [resolve_scenario(gap_label(g, 1.0)) for g in grid.gap_widths]
                cfg = _config(grid, sh, {"sh.order": order})
                out.append(
                    Cell(axis, sh, "NarrowGap", order, _specs(sh, refs, grid.gap_seeds, cfg))
                )
        elif axis is Axis.HORIZON:
            for text in grid.horizon_variants:
                v = parse_variant(text)
                for scen in grid.closed_loop_scenarios:
                    for n in grid.horizon_steps:
                        cfg = _config(grid, v, {"mpc.steps": n, "mpc.horizon": grid.horizon_s})
                        specs = _specs(v, [resolve_scenario(scen)], grid.seeds, cfg)
                        out.append(Cell(axis, v, scen, n, specs))
    return out


def parse_axes(text: str) -> tuple[Axis, ...]:
    """ "obstacles,rays" -> (Axis.OBSTACLES, Axis.RAYS); "all" -> every axis."""
    names = [t.strip() for t in str(text).split(",") if t.strip()]
    if names == ["all"]:
        return tuple(Axis)
    bad = [n for n in names if n not in AXIS_NAMES]
    if bad or not names:
        raise ScalingError(f"unknown axes {bad or text!r}; valid: all, {', '.join(AXIS_NAMES)}")
    return tuple(Axis(n) for n in names)


# A grid small enough for a test: two levels per axis, one seed, 2 s episodes.
TINY_GRID = ScalingGrid(
    seeds=(0,),
    obstacle_variants=("sh-mpc", "ellipsoid-mpc@lidar"),
    densities=(("Forest", (0.05, 0.2)),),
    rays=(256, 512),
    sh_orders=(2, 4),
    horizon_steps=(4, 6),
    horizon_variants=("sh-mpc",),
    closed_loop_scenarios=("Forest",),
    gap_widths=(0.9,),
    gap_seeds=(0,),
    time_limit_s=2.0,
    env_steps=5,
    env_repeats=1,
    env_backends=(("pybullet", 1), ("batched", 4)),
)
