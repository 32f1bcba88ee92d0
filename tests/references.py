"""Independent reference implementations the tests compare the library against: each written out
step by step from its source, sharing no code with mocha_torch."""

import torch


def brax_compute_gae(truncation, termination, rewards, values, bootstrap_value, lambda_, discount):
    """Brax PPO's ``compute_gae`` (google/brax ``brax/training/agents/ppo/losses.py``), written out
    as its reversed scan: time-major ``[L]`` tensors of one objective of one trajectory; returns
    ``(vs, advantages)``. ``values[t + 1]`` is the next step's value, ``bootstrap_value`` the last's."""
    truncation_mask = 1 - truncation
    values_t_plus_1 = torch.cat([values[1:], bootstrap_value[None]])
    deltas = (rewards + discount * (1 - termination) * values_t_plus_1 - values) * truncation_mask
    acc, vs_minus_v = torch.zeros((), dtype=values.dtype), []
    for t in reversed(range(len(rewards))):
        acc = deltas[t] + discount * (1 - termination[t]) * truncation_mask[t] * lambda_ * acc
        vs_minus_v.insert(0, acc)
    vs = torch.stack(vs_minus_v) + values
    vs_t_plus_1 = torch.cat([vs[1:], bootstrap_value[None]])
    advantages = (rewards + discount * (1 - termination) * vs_t_plus_1 - values) * truncation_mask
    return vs, advantages


def gae_scan(rewards, values, next_values, terminated, truncated, gamma, lam):
    """GAE of one trajectory and objective (time-major ``[L]``): ``A_t = delta_t + gamma lam
    A_{t+1}``, cut where an episode ends; a truncated step bootstraps from its next value."""
    adv, following = torch.zeros_like(rewards), torch.zeros((), dtype=rewards.dtype)
    for t in reversed(range(len(rewards))):
        delta = rewards[t] + gamma * (0.0 if terminated[t] else next_values[t]) - values[t]
        following = delta + (0.0 if terminated[t] or truncated[t] else gamma * lam * following)
        adv[t] = following
    return adv
