"""Learning curves of the batched-backend run beside the shipped PyBullet runs, against env
steps and against wall time (issue 20: time to reach 90% on Forest).

    python benchmarks/plot_batched_curve.py --curve docs/bench/batched_training/curve.csv \
        --out docs/bench/batched_training/learning_curve.png

Left: held-out success rate against env steps (log scale); right: against wall time (h).
Batched run: per-scenario evaluation on the batched backend (seeds 100000+, the run's own
model selection), and its Forest collision rate. Shipped PPO and SAC: their curve.csv
(Forest and Clutter together, 8 seeds each, on PyBullet); the PyBullet PPO's curve is kept
in docs/bench/batched_training/previous_ppo/ since this run replaced it, and the PyBullet
SAC's in docs/bench/batched_sac/previous_sac/ once the batched SAC replaced it.

    python benchmarks/plot_batched_curve.py --curve docs/bench/batched_sac/curve.csv \
        --algo sac --compare docs/bench/batched_training/curve.csv \
        --out docs/bench/batched_sac/learning_curve.png

--algo names the batched run in the legend; --compare adds another batched run's Forest
success (the batched PPO beside the batched SAC).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from planners.rl.loading import CHECKPOINT_DIR
from planners.rl.plot import read_curve

OUT = "docs/bench/batched_training/learning_curve.png"
ROOT = Path(__file__).resolve().parents[1]
PREVIOUS_PPO = ROOT / "docs/bench/batched_training/previous_ppo/ppo_curve.csv"
PREVIOUS_SAC = ROOT / "docs/bench/batched_sac/previous_sac/sac_curve.csv"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser()
    p.add_argument("--curve", type=Path, required=True)
    p.add_argument(
        "--out", type=Path, default=Path("docs/bench/batched_training/learning_curve.png")
    )
    p.add_argument("--algo", choices=("ppo", "sac"), default="ppo", help="the batched run's")
    p.add_argument("--compare", type=Path, default=None, help="another batched run's curve.csv")
    p.add_argument("--compare-label", default="batched PPO", help="its name in the legend")
    args = p.parse_args(argv)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run = read_curve(args.curve)
    algo = args.algo.upper()
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    names = [
        k[len("eval_") : -len("_success_rate")]
        for k in run
        if k.startswith("eval_") and k.endswith("_success_rate") and k != "eval_success_rate"
    ]
    for ax, xkey, scale in ((axes[0], "timesteps", 1.0), (axes[1], "wall_time_s", 1 / 3600)):
        for i, name in enumerate(names):
            ax.plot(run[xkey] * scale, run[f"eval_{name}_success_rate"], "-", color=f"C{i}",
                    lw=1.5, label=f"batched {algo}: {name}")  # fmt: skip
        ax.plot(run[xkey] * scale, run["eval_Forest_collision_rate"], ":", color="C0",
                label=f"batched {algo}: Forest collisions")  # fmt: skip
        if args.compare is not None:
            other = read_curve(args.compare)
            ax.plot(other[xkey] * scale, other["eval_Forest_success_rate"], "-", color="grey",
                    lw=1, label=f"{args.compare_label}: Forest")  # fmt: skip
        # the PyBullet runs shipped before this one (PPO's curve kept beside this run's files)
        sac = PREVIOUS_SAC if PREVIOUS_SAC.exists() else CHECKPOINT_DIR / "sac_curve.csv"
        previous = {"ppo": PREVIOUS_PPO, "sac": sac}
        for prev, style in (("ppo", "k--"), ("sac", "k-.")):
            path = previous[prev]
            if path.exists():
                c = read_curve(path)
                ax.plot(c[xkey] * scale, c["eval_success_rate"], style, lw=1,
                        label=f"previous {prev.upper()} (PyBullet): Forest+Clutter")  # fmt: skip
        ax.axhline(0.9, color="grey", lw=0.5)
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set(xscale="log", xlabel="env steps", ylabel="held-out success rate")
    axes[1].set(xlabel="wall time (h), shared 2-core machine", ylabel="held-out success rate")
    axes[0].legend(fontsize=7, loc="lower right")
    fig.suptitle(f"{algo} on the batched backend (five-scenario mix) and the PyBullet runs")
    fig.tight_layout()
    args.out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(args.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
