"""From a rollout to the update's batch, and MOCHA's advantages and value targets of a batch."""

from __future__ import annotations

import torch
from torch import Tensor

from mocha_torch.algorithm.batch import PPOBatch, to_contexts, trajectories
from mocha_torch.algorithm.config import PPOConfig
from mocha_torch.algorithm.gae import vector_gae
from mocha_torch.algorithm.normalization import normalize_groups, scalarize
from mocha_torch.algorithm.storage import RolloutStorage
from mocha_torch.networks.stacked import by_seed


class Advantages:
    """The advantages of a batch of the ``M * K`` contexts of each of ``S`` seeds (``S*M*K``,
    seed-major): vector GAE (``cfg.advantage``) over trajectories of ``steps`` steps, normalised per
    objective within each design group of a seed (``cfg.advantage_norm``), scalarised with each
    context's ``w``.

    ``steps``: the trajectory length (an unroll); if None, each world's whole rollout, set by the
    first ``prepare``.
    """

    def __init__(self, cfg: PPOConfig, M: int, K: int, device: torch.device, steps: int | None = None,
                 seeds: int = 1) -> None:
        self.cfg, self.M, self.S, self.steps = cfg, M, seeds, steps
        self.groups = torch.arange(seeds * M * K, device=device) % (M * K) // K  # each context's design in its seed

    @torch.no_grad()
    def prepare(self, storage: RolloutStorage, contexts: Tensor) -> PPOBatch:
        """The rollout regrouped per context; with ``recompute == "update"``, also its advantages
        (vector GAE from the rollout's values, normalised, scalarised) and value targets."""
        valid, G = storage.valid, len(self.groups)  # valid: [T, N]
        self.steps = self.steps or storage.T

        def grouped(x: Tensor) -> Tensor:  # [T, N, ...] -> [G, C*T, ...], invalid entries 0
            return to_contexts(torch.where(valid.view(*valid.shape, *[1] * (x.dim() - 2)), x, 0), G)

        common = dict(contexts=contexts, groups=self.groups, u=grouped(storage.u), log_prob=grouped(storage.log_prob),
                      valid=to_contexts(valid, G))
        transitions = dict(rewards=grouped(storage.rewards), terminated=to_contexts(storage.terminated, G),
                           truncated=to_contexts(storage.truncated, G))
        if self.cfg.recompute == "minibatch":
            return PPOBatch(obs=grouped(storage.raw_obs), next_obs=grouped(storage.final_obs), **common, **transitions)
        advantages, returns = self(PPOBatch(obs=grouped(storage.obs), **common, **transitions),
                                   grouped(storage.values), grouped(storage.next_values))
        return PPOBatch(obs=grouped(storage.obs), advantages=advantages, returns=returns, **common)

    def __call__(self, batch: PPOBatch, values: Tensor, next_values: Tensor) -> tuple[Tensor, Tensor]:
        """Scalarised advantages ``[G, S]`` and vector value targets ``[G, S, n_obj]`` of ``batch``'s
        transitions, from ``values`` and ``next_values [G, S, n_obj]``."""
        cfg, L = self.cfg, self.steps
        if L is None:
            raise RuntimeError("the trajectory length is not known: give MOPPO trajectory_length, or prepare a batch first")
        adv, returns = vector_gae(*(trajectories(x, L) for x in (batch.rewards, values, next_values, batch.terminated,
                                                                 batch.truncated)),
                                  cfg.gamma, cfg.gae_lambda, cfg.advantage, valid=trajectories(batch.valid, L))
        adv, returns = adv.flatten(1, 2), returns.flatten(1, 2)
        per_design = cfg.advantage_norm == "per_design"
        groups = batch.groups if per_design else torch.zeros_like(batch.groups)
        adv = normalize_groups(*(by_seed(x, self.S) for x in (adv, groups)), self.M if per_design else 1,
                               by_seed(batch.valid, self.S)).flatten(0, 1)  # within each seed
        return scalarize(adv, batch.contexts[:, : values.shape[-1]]), returns
