"""Load trained PPO/SAC policies as planners: `planners.make("ppo" | "sac", env)`.

The planner reads only `env.unwrapped.planner_interface()` and the raw observation,
encodes it exactly as in training (`wrappers.ObservationEncoder`, with the config stored
beside the checkpoint) and decodes the action to the env's world-frame velocity action.
`predict` has the SB3 signature and accepts one observation dict or a batch (the dict a
VecEnv returns), so `stable_baselines3.common.evaluation.evaluate_policy` runs on it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from planners.rl.config import ObsConfig, config_from_dict

CHECKPOINT_DIR = Path(__file__).resolve().parent / "checkpoints"
RL_EXTRA_HINT = 'the RL planners need the rl extra: pip install -e ".[rl]"'


def _sb3():
    try:
        import stable_baselines3
        import torch  # noqa: F401
    except ImportError as exc:
        raise ImportError(f"{RL_EXTRA_HINT} ({exc})") from exc
    return stable_baselines3


class RLPlanner:
    """A trained SB3 model behind the planner interface.

    predict(observation, state=None, episode_start=None, deterministic=True)
        -> (action, state): action (4,) float32 in [-1, 1] for one observation dict,
        or (n, 4) for a batched dict (leading axis n). `state` is passed through (None).
    """

    def __init__(self, model: Any, env: Any, obs_cfg: ObsConfig, meta: dict[str, Any]) -> None:
        from planners.rl.wrappers import ActionDecoder

        self.model, self.env, self.meta, self.obs_cfg = model, env, meta, obs_cfg
        self.encoder: Any = None  # built on first use: the env's interface exists after reset
        self.decoder = ActionDecoder()
        # (n, 3) the policy's own last actions, heading frame (before any shield)
        self.previous: np.ndarray | None = None

    def reset(self) -> None:
        """Re-read the env's lidar and flight-volume bounds and forget the previous
        action (call after each env reset)."""
        from planners.rl.wrappers import ObservationEncoder

        self.previous = None
        iface = self.env.unwrapped.planner_interface()
        if self.encoder is None:
            self.encoder = ObservationEncoder(iface, self.obs_cfg)
        else:
            self.encoder.set_bounds(iface)

    def predict(
        self,
        observation: dict[str, np.ndarray],
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        lidar = np.asarray(observation["lidar"])
        starts = None if episode_start is None else np.asarray(episode_start, bool).reshape(-1)
        if self.encoder is None or (starts is not None and starts.any()):
            kept = self.previous
            self.reset()
            if kept is not None and len(starts) == len(kept):  # a batch: only these restart
                self.previous = np.where(starts[:, None], 0.0, kept)
        batched = lidar.ndim == 2
        obs_list = (
            [{k: np.asarray(v)[i] for k, v in observation.items()} for i in range(lidar.shape[0])]
            if batched
            else [observation]
        )
        if self.previous is None or len(self.previous) != len(obs_list):
            from planners.rl.wrappers import N_PREVIOUS

            self.previous = np.zeros((len(obs_list), N_PREVIOUS))
        x = np.stack([self.encoder(o, p) for o, p in zip(obs_list, self.previous, strict=True)])
        a, _ = self.model.predict(x, deterministic=deterministic)
        self.previous = np.asarray(a, dtype=float).reshape(len(obs_list), -1)
        actions = np.stack([self.decoder(ai, o) for ai, o in zip(a, obs_list, strict=True)])
        return (actions if batched else actions[0]), state


def load_policy(algo: str, env: Any, path: str | Path | None = None) -> RLPlanner:
    """Load `path` (default the shipped planners/rl/checkpoints/<algo>.zip) for `env`.

    The JSON beside the zip (same stem) holds the training config; its `obs` section
    fixes the observation encoding. Raises FileNotFoundError naming a missing file.
    """
    sb3 = _sb3()
    path = Path(path) if path is not None else CHECKPOINT_DIR / f"{algo}.zip"
    meta_path = path.with_suffix(".json")
    for p in (path, meta_path):
        if not p.exists():
            raise FileNotFoundError(f"no {algo} checkpoint file at {p}")
    meta = json.loads(meta_path.read_text())
    if meta.get("algorithm") != algo:
        raise ValueError(f"{meta_path} is a {meta.get('algorithm')!r} checkpoint, not {algo!r}")
    cfg = config_from_dict(algo, meta["config"])
    cls = {"ppo": sb3.PPO, "sac": sb3.SAC}[algo]
    model = cls.load(path, device="cpu")
    return RLPlanner(model, env, cfg.obs, meta)


def make_ppo(env: Any, path: str | Path | None = None) -> RLPlanner:
    """The shipped PPO policy (or the checkpoint at `path`) as a planner for `env`."""
    return load_policy("ppo", env, path)


def make_sac(env: Any, path: str | Path | None = None) -> RLPlanner:
    """The shipped SAC policy (or the checkpoint at `path`) as a planner for `env`."""
    return load_policy("sac", env, path)
