"""Rank a batched run's checkpoints on more held-out seeds than its training-time evaluation,
on the batched backend, to choose the one to evaluate on PyBullet (and perhaps ship).

    nice -n 10 python benchmarks/select_checkpoint.py --run runs/ppo_mix --seeds 50 \
        [--every 2] [--json docs/bench/batched_training/selection.json]

Seeds 100000 + i (i < --seeds) of every scenario of the run: the model-selection seeds
(`wrappers.EVAL_SEED_BASE`), never the test seeds 0-49 of the reported evaluation, nor the
training seeds (2**20 and up). Score: success rate minus collision rate over all scenarios.

`--candidates A.zip B.zip ...` ranks checkpoints of several runs instead (each with its
JSON beside it, all trained on the same scenarios; a row's "checkpoint" is then its path),
for a final choice on more seeds among the best of each run's own ranking.

`--rule bar` (issue 20's bar, decided before looking at the test seeds): among the
checkpoints with at least 95% success on Forest and Clutter and 50% on NarrowGap (those of
these the run trains on), the one with the fewest collisions in the scenario with the most,
then the fewest collisions in all, then the highest score; with none passing, the score's
choice. Each checkpoint's row has "bar_ok" and "worst_collision".
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

BAR_SUCCESS = {"Forest": 0.95, "Clutter": 0.95, "NarrowGap": 0.5}


def main(argv: list[str] | None = None) -> int:
    import torch
    from stable_baselines3 import PPO, SAC

    from planners.rl.batched import evaluate_batched
    from planners.rl.config import config_from_dict
    from planners.rl.wrappers import EVAL_SEED_BASE, eval_pairs

    p = argparse.ArgumentParser()
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--run", type=Path)
    src.add_argument("--candidates", type=Path, nargs="+", help="checkpoint zips, any runs")
    p.add_argument("--seeds", type=int, default=50)
    p.add_argument("--every", type=int, default=1, help="every k-th checkpoint (and the last)")
    p.add_argument("--min-steps", type=int, default=0, help="only checkpoints from here on")
    p.add_argument("--json", type=Path, default=None)
    p.add_argument("--rule", choices=("score", "bar"), default="score")
    args = p.parse_args(argv)
    torch.set_num_threads(1)
    if args.run is not None:
        state = json.loads((args.run / "run.json").read_text())
        ckpts = sorted((args.run / "checkpoints").glob("model_*.zip"),
                       key=lambda q: int(q.stem.split("_")[1]))  # fmt: skip
        ckpts = [q for q in ckpts if int(q.stem.split("_")[1]) >= args.min_steps]
        chosen = ckpts[:: args.every] + ([ckpts[-1]] if (len(ckpts) - 1) % args.every else [])
        metas = [state] * len(chosen)
    else:
        chosen = list(args.candidates)
        metas = [json.loads(q.with_suffix(".json").read_text()) for q in chosen]
        state = {"algo": metas[0]["algorithm"], **metas[0]}
        for q, m in zip(chosen, metas, strict=True):
            same = (m["algorithm"], m["scenarios"], m.get("env_kwargs"))
            if same != (state["algo"], state["scenarios"], state.get("env_kwargs")):
                raise SystemExit(f"{q}: another algorithm, scenario list or env_kwargs")
    cls = {"ppo": PPO, "sac": SAC}[state["algo"]]
    pairs = eval_pairs(state["scenarios"], range(EVAL_SEED_BASE, EVAL_SEED_BASE + args.seeds))
    rows = []
    for path, meta in zip(chosen, metas, strict=True):
        cfg = config_from_dict(state["algo"], meta["config"])
        model = cls.load(path, device="cpu")
        eps = evaluate_batched(model, pairs, cfg.obs, state.get("env_kwargs"))
        name = path.name if args.run is not None else str(path)
        steps = int(path.stem.split("_")[1]) if args.run is not None else int(meta["steps"])
        row = {"checkpoint": name, "steps": steps}
        for name in state["scenarios"]:
            sel = [e for e in eps if e["scenario"] == name]
            row[f"{name}_success"] = float(np.mean([e["is_success"] for e in sel]))
            row[f"{name}_collision"] = float(np.mean([e["collision"] for e in sel]))
        row["success"] = float(np.mean([e["is_success"] for e in eps]))
        row["collision"] = float(np.mean([e["collision"] for e in eps]))
        row["score"] = row["success"] - row["collision"]
        row["bar_ok"] = all(row[f"{n}_success"] >= BAR_SUCCESS[n]
                            for n in state["scenarios"] if n in BAR_SUCCESS)  # fmt: skip
        row["worst_collision"] = max(row[f"{n}_collision"] for n in state["scenarios"])
        rows.append(row)
        cells = " ".join(f"{n[:6]} {row[f'{n}_success']:.2f}/{row[f'{n}_collision']:.2f}"
                         for n in state["scenarios"])  # fmt: skip
        print(f"{row['steps']:>9d} score {row['score']:.3f}  {cells}", flush=True)
    best = max(rows, key=lambda r: (r["score"], r["steps"]))
    passing = [r for r in rows if r["bar_ok"]]
    if args.rule == "bar" and passing:
        best = min(passing, key=lambda r: (r["worst_collision"], r["collision"], -r["score"],
                                           -r["steps"]))  # fmt: skip
    print("best:", best["checkpoint"])
    if args.json:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        seeds = f"{EVAL_SEED_BASE}-{EVAL_SEED_BASE + args.seeds - 1}"
        meta = {"run": str(args.run) if args.run else None, "seeds": seeds, "rule": args.rule,
                "best": best["checkpoint"], "rows": rows}  # fmt: skip
        args.json.write_text(json.dumps(meta, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
