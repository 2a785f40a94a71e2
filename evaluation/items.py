"""The CLI's planner and scenario items, resolved and checked (plug-ins included).

- Planner items `[LABEL=]NAME[:key=value...]` (`evaluation.variants`): NAME is a
  registered planner, an entry point of the group `sh_gym.planners`, or an import path
  `package.module:factory`; `all` is every registered planner (aliases once).
- Scenario items: a built-in (or registered plug-in) name with `:key=value`
  parameters, an import path `package.module:generator` followed by parameters, or a
  JSON file path (labelled by its stem). Labels must be distinct.

Both raise `ItemError` (a ValueError) with a message for the user.
"""

from __future__ import annotations

import dataclasses

from evaluation.rollout import ScenarioRef, resolve_scenario
from evaluation.variants import PlannerVariant


class ItemError(ValueError):
    """A planner or scenario item that cannot be resolved."""


def parse_planner_items(text: str | list) -> list[PlannerVariant]:
    """Planner items -> variants; every name registered, an entry point or importable."""
    import planners
    from evaluation.plugins import PluginError, ensure_planner, load_planner_plugins
    from evaluation.variants import PlannerVariant, VariantError, parse_variants

    load_planner_plugins()
    try:
        if isinstance(text, str) and text.strip() == "all":
            variants = [PlannerVariant(n, n) for n in planners.distinct()]  # aliases once
        else:
            variants = parse_variants(text)
    except VariantError as exc:
        raise ItemError(str(exc)) from None
    if not variants:
        raise ItemError(f"no planners given; registered: {', '.join(planners.registered())}")
    problems = []
    for v in variants:
        try:
            ensure_planner(v.name)
        except PluginError as exc:
            problems.append(str(exc))
    if problems:
        raise ItemError("\n".join(dict.fromkeys(problems)))
    return variants


def _plugin_item(item: str) -> tuple[str, str]:
    """("package.module:attr", rest) if `item` starts with an import path, else ("", item)."""
    from evaluation.variants import is_module_name
    from sh_gym.scenarios import scenario_names

    parts = item.split(":")
    if (
        len(parts) >= 2
        and is_module_name(parts[0])
        and parts[1].isidentifier()
        and parts[0] not in scenario_names()
    ):
        return f"{parts[0]}:{parts[1]}", ":".join(parts[2:])
    return "", item


def parse_scenario_items(text: str | list) -> list[ScenarioRef]:
    import gymnasium as gym

    import sh_gym  # noqa: F401  (registers the ids)
    from sh_gym.registration import import_generator
    from sh_gym.scenarios.types import ScenarioError

    items = text.split(",") if isinstance(text, str) else [str(t) for t in text]
    refs = []
    for item in (s.strip() for s in items):
        if not item:
            continue
        try:
            plugin, rest = _plugin_item(item)
            if plugin:
                gen = import_generator(plugin)
                ref = resolve_scenario(":".join(filter(None, [gen.name, rest])))
                ref = dataclasses.replace(ref, plugin=plugin)
            else:
                ref = resolve_scenario(item)
            gym.spec(ref.env_id)
        except ScenarioError as exc:
            raise ItemError(f"scenario {item!r}: {exc}") from None
        except gym.error.Error as exc:
            ids = sorted(
                i.split("/")[1].rsplit("-v", 1)[0] for i in gym.registry if i.startswith("ShGym/")
            )
            raise ItemError(f"scenario {item!r}: {exc}; built-in: {', '.join(ids)}") from None
        except ValueError as exc:
            raise ItemError(f"scenario {item!r}: {exc}") from None
        refs.append(ref)
    if not refs:
        raise ItemError("no scenarios given")
    labels = [r.label for r in refs]
    twice = sorted({x for x in labels if labels.count(x) > 1})
    if twice:
        raise ItemError(
            f"scenario label(s) {twice} given twice (JSON files are labelled by their stem); "
            "rename one of the files"
        )
    return refs
