"""The planner registry: `planners.make(name, env, **config)`.

A planner factory takes the env (it reads only `env.unwrapped.planner_interface()`,
plain data) and keyword config, and returns an object with the stable-baselines3
signature `predict(observation, state=None, episode_start=None, deterministic=True)
-> (action, state)` and a `reset()` method.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

_REGISTRY: dict[str, Callable[..., Any] | str] = {}


def register(name: str, factory: Callable[..., Any] | str) -> None:
    """Register a factory (callable or "module:attr" string, imported lazily)."""
    if name in _REGISTRY:
        raise ValueError(f"planner {name!r} is already registered")
    _REGISTRY[name] = factory


def registered() -> list[str]:
    """Names of all registered planners, sorted."""
    return sorted(_REGISTRY)


def distinct() -> list[str]:
    """Registered names without aliases: the first name, sorted, of each distinct factory
    (so "all" in a sweep does not run `halfspace-mpc` and `ellipsoid-tangent` twice)."""
    seen: set[Any] = set()
    out = []
    for name in registered():
        key = _REGISTRY[name]
        if key not in seen:
            seen.add(key)
            out.append(name)
    return out


def make(name: str, env: Any, **config: Any) -> Any:
    """Build the planner registered as `name` for `env`."""
    try:
        factory = _REGISTRY[name]
    except KeyError:
        raise ValueError(
            f"unknown planner {name!r}; registered planners: {', '.join(registered())}"
        ) from None
    if isinstance(factory, str):
        module, _, attr = factory.partition(":")
        factory = getattr(importlib.import_module(module), attr)
    return factory(env, **config)
