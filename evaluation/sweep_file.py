"""Sweep files: a study's `sh-gym bench` options in TOML.

    scenarios = ["NarrowGap", "Forest"]      # or one comma-separated string
    seeds = "0-19"                           # or a list of integers
    out = "results/sh_order"
    workers = 1                              # any bench option, by its long name
    planners = "L6=sh-mpc:sh.order=6,sh-mpc" # items as on the command line, or tables:

    [[planners]]
    label = "L2"                             # optional (default: the name)
    name = "sh-mpc"                          # a registered name or package.module:factory
    overrides = { "sh.order" = 2 }           # or [planners.overrides] / sh = { order = 2 }

Keys are the bench options' long names with `_` for `-` (`episode_timeout`,
`time_limit`, ...); an unknown key raises `SweepFileError` listing the valid ones.
Nested override tables become dotted keys (`sh = {order = 2}` is `sh.order = 2`).
Options given on the command line win over the file.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

try:
    import tomllib
except ImportError:  # Python 3.10
    import tomli as tomllib

from evaluation.variants import PlannerVariant, VariantError, check_unique, parse_variants

SWEEP_KEYS = (
    "planners",
    "scenarios",
    "seeds",
    "out",
    "workers",
    "backend",
    "ray_address",
    "episode_timeout",
    "time_limit",
    "stuck_window",
    "stuck_progress",
    "planner_config",
    "no_plots",
)


class SweepFileError(ValueError):
    """A sweep file that cannot be read or holds an unknown or malformed entry."""


def flatten(d: dict, prefix: str = "") -> dict[str, Any]:
    """{"sh": {"order": 6}} -> {"sh.order": 6} (TOML tables to dotted override keys)."""
    out: dict[str, Any] = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def _variants(items: Any) -> list[PlannerVariant]:
    if isinstance(items, str):
        return parse_variants(items)
    if isinstance(items, list) and all(isinstance(t, str) for t in items):
        return parse_variants(items)
    if isinstance(items, list) and all(isinstance(t, dict) for t in items):
        out = []
        for t in items:
            bad = sorted(set(t) - {"label", "name", "overrides"})
            if bad or "name" not in t:
                raise VariantError(
                    f"[[planners]] entry {t} needs 'name' and may have 'label' and "
                    f"'overrides' (unknown: {bad})"
                )
            out.append(
                PlannerVariant(
                    t.get("label", t["name"]), t["name"], flatten(t.get("overrides", {}))
                )
            )
        check_unique(out)
        return out
    raise VariantError(
        "'planners' must be a string, a list of strings, or [[planners]] tables with name, "
        "label and overrides"
    )


def load_sweep_file(path: str | os.PathLike) -> tuple[dict[str, Any], list[PlannerVariant] | None]:
    """(bench options by dest name, planner variants or None) from a TOML sweep file."""
    path = Path(path)
    where = f"sweep file {str(path)!r}"
    try:
        doc = tomllib.loads(path.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise SweepFileError(f"{where}: {exc}") from None
    unknown = sorted(set(doc) - set(SWEEP_KEYS))
    if unknown:
        raise SweepFileError(f"{where}: unknown key(s) {unknown}; valid: {list(SWEEP_KEYS)}")
    options: dict[str, Any] = {}
    for key, value in doc.items():
        if key == "planners":
            continue
        if key == "out":
            value = Path(value)
        elif key == "planner_config" and isinstance(value, dict):
            value = json.dumps(value)
        elif key in ("scenarios", "seeds") and isinstance(value, list):
            value = ",".join(str(v) for v in value)
        options[key] = value
    variants = None
    if "planners" in doc:
        try:
            variants = _variants(doc["planners"])
        except VariantError as exc:
            raise SweepFileError(f"{where}: {exc}") from None
        options["planners"] = ",".join(v.label for v in variants)
    return options, variants
