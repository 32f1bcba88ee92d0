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
from dataclasses import asdict, dataclass
from typing import ClassVar

import numpy as np

from envs import get_robot
from envs.parametric import design_to_scales
from mocha_torch.algorithm.sampling import das_dennis_partitions, simplex_grid
from mocha_torch.checks import check_search_fields
from mocha_torch.metrics import front_metrics
from mocha_torch.runner.run import Run, RunEvaluator
from mocha_torch.search.constraints import ConstraintSet
from mocha_torch.search.pareto import (
    SearchResult, archive_front, design_pareto_set, evaluate_candidates, random_candidates, search_design_front,
)

METRICS = ("hypervolume", "spacing", "size")
"""What `front_metrics` gives for each front, and `summary.json` for each method."""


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
                          tied: bool = False) -> dict:
    """Design Pareto set of `archive` for `w_star`, re-evaluated on fresh rollouts; with `tied`,
    also each chosen design conditioned on `w*` itself."""
    index = design_pareto_set(archive, w_star)  # [E]
    w_tilde, designs = archive.tradeoffs[index], archive.designs[index]
    fresh = evaluator(w_tilde, designs)
    g = None if archive.constraints is None else archive.constraints[index]
    result = {"index": index, "w_star": w_star, "w_tilde": w_tilde, "designs": designs, "returns": fresh, "g": g,
              "search_returns": archive.returns[index], "metrics": front_metrics(fresh),
              "w_distance": np.abs(w_tilde - w_star).sum(-1) / 2}  # total-variation distance, in [0, 1]
    if tied:
        result["tied_returns"] = evaluator(w_star, designs)
        result["tied_metrics"] = front_metrics(result["tied_returns"])
    return result


def search_seed(evaluator: RunEvaluator, cfg: ParetoConfig, seed: int, progress=print,
                constraints: ConstraintSet | None = None) -> dict:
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
    return {"seed": seed, "search_s": search_s, "evaluations": len(archive.returns),
            "feasible_evaluations": int(archive.feasible.sum()), "archive": archive, "random_archive": random,
            "archive_front": {"nsga3": front_metrics(archive.returns[archive.feasible]),
                              "random": front_metrics(random.returns)},
            "design_pareto_set": {"nsga3": select_and_reevaluate(archive, w_star, evaluator, tied=True),
                                  "random": select_and_reevaluate(random, w_star, evaluator)},
            "total_s": time.perf_counter() - start}


def design_front(run: Run, cfg: ParetoConfig, progress=print, on_seed=None) -> dict:
    """Run the searches for every seed; returns per-seed results and a summary.

    `on_seed`, if given, gets the result so far after every seed, so a caller can save it
    before the next seed starts (a search stopped later keeps the seeds already done).
    """
    seeds = []
    constraints = search_constraints(get_robot(run.config.robot), cfg.constraints, progress)  # before any rollout

    def result() -> dict:
        return {"config": asdict(cfg), "seeds": list(seeds), "summary": summarize(seeds),
                "constraints": constraints.texts}

    for seed in cfg.seeds:
        evaluator = RunEvaluator(run, cfg.pop_size, cfg.trials, seed=1000 + seed, steps=cfg.steps)
        seeds.append(search_seed(evaluator, cfg, seed, progress, constraints))
        front, dps = seeds[-1]["archive_front"], seeds[-1]["design_pareto_set"]
        progress(f"seed {seed}: archive front hypervolume {front['nsga3']['hypervolume']:.4g} "
                 f"(random {front['random']['hypervolume']:.4g}) | Design Pareto set "
                 f"{dps['nsga3']['metrics']['hypervolume']:.4g} (random {dps['random']['metrics']['hypervolume']:.4g}, "
                 f"tied w~=w* {dps['nsga3']['tied_metrics']['hypervolume']:.4g}) | {seeds[-1]['search_s']:.0f} s")
        if on_seed is not None and len(seeds) < len(cfg.seeds):
            on_seed(result())
    return result()


def seed_metrics(seed: dict) -> dict:
    """One seed's metrics by front and method, as `summary.json` lists them."""
    dps = seed["design_pareto_set"]
    return {"archive_front": seed["archive_front"],
            "design_pareto_set": {"nsga3": dps["nsga3"]["metrics"], "random": dps["random"]["metrics"],
                                  "tied": dps["nsga3"]["tied_metrics"]}}


def summarize(seeds: list[dict]) -> dict:
    """Mean, standard deviation and per-seed values of every metric of every front and method."""
    def spread(values) -> dict:
        values = np.asarray(values, dtype=np.float64)
        return {"mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                "values": values.tolist()}

    per_seed = [seed_metrics(s) for s in seeds]
    summary = {front: {method: {k: spread([m[front][method][k] for m in per_seed]) for k in METRICS}
                       for method in methods}
               for front, methods in per_seed[0].items()}
    distances = np.concatenate([s["design_pareto_set"]["nsga3"]["w_distance"] for s in seeds])
    summary["design_pareto_set"]["w_distance"] = {"mean": float(distances.mean()),
                                                  "median": float(np.median(distances)), "max": float(distances.max())}
    # The Design Pareto set's metrics, at the top level too, where benchmarks/run_files.py reads them.
    summary |= {method: summary["design_pareto_set"][method] for method in ("nsga3", "random", "tied")}
    return summary | {"search_seconds": [s["search_s"] for s in seeds]}


def design_columns(robot, d: np.ndarray) -> dict[str, float]:
    """A design as a designer reads it: d, each link's scale, and its capsule length in metres."""
    scales = design_to_scales(np.asarray(d))
    row = {f"d_{link.name}": float(v) for link, v in zip(robot.links, d)}
    row |= {f"scale_{link.name}": float(s) for link, s in zip(robot.links, scales)}
    row |= {f"length_m_{link.name}": float(2 * link.geom.half_length * s) for link, s in zip(robot.links, scales)}
    return row


def constraint_columns(g: np.ndarray | None) -> dict[str, float]:
    """One design's constraint values `g [C]` as columns `constraint_0`, ... (satisfied where `<= 0`;
    the texts, in this order, are in the files' `constraints`)."""
    return {} if g is None else {f"constraint_{i}": float(v) for i, v in enumerate(g)}


def candidate_row(robot, w_tilde: np.ndarray, design: np.ndarray, returns: np.ndarray,
                  g: np.ndarray | None = None) -> dict[str, float]:
    """One evaluated candidate: its w~, its design (`design_columns`), its constraint values and its returns."""
    names = robot.objective_names
    row = {f"w_tilde_{n}": float(v) for n, v in zip(names, w_tilde)}
    row |= design_columns(robot, design) | constraint_columns(g)
    return row | {f"return_{n}": float(v) for n, v in zip(names, returns)}


def front_rows(result: dict, robot) -> list[dict]:
    """One row per evaluation trade-off of a Design Pareto set: w*, then `candidate_row` with
    the re-evaluated returns (for JSON and CSV)."""
    names, g = robot.objective_names, result.get("g")
    return [{f"w_star_{n}": float(v) for n, v in zip(names, result["w_star"][e])}
            | candidate_row(robot, result["w_tilde"][e], result["designs"][e], result["returns"][e],
                            None if g is None else g[e])
            for e in range(len(result["w_star"]))]


def archive_front_rows(archive: SearchResult, robot) -> list[dict]:
    """One `candidate_row` per entry of the archive front, with the returns the search saw."""
    g = archive.constraints
    return [candidate_row(robot, archive.tradeoffs[i], archive.designs[i], archive.returns[i],
                          None if g is None else g[i])
            for i in archive_front(archive)]
