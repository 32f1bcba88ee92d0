"""The training configuration's schema: one dataclass with a docstring per field, and its checks.

The same fields are the command line (`mocha-torch train --help`), the JSON config file
format (`--config FILE`, with command-line options overriding it) and the `config.json`
saved in every run directory. Their readings from text are tyro's (`options.py`), the presets
are in `presets.py`, and how the configs of runs saved by earlier versions read today is in
`migrations.py`, beside the checkpoint format.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import torch

from mocha_torch.algorithm.config import PPOConfig
from mocha_torch.checks import check_choices
from mocha_torch.networks import NetworkSizes
from mocha_torch.networks.factory import Architecture
from mocha_torch.networks.normalizer import NormalizerConfig
from mocha_torch.sim import MAX_COUNT

FLOAT32_MAX = float(torch.finfo(torch.float32).max)


@dataclass
class SpeedConfig:
    """Switches for speed on a GPU: none changes the recipe; only tf32 and bf16 lower the arithmetic's precision."""

    tf32: bool = False
    """Allow TF32 matmuls on the GPU (faster, a 10-bit mantissa in matrix products)."""
    bf16: bool = False
    """The networks' hidden layers in bfloat16 (autocast) while training; the rest float32 (docs/performance.md)."""
    collect_cuda_graph: bool = False
    """Replay each rollout's control steps from one captured CUDA graph (GPU only)."""
    collect_compile: bool = False
    """Run the rollout's per-step torch work through torch.compile (a C++ compiler on the CPU, Triton on the GPU)."""
    update_cuda_graph: bool = False
    """Replay each minibatch step (loss, backward, clip, Adam) from one captured CUDA graph (one GPU)."""
    update_compile: bool = False
    """Run each minibatch's loss, forward and backward, through torch.compile (Inductor)."""
    fused_adam: bool = False
    """Adam's fused implementation: one multi-tensor kernel per step, the same arithmetic."""


@dataclass
class TrainConfig:
    """Everything a training run needs; sizes derived from it are computed in one place."""

    robot: str = "cheetah"
    """Robot to co-design: a built-in robot (envs.ROBOTS) or a robot file path/to/robot.py:NAME (docs/robots.md)."""
    arch: Architecture = "mdh"
    """Network: mdh (the hypernetwork) or mlp (the parameter-matched MDMLP baseline)."""
    steps: int = 3_000_000_000
    """Total environment steps (every world's control steps added up)."""
    device: str = "cuda"
    """Torch device: cuda or cpu."""
    seed: int = 0
    """Seed of every random stream (designs, trade-offs, actions, resets, initial weights)."""
    designs: int = 8
    """M: designs per epoch, a scrambled Sobol sample of [0, 1]^design_dim."""
    tradeoffs: int = 16
    """K: trade-offs per epoch; the first K - n_obj from Dirichlet(1), the last the simplex corners."""
    trials: int = 32
    """C: worlds per (design, trade-off) context; M * K * C worlds in all."""
    unroll: int = 20
    """Control steps of one unroll: a trajectory of its own for GAE (its last step bootstraps)."""
    unrolls: int = 2
    """Unrolls collected per world, one after the other, before each PPO update."""
    epoch_iterations: int = 69
    """Iterations per epoch, after which the (design, trade-off) grid is redrawn and every world reset (0: one episode)."""
    warmup_epochs: int = 28
    """Epochs at the start that keep the first epoch's designs (their trade-offs are redrawn)."""
    network: NetworkSizes = field(default_factory=NetworkSizes)
    """Network sizes (the paper's by default)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """MO-PPO hyperparameters."""
    normalizer: NormalizerConfig = field(default_factory=NormalizerConfig)
    """The running normalisation of the networks' inputs."""
    speed: SpeedConfig = field(default_factory=SpeedConfig)
    """Switches that speed training up on a GPU (all off: the plain float32 recipe)."""
    checkpoint_every: int = 276
    """Write checkpoint.pt every this many iterations (and at the end, and on Ctrl-C / SIGTERM)."""
    keep_checkpoints: int = 0
    """Also keep a copy checkpoint_<iteration>.pt every this many iterations (0: never)."""
    eval_every: int = 276
    """Quick evaluation front (hypervolume, spacing) every this many iterations (0: never)."""
    eval_designs: int = 8
    """Designs in the quick evaluation: the original and a fixed Sobol sample."""
    eval_partitions: int = 4
    """Trade-offs in the quick evaluation: a Das-Dennis grid with this many partitions."""
    eval_steps: int = 500
    """Episode length of the quick evaluation (the robot's own limit at most)."""
    mocha_eval_every: int = 276
    """MOCHA's evaluation front (non-dominated cell means of a fixed grid) every this many iterations (0: never)."""
    mocha_eval_designs: int = 16
    """Designs of MOCHA's evaluation grid, a fixed scrambled Sobol sample."""
    mocha_eval_tradeoffs: int = 16
    """Trade-offs of MOCHA's evaluation grid, drawn as the training trade-offs are (corners last)."""
    mocha_eval_trials: int = 4
    """Rollouts of each cell of MOCHA's evaluation grid (500 steps, deterministic policy)."""
    cpu_threads: int = 1
    """Torch CPU threads (0: torch's default); 1 suits small networks beside Warp's one-threaded CPU backend."""
    progress: bool = True
    """Show a progress bar."""

    def __post_init__(self) -> None:
        from envs import get_robot

        robot = get_robot(self.robot)
        check_choices(self)
        if self.device not in ("cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"unknown device {self.device!r}; use cpu or cuda")
        for name in ("steps", "designs", "tradeoffs", "trials", "unroll", "unrolls", "eval_designs", "eval_partitions",
                     "eval_steps", "mocha_eval_designs", "mocha_eval_tradeoffs", "mocha_eval_trials",
                     "checkpoint_every", "ppo.epochs", "ppo.minibatches", "network.embedding_dim",
                     "network.mlp_hidden_layers"):
            if _get(self, name) < 1:
                raise ValueError(f"{name} must be a positive integer, got {_get(self, name)}")
        for name in ("keep_checkpoints", "eval_every", "mocha_eval_every", "cpu_threads", "warmup_epochs"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 (0 switches it off), got {getattr(self, name)}")
        for name in ("network.encoder_hidden", "network.base_hidden", "network.mlp_widths"):
            widths = _get(self, name)
            if (not widths and name != "network.mlp_widths") or any(width < 1 for width in widths):
                raise ValueError(f"{name} widths must be positive integers, got {widths}")
        for name, value in flatten(self.to_dict()).items():
            numbers = value if isinstance(value, tuple) else (value,)
            if any(isinstance(v, float) and not abs(v) <= FLOAT32_MAX for v in numbers):  # NaN too
                raise ValueError(f"{name} must be a finite number, at most {FLOAT32_MAX:.3g} in size (the "
                                 f"networks compute in float32), got {value}")
            if name != "steps" and any(isinstance(v, int) and abs(v) > MAX_COUNT for v in numbers):
                raise ValueError(f"{name} {value} is out of range: at most {MAX_COUNT} (sizes and seeds are 32-bit)")
        if self.num_worlds > MAX_COUNT:
            raise ValueError(f"designs * tradeoffs * trials = {self.num_worlds} worlds is too many: at most {MAX_COUNT} "
                             f"(MuJoCo Warp counts worlds in 32 bits)")
        ppo = self.ppo
        for name, value, ok, allowed in (("learning_rate", ppo.learning_rate, ppo.learning_rate > 0, "> 0"),
                                         ("gamma", ppo.gamma, 0 < ppo.gamma <= 1, "in (0, 1]"),
                                         ("gae_lambda", ppo.gae_lambda, 0 <= ppo.gae_lambda <= 1, "in [0, 1]"),
                                         ("clip", ppo.clip, 0 < ppo.clip <= 1, "in (0, 1]"),
                                         ("adam_eps", ppo.adam_eps, ppo.adam_eps >= 0, ">= 0"),
                                         ("max_grad_norm", ppo.max_grad_norm, ppo.max_grad_norm > 0, "> 0")):
            if not ok:
                raise ValueError(f"ppo.{name} must be {allowed}, got {value}")
        if not self.normalizer.clip >= 0:
            raise ValueError(f"normalizer.clip must be >= 0 (0: no clip), got {self.normalizer.clip}")
        for name in ("tradeoffs", "mocha_eval_tradeoffs"):
            if getattr(self, name) < robot.n_obj:
                raise ValueError(f"{name} (K={getattr(self, name)}) must be at least the {robot.n_obj} objectives of "
                                 f"{self.robot}: the simplex corners are always among the sampled trade-offs")
        for name, on in (("speed.update_cuda_graph", self.speed.update_cuda_graph),
                         ("speed.collect_cuda_graph", self.speed.collect_cuda_graph)):
            if on and self.device == "cpu":
                raise ValueError(f"{name} needs a GPU (--device cuda); leave it off on the CPU")
        if self.ppo.minibatch_mode == "contexts" and (self.designs * self.tradeoffs) % self.ppo.minibatches:
            raise ValueError(f"ppo.minibatches={self.ppo.minibatches} must divide designs * tradeoffs = "
                             f"{self.designs * self.tradeoffs}, since minibatches are whole contexts")
        if self.ppo.minibatch_mode == "stratified" and (self.unrolls * self.trials) % self.ppo.minibatches:
            raise ValueError(f"ppo.minibatches={self.ppo.minibatches} must divide unrolls * trials = "
                             f"{self.unrolls * self.trials}, the trajectories of each context (stratified minibatches)")
        if self.epoch_iterations == 0:
            self.epoch_iterations = math.ceil(robot.episode_length / self.rollout_steps)
        if self.epoch_iterations < 0:
            raise ValueError(f"epoch_iterations must be >= 0 (0: one full episode per epoch), "
                             f"got {self.epoch_iterations}")

    # --- derived sizes ---------------------------------------------------------------------
    @property
    def num_worlds(self) -> int:
        return self.designs * self.tradeoffs * self.trials

    @property
    def rollout_steps(self) -> int:
        """Control steps per world per iteration: `unrolls` unrolls of `unroll` steps."""
        return self.unroll * self.unrolls

    @property
    def steps_per_iteration(self) -> int:
        return self.num_worlds * self.rollout_steps

    @property
    def iterations(self) -> int:
        return max(1, math.ceil(self.steps / self.steps_per_iteration))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _get(cfg: TrainConfig, name: str) -> Any:
    """Field `name` or `group.name` of `cfg`."""
    group, _, leaf = name.rpartition(".")
    return getattr(getattr(cfg, group) if group else cfg, leaf)


# --- the schema's fields ----------------------------------------------------------------

def groups(cls=TrainConfig) -> dict[str, type]:
    """The groups of fields (`network`, `ppo`, `normalizer`, `speed`) and their dataclasses."""
    return {f.name: f.default_factory for f in dataclasses.fields(cls) if dataclasses.is_dataclass(f.default_factory)}


def flat_fields(cls=TrainConfig, prefix: str = "") -> dict[str, dataclasses.Field]:
    """Every leaf field as `name` or `group.name` (one level of nesting)."""
    out = {}
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(f.default_factory):
            out.update(flat_fields(f.default_factory, f"{f.name}."))
        else:
            out[prefix + f.name] = f
    return out


def flatten(config_dict: dict[str, Any]) -> dict[str, Any]:
    """`{"ppo": {"clip": 0.1}}` -> `{"ppo.clip": 0.1}`."""
    out = {}
    for key, value in config_dict.items():
        if isinstance(value, dict):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out
