"""A trained run: load it, get the policy of a (trade-off, design) and act (notebooks), or evaluate
its policy on many pairs at once (`RunEvaluator`: the searches; `pair_returns`: `evaluate` and `export`)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from envs import get_robot
from mocha_torch.algorithm.sampling import as_float_tensor, check_designs, check_tradeoffs
from mocha_torch.env import resolve_device
from mocha_torch.evaluation import PolicyEvaluator
from mocha_torch.networks import Actor, Critic, build_actor_critic, distributions
from mocha_torch.networks.normalizer import RunningMeanStd
from mocha_torch.runner.checkpoint import CHECKPOINT, damaged, load_checkpoint
from mocha_torch.runner.config import TrainConfig, saved_config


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


class RunEvaluator:
    """A trained run's `PolicyEvaluator` for any number of pairs, NumPy in and out (float64).

    Pairs are evaluated `capacity` at a time, each times `trials` worlds, in one batched
    rollout. Calling it gives the mean returns `[P, n_obj]`: the searches' `evaluate`.
    """

    def __init__(self, run: Run, capacity: int, trials: int, seed: int, steps: int | None = None):
        self.robot = get_robot(run.config.robot)
        self.evaluator = PolicyEvaluator(run.actor, run.normalizer, self.robot, capacity, trials, run.device,
                                         seed=seed, steps=steps)
        self.capacity = capacity

    def returns(self, tradeoffs, designs) -> np.ndarray:
        """Per-trial returns `[P, trials, n_obj]` for `tradeoffs [P, n_obj]`, `designs [P, design_dim]`."""
        w = torch.as_tensor(np.asarray(tradeoffs), dtype=torch.float32)
        d = torch.as_tensor(np.asarray(designs), dtype=torch.float32)
        out = []  # the evaluator refuses trade-offs off the simplex and designs outside [0, 1]
        for start in range(0, len(w), self.capacity):
            chunk = slice(start, start + self.capacity)
            out.append(self.evaluator.returns(w[chunk], d[chunk]).cpu().double().numpy())
        return np.concatenate(out)

    def __call__(self, tradeoffs, designs) -> np.ndarray:
        return self.returns(tradeoffs, designs).mean(axis=1)


def pair_returns(run: Run, tradeoff, design, trials: int, seed: int, steps: int | None = None):
    """`evaluate`'s numbers: the mean return `[n_obj]` of one (trade-off, design) over `trials`
    rollouts, and its standard error (zero for one rollout)."""
    returns = RunEvaluator(run, 1, trials, seed=seed, steps=steps).returns([tradeoff], [design])[0]
    sem = returns.std(0, ddof=1) / np.sqrt(len(returns)) if len(returns) > 1 else np.zeros(returns.shape[1])
    return returns.mean(0), sem
