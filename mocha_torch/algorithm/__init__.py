"""MO-PPO: trade-off/design sampling, vector GAE, per-design normalisation, observation stats."""

from mocha_torch.algorithm.gae import vector_gae
from mocha_torch.algorithm.mo_ppo import (
    ADVANTAGE_NORMS,
    METRICS,
    MOPPO,
    PPOBatch,
    PPOConfig,
    PPOLoss,
    explained_variance,
    from_contexts,
    masked_mean,
    normalize_advantages,
    ppo_loss,
    to_contexts,
)
from mocha_torch.algorithm.normalization import (
    RunningMeanStd,
    Stats,
    merge_stats,
    normalize_per_design,
    scalarize,
)
from mocha_torch.algorithm.sampling import (
    SIMPLEX_ATOL,
    check_designs,
    check_tradeoffs,
    context_grid,
    sample_designs,
    sample_tradeoffs,
    world_contexts,
)
from mocha_torch.algorithm.storage import RolloutStorage

__all__ = [
    "SIMPLEX_ATOL",
    "RunningMeanStd",
    "Stats",
    "check_designs",
    "check_tradeoffs",
    "context_grid",
    "merge_stats",
    "normalize_per_design",
    "sample_designs",
    "sample_tradeoffs",
    "scalarize",
    "vector_gae",
    "world_contexts",
    "ADVANTAGE_NORMS",
    "METRICS",
    "MOPPO",
    "PPOBatch",
    "PPOConfig",
    "PPOLoss",
    "RolloutStorage",
    "explained_variance",
    "from_contexts",
    "masked_mean",
    "normalize_advantages",
    "ppo_loss",
    "to_contexts",
]
