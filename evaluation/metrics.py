"""Per-episode metrics, the episodes.csv schema, and the statistics the reports use.

Units: metres, seconds, milliseconds (for planning times). The metrics are computed
from the per-step arrays a rollout records (see `evaluation.rollout`), so they can
be recomputed from a saved trajectory without rerunning anything.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

# A row's identity: `label` names the planner variant (the planner's name when no label
# is given); `planner` is the registered name or import path it was built from, and
# `config_hash` a digest of everything that configures the episode (see evaluation.variants).
KEY_COLUMNS: tuple[str, ...] = ("label", "scenario", "seed")
ID_COLUMNS: tuple[str, ...] = ("planner", "config_hash")
# Columns added after files were written without them, with the value an old row reads as.
ADDED_COLUMNS: dict[str, str] = {"region_violations": "0", "min_region_margin_m": ""}


def _metric(default: Any) -> Any:
    """A field of our metrics (`METRIC_COLUMNS`, in the order the issue names them)."""
    return field(default=default, metadata={"column": "metric"})


def _field_metric() -> Any:
    """A field of the field's metrics (AvoidBench, Yu et al. 2022; `evaluation.field_metrics`,
    docs/metrics.md): per episode, then per scenario and seed (`FIELD_COLUMNS`)."""
    return field(default=math.nan, metadata={"column": "field"})


@dataclass(frozen=True)
class StuckRule:
    """When an episode counts as `stuck` (the freezing the paper describes).

    Stuck at time t if the best distance to the goal reached by t improved by less
    than `min_progress_m` over the last `window_s` seconds. With
    `stop_episode=True` the rollout ends the episode there (it saves compute; a
    frozen planner rarely recovers). Units: seconds, metres.
    """

    window_s: float = 10.0
    min_progress_m: float = 0.1
    stop_episode: bool = True

    def __post_init__(self) -> None:
        if not (self.window_s > 0 and math.isfinite(self.window_s)):
            raise ValueError(f"StuckRule.window_s must be positive, got {self.window_s!r}")
        if not (self.min_progress_m >= 0 and math.isfinite(self.min_progress_m)):
            raise ValueError(f"StuckRule.min_progress_m must be >= 0, got {self.min_progress_m!r}")


@dataclass
class EpisodeResult:
    """One episode's row in episodes.csv, plus its per-step trajectory.

    Float metrics are NaN where undefined (time_to_goal_s of a failed episode; all
    metrics of an episode with an `error`). `trajectory` holds the arrays written
    to the episode's .npz (not a CSV column). `label` defaults to `planner`; the
    field metrics (`FIELD_COLUMNS`) are filled in by the sweep's recorder
    (`evaluation.field_metrics.add_field_metrics`), from the trajectory.
    """

    planner: str
    scenario: str
    seed: int
    label: str = ""
    config_hash: str = ""
    success: bool = _metric(False)
    collision: bool = _metric(False)
    timeout: bool = _metric(False)
    stuck: bool = _metric(False)
    steps: int = _metric(0)
    time_to_goal_s: float = _metric(math.nan)
    path_length_m: float = _metric(math.nan)
    min_clearance_m: float = _metric(math.nan)
    mean_speed_mps: float = _metric(math.nan)
    plan_ms_p50: float = _metric(math.nan)
    plan_ms_p95: float = _metric(math.nan)
    plan_ms_max: float = _metric(math.nan)
    solver_failures: int = _metric(0)
    fallbacks: int = _metric(0)
    # the safety monitor (the planner's step record `monitor_violation` / `monitor_margin`):
    # steps whose flown position lay outside the region its command was planned in, and the
    # smallest margin (m) inside it
    region_violations: int = _metric(0)
    min_region_margin_m: float = _metric(math.nan)
    plan_ms_mean: float = _field_metric()
    shortest_path_m: float = _field_metric()
    optimality_factor: float = _field_metric()
    mission_progress: float = _field_metric()
    avg_goal_velocity_mps: float = _field_metric()
    relative_gap: float = _field_metric()
    traversability: float = _field_metric()
    # empty for a normal episode; otherwise why the episode has no metrics (planner raised,
    # wall-clock timeout, worker died, ...) or, when the planner caught an exception of its
    # own and flew on (its step record's `error`), which one: "planner error at step k
    # (n steps): Type: message at file:line in function"
    error: str = ""
    trajectory: dict[str, Any] = field(default_factory=dict, repr=False, compare=False)
    frames: list = field(default_factory=list, repr=False, compare=False)  # RGB, if rendered

    def __post_init__(self) -> None:
        if not self.label:
            self.label = self.planner

    @classmethod
    def failed(
        cls, planner: str, scenario: str, seed: int, error: str, label: str = ""
    ) -> EpisodeResult:
        """A row for an episode that produced no metrics; `error` says why."""
        return cls(
            planner=planner, scenario=scenario, seed=int(seed), error=error or "error", label=label
        )

    @property
    def key(self) -> tuple[str, str, int]:
        """(label, scenario, seed): what identifies the row in episodes.csv."""
        return (self.label, self.scenario, int(self.seed))

    def row(self) -> dict[str, Any]:
        """The CSV row (column -> value), without the trajectory."""
        return {c: getattr(self, c) for c in CSV_COLUMNS}


# The schema, from EpisodeResult's fields (one place): the column groups in CSV order, and
# each column's type for parsing.
_ROW_FIELDS = [f for f in fields(EpisodeResult) if f.name not in ("trajectory", "frames")]
METRIC_COLUMNS: tuple[str, ...] = tuple(
    f.name for f in _ROW_FIELDS if f.metadata.get("column") == "metric"
)
FIELD_COLUMNS: tuple[str, ...] = tuple(
    f.name for f in _ROW_FIELDS if f.metadata.get("column") == "field"
)
CSV_COLUMNS: tuple[str, ...] = (
    KEY_COLUMNS + ID_COLUMNS + METRIC_COLUMNS + FIELD_COLUMNS + ("error",)
)
assert sorted(CSV_COLUMNS) == sorted(f.name for f in _ROW_FIELDS), "a field has no column group"
BOOL_COLUMNS = frozenset(f.name for f in _ROW_FIELDS if f.type == "bool")
INT_COLUMNS = frozenset(f.name for f in _ROW_FIELDS if f.type == "int")
TEXT_COLUMNS = frozenset(f.name for f in _ROW_FIELDS if f.type == "str")


def format_value(value: Any) -> str:
    """CSV text for one value: booleans as 0/1, NaN as empty, floats with 6 significant digits
    after the decimal point trimmed (enough for ms and mm; keeps files diffable)."""
    if isinstance(value, (bool, np.bool_)):
        return "1" if value else "0"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    if isinstance(value, (float, np.floating)):
        v = float(value)
        if not math.isfinite(v):
            return "" if math.isnan(v) else ("inf" if v > 0 else "-inf")
        return f"{v:.6g}"
    # one line per row: the error text must not break the CSV into lines
    return " ".join(str(value).split())


def parse_value(column: str, text: str) -> Any:
    """Inverse of `format_value` for a column of the schema."""
    if column in BOOL_COLUMNS:
        return text == "1"
    if column in INT_COLUMNS:
        return int(text) if text else 0
    if column in TEXT_COLUMNS:
        return text
    return float(text) if text else math.nan


def path_length(positions: np.ndarray) -> float:
    """Sum of segment lengths (m) of a (T, 3) position sequence."""
    p = np.asarray(positions, dtype=float)
    if len(p) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def stuck_step(distances: np.ndarray, dt: float, rule: StuckRule) -> int | None:
    """First step index at which `rule` declares the episode stuck, or None.

    `distances[i]` is the distance to the goal (m) after step i; `dt` the decision
    period (s). Progress is measured on the running minimum, so oscillating does
    not count as progress.
    """
    d = np.minimum.accumulate(np.asarray(distances, dtype=float))
    lag = int(math.ceil(rule.window_s / dt))
    if len(d) <= lag:
        return None
    gained = d[:-lag] - d[lag:]  # progress over the window ending at i + lag
    idx = np.flatnonzero(gained < rule.min_progress_m)
    return int(idx[0] + lag) if len(idx) else None


def plan_time_stats(plan_ms: np.ndarray) -> tuple[float, float, float]:
    """(p50, p95, max) of per-step planning times in ms; NaN for an empty array."""
    t = np.asarray(plan_ms, dtype=float)
    if t.size == 0:
        return (math.nan, math.nan, math.nan)
    p50, p95 = np.percentile(t, [50, 95])
    return (float(p50), float(p95), float(t.max()))


def wilson_interval(successes: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """Wilson score interval for a binomial proportion (default 95 %).

    Returns (low, high) in [0, 1]; (0, 1) when n == 0. Unlike the normal
    approximation it stays inside [0, 1] and is sensible at 0/n and n/n.
    """
    if n < 0 or not (0 <= successes <= n):
        raise ValueError(f"need 0 <= successes <= n, got successes={successes}, n={n}")
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)  # exact ends: no rounding
    hi = 1.0 if successes == n else min(1.0, centre + half)
    return (lo, hi)
