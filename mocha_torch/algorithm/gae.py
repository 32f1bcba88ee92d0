"""Generalised advantage estimation with one advantage per objective, over whole trajectories."""

from __future__ import annotations

from typing import Literal, get_args

import torch
from torch import Tensor

AdvantageEstimator = Literal["brax", "gae"]
ADVANTAGE_ESTIMATORS = get_args(AdvantageEstimator)
"""``"brax"``: Brax PPO's ``compute_gae`` (MOCHA's); ``"gae"``: the policy advantage is ``GAE_t``."""


def vector_gae(
    rewards: Tensor,
    values: Tensor,
    next_values: Tensor,
    terminated: Tensor,
    truncated: Tensor,
    gamma: float,
    lam: float,
    estimator: AdvantageEstimator = "gae",
    valid: Tensor | None = None,
) -> tuple[Tensor, Tensor]:
    """Per-objective ``(policy advantages, value targets)`` of trajectories, each ``[..., L, n_obj]``.

    ``rewards, values, next_values: [..., L, n_obj]`` with time in dimension -2, one trajectory
    per leading index; ``terminated, truncated: [..., L]`` bool. ``values[t] = V(s_t)`` and
    ``next_values[t] = V(s_{t+1})`` of the transition's true next state (the final observation
    before an automatic reset), so each trajectory's last step bootstraps from its own.

    ``delta_t = r_t + gamma (1 - terminated_t) next_values_t - values_t`` (a terminated step does
    not bootstrap, even from a value that is not finite) and ``GAE_t = delta_t + gamma lam (1 -
    done_t) GAE_{t+1}``, cut at ``done = terminated | truncated`` and after the last step.
    ``"gae"``: the advantage is ``GAE_t`` and a truncated step bootstraps from ``V(final obs)``.
    ``"brax"`` (Brax PPO's ``compute_gae``): a truncated step's ``delta`` is 0, and the advantage is
    ``r_t + gamma (1 - terminated_t) vs_{t+1} - V_t = delta_t + gamma (1 - done_t) GAE_{t+1}``. The
    value target is ``vs_t = GAE_t + V_t`` under both.

    ``valid [..., L]`` (bool): an invalid transition (a diverged world) enters with zero reward
    and values and ends its trace as a truncation does, so its advantage and target are 0 and the
    step before it bootstraps from its own ``next_values`` alone.

    The trace is summed in closed form: ``GAE_t = sum_{s >= t} (gamma lam)^(s - t) delta_s`` over
    the steps ``s`` that no episode end separates from ``t``: one matrix product per trajectory
    instead of a loop over its steps.
    """
    if estimator not in ADVANTAGE_ESTIMATORS:
        raise ValueError(f"unknown advantage estimator {estimator!r}; valid: {', '.join(ADVANTAGE_ESTIMATORS)}")
    if not (rewards.shape == values.shape == next_values.shape):
        raise ValueError(
            f"rewards {tuple(rewards.shape)}, values {tuple(values.shape)} and next_values "
            f"{tuple(next_values.shape)} must share the shape [..., L, n_obj]"
        )
    if not (terminated.shape == truncated.shape == rewards.shape[:-1]):
        raise ValueError(
            f"terminated {tuple(terminated.shape)} and truncated {tuple(truncated.shape)} "
            f"must be [..., L] = {tuple(rewards.shape[:-1])}"
        )
    if valid is not None:
        keep = valid.unsqueeze(-1)
        rewards, values, next_values = (torch.where(keep, x, 0.0) for x in (rewards, values, next_values))
        terminated, truncated = terminated & valid, truncated | ~valid
    term, trunc = terminated.unsqueeze(-1), truncated.unsqueeze(-1)  # [..., L, 1]
    done = term | trunc
    deltas = rewards + gamma * torch.where(term, 0.0, next_values) - values  # [..., L, n_obj]
    if estimator == "brax":
        deltas = torch.where(trunc, 0.0, deltas)
    gae = trace_weights(terminated | truncated, gamma * lam, deltas.dtype) @ deltas  # [..., L, n_obj]
    if estimator == "gae":
        return gae, gae + values
    following = torch.cat([gae[..., 1:, :], torch.zeros_like(gae[..., :1, :])], dim=-2)  # GAE_{t+1}, 0 after L
    return deltas + gamma * torch.where(done, 0.0, following), gae + values


def trace_weights(done: Tensor, decay: float, dtype: torch.dtype = torch.float32) -> Tensor:
    """``[..., L, L]`` in ``dtype``: entry ``(t, s)`` is ``decay^(s - t)`` where ``s >= t`` and no
    step of ``t .. s - 1`` is ``done [..., L]``, else 0."""
    L = done.shape[-1]
    steps = torch.arange(L, device=done.device)
    lag = steps - steps[:, None]  # [L, L]: s - t
    powers = torch.where(lag >= 0, torch.pow(decay, lag.clamp_min(0).to(torch.float64)), 0.0)  # float64: exact powers
    ends_before = torch.cumsum(done.to(torch.int32), -1) - done.to(torch.int32)  # episode ends before each step
    same_episode = ends_before.unsqueeze(-1) == ends_before.unsqueeze(-2)  # [..., L, L]
    return torch.where(same_episode, powers.to(dtype), 0.0)
