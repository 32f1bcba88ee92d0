"""Building an actor-critic pair of either architecture from one size configuration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import torch
from torch import nn

from mocha_torch.checks import check_choices
from mocha_torch.networks.hypernetwork import HeadInit, HyperActor, HyperCritic, hyper_param_count
from mocha_torch.networks.mlp import MLPActor, MLPCritic, matched_width

Actor = HyperActor | MLPActor
Critic = HyperCritic | MLPCritic

Architecture = Literal["mdh", "mlp"]
ARCHITECTURES = get_args(Architecture)
"""``"mdh"``: the hypernetwork; ``"mlp"``: the parameter-matched MDMLP baseline."""


@dataclass(frozen=True)
class NetworkSizes:
    """Layer sizes of both architectures; defaults are the paper's."""

    encoder_hidden: tuple[int, ...] = (1024, 1024)
    """Hidden widths of the MDH task encoder on the context ``[w, d]``."""
    embedding_dim: int = 128
    """Width of the task embedding ``f(w, d)`` fed to the parameter head."""
    base_hidden: tuple[int, ...] = (256, 256, 128)
    """Hidden widths of the generated base policy and value networks."""
    mlp_hidden_layers: int = 3
    """Number of equal-width hidden layers of the MDMLP; the width matches the MDH's size."""
    head_init: HeadInit = "zero"
    """The MDH head W at initialisation: zero (the paper's) or random (the ablation, docs/ablations.md)."""

    def __post_init__(self) -> None:
        check_choices(self)


def build_actor_critic(
    arch: str,
    obs_dim: int,
    action_dim: int,
    n_obj: int,
    design_dim: int,
    sizes: NetworkSizes = NetworkSizes(),
    hidden_dtype: torch.dtype = torch.float32,
) -> tuple[Actor, Critic]:
    """Actor and critic of architecture ``arch`` for contexts ``[w (n_obj), d (design_dim)]``.

    For ``"mlp"`` each network's hidden width is solved so that its parameter count
    matches the MDH network it stands in for (actor for actor, critic for critic).
    ``hidden_dtype``: the precision of the per-sample hidden layers (``torch.bfloat16`` for
    ``bf16`` training); the MDH's encoder and head, and every output layer, stay float32.
    """
    actor, critic = _build(arch, obs_dim, action_dim, n_obj, design_dim, sizes)
    actor.hidden_dtype = critic.hidden_dtype = hidden_dtype
    return actor, critic


def _build(arch: str, obs_dim: int, action_dim: int, n_obj: int, design_dim: int,
           sizes: NetworkSizes) -> tuple[Actor, Critic]:
    ctx_dim = n_obj + design_dim
    mdh = dict(encoder_hidden=sizes.encoder_hidden, embedding_dim=sizes.embedding_dim, base_hidden=sizes.base_hidden)
    if arch == "mdh":
        init = sizes.head_init
        return (HyperActor(obs_dim, action_dim, ctx_dim, **mdh, head_init=init),
                HyperCritic(obs_dim, n_obj, ctx_dim, **mdh, head_init=init))
    if arch == "mlp":
        n_hidden, in_dim = sizes.mlp_hidden_layers, obs_dim + ctx_dim
        actor_target = hyper_param_count(obs_dim, 2 * action_dim, ctx_dim, **mdh)
        critic_target = hyper_param_count(obs_dim, n_obj, ctx_dim, **mdh)
        actor_width = matched_width(in_dim, 2 * action_dim, n_hidden, actor_target)
        critic_width = matched_width(in_dim, n_obj, n_hidden, critic_target)
        return (
            MLPActor(obs_dim, action_dim, ctx_dim, actor_width, n_hidden),
            MLPCritic(obs_dim, n_obj, ctx_dim, critic_width, n_hidden),
        )
    raise ValueError(f"unknown network architecture {arch!r}; valid: {', '.join(ARCHITECTURES)}")


def param_count(module: nn.Module) -> int:
    """Number of trainable parameters of ``module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
