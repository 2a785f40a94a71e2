"""Ship a run's model: planners/rl/checkpoints/<algo>.zip plus <algo>.json beside it.

The JSON holds: algorithm, config (the full typed config), steps (env steps of the
model), training_time_s, cpu_time_s, seed, scenarios, env_kwargs, n_envs, backend
("pybullet" or "batched"), scenario_weights, curriculum, init_from (a fine-tuning run's
initial checkpoint and its steps), git_commit (of the code that exported it, with "+dirty"
if the tree had changes), and the run's last evaluation.
The run's curve.csv is copied to <algo>_curve.csv (for `planners.rl.plot`).
Only the policy weights and what SB3 needs to load are kept (no replay buffer).
"""

from __future__ import annotations

import csv
import json
import shutil
import subprocess
from pathlib import Path
from typing import Any

from planners.rl.loading import CHECKPOINT_DIR, _sb3


def git_commit() -> str:
    root = Path(__file__).resolve().parents[2]
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--", "planners/rl"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return sha + ("+dirty" if dirty else "")


def export_checkpoint(
    run: str | Path, which: str | int = "best", dest: str | Path | None = None
) -> Path:
    """Export `run`'s best or last model, or its checkpoint at `which` env steps (an int, or
    its digits: checkpoints/model_<which>.zip); returns the zip path written."""
    sb3 = _sb3()
    run = Path(run)
    state = json.loads((run / "run.json").read_text())
    algo = state["algo"]
    if which == "best":
        src = run / "best" / "best_model.zip"
    elif which == "last":
        src = run / "last_model.zip"
    elif str(which).isdigit():
        src = run / "checkpoints" / f"model_{int(which)}.zip"
    else:
        raise ValueError(f"which must be 'best', 'last' or a checkpoint's steps, got {which!r}")
    if not src.exists():
        raise FileNotFoundError(f"no {which} model at {src}")
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]
    model = cls.load(src, device="cpu")
    dest = Path(dest) if dest is not None else CHECKPOINT_DIR
    dest.mkdir(parents=True, exist_ok=True)
    out = dest / f"{algo}.zip"
    # the optimiser state and buffers are not needed to act; keep the file small
    model.save(out, exclude=["replay_buffer", "rollout_buffer", "ep_info_buffer"])
    meta: dict[str, Any] = {
        "algorithm": algo,
        "config": state["config"],
        "steps": int(model.num_timesteps),
        "training_time_s": state["training_time_s"],
        "run_total_steps": state["timesteps"],
        "seed": state["seed"],
        "scenarios": state["scenarios"],
        "env_kwargs": state["env_kwargs"],
        "n_envs": state["n_envs"],
        "backend": state.get("backend", "pybullet"),
        "cpu_time_s": state.get("cpu_time_s"),
        "scenario_weights": state.get("scenario_weights"),
        "curriculum": state.get("curriculum", []),
        "which": str(which),
        "init_from": state.get("init_from"),
        "contact_margin": state.get("contact_margin", 0.0),
        "failure_replay": state.get("failure_replay", 0.0),
        "git_commit": git_commit(),
        "last_eval": _last_eval(run),
    }
    out.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n")
    if (run / "curve.csv").exists():
        shutil.copyfile(run / "curve.csv", dest / f"{algo}_curve.csv")
    return out


def _last_eval(run: Path) -> dict[str, str] | None:
    path = run / "curve.csv"
    if not path.exists():
        return None
    with path.open() as f:
        rows = list(csv.DictReader(f))
    return rows[-1] if rows else None
