"""Random streams of stacked seeds: a draw for all of them, each seed's block from its own generator.

A seed trained beside others draws exactly what it draws alone: the same generator, seeded the
same, drawing the same shapes in the same order, into its own block of the stacked buffers.
"""

from __future__ import annotations

from typing import Callable, Sequence

import torch
from torch import Tensor


def seed_draws(draw: Callable[..., Tensor], generators: Sequence[torch.Generator], shape: Sequence[int],
               device, out: Tensor | None = None) -> Tensor:
    """`draw` (`torch.randn`, `torch.rand`) of `shape`, its leading dimension split into one equal
    block per generator, each block drawn from its own generator (into `out` if given)."""
    out = torch.empty(tuple(shape), device=device) if out is None else out
    for generator, block in zip(generators, out.chunk(len(generators))):
        draw(block.shape, generator=generator, device=device, out=block)
    return out
