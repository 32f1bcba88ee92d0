"""MO-PPO: the loss against a hand computation, minibatching, normalisation, masking, checkpoints."""

from __future__ import annotations

import copy
import math

import pytest
import torch

from mocha_torch.algorithm import (
    METRICS,
    MOPPO,
    PPOConfig,
    RolloutStorage,
    context_grid,
    from_contexts,
    normalize_groups,
    ppo_loss,
    sample_designs,
    sample_tradeoffs,
    to_contexts,
)
from mocha_torch.networks import ARCHITECTURES, NetworkSizes, build_actor_critic
from mocha_torch.policy import ContextPolicy
from references import brax_compute_gae, gae_scan
from toy_env import fake_rollout

OBS, ACT, N_OBJ, DESIGN = 5, 3, 2, 4
M, K, C, T = 2, 4, 2, 6
G, N = M * K, M * K * C
SMALL = NetworkSizes(encoder_hidden=(32, 32), embedding_dim=8, base_hidden=(16, 16, 8), mlp_widths=(),
                     mlp_hidden_layers=3)
ONE_LAYER = NetworkSizes(encoder_hidden=(16,), embedding_dim=8, base_hidden=(8,), mlp_widths=(), mlp_hidden_layers=1)
"""One hidden layer each: fewer kernels for torch.compile to build (each costs seconds on a CPU)."""


pytestmark = pytest.mark.usefixtures("one_thread")  # conftest.py


def ppo_cfg(**fields) -> PPOConfig:
    """The tests' MO-PPO settings: minibatches of whole contexts, 4 per pass, unless given."""
    return PPOConfig(**{"minibatch_mode": "contexts", "minibatches": 4, **fields})


def networks(arch: str, normalizer=None, sizes: NetworkSizes = SMALL) -> tuple[ContextPolicy, object]:
    """A tiny policy (with `normalizer`, default empty statistics) and critic of `arch`."""
    actor, critic = build_actor_critic(arch, OBS, ACT, N_OBJ, DESIGN, sizes)
    return ContextPolicy(actor, N_OBJ, normalizer), critic


def make_algo(arch: str, cfg: PPOConfig | None = None, init_seed: int = 0, seed: int = 0,
              sizes: NetworkSizes = SMALL, **speed) -> MOPPO:
    """MOPPO over tiny networks, reproducibly initialised; ``speed``: its speed switches."""
    torch.manual_seed(init_seed)
    return MOPPO(*networks(arch, sizes=sizes), cfg or ppo_cfg(), M, K, C, "cpu", seeds=(seed,), **speed)


def make_contexts() -> torch.Tensor:
    """The ``[G, ctx]`` grid of M Sobol designs and K trade-offs (corners last)."""
    w = sample_tradeoffs(K, N_OBJ, torch.Generator().manual_seed(0))
    return context_grid(sample_designs(M, DESIGN, seed=0), w)


def rollout(algo: MOPPO, contexts: torch.Tensor, seed: int) -> RolloutStorage:
    """A fake environment: obs follow the actions, rewards reward ``a[:n_obj]``, a few resets."""
    return fake_rollout(algo, contexts, T, OBS, ACT, seed, truncate=True)


def invalidate(storage: RolloutStorage, fill: str) -> RolloutStorage:
    """A copy with some transitions invalid, their entries set to garbage of kind ``fill``."""
    out = copy.deepcopy(storage)
    out.valid[2:, 3] = False  # a world diverging mid-rollout
    out.valid[:, 12:14] = False  # a whole context
    out.valid[4, 7] = False
    bad = ~out.valid
    g = torch.Generator().manual_seed(99)
    for name in ("obs", "raw_obs", "final_obs", "u", "log_prob", "values", "rewards", "next_values"):
        x = getattr(out, name)
        if fill == "nan":
            garbage = torch.full_like(x, {"rewards": 1e30, "log_prob": math.inf}.get(name, math.nan))
        else:
            garbage = 100 * torch.randn(x.shape, generator=g)
        x[bad] = garbage[bad]
    return out


def params_of(algo: MOPPO) -> list[torch.Tensor]:
    return [p.detach().clone() for p in algo.params]


# --- the loss ----------------------------------------------------------------------------


def test_ppo_loss_matches_hand_computation() -> None:
    # Five valid samples (ratios inside and outside [0.8, 1.2], both advantage signs), one
    # invalid sample full of non-finite numbers.
    ratio = torch.tensor([1.1, 1.5, 0.5, 0.9, 1.3, 1.0], dtype=torch.float64)
    old = torch.tensor([0.3, -1.0, 0.2, 0.0, 2.0, math.inf], dtype=torch.float64)
    valid = torch.tensor([True] * 5 + [False])
    log_prob = torch.where(valid, old + ratio.log(), math.nan).requires_grad_()
    adv = torch.tensor([1.0, 1.0, -1.0, 2.0, -1.0, math.nan], dtype=torch.float64)
    values = torch.tensor(
        [[0, 0], [1, 1], [2, 0], [0, 3], [1, -1], [math.nan, 0]], dtype=torch.float64, requires_grad=True
    )
    returns = torch.tensor([[1, 0], [1, 3], [0, 0], [0, 0], [1, 1], [math.inf, 0]], dtype=torch.float64)
    entropy = torch.tensor([1.0, 2.0, 3.0, 4.0, 5.0, math.nan], dtype=torch.float64, requires_grad=True)

    seed = lambda x: x[None]  # noqa: E731: one seed's samples, [1, ...]
    out = ppo_loss(*map(seed, (log_prob, old, adv, values, returns, entropy, valid)), clip=0.2, value_coef=0.5,
                   entropy_coef=0.01)
    out = type(out)(*(term[0] for term in out))  # the seed's terms

    # min(r A, clip(r) A) = [1.1, 1.2, -0.8, 1.8, -1.3] -> mean 0.4
    torch.testing.assert_close(out.policy_loss, torch.tensor(-0.4, dtype=torch.float64))
    # squared errors averaged over objectives: [0.5, 2, 2, 4.5, 2] -> mean 2.2
    torch.testing.assert_close(out.value_loss, torch.tensor(2.2, dtype=torch.float64))
    torch.testing.assert_close(out.entropy, torch.tensor(3.0, dtype=torch.float64))
    torch.testing.assert_close(out.loss, torch.tensor(-0.4 + 0.5 * 2.2 - 0.01 * 3.0, dtype=torch.float64))
    r = ratio[:5]
    torch.testing.assert_close(out.approx_kl, (r - 1 - r.log()).mean())
    torch.testing.assert_close(out.clip_fraction, torch.tensor(0.6, dtype=torch.float64))

    out.loss.backward()
    # d(-mean surrogate)/d log_prob = -r A / 5 where the unclipped term is the minimum, else 0.
    expected = torch.tensor([-1.1 / 5, 0.0, 0.0, -1.8 / 5, 1.3 / 5, 0.0], dtype=torch.float64)
    torch.testing.assert_close(log_prob.grad, expected)
    expected_values = 0.5 * (values.detach() - returns) / 5  # d(0.5 * mean_n mean_obj err^2)
    expected_values[5] = 0.0
    torch.testing.assert_close(values.grad, expected_values)
    torch.testing.assert_close(entropy.grad, torch.tensor([-0.01 / 5] * 5 + [0.0], dtype=torch.float64))


# --- minibatching and weight generation --------------------------------------------------


def update_seen(algo: MOPPO, contexts: torch.Tensor) -> tuple[list, list]:
    """One update on a rollout whose samples are tagged with their world and step (obs[..., 0]
    and obs[..., 1]); returns the contexts and observations each minibatch's actor saw."""
    storage = rollout(algo, contexts, seed=1)
    for obs in (storage.obs, storage.raw_obs):  # the update reads one of them (PPOConfig.recompute)
        obs[..., 0] = torch.arange(N, dtype=torch.float32)
        obs[..., 1] = torch.arange(T, dtype=torch.float32).unsqueeze(-1)
    seen_contexts, seen_obs = [], []
    actor = algo.policy.actor
    make_params, dist_params = actor.make_params, actor.dist_params
    actor.make_params = lambda ctx: seen_contexts.append(ctx) or make_params(ctx)
    actor.dist_params = lambda P, obs: seen_obs.append(obs) or dist_params(P, obs)
    algo.update(storage, contexts)
    return seen_contexts, seen_obs


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_minibatches_hold_whole_contexts_each_once_per_epoch(arch: str) -> None:
    cfg = ppo_cfg()
    algo = make_algo(arch, cfg)
    contexts = make_contexts()
    seen_contexts, seen_obs = update_seen(algo, contexts)

    per_mb = G // cfg.minibatches
    assert len(seen_contexts) == cfg.epochs * cfg.minibatches
    ids = [torch.cdist(ctx, contexts).argmin(-1) for ctx in seen_contexts]  # context indices
    for ctx, idx in zip(seen_contexts, ids):
        assert ctx.shape[0] == per_mb and torch.equal(ctx, contexts[idx])
    for epoch in range(cfg.epochs):
        in_epoch = torch.cat(ids[epoch * cfg.minibatches : (epoch + 1) * cfg.minibatches])
        assert torch.equal(in_epoch.sort().values, torch.arange(G))
    for idx, obs in zip(ids, seen_obs):
        assert obs.shape == (per_mb, T * C, OBS)
        for g, samples in zip(idx.tolist(), obs):
            pairs = sorted(zip(samples[:, 0].long().tolist(), samples[:, 1].long().tolist()))
            assert pairs == sorted((n, t) for n in range(g * C, (g + 1) * C) for t in range(T))

    rows = algo.layout.indices(T * C, T)
    assert rows.shape == (cfg.minibatches, per_mb)
    assert torch.equal(rows.flatten().sort().values, torch.arange(G))


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_stratified_minibatches_hold_every_context_and_the_same_whole_trajectories(arch: str) -> None:
    """MOCHA's stratified minibatches: each holds every context, with the same share of its
    trajectories (windows of ``trajectory_length`` steps of one world), each once per epoch."""
    L = 3  # T = 6: two unrolls of 3 steps, so 2 x C = 4 trajectories per context
    cfg = ppo_cfg(minibatch_mode="stratified", minibatches=2)
    torch.manual_seed(0)
    algo = MOPPO(*networks(arch), cfg, M, K, C, "cpu", trajectory_length=L)
    contexts = make_contexts()
    seen_contexts, seen_obs = update_seen(algo, contexts)
    assert len(seen_obs) == cfg.epochs * cfg.minibatches
    assert all(torch.equal(ctx, contexts) for ctx in seen_contexts)
    for epoch in range(cfg.epochs):
        trajectories = []
        for obs in seen_obs[epoch * cfg.minibatches:(epoch + 1) * cfg.minibatches]:
            assert obs.shape == (G, T * C // cfg.minibatches, OBS)
            per_context = []
            for g, samples in enumerate(obs):
                world, step = samples[:, 0].long(), samples[:, 1].long()
                assert ((world >= g * C) & (world < (g + 1) * C)).all()
                trajs = sorted({(int(w) % C, int(t) // L) for w, t in zip(world, step)})  # (trial, window)
                steps = sorted((int(w) % C, int(t)) for w, t in zip(world, step))
                assert steps == sorted((c, u * L + i) for c, u in trajs for i in range(L))  # whole windows
                per_context.append(trajs)
            assert all(t == per_context[0] for t in per_context)  # the same share of every context
            trajectories += per_context[0]
        assert sorted(trajectories) == sorted((c, u) for c in range(C) for u in range(T // L))


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_weights_generated_once_per_rollout_and_once_per_minibatch(arch: str) -> None:
    cfg = ppo_cfg()
    algo = make_algo(arch, cfg)
    contexts = make_contexts()
    calls = {"actor": 0, "critic": 0}
    for name, net in (("actor", algo.policy.actor), ("critic", algo.critic)):
        original = net.make_params

        def counted(ctx: torch.Tensor, original=original, name=name):
            calls[name] += 1
            return original(ctx)

        net.make_params = counted
    storage = rollout(algo, contexts, seed=1)  # T steps of sample and value
    assert calls == {"actor": 1, "critic": 1}
    algo.update(storage, contexts)
    steps = cfg.epochs * cfg.minibatches
    assert calls == {"actor": 1 + steps, "critic": 1 + steps}
    with pytest.raises(RuntimeError, match="begin_rollout"):
        algo.act(storage.obs[0])


# --- advantage normalisation -------------------------------------------------------------


def test_normalize_groups_per_design_vs_batch() -> None:
    g = torch.Generator().manual_seed(0)
    S = T * C
    offsets = torch.tensor([[0.0, 5.0], [3.0, -2.0]]).repeat_interleave(K, dim=0)  # [G, n_obj], per design
    adv = torch.randn(G, S, N_OBJ, generator=g) * 2 + offsets[:, None]
    valid = torch.rand(G, S, generator=g) > 0.2
    adv[~valid] = math.nan
    groups = torch.arange(G) // K

    per_design = normalize_groups(adv, groups, M, valid)
    batch = normalize_groups(adv, torch.zeros_like(groups), 1, valid)
    assert torch.isfinite(per_design).all() and (per_design[~valid] == 0).all()

    def moments(x: torch.Tensor, keep: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        vals = x[keep]  # [B, n_obj]
        return vals.mean(0), vals.std(0, unbiased=False)

    for m in range(M):
        rows = slice(m * K, (m + 1) * K)
        mean, std = moments(per_design[rows], valid[rows])
        torch.testing.assert_close(mean, torch.zeros(N_OBJ), atol=1e-6, rtol=0)
        torch.testing.assert_close(std, torch.ones(N_OBJ), atol=1e-5, rtol=0)
        group_mean, _ = moments(batch[rows], valid[rows])
        assert group_mean.abs().min() > 0.3  # batch normalisation keeps the design offsets
    mean, std = moments(batch, valid)
    torch.testing.assert_close(mean, torch.zeros(N_OBJ), atol=1e-6, rtol=0)
    torch.testing.assert_close(std, torch.ones(N_OBJ), atol=1e-5, rtol=0)


def authors_minibatch_targets(mb, values, next_values, L, gamma, lam):
    """MOCHA's loss on one minibatch, by hand: Brax's GAE per trajectory and objective (Brax's
    ``values_t_plus_1`` is the next row's value, its bootstrap the last row's next value), then
    ``(A - mean) / (std + 1e-8)`` per design and objective over the minibatch's rows, then ``w . A``.
    Returns ``(scalar advantages [G, S], value targets [G, S, n_obj])``."""
    G_mb, S, n_obj = values.shape
    adv, vs = torch.zeros(G_mb, S, n_obj), torch.zeros(G_mb, S, n_obj)
    for g in range(G_mb):
        for j in range(S // L):
            rows = slice(j * L, (j + 1) * L)
            for o in range(n_obj):
                vs[g, rows, o], adv[g, rows, o] = brax_compute_gae(
                    mb.truncated[g, rows].float(), mb.terminated[g, rows].float(), mb.rewards[g, rows, o],
                    values[g, rows, o], next_values[g, (j + 1) * L - 1, o], lam, gamma)
    scalar = torch.zeros(G_mb, S)
    for m in mb.groups.unique().tolist():
        of_design = mb.groups == m
        mean, std = adv[of_design].mean((0, 1)), adv[of_design].std((0, 1), unbiased=False)
        for g in of_design.nonzero().flatten().tolist():
            scalar[g] = ((adv[g] - mean) / (std + 1e-8) * mb.contexts[g, :n_obj]).sum(-1)
    return scalar, vs


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_advantages_are_brax_gae_recomputed_in_every_minibatch(arch: str, monkeypatch) -> None:
    """MOCHA's update: every minibatch's advantages and value targets are Brax's ``compute_gae``
    of that minibatch's trajectories (terminations and truncations among them) with the critic
    as it stands before that minibatch's step and the normaliser updated after the rollout, then
    normalised per design over the minibatch and scalarised."""
    import mocha_torch.algorithm.mo_ppo as mo_ppo
    from mocha_torch.networks.normalizer import RunningMeanStd

    L = 3  # T = 6: two unrolls per world
    cfg = ppo_cfg(minibatch_mode="stratified", minibatches=2, learning_rate=1e-2, epochs=1)
    torch.manual_seed(0)
    normalizer = RunningMeanStd(OBS)
    policy, critic = networks(arch, normalizer)
    algo = MOPPO(policy, critic, cfg, M, K, C, "cpu", trajectory_length=L)
    contexts = make_contexts()
    storage = rollout(algo, contexts, seed=1)
    g = torch.Generator().manual_seed(5)
    storage.terminated |= torch.rand(T, N, generator=g) < 0.1  # ends anywhere in a trajectory
    storage.truncated |= (torch.rand(T, N, generator=g) < 0.1) & ~storage.terminated
    assert storage.terminated.any() and storage.truncated.any()
    normalizer.update(storage.raw_obs)
    initial_critic = copy.deepcopy(critic)
    selected, checks = [], []
    select, loss = algo.layout.select, mo_ppo.ppo_loss

    def recorded_select(batch, idx, out=None):
        selected.append(select(batch, idx, out))
        return selected[-1]

    def checked_loss(**terms):
        mb = selected[-1]
        with torch.no_grad():
            references = []
            for net in (critic, initial_critic):  # the critic now, and as it was before any step
                params = net.make_params(mb.contexts)
                references.append(authors_minibatch_targets(
                    mb, net.values(params, normalizer.normalize(mb.obs)),
                    net.values(params, normalizer.normalize(mb.next_obs)), L, cfg.gamma, cfg.gae_lambda))
        checks.append((terms["advantages"].detach()[0], terms["returns"].detach()[0], references))  # the seed's
        return loss(**terms)

    monkeypatch.setattr(algo.layout, "select", recorded_select)
    monkeypatch.setattr(mo_ppo, "ppo_loss", checked_loss)
    algo.update(storage, contexts)
    assert len(checks) == cfg.minibatches
    for step, (advantages, returns, ((adv_now, vs_now), (adv_initial, vs_initial))) in enumerate(checks):
        torch.testing.assert_close(advantages, adv_now, atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(returns, vs_now, atol=1e-5, rtol=1e-5)
        if step > 0:  # after a step, the values are the updated critic's, not the rollout's
            assert (returns - vs_initial).abs().max() > 1e-3


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_update_mode_advantages_are_gae_of_the_rollout_values(arch: str) -> None:
    """``recompute="update"``, ``advantage="gae"``: GAE once per update from the values the
    rollout's critic gave, over each unroll of every world, normalised per design over the whole
    rollout (invalid transitions left out), then scalarised; ``advantage_norm="batch"`` differs."""
    L = 3
    contexts = make_contexts()
    storage = invalidate(rollout(make_algo(arch), contexts, seed=1), "nan")
    cfg = ppo_cfg(recompute="update", advantage="gae")
    algo = MOPPO(*networks(arch), cfg, M, K, C, "cpu", trajectory_length=L)
    valid = storage.valid
    raw = torch.zeros(T, N, N_OBJ)
    for n in range(N):
        for u in range(T // L):
            rows = slice(u * L, (u + 1) * L)
            keep = valid[rows, n]
            for o in range(N_OBJ):
                raw[rows, n, o] = gae_scan(*(torch.where(keep, x[rows, n, o], 0.0) for x in
                                             (storage.rewards, storage.values, storage.next_values)),
                                           storage.terminated[rows, n] & keep, storage.truncated[rows, n] | ~keep,
                                           cfg.gamma, cfg.gae_lambda)
    expected = torch.zeros(G, C * T)  # each context's samples in (c, t) order
    for m in range(M):
        worlds = range(m * K * C, (m + 1) * K * C)
        vals = torch.stack([raw[t, n] for t in range(T) for n in worlds if valid[t, n]])
        mean, std = vals.mean(0), vals.std(0, unbiased=False)
        for n in worlds:
            g, c = divmod(n, C)
            for t in range(T):
                if valid[t, n]:
                    expected[g, c * T + t] = ((raw[t, n] - mean) / (std + 1e-8) * contexts[g, :N_OBJ]).sum()
    torch.testing.assert_close(algo.prepare(storage, contexts).advantages, expected)
    batch_cfg = ppo_cfg(recompute="update", advantage="gae", advantage_norm="batch")
    algo = MOPPO(*networks(arch), batch_cfg, M, K, C, "cpu", trajectory_length=L)
    assert (algo.prepare(storage, contexts).advantages - expected).abs().max() > 1e-2


# --- masking -----------------------------------------------------------------------------


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_invalid_transitions_have_no_effect(arch: str) -> None:
    contexts = make_contexts()
    storage = rollout(make_algo(arch), contexts, seed=1)
    start = params_of(make_algo(arch))
    results = []
    for fill in ("nan", "random"):
        algo = make_algo(arch)
        metrics = algo.update(invalidate(storage, fill), contexts)
        results.append((params_of(algo), metrics))
    (params_nan, metrics_nan), (params_random, metrics_random) = results
    assert all(torch.isfinite(p).all() for p in params_nan)
    assert all(torch.equal(a, b) for a, b in zip(params_nan, params_random))
    assert any(not torch.equal(a, b) for a, b in zip(params_nan, start))
    for name in metrics_nan:
        assert torch.isfinite(metrics_nan[name]).all(), name
        assert torch.equal(metrics_nan[name], metrics_random[name]), name


# --- the update --------------------------------------------------------------------------


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_update_decreases_loss_on_its_batch(arch: str) -> None:
    algo = make_algo(arch, ppo_cfg(recompute="update"))  # fixed targets: the loss before and after compare
    contexts = make_contexts()
    storage = rollout(algo, contexts, seed=1)
    batch = algo.prepare(storage, contexts)
    everything = torch.arange(G)

    def full_loss():
        algo.generators[0].manual_seed(7)  # the same entropy sample both times
        with torch.no_grad():
            return algo.minibatch_loss(algo.layout.select(batch, everything), algo.entropy_noise(batch.u.shape))[0]

    before = full_loss()
    metrics = algo.update(storage, contexts)
    after = full_loss()
    assert after.loss < before.loss
    assert after.policy_loss < before.policy_loss
    assert after.value_loss < before.value_loss
    assert set(metrics) == {*METRICS, "explained_variance"}
    assert metrics["explained_variance"].shape == (1, N_OBJ)  # one row per seed
    assert all(metrics[name].shape == (1,) for name in METRICS)
    assert all(torch.isfinite(v).all() for v in metrics.values())


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_compiled_loss_gradient_and_update_match_plain(arch: str) -> None:
    """``compile_loss`` (``speed.update_compile``: torch.compile of the minibatch loss, forward and backward) against the
    plain path: the loss terms and the clipped gradient of one step on a fixed minibatch, then
    the parameters after a whole update, within float tolerance."""
    from torch._dynamo.utils import counters

    contexts = make_contexts()
    storage = rollout(make_algo(arch, sizes=ONE_LAYER), contexts, seed=1)  # leaves both generators below untouched
    plain, compiled = make_algo(arch, sizes=ONE_LAYER), make_algo(arch, sizes=ONE_LAYER, compile_loss=True)
    batch = plain.prepare(storage, contexts)
    compiled.prepare(storage, contexts)  # the trajectory length comes from the rollout
    mb = plain.layout.select(batch, torch.arange(G // ppo_cfg().minibatches))  # the update's minibatch shape
    noise = torch.randn(mb.u.shape, generator=torch.Generator().manual_seed(3))
    graphs_before = counters["stats"]["unique_graphs"]
    metrics = [algo.minibatch_step(mb, noise) for algo in (plain, compiled)]
    assert counters["stats"]["unique_graphs"] > graphs_before  # the compiled path did compile
    tol = dict(atol=1e-6, rtol=1e-5)
    torch.testing.assert_close(metrics[1], metrics[0], **tol)
    for p, q in zip(plain.params, compiled.params):
        torch.testing.assert_close(q.grad, p.grad, **tol)
        torch.testing.assert_close(q, p, **tol)
    updates = [algo.update(storage, contexts) for algo in (plain, compiled)]
    for key in updates[0]:
        torch.testing.assert_close(updates[1][key], updates[0][key], **tol, equal_nan=True)
    for p, q in zip(params_of(plain), params_of(compiled)):
        torch.testing.assert_close(q, p, **tol)


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_fused_adam_update_matches_foreach(arch: str) -> None:
    """``fused_adam`` (``speed.fused_adam``): a whole update with the fused Adam kernel against the default one."""
    contexts = make_contexts()
    storage = rollout(make_algo(arch), contexts, seed=1)
    plain, fused = make_algo(arch), make_algo(arch, fused_adam=True)
    assert fused.optimizer.param_groups[0]["fused"] and not plain.optimizer.param_groups[0]["fused"]
    updates = [algo.update(storage, contexts) for algo in (plain, fused)]
    for key in updates[0]:
        torch.testing.assert_close(updates[1][key], updates[0][key], atol=1e-6, rtol=1e-5, equal_nan=True)
    initial = params_of(make_algo(arch))
    assert not all(torch.equal(p, p0) for p, p0 in zip(params_of(fused), initial))  # it did step
    for p, q in zip(params_of(plain), params_of(fused)):
        torch.testing.assert_close(q, p, atol=1e-6, rtol=1e-5)


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_state_dict_round_trip_continues_identically(arch: str) -> None:
    contexts = make_contexts()
    first = make_algo(arch, seed=0)
    first.update(rollout(first, contexts, seed=1), contexts)
    first.optimizer.param_groups[0]["lr"] = 1e-3  # a schedule's change must survive too
    state = copy.deepcopy(first.state_dicts()[0])
    for group in state["optimizer"]["param_groups"]:
        group["capturable"] = group["fused"] = True  # as a --speed.update-cuda-graph / fused-Adam run saves it:
        # this run's settings must win

    second = make_algo(arch, init_seed=5, seed=123)  # other weights, other generator
    second.load_state_dicts([state])
    assert second.optimizer.param_groups[0]["lr"] == 1e-3
    assert not any(group["capturable"] or group["fused"] for group in second.optimizer.param_groups)
    runs = []
    for algo in (first, second):
        storage = rollout(algo, contexts, seed=2)
        metrics = algo.update(storage, contexts)
        runs.append((storage.u, params_of(algo), metrics))
    (u_a, params_a, metrics_a), (u_b, params_b, metrics_b) = runs
    assert torch.equal(u_a, u_b)
    assert all(torch.equal(a, b) for a, b in zip(params_a, params_b))
    assert all(torch.equal(metrics_a[k], metrics_b[k]) for k in metrics_a)


@pytest.mark.parametrize("arch", ARCHITECTURES)
def test_sample_and_value_shapes(arch: str) -> None:
    algo = make_algo(arch)
    algo.begin_rollout(make_contexts())
    obs = torch.randn(N, OBS)
    obs_n, action, u, log_prob = algo.act(obs)
    value = algo.value(obs_n)
    assert action.shape == u.shape == (N, ACT) and log_prob.shape == (N,) and value.shape == (N, N_OBJ)
    torch.testing.assert_close(action, torch.tanh(u))
    assert torch.equal(obs_n, algo.policy.normalize(obs))
    for step in (algo.act, algo.value):
        with pytest.raises(ValueError, match="obs"):
            step(obs[:-1])
    # a whole rollout's values in one pass per context are each step's own values
    rollout_obs = torch.randn(3, N, OBS)
    values = algo.rollout_values(rollout_obs)
    assert values.shape == (3, N, N_OBJ)
    for t in range(3):
        torch.testing.assert_close(values[t], algo.value(rollout_obs[t]))
    assert torch.equal(from_contexts(to_contexts(rollout_obs, algo.G), 3), rollout_obs)
    with pytest.raises(ValueError, match="obs"):
        algo.rollout_values(obs)
    # noise drawn ahead (a rollout draws every step's first) acts exactly like sample's own draw
    state = algo.generators[0].get_state()
    drawn = algo.act(obs)
    algo.generators[0].set_state(state)
    ahead = algo.act(obs, algo.action_noise())
    assert all(torch.equal(a, b) for a, b in zip(drawn, ahead))
    with pytest.raises(ValueError, match="minibatches"):
        make_algo(arch, ppo_cfg(minibatches=3))
