"""Tanh-squashed Gaussian policy distribution, as Brax PPO's ``NormalTanhDistribution``.

The actor emits ``2 * A`` numbers per sample: ``loc`` and a raw scale. PPO works with the
pre-tanh sample ``u ~ N(loc, scale)``; the environment receives ``tanh(u)``. All functions
reduce over the last (action) dimension.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import Tensor

MIN_SCALE = 1e-3
"""Floor added to ``softplus(raw)`` so the Gaussian never collapses (Brax's ``min_std``)."""

_LOG_2 = math.log(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)


def loc_scale(out: Tensor) -> tuple[Tensor, Tensor]:
    """Split raw actor output ``[..., 2A]`` into ``loc [..., A]`` and ``scale [..., A]``."""
    loc, raw_scale = out.chunk(2, dim=-1)
    return loc, F.softplus(raw_scale) + MIN_SCALE


def sample(loc: Tensor, scale: Tensor, noise: Tensor | None = None) -> Tensor:
    """Draw the pre-tanh sample ``u ~ N(loc, scale)``; the action is ``tanh(u)``. ``noise``: a
    standard normal draw of ``loc``'s shape made ahead (else drawn from torch's default generator)."""
    if noise is None:
        noise = torch.randn_like(loc)
    return loc + scale * noise


def tanh_log_det_jacobian(u: Tensor) -> Tensor:
    """``sum log(1 - tanh(u)^2)`` over actions, in the form that stays finite for large ``|u|``."""
    return (2.0 * (_LOG_2 - u - F.softplus(-2.0 * u))).sum(dim=-1)


def log_prob(loc: Tensor, scale: Tensor, u: Tensor) -> Tensor:
    """Log density of the squashed action ``tanh(u)``, from the pre-tanh ``u``: ``[...]``."""
    normal = -0.5 * ((u - loc) / scale) ** 2 - scale.log() - _HALF_LOG_2PI
    return normal.sum(dim=-1) - tanh_log_det_jacobian(u)


def entropy(scale: Tensor, u: Tensor) -> Tensor:
    """Brax's entropy estimate: Gaussian entropy plus the tanh log-det-Jacobian at ``u``.

    The squashed distribution has no closed-form entropy; Brax evaluates the Jacobian
    term at one sample (it draws a fresh one; any sample of ``N(loc, scale)`` will do).
    """
    normal = (0.5 + _HALF_LOG_2PI + scale.log()).sum(dim=-1)
    return normal + tanh_log_det_jacobian(u)


def mode(loc: Tensor) -> Tensor:
    """Deterministic action ``tanh(loc)``, used for evaluation rollouts."""
    return torch.tanh(loc)
