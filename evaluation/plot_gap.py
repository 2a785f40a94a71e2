"""`success_vs_gap.png`: success rate against relative gap size, all scenarios, every planner.

Each episode has its scenario's relative gap (narrowest passage a route must pass /
agent diameter; `evaluation.shortest_path`). Episodes are pooled over scenarios and
binned by relative gap (bin edges at `BIN_EDGES`, open-ended at both ends); each
planner label gets its success rate per bin with a 95 % Wilson interval, drawn at
the bin's median gap. Episodes with an error count as failures; episodes without a
reference (no trajectory) are left out.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from evaluation.metrics import wilson_interval  # noqa: E402

BIN_EDGES = (1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 6.0, 10.0)


def gap_bins(rows: list[dict[str, Any]], label: str) -> list[tuple[float, int, int]]:
    """(median relative gap, episodes, successes) per non-empty bin for `label`."""
    sel = [r for r in rows if r["label"] == label and math.isfinite(r["relative_gap"])]
    if not sel:
        return []
    gaps = np.array([r["relative_gap"] for r in sel])
    idx = np.digitize(gaps, BIN_EDGES)
    ok = np.array([bool(r["success"]) for r in sel])
    return [
        (float(np.median(gaps[idx == b])), int((idx == b).sum()), int(ok[idx == b].sum()))
        for b in np.unique(idx)
    ]


def success_vs_gap(out: Path, rows: list[dict[str, Any]], colors) -> Path | None:
    """Draw DIR/plots/success_vs_gap.png (None if no row has a relative gap)."""
    labels = list(dict.fromkeys(r["label"] for r in rows))
    series = {p: gap_bins(rows, p) for p in labels}
    if not any(series.values()):
        return None
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for j, (p, pts) in enumerate(series.items()):
        if not pts:
            continue
        dodge = 10 ** (0.012 * (j - (len(series) - 1) / 2))  # side by side on the log axis
        x = np.array([g for g, _, _ in pts]) * dodge
        y = np.array([k / n for _, n, k in pts])
        ci = np.array([wilson_interval(k, n) for _, n, k in pts])
        yerr = [y - ci[:, 0], ci[:, 1] - y]
        ax.errorbar(x, y, yerr=yerr, color=colors[p], marker="o", capsize=3, label=p)
    for e in BIN_EDGES:
        ax.axvline(e, color="0.85", lw=0.6, zorder=0)
    ax.set_xscale("log")
    ax.set_xlabel("relative gap size (narrowest passage / agent diameter)")
    ax.set_ylabel("success rate")
    ax.set_ylim(-0.03, 1.05)
    ax.grid(alpha=0.3, axis="y")
    ax.legend(fontsize=8)
    ax.set_title("Success vs relative gap, all scenarios pooled (95% Wilson)", fontsize=10)
    fig.tight_layout()
    path = out / "plots" / "success_vs_gap.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
