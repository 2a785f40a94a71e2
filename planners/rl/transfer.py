"""Start a policy with a richer observation from a checkpoint trained on a plainer one:
a finer lidar image, and/or the previous action or the near-field image added.

The observation is [lidar image (n_elevation x n_azimuth, row-major) | 13 vector features
| previous action (3), with `ObsConfig.previous_action` | near-field image, with
`ObsConfig.near_field`] (`planners.rl.wrappers`). Cells nest: with n_azimuth multiplied
by an integer fa (and n_elevation by fe), coarse cell (b, s) is exactly the union of the
fine cells (b * fe + i, s * fa + j), because both encodings bin the same ray directions
with floor(); a coarse cell holds the minimum range of its fine cells.

`refine_lidar_weights` rewrites every first-layer weight matrix that reads the
observation: the weights of coarse cell (b, s) are spread evenly over its fe * fa fine
cells (in both images), the vector features' columns and any columns after the
observation (a critic's action inputs) are copied unchanged, and the columns of a block
the checkpoint did not read start at zero. On an image whose fine cells agree within each
coarse cell the new network computes exactly what the old one did, whatever the added
blocks hold; elsewhere the mean of the fine cells stands in for their minimum, which
fine-tuning then corrects. Only an MLP extractor is supported: the conv extractor's
flattened layer has another layout.
"""

from __future__ import annotations

from typing import Any

from planners.rl.config import ObsConfig
from planners.rl.wrappers import N_PREVIOUS, N_VEC, obs_dim


def refinement_factors(old: ObsConfig, new: ObsConfig) -> tuple[int, int] | None:
    """(fe, fa) if `new` refines `old`'s lidar image by integer factors in elevation and
    azimuth (1, 1 for the same image) and may add the previous action and the near-field
    image, every other field equal; None if the two are the same encoding. Raises
    ValueError for any other difference (no meaningful weight transfer exists)."""
    if old == new:
        return None
    fe, re = divmod(new.n_elevation, old.n_elevation)
    fa, ra = divmod(new.n_azimuth, old.n_azimuth)
    grown = {"n_elevation": new.n_elevation, "n_azimuth": new.n_azimuth,
             "previous_action": new.previous_action, "near_field": new.near_field}  # fmt: skip
    same_rest = ObsConfig(**{**old.__dict__, **grown}) == new
    dropped = (old.previous_action and not new.previous_action) or (
        old.near_field and new.near_field != old.near_field
    )
    if re or ra or fe < 1 or fa < 1 or not same_rest or dropped:
        raise ValueError(
            f"cannot start this policy from the checkpoint's: the new image must refine the "
            f"old by integer factors, the previous action and the near-field image may only "
            f"be added, every other observation setting equal (old {old}, new {new})"
        )
    return fe, fa


def _column_sources(old: ObsConfig, new: ObsConfig, fe: int, fa: int):
    """For each column of `new`'s observation: the column of `old`'s it reads and the
    weight factor (0 for a block the checkpoint did not have)."""
    import torch

    n_old = old.n_elevation * old.n_azimuth
    # fine cell (b, s) reads coarse cell (b // fe, s // fa), with 1 / (fe * fa) of its weight
    band = torch.arange(new.n_elevation).repeat_interleave(new.n_azimuth)
    sector = torch.arange(new.n_azimuth).repeat(new.n_elevation)
    cells = (band // fe) * old.n_azimuth + sector // fa
    share = torch.full((len(cells),), 1.0 / (fe * fa))
    source, weight = [cells, n_old + torch.arange(N_VEC)], [share, torch.ones(N_VEC)]
    after_vec = n_old + N_VEC
    if new.previous_action:
        k = torch.arange(N_PREVIOUS)
        source.append(after_vec + k if old.previous_action else torch.zeros_like(k))
        weight.append(torch.full((N_PREVIOUS,), 1.0 if old.previous_action else 0.0))
    if new.near_field:
        start = after_vec + (N_PREVIOUS if old.previous_action else 0)
        source.append(start + cells if old.near_field else torch.zeros_like(cells))
        weight.append(share if old.near_field else torch.zeros_like(share))
    return torch.cat(source), torch.cat(weight)


def refine_lidar_weights(
    state_dict: dict[str, Any], old: ObsConfig, new: ObsConfig, expected: dict[str, Any]
) -> dict[str, Any]:
    """A copy of `state_dict` (a policy's tensors) for a network built for `new`.

    expected: the new network's own state dict; a 2-D tensor whose shape differs from
    its counterpart there by exactly the growth of the observation (columns) is
    rewritten; every other tensor must match in shape, else ValueError (wrong
    architecture)."""
    import torch

    factors = refinement_factors(old, new)
    if factors is None:
        return dict(state_dict)
    source_cols, scale = _column_sources(old, new, *factors)
    d_old, d_new = obs_dim(old), obs_dim(new)
    out: dict[str, Any] = {}
    for name, tensor in state_dict.items():
        target = expected.get(name)
        if target is None:
            raise ValueError(f"parameter {name!r} has no counterpart in the new network")
        if tuple(tensor.shape) == tuple(target.shape):
            out[name] = tensor.clone()
            continue
        if (
            tensor.dim() != 2
            or tensor.shape[0] != target.shape[0]
            or tensor.shape[1] < d_old
            or target.shape[1] - tensor.shape[1] != d_new - d_old
        ):
            raise ValueError(
                f"parameter {name!r}: shape {tuple(tensor.shape)} cannot become "
                f"{tuple(target.shape)} by refining the observation (an MLP extractor only)"
            )
        obs_part = tensor[:, source_cols] * scale.to(tensor.dtype)
        # columns after the observation (a critic's action inputs) are kept as they were
        out[name] = torch.cat([obs_part, tensor[:, d_old:]], dim=1)
    return out
