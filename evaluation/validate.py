"""Validation before the first episode: every scenario's parameters, every planner's overrides.

A sweep that fails on a typo should fail in a second, not as hundreds of error rows.

- Scenarios: each env is built once (`gym.make(id, **params)`, then closed), which runs
  the generator's parameter checks (an unknown or bad parameter raises
  `ScenarioError` naming it and listing the valid ones) and the env's own checks.
- Planners: each variant is built once with its overrides on the first scenario
  (`planners.make(name, env, **overrides)`), so an unknown key or a bad value is
  reported with the planner's own message, naming the label.

Both raise `SweepConfigError` (a ValueError) with every problem found, one per line.
"""

from __future__ import annotations

from collections.abc import Sequence

from evaluation.plugins import PluginError, ensure_planner, ensure_scenario
from evaluation.rollout import RolloutConfig, ScenarioRef


class SweepConfigError(ValueError):
    """One or more scenarios or planner variants of a sweep are invalid."""


def _message(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


def validate_scenarios(refs: Sequence[ScenarioRef]) -> None:
    """Build (and close) each scenario's env once; raise SweepConfigError listing failures."""
    import gymnasium as gym

    import sh_gym  # noqa: F401  (registers the ids)

    problems = []
    for ref in refs:
        try:
            ensure_scenario(ref.plugin)
            env = gym.make(ref.env_id, **ref.kwargs)
            env.close()
        except Exception as exc:  # any failure here would fail every episode
            problems.append(f"scenario {ref.label!r}: {_message(exc)}")
    if problems:
        raise SweepConfigError("\n".join(problems))


def validate_planners(
    variants: Sequence[tuple[str, str, RolloutConfig]], scenario: ScenarioRef
) -> None:
    """Build each (label, planner name, config) once on `scenario`'s env, then close it.

    Raises SweepConfigError listing every variant that cannot be built.
    """
    import gymnasium as gym

    import planners
    import sh_gym  # noqa: F401

    problems = []
    ensure_scenario(scenario.plugin)
    env = gym.make(scenario.env_id, **scenario.kwargs)
    try:
        env.reset(seed=0)
        for label, name, cfg in variants:
            try:
                ensure_planner(name)
                planner = planners.make(name, env, **cfg.planner_config)
            except PluginError as exc:
                problems.append(f"planner {label!r}: {exc}")
                continue
            except Exception as exc:  # the planner's own message names the bad key or value
                problems.append(
                    f"planner {label!r} ({name} with {cfg.planner_config}): {_message(exc)}"
                )
                continue
            close = getattr(planner, "close", None)
            if callable(close):
                close()
    finally:
        env.close()
    if problems:
        raise SweepConfigError("\n".join(problems))
