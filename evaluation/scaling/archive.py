"""Rows of an earlier scaling run kept beside a new one: `archived_levels`, `merge`.

A scaling report is drawn from the trajectories of its run directory. Curves measured in
an earlier run whose directory is gone survive only as its `levels.csv`; `merge` adds
those curves (one (axis, variant, scenario) each) to the new run's rows, but only curves
the new run has no level of, so no curve mixes two runs (two commits, two loads). Every
row carries `source`: "this run", or the label given for the archive (e.g. its commit).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import Any

# levels.csv columns that hold text or integers (the rest are floats; "" is NaN)
_TEXT = ("axis", "variant", "scenario", "source")
_INT = ("episodes", "errors", "success", "collision", "stuck", "steps")
THIS_RUN = "this run"


def archived_levels(path: str | Path, label: str) -> list[dict[str, Any]]:
    """The rows of a `levels.csv` written by `evaluation.scaling.report`, typed as
    `analysis.level_rows` returns them, each with `source` = `label` unless it has one."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"archived levels file {path} not found")
    out = []
    with open(path, newline="") as fh:
        for raw in csv.DictReader(fh):
            row: dict[str, Any] = {}
            for k, v in raw.items():
                if k in _TEXT:
                    row[k] = v
                elif k in _INT:
                    row[k] = int(float(v)) if v else 0
                else:
                    row[k] = float(v) if v else math.nan
            row["source"] = row.get("source") or label
            out.append(row)
    return out


def merge(current: list[dict[str, Any]], archived: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """`current` (tagged "this run") plus the archived curves it has no level of."""
    now = [{**r, "source": r.get("source") or THIS_RUN} for r in current]
    have = {(r["axis"], r["variant"], r["scenario"]) for r in now}
    return now + [r for r in archived if (r["axis"], r["variant"], r["scenario"]) not in have]
