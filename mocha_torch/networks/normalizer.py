"""The running input normaliser: observations (and the MDMLP's context) to zero mean, unit scale."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

Stats = tuple[Tensor, Tensor, Tensor]
"""``(mean [D], var [D], count [])``: population statistics of ``count`` samples."""

STD_MIN, STD_MAX = 1e-6, 1e6
"""The standard deviation's bounds in ``normalize`` (Brax's ``running_statistics``)."""


@dataclass(frozen=True)
class NormalizerConfig:
    """The running normalisation of the networks' inputs; defaults are the authors' (Brax's)."""

    clip: float = 0.0
    """Clip normalised inputs to [-clip, clip]; 0: no clip (Brax's)."""
    mlp_context: bool = True
    """The MDMLP normalises its context [w, d] too, as the authors' normaliser covers [obs, d, w]; the MDH's is raw."""


def merge_stats(a: Stats, b: Stats) -> Stats:
    """Combine two sets of population statistics (Chan et al.'s parallel update).

    Either side may be empty (``count == 0``); merging two empty sides returns ``a``.
    """
    mean_a, var_a, count_a = a
    mean_b, var_b, count_b = b
    count = count_a + count_b
    frac_b = count_b / count.clamp_min(1)  # counts are whole numbers of samples
    frac_a = 1 - frac_b
    delta = mean_b - mean_a
    mean = mean_a + delta * frac_b
    var = var_a * frac_a + var_b * frac_b + delta.square() * frac_a * frac_b
    return mean, var, count


class RunningMeanStd(nn.Module):
    """Running mean and variance of ``D`` features in float64 buffers (``mean, var, count``).

    ``normalize`` returns ``(x - mean) / std`` with ``std = sqrt(var)`` kept in ``[1e-6, 1e6]``
    (Brax's ``running_statistics``), clipped to ``[-clip, clip]`` if ``clip`` is positive.

    With ``seeds = S`` (stacked seeds, ``networks/stacked.py``) it holds the statistics of ``S``
    seeds, ``mean, var [S, D]`` and ``count [S]``: ``normalize`` takes rows whose leading dimension
    is ``S`` seed-major blocks, and ``seed(s)`` is one seed's statistics, to update.
    """

    mean: Tensor
    var: Tensor
    count: Tensor
    seeds: int | None

    def __init__(self, dim: int, clip: float = 0.0, seeds: int | None = None) -> None:
        super().__init__()
        self.clip, self.seeds = clip, seeds
        lead = () if seeds is None else (seeds,)
        self.register_buffer("mean", torch.zeros(*lead, dim, dtype=torch.float64))
        self.register_buffer("var", torch.ones(*lead, dim, dtype=torch.float64))
        self.register_buffer("count", torch.zeros(lead, dtype=torch.float64))

    def seed(self, s: int) -> RunningMeanStd:
        """Seed ``s``'s statistics as one seed's ``RunningMeanStd``: its buffers are views of these,
        so that what it updates, these hold (without stacked seeds: these statistics themselves)."""
        if self.seeds is None:
            if s != 0:
                raise IndexError(f"statistics of one seed have no seed {s}")
            return self
        one = RunningMeanStd(self.mean.shape[-1], self.clip)
        one.mean, one.var, one.count = self.mean[s], self.var[s], self.count[s]
        return one

    @torch.no_grad()
    def update(self, x: Tensor, mask: Tensor | None = None) -> None:
        """Fold rows ``x [..., D]`` into the statistics; ``mask [...]`` (bool) keeps True rows.

        Raises ``ValueError`` (one host sync) if a kept row is not finite; the statistics are
        then left unchanged. Masked-out rows may hold anything. Stacked seeds update one seed's
        statistics at a time: ``seed(s).update``.
        """
        if self.seeds is not None:
            raise TypeError("the statistics of stacked seeds update one seed at a time: use seed(s).update(x, mask)")
        D = self.mean.shape[0]
        if x.shape[-1] != D:
            raise ValueError(f"expected rows of {D} features, got shape {tuple(x.shape)}")
        if mask is not None and mask.shape != x.shape[:-1]:
            raise ValueError(
                f"mask {tuple(mask.shape)} must match x's leading shape {tuple(x.shape[:-1])}"
            )
        rows = x.reshape(-1, D).to(torch.float64)  # [B, D]
        if mask is None:
            mask = torch.ones(x.shape[:-1], dtype=torch.bool, device=x.device)
        keep = mask.reshape(-1, 1)  # [B, 1]
        bad = keep & ~torch.isfinite(rows)
        if bool(bad.any()):
            raise ValueError(
                f"{int(bad.any(-1).sum())} unmasked rows hold NaN or inf (features "
                f"{bad.any(0).nonzero().flatten().tolist()}); mask them out or fix the source"
            )
        count = keep.sum().to(torch.float64)
        mean = torch.where(keep, rows, 0.0).sum(0) / count.clamp_min(1)
        var = torch.where(keep, rows - mean, 0.0).square().sum(0) / count.clamp_min(1)
        merged = merge_stats((self.mean, self.var, self.count), (mean, var, count))
        for buffer, value in zip((self.mean, self.var, self.count), merged):
            buffer.copy_(value)

    def affine(self, dtype: torch.dtype) -> tuple[Tensor, Tensor]:
        """``(mean, 1 / std)`` in ``dtype``: ``normalize`` is ``(x - mean) * (1 / std)``, then the clip."""
        return self.mean.to(dtype), self.var.sqrt().clamp(STD_MIN, STD_MAX).reciprocal().to(dtype)

    def normalize(self, x: Tensor) -> Tensor:
        """Normalise ``x [..., D]`` with the current statistics, in ``x``'s dtype; with stacked seeds
        ``x [S*B, ..., D]``, each seed's block of ``B`` leading rows with its own statistics."""
        mean, inv_std = self.affine(x.dtype)
        if self.seeds is None:
            return apply_affine(x, mean, inv_std, self.clip)
        blocks = x.unflatten(0, (self.seeds, -1))  # [S, B, ..., D]
        shape = (self.seeds, *[1] * (blocks.dim() - 2), mean.shape[-1])
        return apply_affine(blocks, mean.view(shape), inv_std.view(shape), self.clip).flatten(0, 1)


def apply_affine(x: Tensor, mean: Tensor, inv_std: Tensor, clip: float) -> Tensor:
    """``(x - mean) * inv_std``, clipped to ``[-clip, clip]`` if ``clip`` is positive: ``normalize``
    with its statistics as constants (``RunningMeanStd.affine``), as an exported policy holds them."""
    out = (x - mean) * inv_std
    return out.clamp(-clip, clip) if clip > 0 else out
