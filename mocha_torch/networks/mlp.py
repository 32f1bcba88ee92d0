"""The MDMLP baseline: plain MLPs on ``[obs, w, d]``, with the MDH's interface.

``make_params`` passes the context through, so the per-step network does all the work:
this is what makes the MDMLP slower to train than the MDH at an equal parameter count.
"""

from __future__ import annotations

import math
from typing import Literal

import torch
from torch import Tensor, nn

from mocha_torch.networks import distributions
from mocha_torch.networks.functional import check_grouped, check_width, hidden_precision, kaiming_init_, lecun_init_
from mocha_torch.networks.normalizer import RunningMeanStd

LayerInit = Literal["he", "lecun_normal", "lecun_uniform"]
"""``"he"``: Kaiming-uniform with the ReLU gain on hidden layers, gain 1 on the output;
``"lecun_normal"``: flax ``nn.Dense``'s default (truncated normal, variance ``1 / fan_in``);
``"lecun_uniform"``: Brax's MLP default. Biases start at zero under all three."""


def build_mlp(
    in_dim: int,
    hidden: tuple[int, ...],
    out_dim: int,
    activation: type[nn.Module],
    activate_output: bool = False,
    init: LayerInit = "he",
) -> nn.Sequential:
    """``nn.Linear`` stack ``in_dim -> *hidden -> out_dim``, initialised by ``init``.

    ``activation`` follows every hidden layer, and the output layer too when ``activate_output``.
    """
    widths = [in_dim, *hidden, out_dim]
    layers: list[nn.Module] = []
    for i, (fan_in, fan_out) in enumerate(zip(widths[:-1], widths[1:])):
        linear = nn.Linear(fan_in, fan_out)
        activated = i < len(hidden) or activate_output
        if init == "he":
            kaiming_init_(linear.weight, linear.bias, "relu" if activated else "linear")
        else:
            lecun_init_(linear.weight, linear.bias, init.removeprefix("lecun_").replace("normal", "truncated_normal"))
        layers.append(linear)
        if activated:
            layers.append(activation())
    return nn.Sequential(*layers)


def matched_width(in_dim: int, out_dim: int, n_hidden: int, target: int) -> int:
    """Width ``h`` of ``n_hidden`` equal hidden layers whose MLP has about ``target`` params.

    The count is ``(n_hidden - 1) h^2 + (in_dim + out_dim + n_hidden) h + out_dim``; solve
    the quadratic (linear for one hidden layer) and round to the nearest integer.
    """
    a, b, c = n_hidden - 1, in_dim + out_dim + n_hidden, out_dim - target
    root = -c / b if a == 0 else (-b + math.sqrt(b * b - 4 * a * c)) / (2 * a)
    return max(1, round(root))


class ContextMLP(nn.Module):
    """SiLU MLP on ``[obs, context]`` per sample, hidden layers of ``widths``.

    ``context_norm``: running statistics of the contexts the network trains on (the trainer
    updates them); with them, the context enters normalised, as the observation does.
    """

    hidden_dtype: torch.dtype = torch.float32
    """Precision of the hidden layers (``build_actor_critic``'s ``hidden_dtype``); the output
    layer is float32."""
    seeds: int | None = None
    """Stacked seeds (``networks/stacked.py``): ``S``, the leading axis of every layer's weights, and
    contexts come ``[S*G, ...]``, seed-major; None: one seed's network."""

    def __init__(self, obs_dim: int, out_dim: int, ctx_dim: int, widths: tuple[int, ...], init: LayerInit = "he",
                 context_norm: RunningMeanStd | None = None) -> None:
        super().__init__()
        self.obs_dim, self.ctx_dim, self.out_dim = obs_dim, ctx_dim, out_dim
        self.net = build_mlp(obs_dim + ctx_dim, widths, out_dim, nn.SiLU, init=init)
        self.context_norm = context_norm

    def make_params(self, context: Tensor) -> Tensor:
        """The context ``[G, ctx_dim]``, normalised if the network keeps context statistics: the
        MDMLP generates nothing per context."""
        check_width("context", context, self.ctx_dim)
        return context if self.context_norm is None else self.context_norm.normalize(context)

    def acting_params(self, context: Tensor) -> Tensor:
        """``make_params`` (the MDH's interface; autocast casts this network's own weights)."""
        return self.make_params(context)

    def forward(self, context: Tensor, obs: Tensor) -> Tensor:
        """Raw outputs ``[G, B, out_dim]`` for ``obs [G, B, obs_dim]`` under ``context [G, ctx]``."""
        check_width("obs", obs, self.obs_dim)
        check_grouped("obs", obs, context.shape[0])
        # Every sample of context g sees the same [w, d]; expand is a view, cat copies once.
        ctx = context.unsqueeze(1).expand(-1, obs.shape[1], -1)
        x = torch.cat([obs, ctx], dim=-1)  # [G, B, in]
        if self.seeds is not None:  # stacked seeds: each seed's G*B samples through its own layers
            x = x.view(self.seeds, -1, x.shape[-1])
        *hidden, output = self.net  # the modules themselves: slicing would build a Sequential per call
        with hidden_precision(x, self.hidden_dtype):
            for layer in hidden:
                x = layer(x)
        return output(x.float()).view(*obs.shape[:2], -1)


class MLPActor(ContextMLP):
    """MDMLP policy: tanh-Gaussian parameters from ``[obs, w, d]``."""

    def __init__(self, obs_dim: int, action_dim: int, ctx_dim: int, widths: tuple[int, ...], **kwargs) -> None:
        """``kwargs``: ``ContextMLP``'s (init, context_norm)."""
        super().__init__(obs_dim, 2 * action_dim, ctx_dim, widths, **kwargs)
        self.action_dim = action_dim

    def dist_params(self, params: Tensor, obs: Tensor) -> tuple[Tensor, Tensor]:
        """``(loc, scale)``, each ``[G, B, A]``, for ``obs [G, B, obs_dim]``."""
        return distributions.loc_scale(self(params, obs))


class MLPCritic(ContextMLP):
    """MDMLP value network: one value per objective from ``[obs, w, d]``."""

    def __init__(self, obs_dim: int, n_obj: int, ctx_dim: int, widths: tuple[int, ...], **kwargs) -> None:
        """``kwargs``: ``ContextMLP``'s (init, context_norm)."""
        super().__init__(obs_dim, n_obj, ctx_dim, widths, **kwargs)
        self.n_obj = n_obj

    def values(self, params: Tensor, obs: Tensor) -> Tensor:
        """Vector values ``[G, B, n_obj]`` for ``obs [G, B, obs_dim]``."""
        return self(params, obs)
