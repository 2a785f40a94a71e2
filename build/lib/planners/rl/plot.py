"""Learning curves of the RL runs: success rate and return against env steps.

    python -m planners.rl.plot [--curves planners/rl/checkpoints/sac_curve.csv ...]
        [--out docs/img/rl_learning_curves.png]

Each curve CSV is a run's `curve.csv` (one row per evaluation on held-out seeds; the
export copies it beside the shipped checkpoint as <algo>_curve.csv). Plotted: the
evaluation success rate, the training success rate (last 100 episodes), and the mean
env return (the env's own reward, the same for every planner) on the held-out seeds.
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

import numpy as np

from planners.rl.loading import CHECKPOINT_DIR

DEFAULT_OUT = Path(__file__).resolve().parents[2] / "docs" / "img" / "rl_learning_curves.png"


def read_curve(path: str | Path) -> dict[str, np.ndarray]:
    with Path(path).open() as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f"{path} has no rows")
    return {
        k: np.array([float(r[k]) if r[k] not in ("", "nan") else np.nan for r in rows])
        for k in rows[0]
    }


def plot_curves(curves: dict[str, str | Path], out: str | Path = DEFAULT_OUT) -> Path:
    """curves: label -> curve.csv path. Writes a two-panel PNG and returns its path."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_s, ax_r) = plt.subplots(1, 2, figsize=(11, 4))
    for (label, path), color in zip(curves.items(), ("C0", "C1", "C2", "C3"), strict=False):
        c = read_curve(path)
        steps = c["timesteps"] / 1e3
        ax_s.plot(steps, c["eval_success_rate"], "-o", ms=3, color=color, label=f"{label} eval")
        ax_s.plot(
            steps, c["train_success_rate"], "--", color=color, alpha=0.6, label=f"{label} train"
        )
        ax_r.plot(steps, c["eval_mean_env_return"], "-o", ms=3, color=color, label=label)
    ax_s.set(xlabel="env steps (thousands)", ylabel="success rate", ylim=(-0.02, 1.02))
    ax_s.set_title("Success (eval: held-out seeds; train: last 100 episodes)")
    ax_r.set(xlabel="env steps (thousands)", ylabel="mean env return (held-out seeds)")
    ax_r.set_title("Return (the env's reward)")
    for ax in (ax_s, ax_r):
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m planners.rl.plot")
    p.add_argument("--curves", nargs="*", default=None, help="curve.csv files (label = algo)")
    p.add_argument("--out", default=str(DEFAULT_OUT))
    args = p.parse_args(argv)
    if args.curves:
        curves = {Path(c).parent.name or Path(c).stem: c for c in args.curves}
    else:
        curves = {
            algo.upper(): CHECKPOINT_DIR / f"{algo}_curve.csv"
            for algo in ("ppo", "sac")
            if (CHECKPOINT_DIR / f"{algo}_curve.csv").exists()
        }
    if not curves:
        raise SystemExit("no curve files found")
    print(plot_curves(curves, args.out))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
