"""Typed, frozen configurations for RL training: observation encoding, reward shaping, PPO, SAC.

One config per algorithm (`PPOConfig`, `SACConfig`), each holding the algorithm's
hyperparameters plus the shared `ObsConfig` (how observations are encoded for the
network) and `RewardConfig` (the training-only reward shaping). The defaults are the
values that produced the shipped checkpoints; each checkpoint's JSON records the full
config it was trained with, so a changed default never silently changes a shipped policy.

Units: metres, seconds. Frames: the policy works in the *heading frame* (world z up,
x along the drone's current yaw), see `planners.rl.wrappers`.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

import numpy as np

LIDAR_SCALINGS = ("linear", "log")
EXTRACTORS = ("mlp", "conv")


def _positive(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and v > 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be > 0, got {v!r}")


def _non_negative(obj: Any, *names: str) -> None:
    for name in names:
        v = getattr(obj, name)
        if not (isinstance(v, (int, float)) and v >= 0):
            raise ValueError(f"{type(obj).__name__}.{name} must be >= 0, got {v!r}")


@dataclass(frozen=True)
class ObsConfig:
    """How a raw env observation becomes the network's flat input vector.

    n_elevation, n_azimuth: the lidar is reduced to an (n_elevation, n_azimuth) range
        image in the gravity-aligned heading frame; each cell holds the *minimum*
        range of the rays falling in it (equal-area bands in elevation, equal sectors
        in azimuth), so a thin obstacle is never averaged away.
    lidar_scaling: "linear" (range / max_range, in [0, 1]) or "log"
        (log(1 + r/log_scale) / log(1 + max_range/log_scale), in [0, 1], finer near 0).
    log_scale: m, the knee of the log scaling.
    goal_distance_scale: m; the goal distance enters as min(d, scale) / scale.
    bounds_margin: m; distances to the six faces of the flight volume enter as
        min(dist, margin) / margin (leaving the volume ends an episode, and the
        lidar cannot see its faces).
    previous_action: append the policy's own previous action (heading frame, in
        [-1, 1]^3, zeros on an episode's first step) after the vector features. The
        velocity controller lags its command (first order, about 0.42 s), so the
        velocity alone does not tell the policy where the drone is already headed.
        False (the default) is the encoding of the shipped checkpoints.
    near_field: m; > 0 appends a second copy of the lidar image, min(range, near_field)
        / near_field, after everything else: with the image scaled to the 8 m range a
        centimetre near an obstacle moves an input by about 0.001; here by 1 / near_field
        per metre. 0 (the default, the shipped encoding) leaves it out.
    """

    n_elevation: int = 6
    n_azimuth: int = 24
    lidar_scaling: str = "linear"
    log_scale: float = 0.5
    goal_distance_scale: float = 10.0
    bounds_margin: float = 2.0
    previous_action: bool = False
    near_field: float = 0.0

    def __post_init__(self) -> None:
        _positive(self, "n_elevation", "n_azimuth", "log_scale", "goal_distance_scale")
        _positive(self, "bounds_margin")
        _non_negative(self, "near_field")
        if self.lidar_scaling not in LIDAR_SCALINGS:
            raise ValueError(
                f"lidar_scaling must be one of {LIDAR_SCALINGS}, got {self.lidar_scaling!r}"
            )


@dataclass(frozen=True)
class RewardConfig:
    """Training-only reward, computed from `info` (the env's own reward is unchanged).

    r = env_weight * r_env + progress * (d_prev - d) - time_penalty
        - proximity * closeness^2 - closing * closeness * closing_speed^2
        + success_bonus [on success] - failure_penalty [terminated without success:
        collision or leaving the bounds]

    with d = info["distance_to_goal"] (m), clearance = info["min_clearance"] (m),
    closeness = clip((safe_distance - clearance) / safe_distance, 0, 1) and
    closing_speed = max(0, clearance_prev - clearance) / decision period (m/s), the
    rate at which the nearest obstacle comes closer (0 on an episode's first step).
    progress: per metre of progress toward the goal. safe_distance: m. closing: per
    (m/s)^2 per decision step; summed over an approach it grows with the approach
    speed, so passing an obstacle slowly is cheap and holding still costs nothing
    (0, the default, is the reward the shipped checkpoints were trained with).
    """

    env_weight: float = 0.0
    progress: float = 1.0
    time_penalty: float = 0.005
    proximity: float = 0.1
    safe_distance: float = 0.5
    success_bonus: float = 10.0
    failure_penalty: float = 10.0
    closing: float = 0.0

    def __post_init__(self) -> None:
        _non_negative(self, "env_weight", "progress", "time_penalty", "proximity")
        _non_negative(self, "success_bonus", "failure_penalty", "closing")
        _positive(self, "safe_distance")

    def safety_penalty(self, clearance, previous, period: float):
        """The proximity and closing terms (>= 0, subtracted from r) for clearances (m)
        after and before a decision step of `period` s; scalars or arrays. A clearance
        that is not finite (no obstacle, or no previous step) contributes nothing."""
        clearance = np.asarray(clearance, dtype=float)
        previous = np.asarray(previous, dtype=float)
        known = np.isfinite(clearance)
        c = np.where(known, clearance, self.safe_distance)
        closeness = np.clip((self.safe_distance - c) / self.safe_distance, 0.0, 1.0)
        lost = np.where(known & np.isfinite(previous), previous - c, 0.0)
        speed = np.maximum(lost, 0.0) / float(period)
        return self.proximity * closeness**2 + self.closing * closeness * speed**2


@dataclass(frozen=True)
class PolicyConfig:
    """Network: `extractor` "mlp" (flat input straight into the MLP) or "conv" (a small
    circular 1D conv over azimuth with elevation bands as channels, see `policy.py`).
    net_arch: hidden layer sizes of the actor and critic heads.

    bounded_mean (PPO only): the Gaussian's mean is tanh(network output), inside the
    action bounds (-1, 1) (`policy.BoundedMeanPolicy`). With False (SB3's own policy, the
    default) the mean may leave the bounds and SB3 clips the actions it sends: a mean
    past a bound is a flat region where exploration below the bound (braking, when the
    bound is full speed) all but stops. SAC squashes its actions anyway."""

    extractor: str = "mlp"
    net_arch: tuple[int, ...] = (256, 256)
    conv_channels: tuple[int, ...] = (16, 32)
    bounded_mean: bool = False

    def __post_init__(self) -> None:
        if self.extractor not in EXTRACTORS:
            raise ValueError(f"extractor must be one of {EXTRACTORS}, got {self.extractor!r}")
        object.__setattr__(self, "net_arch", tuple(int(x) for x in self.net_arch))
        object.__setattr__(self, "conv_channels", tuple(int(x) for x in self.conv_channels))
        if not self.net_arch or min(self.net_arch) <= 0:
            raise ValueError(f"net_arch must be positive layer sizes, got {self.net_arch}")


@dataclass(frozen=True)
class SACConfig:
    """Soft Actor-Critic (SB3 `SAC`). Defaults produced the shipped `sac` checkpoint.

    learning_rate, buffer_size (transitions), learning_starts (env steps of random
    actions first), batch_size, tau (target smoothing), gamma (discount per 0.1 s
    decision), train_freq / gradient_steps (per vec-env step: with n_envs=2 one
    gradient step per 2 transitions), ent_coef ("auto" = learned temperature).
    """

    learning_rate: float = 3e-4
    buffer_size: int = 300_000
    learning_starts: int = 5_000
    batch_size: int = 128
    tau: float = 0.005
    gamma: float = 0.99
    train_freq: int = 1
    gradient_steps: int = 1
    ent_coef: str | float = "auto"
    obs: ObsConfig = field(default_factory=ObsConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    # (128, 128) and batch 128: a gradient step costs ~4x less than (256, 256) / 256 on
    # this shared 2-core CPU, which is what bounds SAC here
    policy: PolicyConfig = field(default_factory=lambda: PolicyConfig(net_arch=(128, 128)))

    def __post_init__(self) -> None:
        _positive(self, "learning_rate", "buffer_size", "batch_size", "tau", "gamma")
        _positive(self, "train_freq", "gradient_steps")
        _non_negative(self, "learning_starts")
        if not self.gamma < 1:
            raise ValueError(f"gamma must be < 1, got {self.gamma}")
        if self.policy.bounded_mean:
            raise ValueError("policy.bounded_mean is for PPO; SAC's actions are tanh-squashed")

    def sb3_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for `stable_baselines3.SAC` (policy_kwargs built in policy.py)."""
        keys = ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau")
        keys += ("gamma", "train_freq", "gradient_steps", "ent_coef")
        return {k: getattr(self, k) for k in keys}


@dataclass(frozen=True)
class PPOConfig:
    """Proximal Policy Optimisation (SB3 `PPO`). Defaults produced the shipped `ppo` checkpoint.

    n_steps: rollout length per env (total rollout = n_steps * n_envs), batch_size
    (minibatch), n_epochs, gamma, gae_lambda, clip_range, ent_coef, vf_coef,
    max_grad_norm, learning_rate; log_std_init: initial log std of the Gaussian policy.
    reset_log_std: a run started from a checkpoint (`init_from`) sets the log std to
        `log_std_init` instead of keeping the checkpoint's. The shipped PPO's std stayed at
        about 0.3 of v_max per axis through every fine-tune (ent_coef 0): its training
        flights are that much noisier than the deterministic flights it is judged on.
    reset_optimizer: a run started from a checkpoint starts Adam afresh instead of with
        the checkpoint's moments. Adam's second moments track the size of the (clipped)
        gradients: a fine-tune that changes it, e.g. with another max_grad_norm, would
        otherwise take steps many times learning_rate until they catch up.
    """

    learning_rate: float = 3e-4
    n_steps: int = 1024
    batch_size: int = 256
    n_epochs: int = 10
    gamma: float = 0.99
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5
    log_std_init: float = -0.5
    reset_log_std: bool = False
    reset_optimizer: bool = False
    obs: ObsConfig = field(default_factory=ObsConfig)
    reward: RewardConfig = field(default_factory=RewardConfig)
    policy: PolicyConfig = field(default_factory=PolicyConfig)

    def __post_init__(self) -> None:
        _positive(self, "learning_rate", "n_steps", "batch_size", "n_epochs", "gamma")
        _positive(self, "gae_lambda", "clip_range", "vf_coef", "max_grad_norm")
        _non_negative(self, "ent_coef")
        if not self.gamma < 1:
            raise ValueError(f"gamma must be < 1, got {self.gamma}")

    def sb3_kwargs(self) -> dict[str, Any]:
        """Keyword arguments for `stable_baselines3.PPO` (policy_kwargs built in policy.py)."""
        keys = ("learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda")
        keys += ("clip_range", "ent_coef", "vf_coef", "max_grad_norm")
        return {k: getattr(self, k) for k in keys}


CONFIGS = {"ppo": PPOConfig, "sac": SACConfig}
AlgoConfig = PPOConfig | SACConfig


def config_to_dict(cfg: AlgoConfig) -> dict[str, Any]:
    """Plain JSON-able dict of a config (nested configs as dicts, tuples as lists)."""
    return json_safe(dataclasses.asdict(cfg))


def json_safe(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    return obj


def config_from_dict(algo: str, data: dict[str, Any]) -> AlgoConfig:
    """Inverse of `config_to_dict`; unknown keys raise `ValueError` naming them."""
    try:
        cls = CONFIGS[algo]
    except KeyError:
        raise ValueError(f"algo must be one of {sorted(CONFIGS)}, got {algo!r}") from None
    data = dict(data)
    nested = {"obs": ObsConfig, "reward": RewardConfig, "policy": PolicyConfig}
    for key, sub in nested.items():
        if key in data and isinstance(data[key], dict):
            data[key] = _build(sub, data[key])
    return _build(cls, data)


def _build(cls: type, data: dict[str, Any]) -> Any:
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise ValueError(f"unknown {cls.__name__} field(s): {', '.join(unknown)}")
    return cls(**data)
