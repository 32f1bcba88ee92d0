"""The policy `H(w, d)` of every context: the actor and the running statistics of its inputs.

As Brax's `make_policy((normalizer_params, params))`: whoever holds a policy holds its input
statistics. Training acts with it and updates its statistics, the evaluations and a loaded run
take its deterministic action, `export` writes one context of it as ONNX.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable

import torch
from torch import Tensor

from mocha_torch.checks import as_float_tensor, check_designs, check_tradeoffs
from mocha_torch.networks import Actor, MLPActor, distributions
from mocha_torch.networks.normalizer import RunningMeanStd

Update = Callable[[RunningMeanStd, Tensor, Tensor | None], None]
"""How statistics take new rows: `RunningMeanStd.update` on one process; data-parallel training
merges every rank's rows (`Distributed.update_normalizer`)."""


def update_alone(normalizer: RunningMeanStd, x: Tensor, mask: Tensor | None) -> None:
    normalizer.update(x, mask)


def deterministic_action(normalize: Callable[[Tensor], Tensor], loc: Callable[[Tensor], Tensor], obs: Tensor) -> Tensor:
    """The deterministic policy: normalise the raw `obs`, apply the network (`loc`: the Gaussian's
    mean of each normalised observation), take the mode `tanh(loc)`. `ContextPolicy.deterministic`
    runs it for any contexts, `export`'s `DeployedPolicy` for one context as plain layers."""
    return distributions.mode(loc(normalize(obs)))


class ContextPolicy:
    """`H(w, d)` for contexts `[w (n_obj), d (design_dim)]`: the actor, the running statistics of
    its observations (`normalizer`, also the critic's input statistics while training) and, for
    the MDMLP, those of its context (`actor.context_norm`, shared with its critic).

    Shapes are grouped by context: `obs [G, B, obs_dim]` for `G` contexts of `B` samples each.
    `policy(tradeoff, design)` is the deterministic policy of one context (`Policy`). The policy of
    stacked seeds (`networks/stacked.py`: a stacked actor and statistics) takes the `S*G` contexts
    of its seeds, seed-major, wherever a lone policy takes `G`.
    """

    def __init__(self, actor: Actor, n_obj: int, normalizer: RunningMeanStd | None = None):
        """`n_obj`: the trade-off's part of the context; `normalizer` default: empty statistics
        (the identity)."""
        self.actor, self.n_obj = actor, n_obj
        self.normalizer = RunningMeanStd(actor.obs_dim) if normalizer is None else normalizer

    @property
    def device(self) -> torch.device:
        return self.normalizer.mean.device

    @property
    def arch(self) -> str:
        return "mlp" if isinstance(self.actor, MLPActor) else "mdh"

    @property
    def seeds(self) -> int | None:
        """The number of stacked seeds; None for one seed's policy."""
        return self.actor.seeds

    @property
    def design_dim(self) -> int:
        return self.actor.ctx_dim - self.n_obj

    def to(self, device) -> ContextPolicy:
        self.actor.to(device)
        self.normalizer.to(device)
        return self

    def normalize(self, obs: Tensor) -> Tensor:
        """Observations as the networks see them (the critic's too)."""
        return self.normalizer.normalize(obs)

    def generate(self, contexts: Tensor, acting: bool = False) -> Any:
        """The actor's parameters for `contexts [G, ctx_dim]` (the MDH's generated base networks,
        the MDMLP's normalised context). `acting`: without gradients, the hidden layers already in
        the training precision (`acting_params`); else with gradients, as the update needs them."""
        if acting:
            with torch.no_grad():
                return self.actor.acting_params(contexts)
        return self.actor.make_params(contexts)

    def act(self, params: Any, obs: Tensor, noise: Tensor) -> tuple[Tensor, Tensor, Tensor, Tensor]:
        """A sample for raw `obs [G, C, obs_dim]`: `(normalised obs, tanh(u), u, log_prob [G, C])`.
        `noise`: its standard normal draw `[G, C, action_dim]`."""
        obs_n = self.normalize(obs)
        loc, scale = self.actor.dist_params(params, obs_n)
        u = distributions.sample(loc, scale, noise=noise)
        return obs_n, torch.tanh(u), u, distributions.log_prob(loc, scale, u)

    def deterministic(self, params: Any, obs: Tensor) -> Tensor:
        """The deterministic action `tanh(loc)` `[G, B, A]` for raw `obs [G, B, obs_dim]`: normalise,
        apply the actor, take the mode."""
        return deterministic_action(self.normalize, lambda x: self.actor.dist_params(params, x)[0], obs)

    @torch.no_grad()
    def update_statistics(self, obs: Tensor, contexts: Tensor, mask: Tensor, update: Update = update_alone) -> None:
        """Fold a rollout's valid samples (`mask [..., W]`) into the statistics: raw `obs [..., W,
        obs_dim]` and, where the actor keeps context statistics, each sample's context `contexts
        [..., W, ctx_dim]`. With stacked seeds the `W` rows are the seeds' blocks, seed-major, and
        each seed's statistics take its own block's rows, as that seed alone would."""
        world_dim = mask.dim() - 1
        blocks = zip(*(x.chunk(self.seeds or 1, dim=world_dim) for x in (obs, contexts, mask)))
        for s, (seed_obs, seed_contexts, seed_mask) in enumerate(blocks):
            update(self.normalizer.seed(s), seed_obs, seed_mask)
            if self.actor.context_norm is not None:
                update(self.actor.context_norm.seed(s), seed_contexts, seed_mask)

    def __call__(self, tradeoff, design) -> Policy:
        """The policy of one trade-off (on the simplex) and one design (in [0, 1])."""
        if (self.seeds or 1) > 1:
            raise ValueError(f"the policy of {self.seeds} stacked seeds is no one policy: take one seed's "
                             f"(Trainer.seed_policy(s), or load_run of its run directory)")
        w = as_float_tensor(tradeoff, "trade-off", self.device).reshape(1, -1)
        d = as_float_tensor(design, "design", self.device).reshape(1, -1)
        check_tradeoffs(w, self.n_obj)
        check_designs(d, self.design_dim)
        context = torch.cat([w, d], dim=-1)
        with torch.no_grad():
            return Policy(self, self.generate(context), context)


@dataclass
class Policy:
    """The deterministic policy `H(w, d)` of one context: `policy(obs [B, obs_dim]) -> actions [B, action_dim]`."""

    source: ContextPolicy
    params: Any  # the actor's parameters of this context (`ContextPolicy.generate`)
    context: Tensor  # [1, n_obj + design_dim]

    @torch.no_grad()
    def __call__(self, obs) -> Tensor:
        obs = as_float_tensor(obs, "obs", self.source.device)
        width = self.source.actor.obs_dim
        if obs.dim() != 2 or obs.shape[1] != width:
            raise ValueError(f"obs must have shape [B, {width}] (batch, obs_dim); got {tuple(obs.shape)}")
        return self.source.deterministic(self.params, obs[None])[0]
