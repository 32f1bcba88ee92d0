"""Generalised advantage estimation with one advantage per objective."""

from __future__ import annotations

import torch
from torch import Tensor


def vector_gae(
    rewards: Tensor,
    values: Tensor,
    next_values: Tensor,
    terminated: Tensor,
    truncated: Tensor,
    gamma: float,
    lam: float,
    window: int | None = None,
) -> tuple[Tensor, Tensor]:
    """Per-objective GAE over an unroll; returns ``(advantages, returns)``, each ``[T, N, n_obj]``.

    ``rewards, values, next_values: [T, N, n_obj]``; ``terminated, truncated: [T, N]`` bool.
    ``values[t] = V(s_t)``; ``next_values[t] = V(s_{t+1})`` of the transition's true next state
    (the final observation before an automatic reset; the bootstrap value at ``t = T-1``).

    ``delta_t = r_t + gamma * (1 - terminated_t) * next_values_t - values_t`` (a truncated step
    bootstraps, a terminated one does not, even if its ``next_values`` are not finite), and
    ``A_t = delta_t + gamma * lam * (1 - done_t) * A_{t+1}`` with ``done = terminated | truncated``.
    ``returns = advantages + values``. With ``window``, the rollout is ``T / window`` trajectories
    of ``window`` steps each (Brax PPO's unrolls): the trace is also cut after every window's last
    step, which bootstraps from its ``next_values`` as a truncation does.
    """
    if not (rewards.shape == values.shape == next_values.shape):
        raise ValueError(
            f"rewards {tuple(rewards.shape)}, values {tuple(values.shape)} and next_values "
            f"{tuple(next_values.shape)} must share the shape [T, N, n_obj]"
        )
    if window is not None and (window < 1 or rewards.shape[0] % window):
        raise ValueError(f"window={window} must divide the rollout's T={rewards.shape[0]} steps")
    if not (terminated.shape == truncated.shape == rewards.shape[:2]):
        raise ValueError(
            f"terminated {tuple(terminated.shape)} and truncated {tuple(truncated.shape)} "
            f"must be [T, N] = {tuple(rewards.shape[:2])}"
        )
    term = terminated.unsqueeze(-1)  # [T, N, 1]
    done = (terminated | truncated).unsqueeze(-1)  # [T, N, 1]
    bootstrap = torch.where(term, 0.0, next_values)  # [T, N, n_obj]
    deltas = rewards + gamma * bootstrap - values  # [T, N, n_obj]
    advantages = torch.empty_like(deltas)
    running = torch.zeros_like(deltas[0])  # [N, n_obj], A_{t+1}
    T = deltas.shape[0]
    for t in reversed(range(T)):
        if window is not None and (t + 1) % window == 0:
            running = torch.zeros_like(running)  # a window's last step starts a new trace
        running = deltas[t] + gamma * lam * torch.where(done[t], 0.0, running)
        advantages[t] = running
    return advantages, advantages + values
