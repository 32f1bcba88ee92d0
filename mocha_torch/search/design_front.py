"""`mocha-torch pareto`: the Design Pareto front of a trained run, against random search.

For each seed, NSGA-III over `(w~, d)` records every evaluated candidate (the archive), and
the search is scored two ways:

- the archive front (the MOCHA authors' front): the non-dominated set of every return the
  search evaluated, over all its generations; hypervolume (reference 0), spacing and size;
- the Design Pareto set (ours, stricter): each evaluation trade-off `w*` (a Das-Dennis grid)
  picks the archive's `argmax w* . R`, the chosen pairs are re-evaluated on fresh rollouts,
  and the metrics are those of the re-evaluated returns. "Tied" re-evaluates each chosen
  design conditioned on `w*` itself instead of its `w~`.

Random search with the same number of evaluations goes through both. Design constraints
(`--constraint`, `mocha_torch/search/constraints.py`) bind both searches: NSGA-III through
pymoo's inequality constraints, random search by rejection; the fronts hold feasible
candidates only.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from mocha_torch.algorithm.sampling import das_dennis_partitions, simplex_grid
from mocha_torch.checks import check_search_fields
from mocha_torch.evaluation import RunEvaluator
from mocha_torch.metrics import front_metrics
from mocha_torch.policy import TrainedPolicy
from mocha_torch.search.constraints import ConstraintSet
from mocha_torch.search.pareto import (
    SearchResult, design_pareto_set, evaluate_candidates, random_candidates, search_design_front,
)
from mocha_torch.search.results import ArchiveFronts, DesignParetoSet, FrontMetrics, ParetoResult, SeedSearch


@dataclass
class ParetoConfig:
    """Options of `mocha-torch pareto`; the defaults are the `gpu` preset, the MOCHA authors' budget."""

    PRESETS: ClassVar[dict[str, dict]] = {
        "gpu": {},
        # About 2 minutes on 2 CPU cores for the cpu training preset's networks (docs/search.md).
        "cpu": {"pop_size": 128, "generations": 8, "steps": 200},
    }

    pop_size: int = 1024
    """NSGA-III population, offspring per generation and Riesz reference directions (one batched rollout each)."""
    generations: int = 32
    """Batches of pop_size evaluations (the first the initial population); random search gets as many."""
    trials: int = 1
    """Rollouts per candidate (reset noise differs); the objective is their mean return."""
    eval_points: int = 100
    """About this many evaluation trade-offs w* (a Das-Dennis grid) define the Design Pareto set."""
    seeds: tuple[int, ...] = (0,)
    """One search per seed; with several, the summary gives mean and standard deviation."""
    steps: int = 500
    """Episode length of every rollout."""
    constraints: tuple[str, ...] = ()
    """Design constraints, e.g. 'bthigh + bshin <= 2.5' (docs/search.md); every design of the fronts satisfies them."""

    def __post_init__(self) -> None:
        check_search_fields(self)

    def describe(self) -> str:
        """The search's size in words, as `mocha-torch pareto` prints it."""
        rollouts = "1 rollout" if self.trials == 1 else f"{self.trials} rollouts"
        return (f"population {self.pop_size} x {self.generations} generations "
                f"({self.pop_size * self.generations} evaluations), {rollouts} of {self.steps} steps, "
                f"{len(self.seeds)} seed{'s' if len(self.seeds) > 1 else ''}") + describe_constraints(self.constraints)


def describe_constraints(texts) -> str:
    """`, subject to A and B` for the constraint texts, or nothing."""
    return f", subject to {' and '.join(texts)}" if texts else ""


def search_constraints(robot, texts, progress=print) -> ConstraintSet:
    """The parsed constraints of a search, refused at once where no design of a large Sobol sample
    satisfies them all (a ValueError naming the constraint that fails most)."""
    constraints = ConstraintSet(robot, texts)
    if len(constraints):
        share = constraints.check_feasible(robot.design_dim)
        progress(f"constraints: {share:.1%} of the design space satisfies {' and '.join(constraints.texts)} "
                 f"(a Sobol sample)")
    return constraints


def select_and_reevaluate(archive: SearchResult, w_star: np.ndarray, evaluator: RunEvaluator,
                          tied: bool = False) -> DesignParetoSet:
    """Design Pareto set of `archive` for `w_star`, re-evaluated on fresh rollouts; with `tied`,
    also each chosen design conditioned on `w*` itself."""
    index = design_pareto_set(archive, w_star)  # [E]
    w_tilde, designs = archive.tradeoffs[index], archive.designs[index]
    fresh = evaluator(w_tilde, designs)
    g = None if archive.constraints is None else archive.constraints[index]
    tied_returns = evaluator(w_star, designs) if tied else None
    return DesignParetoSet(index, w_star, w_tilde, designs, fresh, g, archive.returns[index], FrontMetrics.of(fresh),
                           np.abs(w_tilde - w_star).sum(-1) / 2,  # total-variation distance, in [0, 1]
                           tied_returns, None if tied_returns is None else FrontMetrics.of(tied_returns))


def search_seed(evaluator: RunEvaluator, cfg: ParetoConfig, seed: int, progress=print,
                constraints: ConstraintSet | None = None) -> SeedSearch:
    """One seed's NSGA-III search and random search, scored by both fronts (over feasible
    candidates only, with `constraints`)."""
    n_obj, dim = evaluator.robot.n_obj, evaluator.robot.design_dim
    if cfg.pop_size < n_obj:
        raise ValueError(f"--pop-size must be at least the {n_obj} objectives of {evaluator.robot.name} (the initial "
                         f"population holds the simplex corners), got {cfg.pop_size}; use --pop-size {n_obj} or more")
    w_star = simplex_grid(n_obj, das_dennis_partitions(n_obj, cfg.eval_points))
    # Drawn first: a constraint set that rejection cannot satisfy fails before any rollout.
    random_x = random_candidates(n_obj, dim, cfg.pop_size * cfg.generations, seed, constraints)
    start = time.perf_counter()

    def report(generation, archive):
        best = front_metrics(archive.returns[archive.feasible])
        feasible = "" if archive.constraints is None else f" ({int(archive.feasible.sum())} feasible)"
        progress(f"seed {seed} generation {generation}/{cfg.generations}: {len(archive.returns)} evaluated{feasible}, "
                 f"archive front hypervolume {best['hypervolume']:.4g} ({best['size']} points)")

    archive = search_design_front(evaluator, n_obj, dim, cfg.pop_size, cfg.generations, seed, callback=report,
                                  constraints=constraints)
    search_s = time.perf_counter() - start
    random = evaluate_candidates(evaluator, random_x[: len(archive.returns)], n_obj, constraints)
    sets = ArchiveFronts(select_and_reevaluate(archive, w_star, evaluator, tied=True),
                         select_and_reevaluate(random, w_star, evaluator))
    return SeedSearch(seed, search_s, len(archive.returns), int(archive.feasible.sum()), archive, random,
                      ArchiveFronts(FrontMetrics.of(archive.returns[archive.feasible]), FrontMetrics.of(random.returns)),
                      sets, time.perf_counter() - start)


def design_front(run: TrainedPolicy, cfg: ParetoConfig, progress=print, on_seed=None) -> ParetoResult:
    """Run the searches for every seed.

    `on_seed`, if given, gets the result so far after every seed, so a caller can save it
    before the next seed starts (a search stopped later keeps the seeds already done).
    """
    seeds: list[SeedSearch] = []
    constraints = search_constraints(run.robot, cfg.constraints, progress)  # before any rollout
    for seed in cfg.seeds:
        evaluator = RunEvaluator(run, cfg.pop_size, cfg.trials, seed=1000 + seed, steps=cfg.steps)
        seeds.append(search_seed(evaluator, cfg, seed, progress, constraints))
        front, sets = seeds[-1].archive_front, seeds[-1].design_pareto_set
        progress(f"seed {seed}: archive front hypervolume {front.nsga3.hypervolume:.4g} "
                 f"(random {front.random.hypervolume:.4g}) | Design Pareto set "
                 f"{sets.nsga3.metrics.hypervolume:.4g} (random {sets.random.metrics.hypervolume:.4g}, "
                 f"tied w~=w* {sets.nsga3.tied_metrics.hypervolume:.4g}) | {seeds[-1].search_s:.0f} s")
        if on_seed is not None and len(seeds) < len(cfg.seeds):
            on_seed(ParetoResult(cfg, list(seeds), constraints.texts))
    return ParetoResult(cfg, seeds, constraints.texts)
