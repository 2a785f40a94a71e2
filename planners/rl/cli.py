"""`sh-gym train ...` and `python -m planners.rl.cli [train|export] ...`.

train: sh-gym train --algo sac --scenarios Forest,Clutter --timesteps 300000 --n-envs 2
           --seed 0 --out runs/sac
    Re-running the same command with a larger --timesteps resumes the run in --out.
       sh-gym train --algo ppo --backend batched --n-envs 64
           --scenarios Forest,Clutter,NarrowGap,Window,Corridor --weights 2,1,1,1,1 ...
    trains on the batched backend: 64 worlds in this process, a per-world scenario mix.
       sh-gym train ... --init-from planners/rl/checkpoints/sac.zip --out runs/sac_ft
           --config '{"reward": {"failure_penalty": 30}}'
    fine-tunes: a new run from the checkpoint's weights; --config overrides its config.
export: python -m planners.rl.cli export --run runs/sac [--which best|last]
    copies the run's model to planners/rl/checkpoints/<algo>.zip with its JSON.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from planners.rl.config import config_from_dict


def _train_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="sh-gym train", description="Train PPO or SAC (resumable).")
    p.add_argument("--algo", choices=("ppo", "sac"), required=True)
    p.add_argument("--scenarios", default="Forest,Clutter", help="comma-separated names or ids")
    p.add_argument("--timesteps", type=int, required=True, help="total env steps of the run")
    p.add_argument("--n-envs", type=int, default=1, help="envs (pybullet) or worlds (batched)")
    p.add_argument("--backend", choices=("pybullet", "batched"), default="pybullet")
    p.add_argument("--weights", default=None, help="batched: comma-separated scenario weights")
    p.add_argument(
        "--curriculum",
        default=None,
        help="batched: JSON [[start_step, [weights...]], ...], e.g. [[0, [1,1,0]], [1e6, [1,1,1]]]",
    )
    p.add_argument("--num-threads", type=int, default=1, help="batched: numba threads")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--out", required=True, help="run directory (resumed if it exists)")
    p.add_argument("--env-kwargs", default="{}", help='JSON, e.g. {"Forest": {"density": 0.1}}')
    p.add_argument("--config", default=None, help="JSON of config overrides (new runs only)")
    p.add_argument("--init-from", default=None,
                   help="a new run starts from this checkpoint's weights and config")  # fmt: skip
    p.add_argument("--contact-margin", type=float, default=0.0,
                   help="batched: training worlds count a distance <= this (m) from an "
                        "obstacle as a collision (0: exact contact)")  # fmt: skip
    p.add_argument("--failure-replay", type=float, default=0.0,
                   help="batched: probability that a new training episode re-flies one of the "
                        "last 256 that collided (0: never)")  # fmt: skip
    p.add_argument("--eval-freq", type=int, default=10_000, help="env steps between evals")
    p.add_argument("--eval-seeds", type=int, default=8, help="held-out seeds per scenario")
    p.add_argument("--checkpoint-freq", type=int, default=25_000)
    p.add_argument("--tensorboard", action="store_true", help="write TensorBoard logs to OUT/tb")
    p.add_argument("--no-progress", action="store_true")
    return p


def train_main(argv: list[str] | None = None) -> int:
    """Entry point of `sh-gym train`; returns the exit status."""
    args = _train_parser().parse_args(argv)
    from planners.rl.loading import _sb3

    _sb3()  # a clear message if the rl extra is missing
    from planners.rl.config import config_to_dict
    from planners.rl.train import train

    cfg = None
    if args.config:
        from planners.rl.config import PPOConfig, SACConfig

        base = config_to_dict(PPOConfig() if args.algo == "ppo" else SACConfig())
        if args.init_from:
            from planners.rl.train import _init_meta

            base = _init_meta(Path(args.init_from), args.algo).get("config") or base
        for key, value in json.loads(args.config).items():
            if isinstance(value, dict) and isinstance(base.get(key), dict):
                base[key].update(value)
            else:
                base[key] = value
        cfg = config_from_dict(args.algo, base)
    train(
        args.algo,
        [s.strip() for s in args.scenarios.split(",") if s.strip()],
        args.timesteps,
        args.out,
        cfg,
        n_envs=args.n_envs,
        seed=args.seed,
        env_kwargs=json.loads(args.env_kwargs),
        eval_freq=args.eval_freq,
        n_eval_seeds=args.eval_seeds,
        checkpoint_freq=args.checkpoint_freq,
        tensorboard=args.tensorboard,
        progress=not args.no_progress,
        backend=args.backend,
        scenario_weights=None
        if args.weights is None
        else [float(w) for w in args.weights.split(",")],
        curriculum=() if args.curriculum is None else json.loads(args.curriculum),
        num_threads=args.num_threads,
        init_from=args.init_from,
        contact_margin=args.contact_margin,
        failure_replay=args.failure_replay,
    )
    return 0


def export_main(argv: list[str] | None = None) -> int:
    """Copy a run's best (or last) model into planners/rl/checkpoints/ with its JSON."""
    p = argparse.ArgumentParser(prog="python -m planners.rl.cli export")
    p.add_argument("--run", required=True)
    p.add_argument("--which", default="best", help="best, last, or a checkpoint's env steps")
    p.add_argument("--dest", default=None, help="directory (default planners/rl/checkpoints)")
    args = p.parse_args(argv)
    from planners.rl.export import export_checkpoint

    path = export_checkpoint(args.run, which=args.which, dest=args.dest)
    print(path)
    return 0


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] == "export":
        return export_main(argv[1:])
    if argv and argv[0] == "train":
        argv = argv[1:]
    return train_main(argv)


if __name__ == "__main__":
    raise SystemExit(main())
