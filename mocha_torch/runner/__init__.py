"""Runner: the training loop, its configuration, logging, checkpoints, and loading runs."""

from mocha_torch.policy import Policy
from mocha_torch.runner.config import TrainConfig
from mocha_torch.runner.run import Run, load_run
from mocha_torch.runner.trainer import Trainer

__all__ = ["Policy", "Run", "TrainConfig", "Trainer", "load_run"]
