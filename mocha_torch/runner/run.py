"""A trained run loaded from its directory (`load_run`: notebooks, the commands): its policy, critic
and config; and the networks a config builds (`build_networks`: training and loading alike;
`build_seed_networks`: those of several seeds, stacked, for training)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Sequence

import torch

from envs import get_robot
from mocha_torch.env import resolve_device
from mocha_torch.networks import Critic, build_actor_critic
from mocha_torch.networks.normalizer import RunningMeanStd
from mocha_torch.networks.stacked import stack_networks
from mocha_torch.policy import ContextPolicy, TrainedPolicy
from mocha_torch.run_dir import CHECKPOINT, RunDir
from mocha_torch.runner.checkpoint import damaged, load_checkpoint
from mocha_torch.runner.config import TrainConfig
from mocha_torch.runner.migrations import saved_config

DIMS = ("obs_dim", "action_dim", "n_obj", "design_dim")
"""What a checkpoint's `dims` holds: the sizes of the environment trained on."""


@dataclass
class Run(TrainedPolicy):
    """A training run directory's policy (`run.policy(tradeoff, design)` is one context's), critic
    and config."""

    config: TrainConfig
    critic: Critic


def build_networks(cfg: TrainConfig, dims: dict[str, int],
                   hidden_dtype: torch.dtype = torch.float32) -> tuple[ContextPolicy, Critic]:
    """The policy (actor and empty input statistics) and critic that `cfg` builds for an
    environment of `dims` (`DIMS`)."""
    obs_dim, action_dim, n_obj, design_dim = (dims[name] for name in DIMS)
    actor, critic = build_actor_critic(cfg.arch, obs_dim, action_dim, n_obj, design_dim, cfg.network, hidden_dtype,
                                       cfg.normalizer)
    return ContextPolicy(actor, n_obj, RunningMeanStd(obs_dim, clip=cfg.normalizer.clip)), critic


def build_seed_networks(cfg: TrainConfig, seeds: Sequence[int], dims: dict[str, int],
                        hidden_dtype: torch.dtype = torch.float32) -> tuple[ContextPolicy, Critic]:
    """The policy and critic of `seeds` stacked (`networks/stacked.py`): seed `s`'s initial weights
    are those `build_networks` gives under `torch.manual_seed(s)`, as a lone run of that seed starts."""
    pairs = []
    for seed in seeds:
        torch.manual_seed(seed)
        policy, critic = build_networks(cfg, dims, hidden_dtype)
        pairs.append((policy.actor, critic))
    actor, critic = stack_networks(pairs)
    normalizer = RunningMeanStd(dims["obs_dim"], clip=cfg.normalizer.clip, seeds=len(seeds))
    return ContextPolicy(actor, dims["n_obj"], normalizer), critic


def load_run(path: str | Path, device: str | None = None) -> Run:
    """Load `path/checkpoint.pt` (or a checkpoint file) onto `device` (default: the run's, if present)."""
    path = Path(path)
    file = path / CHECKPOINT if path.is_dir() else path
    state = load_checkpoint(file)
    config = saved_config(state["config"])
    if device is None:
        device = config.device if (config.device == "cpu" or torch.cuda.is_available()) else "cpu"
    device = resolve_device(device)
    try:  # networks of other sizes than the dims and config say, or a missing entry
        policy, critic = build_networks(config, state["dims"])
        policy.actor.load_state_dict(state["ppo"]["actor"])
        critic.load_state_dict(state["ppo"]["critic"])
        policy.normalizer.load_state_dict(state["normalizer"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise damaged(file, e) from None
    policy.to(device).actor.eval()
    return Run(RunDir(file.parent, get_robot(config.robot)), policy, state["iteration"], state["env_steps"], config,
               critic.to(device).eval())
