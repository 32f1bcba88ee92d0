"""The Multi-Objective Design Hypernetwork (MDH): ``H(w, d) = W f(w, d) + b``.

A task encoder ``f`` (SiLU MLP with a linear embedding, as MOCHA's) embeds the context ``[w, d]``; one linear head maps the
embedding to every weight and bias of a small base network, which is then applied
functionally to that context's observations. ``W`` starts at zero and ``b`` at a
Kaiming-initialised base network, so at initialisation every context gets the same,
sensibly initialised, policy or value network. ``head_init="random"`` (an ablation,
docs/ablations.md) starts ``W`` random instead: see ``random_head_weight``.
"""

from __future__ import annotations

from typing import Literal, get_args

import torch
from torch import Tensor, nn

from mocha_torch.networks import distributions
from mocha_torch.networks.functional import (
    BaseParams,
    apply_base,
    cast_hidden,
    check_grouped,
    check_width,
    init_base_flat,
    layer_shapes,
    mlp_param_count,
    unflatten_base,
)
from mocha_torch.networks.mlp import LayerInit, build_mlp
from mocha_torch.networks.stacked import by_seed

HeadInit = Literal["zero", "random"]
HEAD_INITS = get_args(HeadInit)
"""Initialisation of the head's ``W``: ``"zero"`` (the paper's) or ``"random"`` (the ablation)."""


def check_head_init(head_init: str) -> None:
    """Raise ``ValueError`` unless ``head_init`` is one of ``HEAD_INITS``."""
    if head_init not in HEAD_INITS:
        raise ValueError(f"unknown head_init {head_init!r}; valid: {', '.join(HEAD_INITS)}")


def random_head_weight(base_shapes: list[tuple[int, int]], embedding_dim: int) -> Tensor:
    """A random head weight ``W [n_base, embedding_dim]`` that keeps base networks Kaiming-sized.

    The rows generating each base layer (its weight, then its bias, as ``unflatten_base``
    reads them) are drawn like an ordinary linear layer on the embedding (Kaiming-uniform,
    fan-in ``embedding_dim``, gain 1: standard deviation ``1 / sqrt(embedding_dim)``), then
    scaled by the standard deviation of that base layer's own Kaiming weights
    (``gain / sqrt(fan_in)``, the gains ``init_base_flat`` uses). A generated parameter is then
    ``b_i + (W f)_i`` with ``std((W f)_i) = std(b_layer) * rms(f)``: every context's base network
    is ``b`` plus a context-dependent part of the same scale as ``b`` for an embedding of unit
    root-mean-square, whatever the layer's width.
    """
    blocks = []
    gain = nn.init.calculate_gain("relu")
    for fan_out, fan_in in base_shapes:
        block = torch.empty(fan_out * (fan_in + 1), embedding_dim)
        nn.init.kaiming_uniform_(block, mode="fan_in", nonlinearity="linear")
        blocks.append(block * (gain / fan_in**0.5))
    return torch.cat(blocks)


def hyper_param_count(
    obs_dim: int,
    out_dim: int,
    ctx_dim: int,
    encoder_hidden: tuple[int, ...],
    embedding_dim: int,
    base_hidden: tuple[int, ...],
) -> int:
    """Trainable parameters of a ``Hypernetwork`` (encoder + head), without building it."""
    encoder = mlp_param_count(layer_shapes(ctx_dim, encoder_hidden, embedding_dim))
    n_base = mlp_param_count(layer_shapes(obs_dim, base_hidden, out_dim))
    return encoder + (embedding_dim + 1) * n_base


class Hypernetwork(nn.Module):
    """Generates the base MLP ``obs_dim -> *base_hidden -> out_dim`` for each context.

    ``head_init`` (one of ``HEAD_INITS``) sets the head's ``W`` at initialisation. ``W`` is
    drawn last, so under the same torch seed the encoder and ``b`` of a network are the same
    tensors either way. ``encoder_init``: the task encoder's layers (flax's default, as MOCHA's).
    """

    hidden_dtype: torch.dtype = torch.float32
    """Precision of the base network's hidden layers (``build_actor_critic``'s ``hidden_dtype``)."""
    context_norm = None
    """The MDH's context enters raw: no context statistics (the MDMLP keeps some, ``ContextMLP``)."""
    seeds: int | None = None
    """Stacked seeds (``networks/stacked.py``): ``S``, the leading axis of the encoder's and head's
    weights, and contexts come ``[S*G, ctx_dim]``, seed-major; None: one seed's network."""

    def __init__(
        self,
        obs_dim: int,
        out_dim: int,
        ctx_dim: int,
        encoder_hidden: tuple[int, ...] = (1024, 1024),
        embedding_dim: int = 128,
        base_hidden: tuple[int, ...] = (256, 256, 128),
        head_init: str = "zero",
        encoder_init: LayerInit = "lecun_normal",
    ) -> None:
        super().__init__()
        check_head_init(head_init)
        self.obs_dim, self.ctx_dim, self.out_dim = obs_dim, ctx_dim, out_dim
        self.base_shapes = layer_shapes(obs_dim, base_hidden, out_dim)
        self.encoder = build_mlp(ctx_dim, encoder_hidden, embedding_dim, nn.SiLU, init=encoder_init)
        self.head = nn.Linear(embedding_dim, mlp_param_count(self.base_shapes))
        with torch.no_grad():
            self.head.weight.zero_()
            self.head.bias.copy_(init_base_flat(self.base_shapes))
            if head_init == "random":  # drawn after b, so that b is the same tensor as under "zero"
                self.head.weight.copy_(random_head_weight(self.base_shapes, embedding_dim))

    def make_params(self, context: Tensor) -> BaseParams:
        """Base-network parameters for every context ``[G, ctx_dim]`` (leading dim ``G``).

        One head matmul produces all contexts' weights ``[G, n_base]`` (stacked seeds: one batched
        matmul per layer, each seed's contexts by its own encoder and head); the layers are views into it.
        """
        check_width("context", context, self.ctx_dim)
        flat = self.head(self.encoder(by_seed(context, self.seeds)))  # [G, n_base] or [S, G, n_base]
        return unflatten_base(flat.flatten(0, -2), self.base_shapes)

    def acting_params(self, context: Tensor) -> BaseParams:
        """``make_params`` for acting, without gradients: the hidden layers already in
        ``hidden_dtype`` (bitwise what autocast would give at every step; at bf16 acting then
        reads half the bytes)."""
        params = self.make_params(context)
        return params if self.hidden_dtype == torch.float32 else cast_hidden(params, self.hidden_dtype)

    def forward(self, params: BaseParams, obs: Tensor) -> Tensor:
        """Raw base-network outputs ``[G, B, out_dim]`` for ``obs [G, B, obs_dim]``."""
        check_width("obs", obs, self.obs_dim)
        check_grouped("obs", obs, params[0][0].shape[0])
        return apply_base(params, obs, self.hidden_dtype)


class HyperActor(Hypernetwork):
    """MDH policy ``H_pi(w, d)``: base network emits tanh-Gaussian ``(loc, raw scale)``."""

    def __init__(self, obs_dim: int, action_dim: int, ctx_dim: int, **sizes) -> None:
        """``sizes``: ``Hypernetwork``'s (encoder_hidden, embedding_dim, base_hidden, head_init, encoder_init)."""
        super().__init__(obs_dim, 2 * action_dim, ctx_dim, **sizes)
        self.action_dim = action_dim

    def dist_params(self, params: BaseParams, obs: Tensor) -> tuple[Tensor, Tensor]:
        """``(loc, scale)``, each ``[G, B, A]``, for ``obs [G, B, obs_dim]``."""
        return distributions.loc_scale(self(params, obs))


class HyperCritic(Hypernetwork):
    """MDH value network ``H_V(w, d)``: base network emits one value per objective."""

    def __init__(self, obs_dim: int, n_obj: int, ctx_dim: int, **sizes) -> None:
        """``sizes``: ``Hypernetwork``'s (encoder_hidden, embedding_dim, base_hidden, head_init, encoder_init)."""
        super().__init__(obs_dim, n_obj, ctx_dim, **sizes)
        self.n_obj = n_obj

    def values(self, params: BaseParams, obs: Tensor) -> Tensor:
        """Vector values ``[G, B, n_obj]`` for ``obs [G, B, obs_dim]``."""
        return self(params, obs)
