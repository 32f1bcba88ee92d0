"""MO-PPO: trade-off/design sampling, vector GAE, per-design normalisation, the loss and the update."""

from mocha_torch.algorithm.batch import MINIBATCH_MODES, PPOBatch, from_contexts, to_contexts, trajectories
from mocha_torch.algorithm.gae import ADVANTAGE_ESTIMATORS, vector_gae
from mocha_torch.algorithm.loss import METRICS, PPOLoss, explained_variance, masked_mean, ppo_loss
from mocha_torch.algorithm.config import ADVANTAGE_NORMS, RECOMPUTES, PPOConfig
from mocha_torch.algorithm.mo_ppo import MOPPO
from mocha_torch.algorithm.normalization import normalize_groups, scalarize
from mocha_torch.algorithm.sampling import (
    context_grid,
    sample_designs,
    sample_tradeoffs,
    world_contexts,
)
from mocha_torch.algorithm.storage import RolloutStorage

__all__ = [
    "ADVANTAGE_ESTIMATORS",
    "ADVANTAGE_NORMS",
    "METRICS",
    "MINIBATCH_MODES",
    "MOPPO",
    "PPOBatch",
    "PPOConfig",
    "PPOLoss",
    "RECOMPUTES",
    "RolloutStorage",
    "context_grid",
    "explained_variance",
    "from_contexts",
    "masked_mean",
    "normalize_groups",
    "ppo_loss",
    "sample_designs",
    "sample_tradeoffs",
    "scalarize",
    "to_contexts",
    "trajectories",
    "vector_gae",
    "world_contexts",
]
