"""Building an actor-critic pair of either architecture from one size configuration."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

import torch
from torch import nn

from mocha_torch.checks import check_choices
from mocha_torch.networks.hypernetwork import HeadInit, HyperActor, HyperCritic, hyper_param_count
from mocha_torch.networks.mlp import MLPActor, MLPCritic, matched_width
from mocha_torch.networks.normalizer import NormalizerConfig, RunningMeanStd

Actor = HyperActor | MLPActor
Critic = HyperCritic | MLPCritic

Architecture = Literal["mdh", "mlp"]
ARCHITECTURES = get_args(Architecture)
"""``"mdh"``: the hypernetwork; ``"mlp"``: the parameter-matched MDMLP baseline."""

NetworkInit = Literal["lecun", "he"]
INITS = {"lecun": ("lecun_normal", "lecun_uniform"), "he": ("he", "he")}
"""``NetworkSizes.init`` -> the layer initialisation of (the MDH's task encoders, the MDMLP's layers)."""

AUTHORS_MLP_WIDTHS = (2751, 2686, 2655)
"""The MDMLP's hidden widths in MOCHA's configs, for policy and value alike (docs/fidelity.md)."""


@dataclass(frozen=True)
class NetworkSizes:
    """Layer sizes of both architectures; defaults are the paper's."""

    encoder_hidden: tuple[int, ...] = (1024, 1024)
    """Hidden widths of the MDH task encoder on the context ``[w, d]``."""
    embedding_dim: int = 128
    """Width of the task embedding ``f(w, d)`` fed to the parameter head."""
    base_hidden: tuple[int, ...] = (256, 256, 128)
    """Hidden widths of the generated base policy and value networks."""
    mlp_widths: tuple[int, ...] = AUTHORS_MLP_WIDTHS
    """Hidden widths of the MDMLP's networks (the authors'); none: mlp_hidden_layers equal layers matched to the MDH."""
    mlp_hidden_layers: int = 3
    """Equal hidden layers of each MDMLP network whose width matches its MDH network's size, where mlp_widths is empty."""
    head_init: HeadInit = "zero"
    """The MDH head W at initialisation: zero (the paper's) or random (the ablation, docs/ablations.md)."""
    init: NetworkInit = "lecun"
    """Layers of MDH encoders and MDMLP: lecun (flax's truncated normal, Brax's uniform: the authors') or he (He-uniform)."""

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
    normalizer: NormalizerConfig = NormalizerConfig(),
) -> tuple[Actor, Critic]:
    """Actor and critic of architecture ``arch`` for contexts ``[w (n_obj), d (design_dim)]``.

    For ``"mlp"`` the hidden widths are ``sizes.mlp_widths``, or, where empty, solved for each
    network so that its parameter count matches the MDH network it stands in for (actor for
    actor, critic for critic); with ``normalizer.mlp_context`` each keeps running statistics of
    its context. ``hidden_dtype``: the precision of the per-sample hidden layers
    (``torch.bfloat16`` for ``bf16`` training); the MDH's encoder and head, and every output
    layer, stay float32.
    """
    actor, critic = _build(arch, obs_dim, action_dim, n_obj, design_dim, sizes, normalizer)
    actor.hidden_dtype = critic.hidden_dtype = hidden_dtype
    return actor, critic


def _build(arch: str, obs_dim: int, action_dim: int, n_obj: int, design_dim: int,
           sizes: NetworkSizes, normalizer: NormalizerConfig) -> tuple[Actor, Critic]:
    ctx_dim = n_obj + design_dim
    mdh = dict(encoder_hidden=sizes.encoder_hidden, embedding_dim=sizes.embedding_dim, base_hidden=sizes.base_hidden)
    encoder_init, mlp_init = INITS[sizes.init]
    if arch == "mdh":
        init = dict(head_init=sizes.head_init, encoder_init=encoder_init)
        return (HyperActor(obs_dim, action_dim, ctx_dim, **mdh, **init),
                HyperCritic(obs_dim, n_obj, ctx_dim, **mdh, **init))
    if arch == "mlp":
        def widths(out_dim: int) -> tuple[int, ...]:
            if sizes.mlp_widths:
                return sizes.mlp_widths
            n_hidden = sizes.mlp_hidden_layers
            target = hyper_param_count(obs_dim, out_dim, ctx_dim, **mdh)
            return (matched_width(obs_dim + ctx_dim, out_dim, n_hidden, target),) * n_hidden

        # One set of context statistics, shared by both networks, as the authors' one normaliser.
        context_norm = RunningMeanStd(ctx_dim, clip=normalizer.clip) if normalizer.mlp_context else None
        return (
            MLPActor(obs_dim, action_dim, ctx_dim, widths(2 * action_dim), init=mlp_init, context_norm=context_norm),
            MLPCritic(obs_dim, n_obj, ctx_dim, widths(n_obj), init=mlp_init, context_norm=context_norm),
        )
    raise ValueError(f"unknown network architecture {arch!r}; valid: {', '.join(ARCHITECTURES)}")


def param_count(module: nn.Module) -> int:
    """Number of trainable parameters of ``module``."""
    return sum(p.numel() for p in module.parameters() if p.requires_grad)
