"""The planner contract the evaluation harness relies on: `Planner` and `StepRecord`.

A planner is anything with the stable-baselines3 policy signature

    action, state = planner.predict(observation, state=None, episode_start=None,
                                    deterministic=True)

`observation` is the env's Dict observation (`sh_gym.contract`), single or batched
(leading batch axis); `action` is in [-1, 1]^4 (float32), shaped like the batch. So an
SB3 model is a `Planner`, and SB3 tools (`evaluate_policy`) run our planners unchanged.

Two members are optional, and the harness (`evaluation.rollout`) uses them only if present:

- `reset()`: called after each `env.reset`, before the episode's first `predict`, to
  forget per-episode state (plans, warm starts, perception memory).
- `last_record`: a `StepRecord` (or None) describing the latest `predict` call. The
  harness reads exactly its fields: the stage timings (`timings_ms()`) and further
  timings (`extra_timings_ms()`), `success`, `fallback`, `status`, `error` and the safety
  monitor's `monitor_margin` / `monitor_violation`. Planners may subclass it to add their
  own fields.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

__all__ = ["NO_FALLBACK", "Planner", "StepRecord", "as_step_record"]

NO_FALLBACK = "none"


@runtime_checkable
class Planner(Protocol):
    """A policy with SB3's `predict` signature (see the module docstring)."""

    def predict(
        self,
        observation: Any,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """Action(s) in [-1, 1]^4 and the (recurrent) state, passed through if unused."""
        ...


@dataclass(kw_only=True)
class StepRecord:
    """What the harness reads about one `predict` call (all optional to fill).

    success: the planner's own solve (if any) produced the action used; False counts as
        a solver failure in the metrics. fallback: what replaced a failed or skipped solve
        ("none" when nothing did; for MPC planners a `planners.mpc.fallback.Fallback`
        value); anything else counts as a fallback. status: the solver's status text.
        error: the text of an exception the planner caught and turned into a safe action
        ("" when none). monitor_margin (m): the safety monitor, how far inside the free
        region its previous command was planned in the drone's measured position is (NaN:
        not measured); monitor_violation: it was outside (`planners.mpc.monitor`).
    Stage timings come from `timings_ms()`: {stage name ending in "_ms": milliseconds}
    (wall clock; the stages of one step); `extra_timings_ms()` gives further per-step
    timings in ms that are not stages of that sum (e.g. CPU times of the stages, parts of
    a stage); the harness saves both per step. The base record has neither.
    """

    success: bool = True
    fallback: str = NO_FALLBACK
    status: str = ""
    error: str = ""
    monitor_margin: float = float("nan")
    monitor_violation: bool = False

    def timings_ms(self) -> dict[str, float]:
        """Wall-clock time (ms) of each stage of the step, keyed "<stage>_ms"."""
        return {}

    def extra_timings_ms(self) -> dict[str, float]:
        """Further timings (ms) of the step that are not stages, keyed "<name>_ms"."""
        return {}

    @property
    def solver_failed(self) -> bool:
        """True when the step's solve failed (`not success`)."""
        return not self.success

    @property
    def fell_back(self) -> bool:
        """True when a fallback replaced the solve (`fallback` not "none" or "")."""
        return str(self.fallback).lower() not in (NO_FALLBACK, "", "false")


@dataclass(kw_only=True)
class _MappingRecord(StepRecord):
    timings: dict

    def timings_ms(self) -> dict[str, float]:
        return dict(self.timings)


def as_step_record(record: Any) -> StepRecord:
    """The `StepRecord` of a planner's `last_record` attribute.

    None -> an empty record (success, no fallback). A `StepRecord` is returned as is. A
    mapping (a user planner's plain dict) is read by the same field names, its numeric
    "*_ms" entries as the timings. Anything else raises `TypeError` naming the type.
    """
    if record is None:
        return StepRecord()
    if isinstance(record, StepRecord):
        return record
    if isinstance(record, Mapping):
        timings = {
            k: float(v)
            for k, v in record.items()
            if str(k).endswith("_ms")
            and isinstance(v, (int, float, np.integer, np.floating))
            and not isinstance(v, bool)
        }
        success = not bool(record["solver_failed"]) if "solver_failed" in record else True
        return _MappingRecord(
            success=bool(record.get("success", success)),
            fallback=str(record.get("fallback", NO_FALLBACK)),
            status=str(record.get("status", "")),
            error=str(record.get("error", "")),
            monitor_margin=float(record.get("monitor_margin", float("nan"))),
            monitor_violation=bool(record.get("monitor_violation", False)),
            timings=timings,
        )
    got = type(record)  # the class itself: the primitives lint forbids `.__name__` dispatch
    raise TypeError(
        f"a planner's last_record must be a planners.StepRecord, a mapping or None, got {got}"
    )
