"""The planner registry: `planners.make(name, env, **overrides)` and `planners.describe(name)`.

A planner factory takes the env (it reads only `env.unwrapped.planner_interface()`,
plain data, and works on a fresh env, before `reset()`) and returns a `planners.Planner`
(the stable-baselines3 signature `predict(observation, state=None, episode_start=None,
deterministic=True) -> (action, state)`; `reset()` and `last_record` optional).

A planner registered with a config class (a nested frozen dataclass, `planners.config`)
gets its config built here from the registered preset and the caller's overrides (nested
dicts or dotted keys: `make("sh-mpc", env, **{"sh.order": 6})` or `sh={"order": 6}`); an
unknown key raises `planners.config.ConfigError` (a `ValueError`) listing the valid ones.
A planner registered without one (the RL policies) gets the keyword arguments as they are.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

from planners.config import Knob, build_config, describe_config


@dataclass(frozen=True)
class _Entry:
    factory: Callable[..., Any] | str
    config: type | str | None = None
    preset: Mapping[str, Any] = field(default_factory=dict)
    doc: str = ""


_REGISTRY: dict[str, _Entry] = {}


def _load(ref: Any) -> Any:
    if isinstance(ref, str):
        module, _, attr = ref.partition(":")
        return getattr(importlib.import_module(module), attr)
    return ref


def register(
    name: str,
    factory: Callable[..., Any] | str,
    config: type | str | None = None,
    preset: Mapping[str, Any] | None = None,
    doc: str = "",
) -> None:
    """Register a factory (callable or "module:attr" string, imported lazily).

    config: the planner's config class (or "module:attr"); the factory is then called as
    `factory(env, config_instance)`. preset: documented overrides this registered variant
    applies before the caller's (e.g. sh-mpc-moving's {"moving.speed": 0.8}).
    """
    if name in _REGISTRY:
        raise ValueError(f"planner {name!r} is already registered")
    _REGISTRY[name] = _Entry(factory, config, dict(preset or {}), doc)


def registered() -> list[str]:
    """Names of all registered planners, sorted."""
    return sorted(_REGISTRY)


def distinct() -> list[str]:
    """Registered names without aliases: the first name, sorted, of each distinct factory
    and preset (so "all" in a sweep does not run `halfspace-mpc` and `ellipsoid-tangent`
    twice)."""
    seen: set[Any] = set()
    out = []
    for name in registered():
        e = _REGISTRY[name]
        key = (e.factory, e.config, tuple(sorted(e.preset.items())))
        if key not in seen:
            seen.add(key)
            out.append(name)
    return out


def _entry(name: str) -> _Entry:
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown planner {name!r}; registered planners: {', '.join(registered())}"
        ) from None


def config_of(name: str, **overrides: Any) -> Any:
    """The config `make(name, env, **overrides)` would build (None for planners without a
    config class); raises `ConfigError` for an unknown key."""
    e = _entry(name)
    if e.config is None:
        return None
    cls = _load(e.config)
    base = build_config(cls, e.preset)
    return build_config(cls, overrides, base=base)


def make(name: str, env: Any, **overrides: Any) -> Any:
    """Build the planner registered as `name` for `env` (fresh or reset)."""
    e = _entry(name)
    factory = _load(e.factory)
    if e.config is None:
        return factory(env, **overrides)
    return factory(env, config_of(name, **overrides))


def describe(name: str) -> list[Knob]:
    """Every config field of planner `name`: dotted name, unit, default (with the
    registered preset applied), one line of doc, type. [] for a planner without one."""
    e = _entry(name)
    if e.config is None:
        return []
    cls = _load(e.config)
    return describe_config(cls, base=config_of(name))
