"""MO-PPO's hyperparameters: one dataclass with a docstring per field, MOCHA's values as defaults."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal, get_args

from mocha_torch.algorithm.batch import MinibatchMode
from mocha_torch.algorithm.gae import AdvantageEstimator
from mocha_torch.checks import check_choices

AdvantageNorm = Literal["per_design", "batch"]
ADVANTAGE_NORMS = get_args(AdvantageNorm)
"""``"per_design"``: MOCHA's normalisation within each design group; ``"batch"``: the ablation."""

Recompute = Literal["minibatch", "update"]
RECOMPUTES = get_args(Recompute)
"""When values, GAE and advantages are computed: in every minibatch's loss (Brax's, MOCHA's) or
once per update."""


@dataclass
class PPOConfig:
    """MO-PPO hyperparameters; defaults are MOCHA's (docs/fidelity.md)."""

    gamma: float = 0.98
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE trace decay."""
    clip: float = 0.2
    """PPO ratio clip range ``[1 - clip, 1 + clip]``."""
    entropy_coef: float = 0.01
    """Weight of the entropy bonus subtracted from the loss."""
    value_coef: float = 0.25
    """Weight of the value loss (mean squared error over objectives and samples; Brax's 0.5 * 0.5)."""
    learning_rate: float = 5e-6
    """Adam learning rate, shared by actor and critic (constant)."""
    adam_eps: float = 1e-8
    """Adam's epsilon (optax's default, as in Brax PPO)."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip over actor and critic parameters together."""
    epochs: int = 4
    """Passes over the rollout batch per update."""
    minibatches: int = 8
    """Minibatches per pass (see ``minibatch_mode``)."""
    advantage_norm: AdvantageNorm = "per_design"
    """Advantages normalised per objective within each design group (per_design), or over the (mini)batch."""
    minibatch_mode: MinibatchMode = "stratified"
    """contexts: whole contexts per minibatch; stratified: a share of every context's trajectories."""
    advantage: AdvantageEstimator = "brax"
    """Policy advantage: brax (Brax PPO's compute_gae: r + gamma vs' - V, a truncated step 0) or gae (GAE_t, bootstrapped)."""
    recompute: Recompute = "minibatch"
    """Values, GAE, advantages: in every minibatch with the current critic and normaliser (Brax's), or once per update."""

    def __post_init__(self) -> None:
        check_choices(self)
