"""The trained policy (`ContextPolicy`): its input statistics, acting, the deterministic action of
many contexts at once against one context's, and the statistics a rollout updates."""

from __future__ import annotations

import copy

import pytest
import torch

from mocha_torch.networks import ARCHITECTURES, NetworkSizes, build_actor_critic, distributions
from mocha_torch.networks.normalizer import RunningMeanStd
from mocha_torch.policy import ContextPolicy

OBS, ACT, N_OBJ, DESIGN = 5, 3, 2, 4
SMALL = NetworkSizes(encoder_hidden=(16, 16), embedding_dim=8, base_hidden=(16,), mlp_widths=(16,))

pytestmark = pytest.mark.usefixtures("one_thread")  # conftest.py


def policy_of(arch: str) -> ContextPolicy:
    """A tiny policy with uneven observation statistics (and context statistics for the MDMLP)."""
    torch.manual_seed(0)
    actor, _ = build_actor_critic(arch, OBS, ACT, N_OBJ, DESIGN, SMALL)
    normalizer = RunningMeanStd(OBS)
    normalizer.update(torch.randn(200, OBS, dtype=torch.float64) * torch.linspace(0.5, 3, OBS) + 1)
    policy = ContextPolicy(actor, N_OBJ, normalizer)
    if actor.context_norm is not None:
        actor.context_norm.update(torch.rand(50, N_OBJ + DESIGN, dtype=torch.float64))
    return policy


def contexts(g: int) -> torch.Tensor:
    w = torch.distributions.Dirichlet(torch.ones(N_OBJ)).sample((g,))
    return torch.cat([w, torch.rand(g, DESIGN)], dim=-1)


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_the_deterministic_action_of_many_contexts_is_each_contexts_own(arch):
    policy, ctx, obs = policy_of(arch), contexts(3), torch.randn(3, 4, OBS) * 2
    with torch.no_grad():
        together = policy.deterministic(policy.generate(ctx), obs)
        loc, _ = policy.actor.dist_params(policy.actor.make_params(ctx), policy.normalizer.normalize(obs))
    torch.testing.assert_close(together, torch.tanh(loc), rtol=0, atol=0)  # normalise, apply, mode
    for g in range(3):
        alone = policy(ctx[g, :N_OBJ], ctx[g, N_OBJ:])(obs[g])
        torch.testing.assert_close(alone, together[g], rtol=1e-6, atol=1e-6)


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_acting_normalises_then_samples_the_squashed_gaussian(arch):
    policy, ctx, obs = policy_of(arch), contexts(2), torch.randn(2, 3, OBS)
    noise = torch.randn(2, 3, ACT)
    with torch.no_grad():
        params = policy.generate(ctx, acting=True)
        obs_n, action, u, log_prob = policy.act(params, obs, noise=noise)
        loc, scale = policy.actor.dist_params(params, policy.normalize(obs))
    torch.testing.assert_close(obs_n, policy.normalizer.normalize(obs), rtol=0, atol=0)
    torch.testing.assert_close(u, loc + scale * noise, rtol=0, atol=0)
    torch.testing.assert_close(action, torch.tanh(u), rtol=0, atol=0)
    torch.testing.assert_close(log_prob, distributions.log_prob(loc, scale, u), rtol=0, atol=0)


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_a_rollout_updates_the_observation_and_context_statistics_of_its_valid_samples(arch):
    policy = policy_of(arch)
    held = [policy.normalizer, policy.actor.context_norm]
    expected = [copy.deepcopy(n) for n in held]
    obs, ctx = torch.randn(6, 8, OBS), contexts(8).expand(6, -1, -1)
    valid = torch.rand(6, 8) < 0.7
    for reference, rows in zip(expected, (obs, ctx)):
        if reference is not None:
            reference.update(rows, valid)
    policy.update_statistics(obs, ctx, valid)
    assert (held[1] is None) == (arch == "mdh")  # the MDH's context enters raw
    for mine, reference in zip(held, expected):
        for name in ("mean", "var", "count") if mine is not None else ():
            torch.testing.assert_close(getattr(mine, name), getattr(reference, name), rtol=0, atol=0)
    assert policy.normalizer.count == 200 + valid.sum()


def test_a_context_off_the_simplex_or_outside_the_design_box_is_refused():
    policy = policy_of("mdh")
    with pytest.raises(ValueError, match="off the simplex"):
        policy([0.7, 0.7], [0.5] * DESIGN)
    with pytest.raises(ValueError, match=r"outside \[0, 1\]"):
        policy([0.5, 0.5], [1.5] + [0.5] * (DESIGN - 1))
