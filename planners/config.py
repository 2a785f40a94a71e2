"""Nested, frozen planner configs: one default per knob, overrides by dotted keys, describe.

A planner config is a frozen dataclass made of sections (themselves frozen dataclasses:
`mpc`, `solver`, `sh`, `perception`, `local_goal`, `margins`, ...). Every leaf field is
declared with `knob(default, unit, doc)`, so its unit and one line of doc live beside
its one default, and `describe_config` reads them from there.

    build_config(SHMPCConfig, {"sh.order": 6, "mpc": {"horizon": 3.0}})
    describe_config(SHMPCConfig)  # [Knob(name="mpc.horizon", unit="s", default=2.0, ...)]

Overrides are a mapping of field names to values; a section takes a nested mapping or
dotted keys ("sh.order"), or a whole section object. An unknown key raises `ConfigError`
(a `ValueError`) listing the valid keys.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

__all__ = ["ConfigError", "Knob", "build_config", "describe_config", "knob", "section"]

_MISSING = dataclasses.MISSING


class ConfigError(ValueError):
    """A planner config override names no field, or gives a section a non-mapping."""


def knob(default: Any, unit: str, doc: str) -> Any:
    """A config field with its default, unit ("" for dimensionless, "-" for flags and
    choices) and a one-line doc, as `dataclasses.field` metadata."""
    return dataclasses.field(default=default, metadata={"unit": unit, "doc": doc})


def section(cls: type, doc: str, **preset: Any) -> Any:
    """A config field holding a section `cls` (built from its own defaults, or with the
    documented `preset` values for this planner)."""
    return dataclasses.field(
        default_factory=(lambda: cls(**preset)) if preset else cls,
        metadata={"unit": "section", "doc": doc, "section": cls},
    )


@dataclass(frozen=True)
class Knob:
    """One leaf of a config: dotted name, unit, default, one-line doc, type."""

    name: str
    unit: str
    default: Any
    doc: str
    type: str


def _fields(cls: type) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(cls) if f.init]


def _section_cls(f: dataclasses.Field) -> type | None:
    cls = f.metadata.get("section")
    if cls is not None:
        return cls
    if f.default is not _MISSING and dataclasses.is_dataclass(f.default):
        return type(f.default)
    return None


def _default(f: dataclasses.Field) -> Any:
    if f.default is not _MISSING:
        return f.default
    if f.default_factory is not _MISSING:
        return f.default_factory()
    return _MISSING


def valid_keys(cls: type, prefix: str = "") -> list[str]:
    """Every leaf's dotted name in `cls`, in declaration order."""
    out = []
    for f in _fields(cls):
        sub = _section_cls(f)
        if sub is None:
            out.append(prefix + f.name)
        else:
            out += valid_keys(sub, prefix + f.name + ".")
    return out


class _Dotted(dict):
    """Overrides that came from a dotted key ("a.b"): always a section's keys, never a
    dict-valued leaf (so "mpc.horizon.x" is an unknown key, not horizon={"x": ...})."""


def _nest(overrides: Mapping[str, Any]) -> dict[str, Any]:
    """{"a.b": 1, "a": {"c": 2}} -> {"a": {"b": 1, "c": 2}}."""
    out: dict[str, Any] = {}
    for key, value in overrides.items():
        head, _, rest = str(key).partition(".")
        if rest:
            value = _Dotted(_nest({rest: value}))
        if isinstance(value, Mapping) and isinstance(out.get(head), Mapping):
            merged = _Dotted(out[head]) if isinstance(out[head], _Dotted) else dict(out[head])
            merged.update(value)
            value = merged
        out[head] = value
    return out


def _unknown(cls: type, key: str, prefix: str, root: type) -> ConfigError:
    valid = valid_keys(root)
    leaf = key.rpartition(".")[2]
    near = [k for k in valid if k.rpartition(".")[2] == leaf or k.endswith("." + key)]
    hint = f" (did you mean {', '.join(near)}?)" if near else ""
    return ConfigError(
        f"unknown {root.__name__} key {prefix + key!r}{hint}; valid keys: {', '.join(valid)}"
    )


def build_config(cls: type, overrides: Mapping[str, Any] | None = None, base: Any = None) -> Any:
    """`cls` (or a copy of `base`) with `overrides` applied (see the module docstring)."""
    return _build(cls, _nest(dict(overrides or {})), base, "", cls)


def _build(cls: type, overrides: dict, base: Any, prefix: str, root: type) -> Any:
    names = {f.name: f for f in _fields(cls)}
    kwargs: dict[str, Any] = {}
    for key, value in overrides.items():
        f = names.get(key)
        if f is None:
            raise _unknown(cls, key, prefix, root)
        sub = _section_cls(f)
        if sub is None and isinstance(value, _Dotted):
            raise _unknown(cls, f"{key}.{next(iter(value))}", prefix, root)
        if sub is not None and isinstance(value, Mapping):
            current = getattr(base, key) if base is not None else _default(f)
            inner = dict(value) if isinstance(value, _Dotted) else _nest(value)
            value = _build(sub, inner, current, prefix + key + ".", root)
        elif sub is not None and not isinstance(value, sub):
            raise ConfigError(
                f"{prefix + key} is a section ({sub.__name__}): give a mapping of its keys "
                f"({', '.join(valid_keys(sub))}) or a {sub.__name__}, got {value!r}"
            )
        kwargs[key] = value
    if base is not None:
        return dataclasses.replace(base, **kwargs)
    return cls(**kwargs)


def describe_config(cls: type, prefix: str = "", base: Any = None) -> list[Knob]:
    """Every leaf field of `cls`: dotted name, unit, default (as built), doc, type."""
    out = []
    inst = cls() if base is None else base
    for f in _fields(cls):
        sub = _section_cls(f)
        value = getattr(inst, f.name)
        if sub is not None:
            out += describe_config(sub, prefix + f.name + ".", value)
            continue
        out.append(
            Knob(
                name=prefix + f.name,
                unit=str(f.metadata.get("unit", "")),
                default=getattr(value, "value", value),
                doc=str(f.metadata.get("doc", "")),
                type=str(f.type),
            )
        )
    return out
