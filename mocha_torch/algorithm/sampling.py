"""Trade-off and design sampling, the Das-Dennis trade-off grid, the context grid and the world layout.

Worlds are laid out as ``[M designs, K trade-offs, C trials]``: world ``n = (m*K + k)*C + c``,
context ``g = m*K + k`` and each context owns ``C`` consecutive worlds (docs/architecture.md).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor


def sample_tradeoffs(
    K: int, n_obj: int, generator: torch.Generator, dtype: torch.dtype = torch.float32
) -> Tensor:
    """Draw an epoch's ``K`` trade-offs ``[K, n_obj]`` on the generator's device.

    The first ``K - n_obj`` rows are Dirichlet(1) samples (normalised ``-log U``), the last
    ``n_obj`` rows are the simplex corners (the identity), so every objective alone is trained.
    """
    if K < n_obj:
        raise ValueError(
            f"K={K} trade-offs cannot hold the {n_obj} simplex corners; use K >= n_obj"
        )
    u = torch.rand(K - n_obj, n_obj, generator=generator, device=generator.device, dtype=dtype)
    e = -torch.log1p(-u)  # [K - n_obj, n_obj] Exp(1); log1p(-u) is finite for u in [0, 1)
    dirichlet = e / e.sum(-1, keepdim=True)
    corners = torch.eye(n_obj, device=generator.device, dtype=dtype)
    return torch.cat([dirichlet, corners])


def sample_designs(
    M: int,
    design_dim: int,
    seed: int,
    device: torch.device | str | None = None,
    dtype: torch.dtype = torch.float32,
) -> Tensor:
    """Draw an epoch's ``M`` designs ``[M, design_dim]`` in ``[0, 1]`` from scrambled Sobol.

    Use a power of two for ``M``: then every 1-D projection is stratified exactly.
    """
    engine = torch.quasirandom.SobolEngine(design_dim, scramble=True, seed=seed)
    return engine.draw(M).to(device=device, dtype=dtype)


def das_dennis_partitions(n_obj: int, max_points: int) -> int:
    """Largest partition count whose Das-Dennis lattice has at most `max_points` points."""
    n_partitions = 1
    while math.comb(n_partitions + n_obj, n_obj - 1) <= max_points:
        n_partitions += 1
    return n_partitions


def simplex_grid(n_obj: int, n_partitions: int) -> np.ndarray:
    """Das-Dennis lattice on the simplex: [E, n_obj], E = C(n_partitions + n_obj - 1, n_obj - 1)."""
    from pymoo.util.ref_dirs import get_reference_directions  # pymoo only for those who draw a grid

    return get_reference_directions("das-dennis", n_obj, n_partitions=n_partitions)


def context_grid(designs: Tensor, tradeoffs: Tensor) -> Tensor:
    """All (design, trade-off) pairs: ``[M, D]`` x ``[K, n_obj]`` -> contexts ``[M*K, n_obj + D]``.

    Context ``g = m*K + k`` is ``[w_k, d_m]``.
    """
    M, K = designs.shape[0], tradeoffs.shape[0]
    w = tradeoffs.repeat(M, 1)  # [M*K, n_obj], row g holds w_{g % K}
    d = designs.repeat_interleave(K, dim=0)  # [M*K, D], row g holds d_{g // K}
    return torch.cat([w, d], dim=-1)


def world_contexts(contexts: Tensor, C: int) -> Tensor:
    """Per-context rows ``[G, ...]`` -> per-world rows ``[G*C, ...]``, each repeated ``C`` times."""
    return contexts.repeat_interleave(C, dim=0)
