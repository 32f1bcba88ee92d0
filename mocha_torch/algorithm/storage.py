"""Preallocated rollout buffers of one MO-PPO iteration: ``T`` steps of ``N`` worlds."""

from __future__ import annotations

import torch
from torch import Tensor

from mocha_torch.algorithm.gae import vector_gae


class RolloutStorage:
    """Buffers ``[T, N, ...]`` written in place, one step at a time, by :meth:`add`.

    ``valid [T, N]`` is False for transitions of worlds whose simulation diverged: whatever
    their other entries hold (NaN included), they are masked out of the advantages, the
    normalisation statistics and every loss term. A transition is valid only if its
    observation, reward and ``next_values`` are all finite.
    """

    def __init__(
        self,
        T: int,
        N: int,
        obs_dim: int,
        action_dim: int,
        n_obj: int,
        device: torch.device | str,
        dtype: torch.dtype = torch.float32,
    ) -> None:
        self.T, self.N = T, N

        def buffer(*shape: int, kind: torch.dtype = dtype) -> Tensor:
            return torch.zeros(T, N, *shape, dtype=kind, device=device)

        self.obs = buffer(obs_dim)  # [T, N, obs_dim], normalised by the caller
        self.u = buffer(action_dim)  # [T, N, A], pre-tanh samples
        self.log_prob = buffer()  # [T, N]
        self.values = buffer(n_obj)  # [T, N, n_obj], V(s_t)
        self.rewards = buffer(n_obj)  # [T, N, n_obj]
        self.next_values = buffer(n_obj)  # [T, N, n_obj], V of the true next state
        self.terminated = buffer(kind=torch.bool)  # [T, N]
        self.truncated = buffer(kind=torch.bool)  # [T, N]
        self.valid = buffer(kind=torch.bool)  # [T, N]

    def add(
        self,
        t: int,
        *,
        obs: Tensor,
        u: Tensor,
        log_prob: Tensor,
        rewards: Tensor,
        terminated: Tensor,
        truncated: Tensor,
        valid: Tensor,
        values: Tensor | None = None,
        next_values: Tensor | None = None,
    ) -> None:
        """Copy step ``t``'s tensors (each ``[N, ...]``) into the buffers, allocating nothing.

        ``next_values`` is ``V(final_obs)`` for truncated steps and ``V(next obs)`` otherwise
        (a terminated step's is ignored). ``values`` and ``next_values`` may be left out and
        written for the whole rollout at once (the trainer does: ``MOPPO.rollout_values``).
        """
        self.obs[t].copy_(obs)
        self.u[t].copy_(u)
        self.log_prob[t].copy_(log_prob)
        self.rewards[t].copy_(rewards)
        for buffer, x in ((self.values, values), (self.next_values, next_values)):
            if x is not None:
                buffer[t].copy_(x)
        self.terminated[t].copy_(terminated)
        self.truncated[t].copy_(truncated)
        self.valid[t].copy_(valid)

    def compute_gae(self, gamma: float, lam: float, window: int | None = None) -> tuple[Tensor, Tensor]:
        """Per-objective ``(advantages, returns)``, each ``[T, N, n_obj]``, via ``vector_gae``
        (``window``: trajectories of that many steps).

        Invalid transitions enter as zero rewards and values and end their trace (treated as
        truncated), so their advantages and returns are exactly 0 and the valid step before
        one bootstraps from its own ``next_values`` alone.
        """
        keep = self.valid.unsqueeze(-1)  # [T, N, 1]
        return vector_gae(
            torch.where(keep, self.rewards, 0.0),
            torch.where(keep, self.values, 0.0),
            torch.where(keep, self.next_values, 0.0),
            self.terminated & self.valid,
            self.truncated | ~self.valid,
            gamma,
            lam,
            window,
        )
