"""A trained run for notebooks: load it, get the policy of a (trade-off, design), act."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from mocha_torch.algorithm.sampling import as_float_tensor, check_designs, check_tradeoffs
from mocha_torch.env import resolve_device
from mocha_torch.networks import Actor, Critic, build_actor_critic, distributions
from mocha_torch.networks.normalizer import RunningMeanStd
from mocha_torch.runner.checkpoint import damaged, load_checkpoint
from mocha_torch.runner.config import TrainConfig, saved_config
from mocha_torch.runner.trainer import CHECKPOINT


@dataclass
class Policy:
    """The deterministic policy `H(w, d)`: `policy(obs [B, obs_dim]) -> actions [B, action_dim]`."""

    actor: Actor
    params: object
    normalizer: RunningMeanStd

    @torch.no_grad()
    def __call__(self, obs) -> torch.Tensor:
        obs = as_float_tensor(obs, "obs", self.normalizer.mean.device)
        width = self.normalizer.mean.shape[0]
        if obs.dim() != 2 or obs.shape[1] != width:
            raise ValueError(f"obs must have shape [B, {width}] (batch, obs_dim); got {tuple(obs.shape)}")
        loc, _ = self.actor.dist_params(self.params, self.normalizer.normalize(obs)[None])
        return distributions.mode(loc)[0]


@dataclass
class Run:
    """A training run directory's networks, observation normaliser and config."""

    path: Path
    config: TrainConfig
    actor: Actor
    critic: Critic
    normalizer: RunningMeanStd
    iteration: int
    env_steps: int
    design_dim: int

    @property
    def device(self) -> torch.device:
        return self.normalizer.mean.device

    def policy(self, tradeoff, design) -> Policy:
        """The policy for one trade-off (on the simplex) and one design (in [0, 1])."""
        w = as_float_tensor(tradeoff, "trade-off", self.device).reshape(1, -1)
        d = as_float_tensor(design, "design", self.device).reshape(1, -1)
        check_tradeoffs(w, self.critic.n_obj)
        check_designs(d, self.design_dim)
        with torch.no_grad():
            params = self.actor.make_params(torch.cat([w, d], dim=-1))
        return Policy(self.actor, params, self.normalizer)


def load_run(path: str | Path, device: str | None = None) -> Run:
    """Load `path/checkpoint.pt` (or a checkpoint file) onto `device` (default: the run's, if present)."""
    path = Path(path)
    file = path / CHECKPOINT if path.is_dir() else path
    state = load_checkpoint(file)
    config = saved_config(state["config"])
    if device is None:
        device = config.device if (config.device == "cpu" or torch.cuda.is_available()) else "cpu"
    device = resolve_device(device)
    dims = state["dims"]
    try:  # networks of other sizes than the dims and config say, or a missing entry
        actor, critic = build_actor_critic(config.arch, dims["obs_dim"], dims["action_dim"], dims["n_obj"],
                                           dims["design_dim"], config.network, normalizer=config.normalizer)
        actor.load_state_dict(state["ppo"]["actor"])
        critic.load_state_dict(state["ppo"]["critic"])
        normalizer = RunningMeanStd(dims["obs_dim"], clip=config.normalizer.clip)
        normalizer.load_state_dict(state["normalizer"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise damaged(file, e) from None
    return Run(file.parent, config, actor.to(device).eval(), critic.to(device).eval(), normalizer.to(device),
               state["iteration"], state["env_steps"], dims["design_dim"])
