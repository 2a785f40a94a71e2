"""A checkpoint trained on the batched backend, flown on the PyBullet env (sim-to-sim), with
and without the SH safety shield, on held-out seeds, by the harness's rollout (issue 20).

    nice -n 10 python benchmarks/batched_policy_eval.py --checkpoint RUN/best/best_model.zip \
        --seeds 0-49 --scenarios Forest,Clutter,NarrowGap,Window --out OUT
    python benchmarks/batched_policy_eval.py --summary-only --out OUT

Labels: "<algo>-batched" (the checkpoint, `planners.rl.loading.load_policy`) and
"<algo>-batched+shield" (`planners.shield.SHShield` around it, default `ShieldConfig`);
`--shipped` adds the shipped "<algo>" and "<algo>+shield" for a side-by-side. Each episode
is `evaluation.rollout._fly` (the metrics of episodes.csv); the shield's per-episode
statistics are extra columns. Resumable: rows already in episodes.csv are skipped. The
checkpoint's JSON must sit beside it (the run writes one beside every checkpoint).
"""

from __future__ import annotations

import argparse
import csv
import json
import time
from pathlib import Path

import numpy as np

from evaluation.machine import cpu_model, git_commit

SCENARIOS = ("Forest", "Clutter", "NarrowGap", "Window")
SHIELD_COLUMNS = ("changed_fraction", "delta_mean", "delta_max", "shield_fallbacks")


def factories(algo: str, checkpoint: Path | None, shipped: bool, shield: bool = True) -> dict:
    """label -> (env -> planner); shield=False leaves out the "+shield" labels."""
    import planners
    from planners.rl.loading import load_policy
    from planners.shield import SHShield

    out = {}
    if checkpoint is not None:
        out[f"{algo}-batched"] = lambda env: load_policy(algo, env, checkpoint)
        out[f"{algo}-batched+shield"] = lambda env: SHShield(
            load_policy(algo, env, checkpoint), env
        )
    if shipped:
        out[algo] = lambda env: planners.make(algo, env)
        out[f"{algo}+shield"] = lambda env: planners.make(f"{algo}+shield", env)
    return out if shield else {k: v for k, v in out.items() if not k.endswith("+shield")}


def _done(csv_path: Path) -> set[tuple[str, str, int]]:
    if not csv_path.exists():
        return set()
    with csv_path.open() as fh:
        return {(r["label"], r["scenario"], int(r["seed"])) for r in csv.DictReader(fh)}


def run(seeds: list[int], out: Path, makers: dict, scenarios: tuple[str, ...]) -> None:
    import gymnasium as gym

    import sh_gym  # noqa: F401
    from evaluation.metrics import CSV_COLUMNS, format_value
    from evaluation.rollout import RolloutConfig, _fly, resolve_scenario

    out.mkdir(parents=True, exist_ok=True)
    csv_path = out / "episodes.csv"
    done = _done(csv_path)
    new_file = not csv_path.exists()
    cfg = RolloutConfig()
    with csv_path.open("a", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=[*CSV_COLUMNS, *SHIELD_COLUMNS])
        if new_file:
            writer.writeheader()
        # seeds outermost: a run cut short still covers every label and scenario evenly
        for seed in seeds:
            for scenario in scenarios:
                ref = resolve_scenario(scenario)
                for label, make in makers.items():
                    if (label, ref.label, seed) in done:
                        continue
                    env = gym.make(ref.env_id, **ref.kwargs)
                    planner = make(env)
                    t0 = time.perf_counter()
                    res = _fly((env, planner), ref, label, seed, cfg)
                    res.label = label
                    row = {k: format_value(v) for k, v in res.row().items()}
                    summary = getattr(planner, "episode_summary", None)
                    if callable(summary):
                        s = summary()
                        row.update(changed_fraction=format_value(s["changed_fraction"]),
                                   delta_mean=format_value(s["delta_mean"]),
                                   delta_max=format_value(s["delta_max"]),
                                   shield_fallbacks=str(s["fallbacks"]))  # fmt: skip
                    writer.writerow(row)
                    fh.flush()
                    env.close()
                    print(f"{label:20s} {ref.label:9s} seed {seed:3d}: success={res.success} "
                          f"collision={res.collision} steps={res.steps} "
                          f"({time.perf_counter() - t0:.1f} s)", flush=True)  # fmt: skip


def summary(out: Path) -> str:
    """summary.md and summary.json from episodes.csv (every row)."""
    with (out / "episodes.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    meta = json.loads((out / "meta.json").read_text()) if (out / "meta.json").exists() else {}
    labels = list(dict.fromkeys(r["label"] for r in rows))
    scenarios = list(dict.fromkeys(r["scenario"] for r in rows))
    lines = [
        "# A policy trained on the batched backend, flown on the PyBullet env",
        "",
        f"`{meta.get('command', 'benchmarks/batched_policy_eval.py')}`, commit "
        f"`{meta.get('commit', '?')}`, {meta.get('cpu', '?')}, one process, `nice -n 10` on "
        f"the shared 2-core machine (load {meta.get('load', '?')}). Checkpoint "
        f"`{meta.get('checkpoint', '?')}` ({meta.get('steps', '?')} env steps). Changed: "
        "share of steps whose action the shield changed; |delta a|: norm of the change in "
        "action units, step-weighted mean and max over episodes.",
        "",
        "| scenario | planner | episodes | success | collision | stuck / other | changed "
        "| mean abs(delta a) | max abs(delta a) | fallback steps |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    table = []
    for scenario in scenarios:
        for label in labels:
            sel = [r for r in rows if r["scenario"] == scenario and r["label"] == label]
            if not sel:
                continue
            succ = np.array([r["success"] == "1" for r in sel])
            coll = np.array([r["collision"] == "1" for r in sel])
            entry = {"scenario": scenario, "planner": label, "episodes": len(sel),
                     "seeds": f"{min(int(r['seed']) for r in sel)}-"
                              f"{max(int(r['seed']) for r in sel)}",
                     "success": float(succ.mean()), "collision": float(coll.mean())}  # fmt: skip
            cells = [scenario, label, str(len(sel)), _pct(succ), _pct(coll), _pct(~(succ | coll))]
            if label.endswith("+shield") and sel[0].get("changed_fraction"):
                steps = np.array([int(r["steps"]) for r in sel], dtype=float)
                w = steps / steps.sum()
                entry.update(
                    changed_fraction=float(np.sum(w * [float(r["changed_fraction"]) for r in sel])),
                    delta_mean=float(np.sum(w * [float(r["delta_mean"]) for r in sel])),
                    delta_max=float(max(float(r["delta_max"]) for r in sel)),
                    fallback_steps=int(sum(int(r["shield_fallbacks"]) for r in sel)),
                )
                cells += [f"{100 * entry['changed_fraction']:.0f}%", f"{entry['delta_mean']:.3f}",
                          f"{entry['delta_max']:.2f}",
                          f"{entry['fallback_steps']} of {int(steps.sum())}"]  # fmt: skip
            else:
                cells += ["-"] * 4
            table.append(entry)
            lines.append("| " + " | ".join(cells) + " |")
    (out / "summary.json").write_text(json.dumps({"meta": meta, "rows": table}, indent=1) + "\n")
    text = "\n".join(lines) + "\n"
    (out / "summary.md").write_text(text)
    return text


def _pct(x: np.ndarray) -> str:
    return f"{100 * np.mean(x):.0f}%" if len(x) else "-"


def main(argv: list[str] | None = None) -> None:
    import os

    from evaluation.sweep import parse_seeds

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--checkpoint", type=Path, default=None)
    ap.add_argument("--algo", default="ppo")
    ap.add_argument("--shipped", action="store_true", help="also the shipped policy")
    ap.add_argument("--seeds", default="0-49")
    ap.add_argument("--scenarios", default=",".join(SCENARIOS))
    ap.add_argument("--out", type=Path, default=Path("docs/bench/batched_training/eval"))
    ap.add_argument("--summary-only", action="store_true")
    ap.add_argument("--no-shield", action="store_true", help="the policies alone only")
    args = ap.parse_args(argv)
    if not args.summary_only:
        import torch

        torch.set_num_threads(1)
        args.out.mkdir(parents=True, exist_ok=True)
        steps = None
        if args.checkpoint is not None:
            steps = json.loads(args.checkpoint.with_suffix(".json").read_text())["steps"]
        meta = {
            "command": "nice -n 10 python benchmarks/batched_policy_eval.py "
            + " ".join(argv if argv is not None else __import__("sys").argv[1:]),
            "commit": git_commit() or "unknown",
            "cpu": cpu_model(),
            "checkpoint": str(args.checkpoint),
            "steps": steps,
            "seeds": args.seeds,
            "load": "{:.1f} {:.1f} {:.1f} (1, 5, 15 min, at the start)".format(*os.getloadavg()),
        }
        (args.out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n")
        makers = factories(args.algo, args.checkpoint, args.shipped, not args.no_shield)
        run(parse_seeds(args.seeds), args.out, makers, tuple(args.scenarios.split(",")))
    print(summary(args.out))


if __name__ == "__main__":
    main()
