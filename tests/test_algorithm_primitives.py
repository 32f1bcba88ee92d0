"""Sampling, vector GAE and normalisation primitives of MO-PPO, against hand-computed cases."""

import numpy as np
import pytest
import torch

from mocha_torch.algorithm import (
    context_grid,
    normalize_groups,
    sample_designs,
    sample_tradeoffs,
    scalarize,
    world_contexts,
)
from mocha_torch.algorithm import vector_gae as trajectory_gae
from mocha_torch.checks import check_designs, check_tradeoffs
from mocha_torch.networks.normalizer import RunningMeanStd, merge_stats
from references import brax_compute_gae, gae_scan


def vector_gae(rewards, values, next_values, terminated, truncated, gamma, lam, estimator="gae"):
    """``vector_gae`` on time-major ``[T, N, ...]`` tensors, each world one trajectory."""
    adv, ret = trajectory_gae(*(x.transpose(0, 1) for x in (rewards, values, next_values, terminated, truncated)),
                              gamma, lam, estimator)
    return adv.transpose(0, 1), ret.transpose(0, 1)


def _gen(seed: int) -> torch.Generator:
    return torch.Generator().manual_seed(seed)


# --- sampling ----------------------------------------------------------------------------


def test_tradeoffs_on_simplex_with_corners_last():
    w = sample_tradeoffs(10, 3, _gen(0))
    assert w.shape == (10, 3)
    assert (w >= 0).all()
    torch.testing.assert_close(w.sum(-1), torch.ones(10))
    assert torch.equal(w[-3:], torch.eye(3))
    check_tradeoffs(w, 3)


def test_tradeoffs_reproducible_and_seed_dependent():
    assert torch.equal(sample_tradeoffs(8, 2, _gen(1)), sample_tradeoffs(8, 2, _gen(1)))
    assert not torch.equal(sample_tradeoffs(8, 2, _gen(1)), sample_tradeoffs(8, 2, _gen(2)))


def test_tradeoffs_only_corners_and_too_few():
    assert torch.equal(sample_tradeoffs(2, 2, _gen(0)), torch.eye(2))
    with pytest.raises(ValueError, match="K >= n_obj"):
        sample_tradeoffs(2, 3, _gen(0))


def test_dirichlet_one_marginals():
    n_obj, draws = 3, 40_000
    w = sample_tradeoffs(draws + n_obj, n_obj, _gen(3), dtype=torch.float64)[:draws]
    # Dirichlet(1) marginal is Beta(1, n-1): mean 1/n, variance (n-1) / (n^2 (n+1)).
    torch.testing.assert_close(w.mean(0), torch.full((n_obj,), 1 / n_obj, dtype=torch.float64),
                               atol=0.006, rtol=0)
    expected_var = (n_obj - 1) / (n_obj**2 * (n_obj + 1))
    torch.testing.assert_close(w.var(0), torch.full((n_obj,), expected_var, dtype=torch.float64),
                               atol=0.003, rtol=0)


def test_sobol_designs_stratify_the_box():
    d = sample_designs(64, 6, seed=0)
    assert d.shape == (64, 6)
    assert ((d >= 0) & (d <= 1)).all()
    check_designs(d, 6)
    for bins in (2, 64):  # each half holds 32 points; each 1/64 slice exactly one
        counts = torch.stack([torch.bincount((d[:, j] * bins).long(), minlength=bins)
                              for j in range(6)])
        assert (counts == 64 // bins).all()
    for i in range(6):  # every 2-D projection: 4 points in each cell of a 4 x 4 grid
        for j in range(i + 1, 6):
            cell = (d[:, i] * 4).long() * 4 + (d[:, j] * 4).long()
            assert (torch.bincount(cell, minlength=16) == 4).all()


def test_sobol_designs_seeded():
    assert torch.equal(sample_designs(16, 6, seed=5), sample_designs(16, 6, seed=5))
    assert not torch.equal(sample_designs(16, 6, seed=5), sample_designs(16, 6, seed=6))


def test_context_grid_and_world_layout():
    designs = torch.tensor([[0.1, 0.2], [0.3, 0.4]])  # M = 2, D = 2
    tradeoffs = torch.tensor([[1.0, 0.0], [0.5, 0.5], [0.0, 1.0]])  # K = 3
    contexts = context_grid(designs, tradeoffs)
    expected = torch.tensor([
        [1.0, 0.0, 0.1, 0.2], [0.5, 0.5, 0.1, 0.2], [0.0, 1.0, 0.1, 0.2],
        [1.0, 0.0, 0.3, 0.4], [0.5, 0.5, 0.3, 0.4], [0.0, 1.0, 0.3, 0.4],
    ])
    assert torch.equal(contexts, expected)
    M, K, C = 2, 3, 2
    worlds = world_contexts(contexts, C)
    assert worlds.shape == (M * K * C, 4)
    for m in range(M):
        for k in range(K):
            for c in range(C):
                assert torch.equal(worlds[(m * K + k) * C + c], expected[m * K + k])


# --- validators --------------------------------------------------------------------------


@pytest.mark.parametrize("w, n_obj, message", [
    (torch.tensor([[0.5, 0.5, 0.0]]), 2, "wrong width"),
    (torch.tensor([[float("nan"), 1.0]]), 2, "NaN"),
    (torch.tensor([[1.5, -0.5]]), 2, "negative entries"),
    (torch.tensor([[0.6, 0.6]]), 2, "sum to 1"),
    (torch.tensor([0.5, 0.5 + 2e-5]), None, "sum to 1"),
])
def test_check_tradeoffs_rejects(w, n_obj, message):
    with pytest.raises(ValueError, match=message):
        check_tradeoffs(w, n_obj)


def test_check_tradeoffs_accepts_within_tolerance():
    check_tradeoffs(torch.tensor([0.25, 0.75 + 5e-6]), 2)


@pytest.mark.parametrize("d, dim, message", [
    (torch.full((2, 5), 0.5), 6, "wrong width"),
    (torch.tensor([0.5, float("inf")]), None, "NaN or inf"),
    (torch.tensor([0.5, 1.1]), 2, r"outside \[0, 1\]"),
    (torch.tensor([-0.1, 0.5]), 2, r"outside \[0, 1\]"),
])
def test_check_designs_rejects(d, dim, message):
    with pytest.raises(ValueError, match=message):
        check_designs(d, dim)


# --- vector GAE --------------------------------------------------------------------------

GAMMA, LAM = 0.5, 0.5  # gamma * lam = 0.25


def _trajectory():
    """T = 4, N = 2, n_obj = 2. World 0 terminates at t=1 and is truncated at t=2."""
    rewards = torch.tensor([  # [T, N, n_obj]
        [[1.0, 0.0], [1.0, 2.0]],
        [[2.0, -1.0], [1.0, 0.0]],
        [[3.0, 2.0], [1.0, 2.0]],
        [[4.0, 1.0], [1.0, 0.0]],
    ])
    values = torch.tensor([
        [[1.0, 0.0], [1.0, 0.0]],
        [[1.0, 1.0], [2.0, 0.0]],
        [[2.0, 0.0], [3.0, 0.0]],
        [[2.0, 1.0], [4.0, 0.0]],
    ])
    next_values = torch.tensor([
        [[1.0, 1.0], [2.0, 0.0]],
        [[8.0, 6.0], [3.0, 0.0]],  # world 0 terminated: must not be used
        [[4.0, 2.0], [4.0, 0.0]],  # world 0 truncated: V(final obs) is bootstrapped
        [[2.0, 4.0], [4.0, 8.0]],  # bootstrap values of the unroll's last step
    ])
    terminated = torch.tensor([[False, False], [True, False], [False, False], [False, False]])
    truncated = torch.tensor([[False, False], [False, False], [True, False], [False, False]])
    return rewards, values, next_values, terminated, truncated


# World 0, delta = r + 0.5 * (1 - term) * V' - V:
#   obj 0: 1+0.5-1 = 0.5, 2-1 = 1 (no bootstrap), 3+2-2 = 3 (bootstrap 4), 4+1-2 = 3
#   obj 1: 0+0.5-0 = 0.5, -1-1 = -2, 2+1-0 = 3, 1+2-1 = 2
#   A3 = delta3; A2 = delta2 (truncated: cut); A1 = delta1 (terminated: cut); A0 = d0 + A1/4
# World 1 (no episode end), A_t = delta_t + A_{t+1} / 4:
#   obj 0: deltas 1, 0.5, 0, -1 -> A = 1.109375, 0.4375, -0.25, -1
#   obj 1: deltas 2, 0, 2, 4 -> A = 2.1875, 0.75, 3, 4
EXPECTED_ADV = torch.tensor([
    [[0.75, 0.0], [1.109375, 2.1875]],
    [[1.0, -2.0], [0.4375, 0.75]],
    [[3.0, 3.0], [-0.25, 3.0]],
    [[3.0, 2.0], [-1.0, 4.0]],
])


def test_vector_gae_hand_computed():
    rewards, values, next_values, terminated, truncated = _trajectory()
    adv, ret = vector_gae(rewards, values, next_values, terminated, truncated, GAMMA, LAM)
    torch.testing.assert_close(adv, EXPECTED_ADV, rtol=0, atol=1e-6)
    torch.testing.assert_close(ret, EXPECTED_ADV + values, rtol=0, atol=1e-6)
    torch.testing.assert_close(ret[:, 0], torch.tensor([[1.75, 0.0], [2.0, -1.0], [5.0, 3.0],
                                                        [5.0, 3.0]]), rtol=0, atol=1e-6)


def test_vector_gae_single_world_and_bootstrap_rules():
    rewards, values, next_values, terminated, truncated = _trajectory()
    one = vector_gae(rewards[:, :1], values[:, :1], next_values[:, :1], terminated[:, :1],
                     truncated[:, :1], GAMMA, LAM)[0]
    torch.testing.assert_close(one, EXPECTED_ADV[:, :1], rtol=0, atol=1e-6)
    # The terminated step ignores its next value, even a non-finite one.
    next_values[1, 0] = float("nan")
    adv, _ = vector_gae(rewards, values, next_values, terminated, truncated, GAMMA, LAM)
    torch.testing.assert_close(adv, EXPECTED_ADV, rtol=0, atol=1e-6)
    # The truncated step bootstraps: raising V(final obs) by 2 raises A2 by gamma * 2 = 1,
    # and nothing before it (the recursion is cut there).
    next_values[2, 0] += 2.0
    adv2, _ = vector_gae(rewards, values, next_values, terminated, truncated, GAMMA, LAM)
    torch.testing.assert_close(adv2 - adv, torch.zeros(4, 2, 2).index_put_(
        (torch.tensor([2, 2]), torch.tensor([0, 0]), torch.tensor([0, 1])), torch.tensor(1.0)))


# --- advantage normalisation -------------------------------------------------------------


def test_normalize_groups_hand_computed():
    adv = torch.tensor([[[1.0], [3.0]], [[1.0], [3.0]], [[0.0], [4.0]], [[2.0], [2.0]]])  # [G=4, S=2, 1]
    # contexts 0, 1 are design 0: {1, 3, 1, 3} mean 2 std 1; contexts 2, 3 design 1: {0, 4, 2, 2} mean 2 std sqrt(2)
    s = 2**0.5
    expected = torch.tensor([[[-1.0], [1.0]], [[-1.0], [1.0]], [[-2 / s], [2 / s]], [[0.0], [0.0]]])
    groups = torch.tensor([0, 0, 1, 1])
    torch.testing.assert_close(normalize_groups(adv, groups, 2, torch.ones(4, 2, dtype=torch.bool)), expected)


def _group_stats(out, valid, groups):
    for m in groups.unique():
        rows = out[groups == m][valid[groups == m]]
        torch.testing.assert_close(rows.mean(0), torch.zeros(out.shape[-1], dtype=out.dtype), atol=1e-10, rtol=0)
        torch.testing.assert_close(rows.var(0, unbiased=False), torch.ones(out.shape[-1], dtype=out.dtype),
                                   atol=1e-6, rtol=0)


def test_normalize_groups_of_any_contexts_with_a_mask():
    """Groups of contexts in any order (a minibatch of some contexts), invalid entries left out."""
    G, S, n_obj = 7, 5, 3
    adv = torch.randn(G, S, n_obj, generator=_gen(1), dtype=torch.float64) * 3 + 7
    valid = torch.rand(G, S, generator=_gen(2)) < 0.6
    adv[~valid] = float("nan")  # invalid entries may hold anything
    groups = torch.tensor([2, 0, 2, 1, 0, 2, 1])
    out = normalize_groups(adv, groups, 4, valid)  # group 3 has no context: no effect
    assert torch.equal(out[~valid], torch.zeros_like(out[~valid]))
    _group_stats(out, valid, groups)
    changed = adv.clone()
    changed[groups == 1] = changed[groups == 1] * 100 - 50  # group 1 only
    out2 = normalize_groups(changed, groups, 4, valid)
    assert torch.equal(out2[groups != 1], out[groups != 1])


def test_scalarize():
    adv = torch.tensor([[[1.0, 2.0]], [[3.0, 4.0]]])  # [G=2, S=1, 2]
    w = torch.tensor([[0.25, 0.75], [1.0, 0.0]])
    torch.testing.assert_close(scalarize(adv, w), torch.tensor([[1.75], [3.0]]))


# --- running observation statistics ------------------------------------------------------


def test_running_mean_std_matches_numpy():
    g = _gen(4)
    batches = [torch.randn(n, 3, generator=g, dtype=torch.float64) * 2 + 5 for n in (7, 1, 30)]
    batches.append(torch.randn(4, 5, 3, generator=g, dtype=torch.float64))  # [T, N, D]
    rms = RunningMeanStd(3)
    for b in batches:
        rms.update(b)
    data = np.concatenate([b.reshape(-1, 3).numpy() for b in batches])
    np.testing.assert_allclose(rms.mean.numpy(), data.mean(0), rtol=1e-12)
    np.testing.assert_allclose(rms.var.numpy(), data.var(0), rtol=1e-12)
    assert rms.count.item() == len(data)


def test_merge_stats_of_halves_equals_one_pass():
    x = torch.randn(50, 4, generator=_gen(5), dtype=torch.float64)
    first, second, whole = RunningMeanStd(4), RunningMeanStd(4), RunningMeanStd(4)
    first.update(x[:20])
    second.update(x[20:])
    whole.update(x)
    merged = merge_stats((first.mean, first.var, first.count),
                         (second.mean, second.var, second.count))
    for got, want in zip(merged, (whole.mean, whole.var, whole.count)):
        torch.testing.assert_close(got, want, rtol=1e-12, atol=0)


def test_running_mean_std_mask_and_non_finite():
    x = torch.randn(3, 10, 2, generator=_gen(6))  # [T, N, D] float32
    keep = torch.rand(3, 10, generator=_gen(7)) < 0.5
    x[~keep] = float("nan")  # masked rows may hold anything
    masked, reference = RunningMeanStd(2), RunningMeanStd(2)
    masked.update(x, mask=keep)
    reference.update(x[keep])
    assert torch.equal(masked.state_dict()["mean"], reference.mean)
    assert torch.equal(masked.var, reference.var) and masked.count == keep.sum()
    before = {k: v.clone() for k, v in masked.state_dict().items()}
    masked.update(x, mask=torch.zeros_like(keep))  # nothing kept: unchanged
    with pytest.raises(ValueError, match="NaN or inf"):
        masked.update(x)
    bad = torch.ones(4, 2)
    bad[2, 1] = float("inf")
    with pytest.raises(ValueError, match="NaN or inf"):
        masked.update(bad)
    for k, v in masked.state_dict().items():
        assert torch.equal(v, before[k])


def test_running_mean_std_normalize_and_state_dict():
    """Brax's ``running_statistics``: ``(x - mean) / std`` with the std floored at 1e-6 and no clip by
    default; ``clip`` bounds the result."""
    rms = RunningMeanStd(2)
    rms.update(torch.tensor([[0.0, 10.0], [2.0, 10.0]], dtype=torch.float64))
    # mean (1, 10), var (4 / 4 = 1, 0): feature 1's std is floored at 1e-6
    x = torch.tensor([[3.0, 10.0], [1.0, 10.5]])
    out = rms.normalize(x)
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, torch.tensor([[2.0, 0.0], [0.0, 0.5e6]]))
    rms.clip = 10.0
    torch.testing.assert_close(rms.normalize(x), torch.tensor([[2.0, 0.0], [0.0, 10.0]]))
    restored = RunningMeanStd(2)
    restored.load_state_dict(rms.state_dict())
    assert set(rms.state_dict()) == {"mean", "var", "count"}
    assert torch.equal(restored.var, rms.var) and restored.count == 2


@pytest.mark.parametrize("dtype", [torch.float64, torch.float32])
def test_vector_gae_is_brax_compute_gae_and_the_gae_scan(dtype):
    """The closed-form trace sum against the scans it replaces, on random trajectories with
    terminations and truncations anywhere: ``"brax"`` against Brax's ``compute_gae`` (fed, as Brax
    is, the next step's value and the last step's bootstrap), ``"gae"`` against the plain scan, to
    float round-off."""
    B, L, n_obj = 6, 9, 2
    g = _gen(3)
    rewards, values = (torch.randn(B, L, n_obj, generator=g, dtype=dtype) for _ in range(2))
    bootstrap = torch.randn(B, n_obj, generator=g, dtype=dtype)
    terminated = torch.rand(B, L, generator=g) < 0.15
    truncated = (torch.rand(B, L, generator=g) < 0.15) & ~terminated
    # The true next state's value: the next step's where the episode goes on, anything else at an end.
    next_values = torch.cat([values[:, 1:], bootstrap[:, None]], 1)
    ends = terminated | truncated
    next_values[ends] = torch.randn(int(ends.sum()), n_obj, generator=g, dtype=dtype)
    tol = dict(atol=1e-5, rtol=1e-5) if dtype == torch.float32 else dict(atol=1e-12, rtol=1e-12)
    adv, targets = trajectory_gae(rewards, values, next_values, terminated, truncated, 0.98, 0.95, "brax")
    gae, gae_targets = trajectory_gae(rewards, values, next_values, terminated, truncated, 0.98, 0.95, "gae")
    for b in range(B):
        for o in range(n_obj):
            vs, expected = brax_compute_gae(truncated[b].to(dtype), terminated[b].to(dtype), rewards[b, :, o],
                                            values[b, :, o], bootstrap[b, o], 0.95, 0.98)
            torch.testing.assert_close(adv[b, :, o], expected, **tol)
            torch.testing.assert_close(targets[b, :, o], vs, **tol)
            scan = gae_scan(rewards[b, :, o], values[b, :, o], next_values[b, :, o], terminated[b], truncated[b],
                            0.98, 0.95)
            torch.testing.assert_close(gae[b, :, o], scan, **tol)
            torch.testing.assert_close(gae_targets[b, :, o], scan + values[b, :, o], **tol)
    assert (adv - gae).abs().max() > 1e-2  # the two estimators differ
    with pytest.raises(ValueError, match="unknown advantage estimator"):
        trajectory_gae(rewards, values, next_values, terminated, truncated, 0.98, 0.95, "td")
