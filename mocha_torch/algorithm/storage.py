"""Preallocated rollout buffers of one MO-PPO iteration: ``T`` steps of ``N`` worlds."""

from __future__ import annotations

import torch
from torch import Tensor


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
        self.raw_obs = buffer(obs_dim)  # [T, N, obs_dim], as the env gave them
        self.final_obs = buffer(obs_dim)  # [T, N, obs_dim], raw: each transition's true next observation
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
        raw_obs: Tensor,
        final_obs: Tensor,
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

        ``obs`` is normalised, ``raw_obs`` as the env gave it, ``final_obs`` the transition's true
        next observation (before an automatic reset). ``next_values`` is ``V(final_obs)`` for
        truncated steps and ``V(next obs)`` otherwise (a terminated step's is ignored).
        ``values`` and ``next_values`` may be left out and written for the whole rollout at once
        (the trainer does, when advantages are computed once per update: ``MOPPO.rollout_values``).
        """
        self.obs[t].copy_(obs)
        self.raw_obs[t].copy_(raw_obs)
        self.final_obs[t].copy_(final_obs)
        self.u[t].copy_(u)
        self.log_prob[t].copy_(log_prob)
        self.rewards[t].copy_(rewards)
        for buffer, x in ((self.values, values), (self.next_values, next_values)):
            if x is not None:
                buffer[t].copy_(x)
        self.terminated[t].copy_(terminated)
        self.truncated[t].copy_(truncated)
        self.valid[t].copy_(valid)
