"""The MO-PPO loss: clipped surrogate on the scalarised advantage, vector value error, entropy."""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import Tensor


class PPOLoss(NamedTuple):
    """The loss and its terms, each ``[S]``: one per seed (only ``loss`` carries gradients)."""

    loss: Tensor
    """``policy_loss + value_coef * value_loss - entropy_coef * entropy``."""
    policy_loss: Tensor
    """Negated clipped surrogate, averaged over valid samples."""
    value_loss: Tensor
    """Squared error of vector values against vector returns, mean over objectives and samples."""
    entropy: Tensor
    """Mean entropy estimate."""
    approx_kl: Tensor
    """Mean of ``(ratio - 1) - log(ratio)``, an estimate of KL(old || new)."""
    clip_fraction: Tensor
    """Fraction of valid samples with ``|ratio - 1| > clip``."""


METRICS = (*PPOLoss._fields, "grad_norm")
"""Scalar metrics of ``MOPPO.update``, besides ``explained_variance [n_obj]``."""


def masked_mean(x: Tensor, valid: Tensor) -> Tensor:
    """Per seed, the mean of ``x [S, ...]`` over the entries where ``valid`` (same shape, bool): ``[S]``;
    0 where there are none."""
    return torch.where(valid, x, 0.0).flatten(1).sum(1) / valid.flatten(1).sum(1).clamp_min(1)


def ppo_loss(
    log_prob: Tensor,
    old_log_prob: Tensor,
    advantages: Tensor,
    values: Tensor,
    returns: Tensor,
    entropy: Tensor,
    valid: Tensor,
    clip: float,
    value_coef: float,
    entropy_coef: float,
) -> PPOLoss:
    """Clipped PPO surrogate on scalar advantages plus the vector value loss, masked by ``valid``:
    each seed's loss over its own samples.

    ``log_prob, old_log_prob, advantages, entropy, valid: [S, ...]``; ``values, returns:
    [S, ..., n_obj]``. Invalid samples affect neither the loss nor its gradients, even where
    they hold NaN or inf.
    """
    log_ratio = torch.where(valid, log_prob - old_log_prob, 0.0)
    ratio = log_ratio.exp()
    surrogate = torch.minimum(ratio * advantages, ratio.clamp(1 - clip, 1 + clip) * advantages)
    policy_loss = -masked_mean(surrogate, valid)
    error = torch.where(valid.unsqueeze(-1), values - returns, 0.0)  # masked before squaring
    value_loss = masked_mean(error.square().mean(-1), valid)
    mean_entropy = masked_mean(entropy, valid)
    with torch.no_grad():
        approx_kl = masked_mean((ratio - 1) - log_ratio, valid)
        clip_fraction = masked_mean(((ratio - 1).abs() > clip).to(ratio.dtype), valid)
    loss = policy_loss + value_coef * value_loss - entropy_coef * mean_entropy
    return PPOLoss(loss, policy_loss, value_loss, mean_entropy, approx_kl, clip_fraction)


def explained_variance(values: Tensor, returns: Tensor, valid: Tensor) -> Tensor:
    """Per seed, ``1 - Var(returns - values) / Var(returns)`` per objective over valid entries: ``[S, n_obj]``.

    ``values, returns: [S, ..., n_obj]``, ``valid: [S, ...]``; NaN where the returns do not vary.
    """
    keep = valid.unsqueeze(-1).flatten(1, -2)  # [S, B, 1]
    count = keep.sum(1).clamp_min(1)  # [S, 1]

    def variance(x: Tensor) -> Tensor:  # [S, ..., n_obj] -> [S, n_obj]
        x = x.flatten(1, -2)
        mean = torch.where(keep, x, 0.0).sum(1, keepdim=True) / count.unsqueeze(1)
        return torch.where(keep, x - mean, 0.0).square().sum(1) / count

    var_returns = variance(returns)
    return torch.where(var_returns > 0, 1 - variance(returns - values) / var_returns, torch.nan)
