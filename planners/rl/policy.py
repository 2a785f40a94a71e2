"""Feature extractors and `policy_kwargs` for the SB3 policies.

The encoded observation (see `wrappers.ObservationEncoder`) is flat:
[lidar image (n_elevation * n_azimuth, row-major) | 13 vector features].

- "mlp": SB3's default `FlattenExtractor`, the whole vector into the MLP heads.
- "conv": `LidarConvExtractor`, a small 1D convolution over azimuth with *circular*
  padding (the range image wraps around at +-pi) and the elevation bands as input
  channels, then stride-2 downsampling; its output is concatenated with the vector
  features. Far fewer weights on the lidar than an MLP, and equivariant to yaw shifts.
"""

from __future__ import annotations

from typing import Any

import torch
from gymnasium import spaces
from stable_baselines3.common.distributions import DiagGaussianDistribution
from stable_baselines3.common.policies import ActorCriticPolicy
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from torch import nn

from planners.rl.config import ObsConfig, PolicyConfig
from planners.rl.wrappers import N_VEC


class LidarConvExtractor(BaseFeaturesExtractor):
    """Circular 1D conv over the (n_elevation, n_azimuth) range image + the vector part.

    conv_channels: output channels of each conv layer (kernel 5, stride 2, circular pad).
    """

    def __init__(
        self,
        observation_space: spaces.Box,
        n_elevation: int,
        n_azimuth: int,
        conv_channels: tuple[int, ...] = (16, 32),
    ) -> None:
        n_cells = n_elevation * n_azimuth
        if observation_space.shape != (n_cells + N_VEC,):
            raise ValueError(
                f"observation shape {observation_space.shape} does not match a "
                f"{n_elevation}x{n_azimuth} lidar image plus {N_VEC} vector features"
            )
        layers: list[nn.Module] = []
        c_in, width = n_elevation, n_azimuth
        for c_out in conv_channels:
            layers += [
                nn.Conv1d(c_in, c_out, kernel_size=5, stride=2, padding=2, padding_mode="circular"),
                nn.ReLU(),
            ]
            c_in, width = c_out, (width + 1) // 2
        conv_dim = c_in * width
        super().__init__(observation_space, features_dim=conv_dim + N_VEC)
        self.n_elevation, self.n_azimuth, self.n_cells = n_elevation, n_azimuth, n_cells
        self.conv = nn.Sequential(*layers, nn.Flatten())

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        img = observations[:, : self.n_cells].reshape(-1, self.n_elevation, self.n_azimuth)
        return torch.cat([self.conv(img), observations[:, self.n_cells :]], dim=1)


class BoundedMeanPolicy(ActorCriticPolicy):
    """SB3's actor-critic with the Gaussian's mean squashed by tanh into (-1, 1).

    The samples are still Gaussian (and clipped by SB3 to the bounds when sent), so the
    log-probabilities and PPO's loss are SB3's; only the mean cannot drift past a bound,
    where a clipped action stops responding to it. Same parameters as `MlpPolicy`, so a
    checkpoint of either initialises the other (`sh-gym train --init-from`)."""

    def __init__(self, observation_space, action_space, *args, **kwargs) -> None:
        bounded = isinstance(action_space, spaces.Box) and (
            (action_space.low == -1).all() and (action_space.high == 1).all()
        )
        if not bounded:
            raise ValueError(f"BoundedMeanPolicy needs a [-1, 1] Box action space: {action_space}")
        super().__init__(observation_space, action_space, *args, **kwargs)
        if not isinstance(self.action_dist, DiagGaussianDistribution):  # e.g. use_sde=True
            raise TypeError("BoundedMeanPolicy needs a diagonal Gaussian (no gSDE)")

    def _get_action_dist_from_latent(self, latent_pi: torch.Tensor):
        mean = torch.tanh(self.action_net(latent_pi))
        return self.action_dist.proba_distribution(mean, self.log_std)


def policy_class(policy: PolicyConfig, algo: str) -> str | type[ActorCriticPolicy]:
    """The SB3 policy for `algo`: "MlpPolicy", or `BoundedMeanPolicy` (PPO, bounded_mean)."""
    return BoundedMeanPolicy if algo == "ppo" and policy.bounded_mean else "MlpPolicy"


def policy_kwargs(policy: PolicyConfig, obs: ObsConfig, algo: str) -> dict[str, Any]:
    """`policy_kwargs` for SB3's `MlpPolicy` of `algo` ("ppo" or "sac")."""
    arch = list(policy.net_arch)
    kwargs: dict[str, Any] = {
        "net_arch": dict(pi=arch, vf=arch) if algo == "ppo" else dict(pi=arch, qf=arch)
    }
    if policy.extractor == "conv":
        kwargs["features_extractor_class"] = LidarConvExtractor
        kwargs["features_extractor_kwargs"] = {
            "n_elevation": obs.n_elevation,
            "n_azimuth": obs.n_azimuth,
            "conv_channels": tuple(policy.conv_channels),
        }
    return kwargs
