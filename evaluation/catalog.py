"""What `sh-gym list` and `sh-gym validate` print: planners, scenarios, a scenario check.

- `describe_planners()`: every registered planner (built-in, entry point, registered
  by a call) with one line from its factory's module docstring; aliases are marked.
- `describe_scenarios()`: every registered generator with its parameters and their
  defaults, then the bundled example files.
- `validate_scenario_file(path)`: loads a scenario (JSON file, or a built-in name with
  `:key=value` parameters and a seed), prints what it holds and its reference (shortest
  path, narrowest passage, traversability; `evaluation.shortest_path`), and writes a
  top and side preview PNG with the shortest path drawn.
"""

from __future__ import annotations

import dataclasses
import importlib
from pathlib import Path


def _first_line(doc: str | None) -> str:
    for line in (doc or "").strip().splitlines():
        if line.strip():
            return line.strip()
    return ""


def _planner_line(entry) -> str:
    """The registered doc, else the first docstring line of the factory's module."""
    if getattr(entry, "doc", ""):
        return _first_line(entry.doc)
    factory = getattr(entry, "factory", entry)
    if isinstance(factory, str):
        module = factory.partition(":")[0]
        try:
            return _first_line(importlib.import_module(module).__doc__)
        except ImportError as exc:
            return f"(cannot import {module}: {exc})"
    mod = importlib.import_module(factory.__module__) if hasattr(factory, "__module__") else None
    return _first_line(factory.__doc__) or _first_line(getattr(mod, "__doc__", ""))


def _key(entry) -> tuple:
    preset = tuple(sorted(getattr(entry, "preset", {}).items()))
    return (getattr(entry, "factory", entry), getattr(entry, "config", None), preset)


def describe_planners() -> str:
    """One line per registered planner (aliases and presets marked, knob counts)."""
    import planners
    from planners.registry import _REGISTRY

    first: dict[tuple, str] = {}
    names = planners.registered()
    lines = ["Planners (sh-gym bench --planners [LABEL=]NAME[:key=value...]):"]
    width = max(len(n) for n in names)
    for name in names:
        entry = _REGISTRY[name]
        key = _key(entry)
        if key in first:
            lines.append(f"  {name:<{width}}  alias of {first[key]}")
            continue
        first[key] = name
        line = _planner_line(entry)
        preset = getattr(entry, "preset", {})
        if preset:
            line += f" Preset: {dict(preset)}."
        try:
            n = len(planners.describe(name))
        except Exception as exc:  # an optional stack (torch) missing: say so, go on
            n, line = 0, line + f" ({type(exc).__name__}: {exc})"
        if n:
            line += f" [{n} knobs: sh-gym list {name}]"
        lines.append(f"  {name:<{width}}  {line}")
    lines.append("  (or an import path package.module:factory; entry point group sh_gym.planners)")
    return "\n".join(lines)


def describe_planner(name: str) -> str:
    """Every config knob of planner `name`: dotted key, default, unit, one line of doc."""
    import planners

    knobs = planners.describe(name)
    if not knobs:
        return f"{name}: no config knobs (keyword arguments go to its factory as they are)"
    width = max(len(k.name) for k in knobs)
    lines = [f"{name}: override as {name}:KEY=VALUE (e.g. L=...:{knobs[0].name}=...)"]
    for k in knobs:
        unit = f" {k.unit}" if k.unit else ""
        lines.append(f"  {k.name:<{width}}  = {k.default!r}{unit}  {k.doc}")
    return "\n".join(lines)


def describe_scenarios() -> str:
    """Every registered scenario generator with its parameters and defaults; bundled files."""
    from sh_gym.scenarios import SCENARIOS, bundled_scenarios

    lines = ["Scenarios (sh-gym bench --scenarios NAME[:key=value...]):"]
    for name, gen in SCENARIOS.items():
        lines.append(f"  {name}: {_first_line(gen.doc)}")
        params = [
            f"{f.name}={getattr(gen.default_params, f.name)!r}"
            for f in dataclasses.fields(gen.params_cls)
        ]
        lines.append("      " + ", ".join(params))
    files = bundled_scenarios()
    if files:
        lines.append("Bundled scenario files (pass the path; labelled by the stem):")
        lines.extend(f"  {p}" for p in files.values())
    lines.append("  (or package.module:generator; entry point group sh_gym.scenarios)")
    return "\n".join(lines)


def _load(spec_text: str, seed: int):
    import numpy as np

    from evaluation.rollout import resolve_scenario
    from sh_gym.scenarios import load_scenario, make_scenario
    from sh_gym.scenarios.types import ScenarioError

    if spec_text.lower().endswith(".json") or Path(spec_text).is_file():
        return load_scenario(spec_text), Path(spec_text).stem
    ref = resolve_scenario(spec_text)
    name = ref.env_id.split("/")[-1].rsplit("-v", 1)[0]
    try:
        return make_scenario(name, np.random.default_rng(seed), **ref.kwargs), f"{name}_{seed}"
    except ScenarioError:
        raise
    except TypeError as exc:
        raise ScenarioError(f"scenario {spec_text!r}: {exc}") from None


def validate_scenario_file(
    spec_text: str,
    out: str | Path | None = None,
    seed: int = 0,
    resolution_m: float | None = None,
    agent_radius: float = 0.2,
) -> str:
    """Check a scenario and write its preview PNG; returns the text report.

    Raises `ScenarioError` (a ValueError) naming the field if the scenario is invalid.
    `agent_radius` (m) is the drone's (0.2 m, the env's default airframe).
    """
    from evaluation.shortest_path import GridConfig, compute_reference
    from sh_gym.plotting import plot_episode

    spec, stem = _load(str(spec_text), seed)
    grid = GridConfig() if resolution_m is None else GridConfig(resolution_m=resolution_m)
    ref = compute_reference(
        spec.obstacles,
        spec.start_position,
        spec.goal_position,
        spec.bounds_min,
        spec.bounds_max,
        agent_radius,
        grid,
    )
    out_path = Path(out) if out is not None else Path(f"{stem}_preview.png")
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig = plot_episode(
        spec, ref.path, None, agent_radius=agent_radius, title=f"{spec.name}: shortest path"
    )
    fig.savefig(out_path, dpi=100)
    moving = sum(o.motion is not None for o in spec.obstacles)
    lines = [
        f"{spec_text}: valid scenario {spec.name!r}",
        f"  obstacles: {len(spec.obstacles)} ({moving} moving)",
        f"  bounds: {list(spec.bounds_min)} .. {list(spec.bounds_max)} m",
        f"  start {list(spec.start_position)}, goal {list(spec.goal_position)} "
        f"(tolerance {spec.goal_tolerance} m), time limit {spec.time_limit} s",
        f"  shortest path for r = {agent_radius} m: {ref.length_m:.3f} m "
        f"(grid {grid.resolution_m} m, static obstacles)",
        f"  narrowest passage: {ref.gap_m:.3f} m (relative gap {ref.relative_gap:.2f}), "
        f"traversability {ref.traversability:.2f}",
        f"  preview (top and side): {out_path}",
    ]
    return "\n".join(lines)
