"""Deterministic rollouts of `H(w, d)` for batches of (trade-off, design) pairs.

`PolicyEvaluator` runs every pair of a batch (times `trials`) in one batched environment. The
training loop's evaluation fronts use it (`EvalGrid`, `FrontEvaluation`), and so does a trained
policy's `RunEvaluator` (the searches, `evaluate`, `export`: any number of pairs, NumPy in and out).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from envs.parametric import ORIGINAL_DESIGN_VALUE
from mocha_torch.algorithm.sampling import context_grid, sample_designs, sample_tradeoffs, simplex_grid
from mocha_torch.checks import check_designs, check_tradeoffs
from mocha_torch.env import MochaEnv, SimConfig
from mocha_torch.metrics import hypervolume, spacing
from mocha_torch.policy import ContextPolicy, TrainedPolicy


class PolicyEvaluator:
    """Undiscounted episode returns (alive terms included) of the deterministic policy."""

    def __init__(self, policy: ContextPolicy, robot, capacity: int, trials: int, device: torch.device | str,
                 seed: int = 0, steps: int | None = None):
        self.policy, self.capacity, self.trials = policy, capacity, trials
        self.env = MochaEnv(robot, capacity * trials, device, seed, SimConfig(check_inputs=False))
        self.steps = min(steps or robot.episode_length, robot.episode_length)
        self.device = self.env.device

    @torch.no_grad()
    def returns(self, tradeoffs: torch.Tensor, designs: torch.Tensor) -> torch.Tensor:
        """`[P, trials, n_obj]` returns for `tradeoffs [P, n_obj]`, `designs [P, design_dim]`, P <= capacity."""
        env, n_obj = self.env, self.env.n_obj
        tradeoffs = torch.as_tensor(tradeoffs, dtype=torch.float32, device=self.device)
        designs = torch.as_tensor(designs, dtype=torch.float32, device=self.device)
        check_tradeoffs(tradeoffs, n_obj)
        check_designs(designs, env.design_dim)
        P = tradeoffs.shape[0]
        if P > self.capacity or designs.shape[0] != P:
            raise ValueError(f"expected at most {self.capacity} (trade-off, design) pairs of equal count; "
                             f"got {P} trade-offs and {designs.shape[0]} designs")
        pad = self.capacity - P  # fill the batch by repeating the last pair
        tradeoffs = torch.cat([tradeoffs, tradeoffs[-1:].expand(pad, -1)])
        designs = torch.cat([designs, designs[-1:].expand(pad, -1)])
        params = self.policy.generate(torch.cat([tradeoffs, designs], dim=-1))
        env.set_designs(designs.repeat_interleave(self.trials, dim=0))
        obs = env.reset()
        total = torch.zeros(env.num_worlds, n_obj, device=self.device)
        running = torch.ones(env.num_worlds, dtype=torch.bool, device=self.device)
        for _ in range(self.steps):
            actions = self.policy.deterministic(params, obs.view(self.capacity, self.trials, -1))
            obs, rewards, terminated, truncated, _ = env.step(actions.flatten(0, 1))
            total += rewards * running[:, None]
            running &= ~(terminated | truncated)
        env.sim.check_overflow()
        return total.view(self.capacity, self.trials, n_obj)[:P]


@dataclass(frozen=True)
class EvalGrid:
    """A fixed set of (trade-off, design) cells, each rolled out `trials` times for `steps` steps
    (`None`: the robot's episode)."""

    tradeoffs: torch.Tensor  # [P, n_obj]
    designs: torch.Tensor  # [P, design_dim]
    trials: int
    steps: int | None


def _cross(tradeoffs: torch.Tensor, designs: torch.Tensor, trials: int, steps: int | None) -> EvalGrid:
    """Every design with every trade-off, laid out as the training's contexts (`context_grid`)."""
    contexts = context_grid(designs, tradeoffs)
    n_obj = tradeoffs.shape[1]
    return EvalGrid(contexts[:, :n_obj], contexts[:, n_obj:], trials, steps)


def quick_grid(cfg, n_obj: int, design_dim: int, device) -> EvalGrid:
    """Ours: the original design and `eval_designs - 1` Sobol designs x a Das-Dennis grid of
    `eval_partitions`, one rollout of `eval_steps` each."""
    tradeoffs = torch.as_tensor(simplex_grid(n_obj, cfg.eval_partitions), dtype=torch.float32, device=device)
    original = torch.full((1, design_dim), ORIGINAL_DESIGN_VALUE, device=device)
    others = sample_designs(cfg.eval_designs - 1, design_dim, seed=12345, device=device) if cfg.eval_designs > 1 else original[:0]
    return _cross(tradeoffs, torch.cat([original, others]), trials=1, steps=cfg.eval_steps)


MOCHA_EVAL_SEED = 1000
"""Seed of MOCHA's evaluation grid (theirs draws it from `default_rng(1000)`), fixed for every run."""


def mocha_grid(cfg, n_obj: int, design_dim: int, device) -> EvalGrid:
    """MOCHA's: `mocha_eval_designs` Sobol designs x `mocha_eval_tradeoffs` trade-offs drawn as the
    training trade-offs are (corners last), `mocha_eval_trials` rollouts of a whole episode each."""
    designs = sample_designs(cfg.mocha_eval_designs, design_dim, seed=MOCHA_EVAL_SEED, device=device)
    generator = torch.Generator(device=device).manual_seed(MOCHA_EVAL_SEED)
    tradeoffs = sample_tradeoffs(cfg.mocha_eval_tradeoffs, n_obj, generator)
    return _cross(tradeoffs, designs, trials=cfg.mocha_eval_trials, steps=None)


class FrontEvaluation:
    """The front of one `EvalGrid` under the current policy: the non-dominated set of its cells'
    mean returns, its hypervolume (reference 0) and spacing."""

    def __init__(self, grid: EvalGrid, policy: ContextPolicy, robot, device, seed: int):
        self.grid = grid
        self.evaluator = PolicyEvaluator(policy, robot, len(grid.tradeoffs), grid.trials, device, seed=seed,
                                         steps=grid.steps)

    def __call__(self) -> dict:
        returns = self.evaluator.returns(self.grid.tradeoffs, self.grid.designs).mean(1)  # [P, n_obj] cell means
        returns = returns.cpu().double().numpy()
        return {"hypervolume": hypervolume(returns), "spacing": spacing(returns), "returns": returns}


class TrainingFronts:
    """The fronts a training run logs, by kind: ``eval`` (ours: the original and Sobol designs x a
    Das-Dennis grid) or ``eval_mocha`` (MOCHA's: Sobol designs x sampled trade-offs, the
    non-dominated cell means). Each kind's grid is built at its first evaluation."""

    GRIDS = {"eval": quick_grid, "eval_mocha": mocha_grid}

    def __init__(self, cfg, policy: ContextPolicy, robot, device, dims: tuple[int, int]) -> None:
        """``dims``: ``(n_obj, design_dim)`` of the environment trained on."""
        self.cfg, self.policy, self.robot, self.device = cfg, policy, robot, device
        self.dims, self.fronts = dims, {}

    def __call__(self, kind: str = "eval") -> dict:
        """The front of kind ``kind`` under the current policy: its hypervolume, spacing and cell returns."""
        if kind not in self.fronts:
            grid = self.GRIDS[kind](self.cfg, *self.dims, self.device)
            self.fronts[kind] = FrontEvaluation(grid, self.policy, self.robot, self.device, seed=self.cfg.seed + 1)
        return self.fronts[kind]()


class RunEvaluator:
    """A trained policy's `PolicyEvaluator` for any number of pairs, NumPy in and out (float64).

    Pairs are evaluated `capacity` at a time, each times `trials` worlds, in one batched
    rollout. Calling it gives the mean returns `[P, n_obj]`: the searches' `evaluate`.
    """

    def __init__(self, run: TrainedPolicy, capacity: int, trials: int, seed: int, steps: int | None = None):
        self.robot = run.robot
        self.evaluator = PolicyEvaluator(run.policy, self.robot, capacity, trials, run.policy.device, seed=seed, steps=steps)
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


def pair_returns(run: TrainedPolicy, tradeoff, design, trials: int, seed: int, steps: int | None = None):
    """`evaluate`'s numbers: the mean return `[n_obj]` of one (trade-off, design) over `trials`
    rollouts, and its standard error (zero for one rollout)."""
    returns = RunEvaluator(run, 1, trials, seed=seed, steps=steps).returns([tradeoff], [design])[0]
    sem = returns.std(0, ddof=1) / np.sqrt(len(returns)) if len(returns) > 1 else np.zeros(returns.shape[1])
    return returns.mean(0), sem
