"""Functional base networks: one small MLP per context, its parameters a pytree.

A base network's parameters are a list of ``(weight [G, out, in], bias [G, out])`` pairs,
one per layer, with a leading context dimension ``G`` (the same layout as ``nn.Linear``,
batched). Applying it to ``obs [G, B, in]`` runs each layer as one ``torch.bmm``: a single
batched matmul in which context ``g``'s ``B`` samples meet context ``g``'s weights, then the
bias. Batched matmuls were faster than ``torch.func.vmap(F.linear)`` (one H200, G=1024, B=32,
paper sizes: forward 0.46 vs 0.63 ms, forward+backward 2.41 vs 2.48 ms, with ``baddbmm``),
and they leave no ``torch.func`` transform for ``torch.compile`` to trace.
"""

from __future__ import annotations

from contextlib import nullcontext

import torch
import torch.nn.functional as F
from torch import Tensor
# torch's own pytree utilities: the ones torch.compile traces natively.
from torch.utils._pytree import PyTree, tree_map

LayerParams = tuple[Tensor, Tensor]
"""``(weight [G, out, in], bias [G, out])`` of one layer."""

BaseParams = list[LayerParams]
"""All layers of a base network, input layer first."""


def layer_shapes(in_dim: int, hidden: tuple[int, ...], out_dim: int) -> list[tuple[int, int]]:
    """``(out, in)`` of every linear layer of an MLP ``in_dim -> *hidden -> out_dim``."""
    widths = [in_dim, *hidden, out_dim]
    return [(fan_out, fan_in) for fan_in, fan_out in zip(widths[:-1], widths[1:])]


def mlp_param_count(shapes: list[tuple[int, int]]) -> int:
    """Number of weights and biases of an MLP with these ``(out, in)`` layer shapes."""
    return sum(fan_out * (fan_in + 1) for fan_out, fan_in in shapes)


TRUNCATED_NORMAL_STD = 0.87962566103423978
"""The standard deviation of a standard normal truncated to [-2, 2] (JAX's and flax's constant)."""


def kaiming_init_(weight: Tensor, bias: Tensor, nonlinearity: str) -> None:
    """Kaiming-uniform ``weight [out, in]`` (fan-in mode) and zero ``bias``, in place.

    ``nonlinearity`` is what follows the layer: ``"relu"`` for ReLU and for SiLU (which has
    no gain in ``torch.nn.init`` and is ReLU-like for large inputs), ``"linear"`` for an
    output layer.
    """
    torch.nn.init.kaiming_uniform_(weight, mode="fan_in", nonlinearity=nonlinearity)
    torch.nn.init.zeros_(bias)


def lecun_init_(weight: Tensor, bias: Tensor, distribution: str) -> None:
    """LeCun ``weight [out, in]`` (variance ``1 / fan_in``) and zero ``bias``, in place.

    ``"truncated_normal"``: flax's ``nn.Dense`` default, a normal truncated to two of its standard
    deviations and scaled so that the variance is ``1 / fan_in``; ``"uniform"``: Brax's MLP
    default, ``U(-sqrt(3 / fan_in), sqrt(3 / fan_in))``.
    """
    fan_in = weight.shape[1]
    if distribution == "truncated_normal":
        std = (1 / fan_in) ** 0.5 / TRUNCATED_NORMAL_STD
        torch.nn.init.trunc_normal_(weight, std=std, a=-2 * std, b=2 * std)
    elif distribution == "uniform":
        bound = (3 / fan_in) ** 0.5
        torch.nn.init.uniform_(weight, -bound, bound)
    else:
        raise ValueError(f"unknown LeCun distribution {distribution!r}; valid: truncated_normal, uniform")
    torch.nn.init.zeros_(bias)


def init_base_flat(shapes: list[tuple[int, int]]) -> Tensor:
    """Kaiming-initialised parameters of one base network, flattened to ``[n_params]``.

    Layout per layer: weight ``[out, in]`` row-major, then bias ``[out]``; this is the
    layout ``unflatten_base`` reads. Every layer, the output one too, gets the ReLU gain: He-uniform,
    MOCHA's `kaiming_uniform` base networks (docs/fidelity.md).
    """
    chunks = []
    for fan_out, fan_in in shapes:
        weight, bias = torch.empty(fan_out, fan_in), torch.empty(fan_out)
        kaiming_init_(weight, bias, "relu")
        chunks += [weight.flatten(), bias]
    return torch.cat(chunks)


def unflatten_base(flat: Tensor, shapes: list[tuple[int, int]]) -> BaseParams:
    """Split ``flat [G, n_params]`` into per-layer ``(weight, bias)`` views (no copies)."""
    sizes = [size for fan_out, fan_in in shapes for size in (fan_out * fan_in, fan_out)]
    pieces = torch.split(flat, sizes, dim=-1)
    return [
        (pieces[2 * i].unflatten(-1, (fan_out, fan_in)), pieces[2 * i + 1])
        for i, (fan_out, fan_in) in enumerate(shapes)
    ]


def hidden_precision(x: Tensor, dtype: torch.dtype):
    """Autocast to ``dtype`` for a network's hidden layers (``bf16`` training); at float32 a
    context that changes nothing (a caller's own autocast stays in force). Autocast's cache of
    cast weights stays off: CUDA graph capture does not allow it."""
    if dtype == torch.float32:
        return nullcontext()
    return torch.autocast(x.device.type, dtype=dtype, cache_enabled=False)


def cast_hidden(params: BaseParams, dtype: torch.dtype) -> BaseParams:
    """``params`` with the hidden layers' weights and biases in ``dtype`` and the output layer
    as it is: what ``apply_base`` under ``hidden_precision`` casts them to on every call, cast
    once (acting reuses one rollout's weights at every step)."""
    *hidden, output = params
    return [(w.to(dtype), b.to(dtype)) for w, b in hidden] + [output]


def apply_base(params: BaseParams, x: Tensor, hidden_dtype: torch.dtype = torch.float32) -> Tensor:
    """Run the base MLP of every context: ``x [G, B, in] -> [G, B, out]``.

    Hidden layers use SiLU (swish, Brax PPO's default), computed in ``hidden_dtype``; the
    output layer is linear and float32, as the log-probabilities and values need.
    """
    *hidden, (weight, bias) = params
    with hidden_precision(x, hidden_dtype):
        for w, b in hidden:
            x = F.silu(linear(x, w, b))
    return linear(x.float(), weight, bias)


def linear(x: Tensor, weight: Tensor, bias: Tensor) -> Tensor:
    """``x [G, B, in] @ weight[g].T + bias[g]`` per context, the bias in the product's dtype.

    ``bmm`` and then the bias, not ``baddbmm``: ``baddbmm`` first copies the broadcast bias into
    its whole output (one activation-sized copy per layer), where the addition after the product
    fuses into the next elementwise kernel under ``torch.compile`` (docs/performance.md).
    ``weight.mT`` is a view that BLAS reads transposed.
    """
    y = torch.bmm(x, weight.mT)
    return y + bias.unsqueeze(-2).to(y.dtype)


def check_width(name: str, x: Tensor, expected: int) -> None:
    """Raise ``ValueError`` unless ``x``'s last dimension is ``expected`` wide."""
    if x.shape[-1] != expected:
        raise ValueError(f"{name} width: expected {expected}, got {x.shape[-1]} (shape {tuple(x.shape)})")


def check_grouped(name: str, x: Tensor, n_contexts: int) -> None:
    """Raise ``ValueError`` unless ``x`` is ``[G, B, width]`` with ``G == n_contexts``."""
    if x.dim() != 3 or x.shape[0] != n_contexts:
        raise ValueError(f"{name}: expected shape [{n_contexts}, B, width], got {tuple(x.shape)}")


def select_contexts(params: PyTree, idx: Tensor | slice) -> PyTree:
    """Take contexts ``idx`` (along the leading dim ``G``) of every tensor in ``params``.

    Works for any architecture's ``make_params`` output (MDH layer list, MDMLP context).
    """
    return tree_map(lambda t: t[idx], params)
