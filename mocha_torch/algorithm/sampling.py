"""Trade-off and design sampling, the Das-Dennis trade-off grid, the context grid and the world layout.

Worlds are laid out as ``[M designs, K trade-offs, C trials]``: world ``n = (m*K + k)*C + c``,
context ``g = m*K + k`` and each context owns ``C`` consecutive worlds (docs/architecture.md).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import Tensor

SIMPLEX_ATOL = 1e-5
"""How far a trade-off's sum may stray from 1 and still count as on the simplex."""


def as_float_tensor(value, name: str, device) -> Tensor:
    """`value` (a tensor, array or nested list of numbers) as a float32 tensor on `device`; a
    TypeError naming `name` for anything else (text, None, ragged lists, a tensor without data)."""
    try:
        tensor = torch.as_tensor(value, device=device)
    except (TypeError, ValueError, RuntimeError, NotImplementedError, OverflowError) as e:
        raise TypeError(f"{name} must be numbers (a tensor, array or list of one shape); got "
                        f"{type(value).__name__} ({str(e)[:100]})") from None
    if tensor.is_complex():  # a cast would drop the imaginary part without a word
        raise TypeError(f"{name} must be real numbers; got {tensor.dtype}")
    return tensor.to(torch.float32)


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


def _check_rows(x: Tensor, width: int | None, what: str, width_name: str, entry: str, allowed: str) -> None:
    """Raise ``ValueError`` unless ``x [..., width]`` has the width and only finite entries."""
    if x.dim() == 0 or (width is not None and x.shape[-1] != width):
        raise ValueError(f"{what} have wrong width: expected shape [..., {width or width_name}], got "
                         f"{tuple(x.shape)}; pass one {entry} in the last axis")
    if not bool(torch.isfinite(x).all()):
        raise ValueError(f"{what} contain NaN or inf; pass {allowed}")


def check_tradeoffs(w: Tensor, n_obj: int | None = None) -> None:
    """Raise ``ValueError`` unless ``w [..., n_obj]`` is finite and on the simplex.

    Validates user input (it reads values back to the host); keep it out of hot paths.
    """
    _check_rows(w, n_obj, "trade-offs", "n_obj", "weight per objective", "finite weights on the simplex")
    if bool((w < 0).any()):
        raise ValueError(
            f"trade-offs are off the simplex: negative entries (min {float(w.min()):.3g}); "
            "clip at 0 and renormalise: w = w.clamp_min(0); w = w / w.sum(-1, keepdim=True)"
        )
    err = (w.double().sum(-1) - 1).abs()
    if bool((err > SIMPLEX_ATOL).any()):
        raise ValueError(
            f"trade-offs are off the simplex: rows must sum to 1 within {SIMPLEX_ATOL:g}, "
            f"worst is off by {float(err.max()):.3g}; renormalise: w = w / w.sum(-1, keepdim=True)"
        )


def check_designs(d: Tensor, design_dim: int | None = None) -> None:
    """Raise ``ValueError`` unless ``d [..., design_dim]`` is finite and inside ``[0, 1]``.

    Validates user input (it reads values back to the host); keep it out of hot paths.
    """
    _check_rows(d, design_dim, "designs", "design_dim", "coordinate per design dimension", "finite designs in [0, 1]")
    if bool(((d < 0) | (d > 1)).any()):
        raise ValueError(
            f"designs lie outside [0, 1] (range {float(d.min()):.3g}..{float(d.max()):.3g}); "
            "designs are normalised coordinates: rescale them to the unit box or d.clamp(0, 1)"
        )
