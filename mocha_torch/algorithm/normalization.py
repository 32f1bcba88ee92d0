"""Advantage normalisation within design groups, and scalarisation with each context's trade-off."""

from __future__ import annotations

import torch
from torch import Tensor


def normalize_groups(adv: Tensor, groups: Tensor, n_groups: int, valid: Tensor, eps: float = 1e-8) -> Tensor:
    """Normalise advantages ``adv [..., G, S, n_obj]`` (``S`` samples of each of ``G`` contexts) per
    objective within each group of contexts.

    ``groups [..., G]`` (long, in ``[0, n_groups)``) names each context's group: its design for
    MOCHA's per-design normalisation, all 0 for the whole batch. Every objective of a group is
    shifted to zero mean and scaled to unit (population) variance over the valid samples
    (``valid [..., G, S]`` bool) of the group's contexts: ``(A - mean) / (std + eps)``. Invalid entries
    come out as 0, whatever they held. Leading dimensions (stacked seeds) are separate batches: no
    group reaches across them. No host sync.
    """
    member = (groups.unsqueeze(-1) == torch.arange(n_groups, device=adv.device)).to(adv.dtype)  # [..., G, n_groups]
    keep = valid.unsqueeze(-1)  # [..., G, S, 1]
    count = (member.mT @ valid.sum(-1, keepdim=True).to(adv.dtype)).clamp_min(1)  # [..., n_groups, 1]

    def group_mean(x: Tensor) -> Tensor:  # [..., G, S, n_obj] -> each context's group mean [..., G, 1, n_obj]
        return (member @ (member.mT @ torch.where(keep, x, 0.0).sum(-2) / count)).unsqueeze(-2)

    centred = torch.where(keep, adv - group_mean(adv), 0.0)
    return centred / (group_mean(centred.square()).sqrt() + eps)


def scalarize(adv: Tensor, w: Tensor) -> Tensor:
    """Scalarise advantages ``[G, S, n_obj]`` with each context's trade-off ``w [G, n_obj]`` -> ``[G, S]``."""
    return (adv * w.unsqueeze(1)).sum(-1)
