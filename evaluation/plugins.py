"""Planners and scenarios from outside the package, in this process and in every worker.

Planners come in three ways:

- `planners.register(name, factory)` (a callable or a "module:attr" string), the
  documented registration call;
- an entry point in the group `sh_gym.planners` of an installed package
  (`potential-field = "my_pkg.pf:make_pf"` under
  `[project.entry-points."sh_gym.planners"]`), registered under its name;
- an import path `package.module:factory` given as the planner name, registered
  under that path.

A factory has the signature `factory(env, **config) -> planner` (see
`planners.registry`). Scenario generators are loaded by `sh_gym.registration`
(group `sh_gym.scenarios`, or `package.module:generator`).

Worker processes (spawned) and Ray tasks start from a fresh interpreter, so
`ensure_planner` and `ensure_scenario` run again inside each episode function
before anything is built: an import path or an entry point resolves there exactly
as in the process that validated the sweep.
"""

from __future__ import annotations

import importlib
from importlib import metadata

PLANNER_GROUP = "sh_gym.planners"
_loaded_entry_points = False


class PluginError(ValueError):
    """A planner or scenario plug-in that cannot be found or imported."""


def load_planner_plugins() -> list[str]:
    """Register the `sh_gym.planners` entry points not yet registered (once per process)."""
    global _loaded_entry_points
    import planners

    names = []
    if not _loaded_entry_points:
        _loaded_entry_points = True
        for ep in metadata.entry_points(group=PLANNER_GROUP):
            if ep.name not in planners.registered():
                planners.register(ep.name, ep.value)  # a "module:attr" string: imported lazily
                names.append(ep.name)
    return names


def _import_attr(path: str):
    module, _, attr = path.partition(":")
    try:
        return getattr(importlib.import_module(module), attr)
    except (ImportError, AttributeError) as exc:
        raise PluginError(f"cannot import planner factory {path!r}: {exc}") from None


def ensure_planner(name: str) -> None:
    """Make `name` buildable by `planners.make` in this process, or raise PluginError."""
    import planners

    if name in planners.registered():
        return
    load_planner_plugins()
    if name in planners.registered():
        return
    if ":" in name:
        module, _, attr = name.partition(":")
        if not module or not attr or ":" in attr:
            raise PluginError(f"planner import path {name!r} must be 'package.module:factory'")
        if not callable(_import_attr(name)):
            raise PluginError(f"planner factory {name!r} is not callable")
        planners.register(name, name)
        return
    raise PluginError(
        f"unknown planner {name!r}; registered: {', '.join(planners.registered())}; "
        "or give an import path package.module:factory"
    )


def ensure_scenario(import_path: str) -> None:
    """Import and register the scenario generator at `import_path` ("" = nothing to do)."""
    if import_path:
        from sh_gym.registration import import_generator

        import_generator(import_path)
