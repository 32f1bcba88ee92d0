"""`mocha-torch generalist`: the design whose own fixed-design front is best, with TuRBO.

A candidate design `d` is scored by the hypervolume (reference 0) of the returns of
`H(w, d)` over a fixed set of trade-offs `w` (`generalist_tradeoffs`: Dirichlet(1) draws
and the simplex corners); TuRBO evaluates `batch` candidates at a time, all their
trade-offs in one batched rollout, until its trust region collapses. The specialists are
the evaluated designs with the best return at each simplex corner. The generalist, the
original robot and the specialists are then re-evaluated on fresh rollouts over a larger
trade-off set, their fixed-design fronts.

With design constraints (`--constraint`) the search is SCBO (`turbo.py`): a GP per constraint
beside the hypervolume's, constrained Thompson sampling; the generalist and the specialists
are the best feasible evaluated designs.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import torch

from mocha_torch.checks import check_search_fields
from mocha_torch.evaluation import RunEvaluator
from mocha_torch.metrics import hypervolume
from mocha_torch.policy import TrainedPolicy
from mocha_torch.search.design_front import describe_constraints, search_constraints
from mocha_torch.search.pareto import tradeoffs_with_corners
from mocha_torch.search.results import GeneralistResult
from mocha_torch.search.turbo import TurboConfig, turbo_maximize

TRADEOFF_SEED = 0
"""Seed of `numpy.random.default_rng` that draws the fixed trade-off sets."""


@dataclass
class GeneralistConfig:
    """Options of `mocha-torch generalist`; the defaults are the `gpu` preset, the MOCHA authors'
    settings (but `budget`, ours)."""

    PRESETS: ClassVar[dict[str, dict]] = {
        "gpu": {},
        # About 2 minutes on 2 CPU cores for the cpu training preset's networks (docs/search.md).
        "cpu": {"batch": 8, "n_init": 8, "budget": 128, "tradeoffs": 16,
                "front_tradeoffs": 32, "front_steps": 200},
    }

    batch: int = 16
    """Designs per TuRBO batch (one batched rollout of batch x tradeoffs x trials worlds)."""
    n_init: int = 16
    """Sobol designs that start the search."""
    budget: int = 1024
    """At most this many designs in all; TuRBO stops sooner when its trust region collapses."""
    tradeoffs: int = 32
    """Trade-offs of each design's front during the search (Dirichlet(1) draws, then the simplex corners)."""
    trials: int = 1
    """Rollouts per (design, trade-off)."""
    steps: int = 200
    """Episode length of the search's rollouts."""
    front_tradeoffs: int = 128
    """Trade-offs of the chosen designs' re-evaluated fronts, drawn as `tradeoffs` is."""
    front_steps: int = 500
    """Episode length of the chosen designs' re-evaluated fronts."""
    seed: int = 0
    """TuRBO's seed."""
    constraints: tuple[str, ...] = ()
    """Design constraints, e.g. 'bthigh + bshin <= 2.5' (docs/search.md): the search becomes SCBO."""

    def __post_init__(self) -> None:
        check_search_fields(self)

    def describe(self) -> str:
        """The search's size in words, as `mocha-torch generalist` prints it."""
        rollouts = "1 rollout" if self.trials == 1 else f"{self.trials} rollouts"
        return (f"{'SCBO' if self.constraints else 'TuRBO'} batches of {self.batch} designs after {self.n_init} "
                f"Sobol designs, until the trust region collapses or {self.budget} designs; each design "
                f"{self.tradeoffs} trade-offs x {rollouts} of {self.steps} steps") + describe_constraints(self.constraints)


def generalist_tradeoffs(n: int, n_obj: int) -> np.ndarray:
    """The fixed trade-off set of `n` (`tradeoffs_with_corners` of `default_rng(TRADEOFF_SEED)`)."""
    return tradeoffs_with_corners(np.random.default_rng(TRADEOFF_SEED), n, n_obj)


class DesignHypervolume:
    """TuRBO's objective `f(designs [q, D]) -> [q]`: the hypervolume of each design's own front
    over the fixed `tradeoffs`; remembers every evaluation."""

    def __init__(self, evaluator: RunEvaluator, tradeoffs: np.ndarray):
        self.evaluator, self.tradeoffs = evaluator, tradeoffs
        self.designs: list[np.ndarray] = []
        self.returns: list[np.ndarray] = []  # [B, n_obj] per design

    def fronts(self, designs: np.ndarray) -> np.ndarray:
        """Returns `[q, B, n_obj]` of `H(w_b, d_q)`."""
        q, B = len(designs), len(self.tradeoffs)
        w = np.tile(self.tradeoffs, (q, 1))
        d = np.repeat(designs, B, axis=0)
        return self.evaluator(w, d).reshape(q, B, -1)

    def __call__(self, X: torch.Tensor) -> torch.Tensor:
        designs = X.detach().cpu().double().numpy()
        returns = self.fronts(designs)
        self.designs.extend(designs)
        self.returns.extend(returns)
        return torch.tensor([hypervolume(r) for r in returns], dtype=X.dtype)


def generalist(run: TrainedPolicy, cfg: GeneralistConfig, progress=print) -> GeneralistResult:
    """TuRBO (SCBO under constraints) over designs, then the chosen designs' fronts re-evaluated."""
    robot = run.robot
    n_obj = robot.n_obj
    for name in ("tradeoffs", "front_tradeoffs"):
        if getattr(cfg, name) < n_obj:
            option = f"--{name.replace('_', '-')}"
            raise ValueError(f"{option} must be at least the {n_obj} objectives of {robot.name} (the simplex corners "
                             f"are among them), got {getattr(cfg, name)}; use {option} {n_obj} or more")
    constraints = search_constraints(robot, cfg.constraints, progress)  # before any rollout
    tradeoffs = generalist_tradeoffs(cfg.tradeoffs, n_obj)
    objective = DesignHypervolume(RunEvaluator(run, cfg.batch * len(tradeoffs), cfg.trials, seed=2000 + cfg.seed,
                                               steps=cfg.steps), tradeoffs)
    start = time.perf_counter()

    def report(n_evals, best_y, state):
        progress(f"TuRBO {n_evals} designs: best hypervolume {best_y:.4g}, trust region {state.length:.3g}")

    c = (lambda X: torch.from_numpy(constraints(X))) if len(constraints) else None
    best_x, best_y, history = turbo_maximize(objective, robot.design_dim, cfg.budget, cfg.batch, cfg.seed,
                                             TurboConfig(n_init=cfg.n_init), callback=report, constraints=c)
    search_s = time.perf_counter() - start
    designs, returns = np.stack(objective.designs), np.stack(objective.returns)  # [n, D], [n, B, n_obj]
    feasible = constraints.feasible(designs) if len(constraints) else np.ones(len(designs), dtype=bool)  # [n]
    if not feasible.any():
        raise ValueError(f"SCBO evaluated {len(designs)} designs and none satisfies {' and '.join(constraints.texts)}; "
                         f"loosen the constraints or raise --budget")
    corners = [int(np.flatnonzero(np.isclose(tradeoffs[:, i], 1.0))[0]) for i in range(n_obj)]
    corner_returns = np.where(feasible[:, None], returns[:, corners, range(n_obj)], -np.inf)  # [n, n_obj]
    specialists = {name: int(np.argmax(corner_returns[:, i])) for i, name in enumerate(robot.objective_names)}
    chosen = {"generalist": best_x.double().numpy(), "original": robot.original_design()}
    chosen |= {f"{name} specialist": designs[i] for name, i in specialists.items()}
    # Every chosen design's front, re-evaluated on fresh rollouts over a larger trade-off set, in one rollout.
    front_tradeoffs = generalist_tradeoffs(cfg.front_tradeoffs, n_obj)
    final = DesignHypervolume(RunEvaluator(run, len(chosen) * len(front_tradeoffs), cfg.trials, seed=3000 + cfg.seed,
                                           steps=cfg.front_steps), front_tradeoffs)
    fronts = dict(zip(chosen, final.fronts(np.stack([np.asarray(d, dtype=np.float64) for d in chosen.values()]))))
    values = ({label: constraints(np.asarray(d, dtype=np.float64))[0] for label, d in chosen.items()}
              if len(constraints) else None)
    return GeneralistResult(cfg, constraints.texts, values, search_s, best_y, int(feasible.sum()), history.stopped,
                            history.length, tradeoffs, front_tradeoffs, designs, returns, history.Y.numpy(), chosen,
                            fronts, {label: hypervolume(r) for label, r in fronts.items()})
