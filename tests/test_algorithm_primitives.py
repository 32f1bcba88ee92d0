"""Sampling, vector GAE and normalisation primitives of MO-PPO, against hand-computed cases."""

import numpy as np
import pytest
import torch

from mocha_torch.algorithm import (
    RunningMeanStd,
    check_designs,
    check_tradeoffs,
    context_grid,
    merge_stats,
    normalize_per_design,
    sample_designs,
    sample_tradeoffs,
    scalarize,
    vector_gae,
    world_contexts,
)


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


def test_normalize_per_design_hand_computed():
    adv = torch.tensor([[[1.0], [3.0], [0.0], [4.0]],
                        [[1.0], [3.0], [2.0], [2.0]]])  # [T=2, N=4, 1], M = 2 groups of 2
    # group 0: {1, 3, 1, 3} mean 2 std 1; group 1: {0, 4, 2, 2} mean 2 std sqrt(2)
    s = 2**0.5
    expected = torch.tensor([[[-1.0], [1.0], [-2 / s], [2 / s]],
                             [[-1.0], [1.0], [0.0], [0.0]]])
    torch.testing.assert_close(normalize_per_design(adv, 2), expected)


def _group_stats(out, valid, M):
    T, N, n_obj = out.shape
    for m in range(M):
        rows = out[:, m * N // M:(m + 1) * N // M][valid[:, m * N // M:(m + 1) * N // M]]
        torch.testing.assert_close(rows.mean(0), torch.zeros(n_obj, dtype=out.dtype),
                                   atol=1e-10, rtol=0)
        torch.testing.assert_close(rows.var(0, unbiased=False), torch.ones(n_obj, dtype=out.dtype),
                                   atol=1e-6, rtol=0)


def test_normalize_per_design_groups():
    T, M, KC, n_obj = 5, 3, 4, 2
    adv = torch.randn(T, M * KC, n_obj, generator=_gen(0), dtype=torch.float64) * 3 + 7
    out = normalize_per_design(adv, M)
    _group_stats(out, torch.ones(T, M * KC, dtype=torch.bool), M)
    changed = adv.clone()
    changed[:, KC:2 * KC] = changed[:, KC:2 * KC] * 100 - 50  # group 1 only
    out2 = normalize_per_design(changed, M)
    assert torch.equal(out2[:, :KC], out[:, :KC])
    assert torch.equal(out2[:, 2 * KC:], out[:, 2 * KC:])
    with pytest.raises(ValueError, match="equal design groups"):
        normalize_per_design(adv, 5)


def test_normalize_per_design_mask():
    T, M, KC, n_obj = 6, 2, 5, 3
    adv = torch.randn(T, M * KC, n_obj, generator=_gen(1), dtype=torch.float64)
    valid = torch.rand(T, M * KC, generator=_gen(2)) < 0.6
    adv[~valid] = float("nan")  # invalid entries may hold anything
    out = normalize_per_design(adv, M, mask=valid)
    assert torch.equal(out[~valid], torch.zeros_like(out[~valid]))
    _group_stats(out, valid, M)


def test_scalarize():
    adv = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])  # [T=1, N=2, 2]
    w = torch.tensor([[0.25, 0.75], [1.0, 0.0]])
    torch.testing.assert_close(scalarize(adv, w), torch.tensor([[1.75, 3.0]]))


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
    rms = RunningMeanStd(2, clip=10.0)
    rms.update(torch.tensor([[0.0, 10.0], [2.0, 10.0]], dtype=torch.float64))
    # mean (1, 10), var (1, 0): feature 1 is scaled by 1/sqrt(1e-8) and clipped
    out = rms.normalize(torch.tensor([[3.0, 10.0], [1.0, 11.0]]))
    assert out.dtype == torch.float32
    torch.testing.assert_close(out, torch.tensor([[2.0, 0.0], [0.0, 10.0]]))
    restored = RunningMeanStd(2)
    restored.load_state_dict(rms.state_dict())
    assert set(rms.state_dict()) == {"mean", "var", "count"}
    assert torch.equal(restored.var, rms.var) and restored.count == 2


def test_gae_windows_are_separate_trajectories() -> None:
    """``window``: GAE over a rollout of two unrolls equals GAE over each unroll alone, the
    first's last step bootstrapping from its next value (Brax PPO's batch of unrolls)."""
    g = torch.Generator().manual_seed(0)
    T, N, n_obj = 8, 3, 2
    rewards, values, next_values = (torch.randn(T, N, n_obj, generator=g) for _ in range(3))
    terminated = torch.rand(T, N, generator=g) < 0.15
    truncated = torch.zeros(T, N, dtype=torch.bool)
    adv, ret = vector_gae(rewards, values, next_values, terminated, truncated, 0.9, 0.8, window=4)
    for w in (slice(0, 4), slice(4, 8)):
        a, r = vector_gae(rewards[w], values[w], next_values[w], terminated[w], truncated[w], 0.9, 0.8)
        torch.testing.assert_close(adv[w], a)
        torch.testing.assert_close(ret[w], r)
    whole, _ = vector_gae(rewards, values, next_values, terminated, truncated, 0.9, 0.8)
    assert not torch.allclose(whole[:4], adv[:4])  # the cut changed the first window's traces
    with pytest.raises(ValueError, match="window=3 must divide"):
        vector_gae(rewards, values, next_values, terminated, truncated, 0.9, 0.8, window=3)
