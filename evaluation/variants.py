"""Labelled planner variants: `LABEL=NAME:key=value:key=value`, and their config hashes.

A sweep compares *variants*: a label (what the tables and rows call it), the planner
it is built from (a registered name such as `sh-mpc`, or an import path
`package.module:factory`) and overrides passed to the factory as keyword arguments
(`planners.make(name, env, **overrides)`; dotted keys such as `sh.order` select a
section of a nested planner config). The text syntax is the one of scenario
parameters::

    sh-mpc                               label "sh-mpc", no overrides
    L6=sh-mpc:sh.order=6:mpc.steps=6     label "L6"
    my_pkg.planners:make_pf              an import path; label "my_pkg.planners:make_pf"
    PF=my_pkg.planners:make_pf:gain=2    an import path with a label and an override

Values are parsed as int, float, true/false, none, else kept as strings. Labels may
not contain `,`, `=` or whitespace. The config hash (12 hex digits of SHA-256)
covers the planner, its overrides and the rollout settings that change results, so a
resumed sweep can refuse rows of a label that was run with another configuration.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

_LABEL_RE = re.compile(r"^[^\s,=]+$")


class VariantError(ValueError):
    """A malformed planner variant (label, name or override)."""


def parse_value(text: str) -> Any:
    """`key=value` value text -> int, float, bool, None or the string itself."""
    t = text.strip()
    for conv in (int, float):
        try:
            return conv(t)
        except ValueError:
            pass
    low = t.lower()
    if low in ("true", "false"):
        return low == "true"
    if low in ("none", "null"):
        return None
    return t


@dataclass(frozen=True)
class PlannerVariant:
    """One planner configuration in a sweep.

    label: the row label (unique in a sweep); name: a registered planner name or an
    import path `module:factory`; overrides: keyword config for the factory (keys may
    be dotted, e.g. `sh.order`).
    """

    label: str
    name: str
    overrides: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.label, str) or not _LABEL_RE.match(self.label or ""):
            raise VariantError(
                f"planner label {self.label!r} must be non-empty, without whitespace, ',' "
                "or '=' (an import path's ':' is allowed)"
            )
        if not isinstance(self.name, str) or not self.name.strip():
            raise VariantError(f"planner name of label {self.label!r} is empty")
        if not isinstance(self.overrides, Mapping) or not all(
            isinstance(k, str) and k for k in self.overrides
        ):
            raise VariantError(
                f"overrides of {self.label!r} must map non-empty string keys to values"
            )
        object.__setattr__(self, "overrides", dict(self.overrides))

    @property
    def is_import_path(self) -> bool:
        return ":" in self.name

    def text(self) -> str:
        """The variant in the command-line syntax (round-trips through `parse_variant`)."""
        head = self.name if self.label == self.name else f"{self.label}={self.name}"
        return ":".join([head, *(f"{k}={_value_text(v)}" for k, v in self.overrides.items())])


def _value_text(v: Any) -> str:
    return "none" if v is None else str(v).lower() if isinstance(v, bool) else str(v)


def is_module_name(text: str) -> bool:
    """Whether `text` is a dotted Python module name (`pkg.mod`), as in an import path."""
    return bool(text) and all(p.isidentifier() for p in text.split("."))


def parse_variant(text: str) -> PlannerVariant:
    """Parse one `[LABEL=]NAME[:key=value...]` item (see the module docstring)."""
    item = text.strip()
    if not item:
        raise VariantError("empty planner item")
    eq, colon = item.find("="), item.find(":")
    label = None
    if eq != -1 and (colon == -1 or eq < colon):
        label, item = item[:eq].strip(), item[eq + 1 :].strip()
    parts = [p.strip() for p in item.split(":")]
    name, rest = parts[0], parts[1:]
    if rest and "=" not in rest[0] and is_module_name(name) and rest[0].isidentifier():
        name, rest = f"{name}:{rest[0]}", rest[1:]  # module:attr, an import path
    if not name:
        raise VariantError(f"planner item {text!r} has no planner name")
    overrides: dict[str, Any] = {}
    for opt in rest:
        key, sep, value = opt.partition("=")
        key = key.strip()
        if not sep or not key:
            raise VariantError(
                f"planner option {opt!r} in {text!r} must be key=value (e.g. L6=sh-mpc:sh.order=6)"
            )
        if key in overrides:
            raise VariantError(f"planner option {key!r} given twice in {text!r}")
        overrides[key] = parse_value(value)
    return PlannerVariant(label if label is not None else name, name, overrides)


def parse_variants(text: str | Iterable[str]) -> list[PlannerVariant]:
    """A comma-separated list (or an iterable) of items -> variants, labels unique."""
    items = text.split(",") if isinstance(text, str) else list(text)
    out = [parse_variant(i) for i in items if str(i).strip()]
    check_unique(out)
    return out


def check_unique(variants: Iterable[PlannerVariant]) -> None:
    seen: dict[str, PlannerVariant] = {}
    for v in variants:
        if v.label in seen:
            raise VariantError(
                f"label {v.label!r} is given twice ({seen[v.label].text()!r} and {v.text()!r}); "
                "give each variant its own label, e.g. A=sh-mpc,B=sh-mpc:sh.order=6"
            )
        seen[v.label] = v


def config_hash(record: Mapping[str, Any]) -> str:
    """12 hex digits of SHA-256 over the canonical JSON of `record`."""
    canon = json.dumps(record, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(canon.encode("utf-8")).hexdigest()[:12]
