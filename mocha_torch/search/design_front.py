"""`mocha-torch pareto`: the Design Pareto front of a trained run, against random search.

For each seed: NSGA-III over `(w~, d)` records every evaluated candidate; the Design
Pareto set maps each evaluation trade-off `w*` (a dense Das-Dennis grid) to the archive's
`argmax w* . R`; the chosen pairs are re-evaluated on fresh rollouts, and hypervolume
(reference 0) and spacing are computed on the non-dominated set of those returns. Random
search with the same number of evaluations goes through the same selection. "Tied"
re-evaluates each chosen design conditioned on `w*` itself instead of its `w~`.
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass

import numpy as np

from envs.parametric import design_to_scales
from mocha_torch.runner.run import Run
from mocha_torch.search.metrics import hypervolume, non_dominated, spacing
from mocha_torch.search.objective import PolicyReturns
from mocha_torch.search.pareto import (
    SearchResult, das_dennis_partitions, design_pareto_set, random_search, search_design_front, simplex_grid,
)


@dataclass
class ParetoConfig:
    """Options of `mocha-torch pareto`."""

    pop_size: int = 128
    """NSGA-III population (every generation is one batched rollout of pop_size x trials worlds)."""
    generations: int = 30
    """NSGA-III generations; random search gets pop_size x generations evaluations too."""
    trials: int = 4
    """Rollouts per candidate (reset noise differs); the objective is their mean return."""
    eval_points: int = 100
    """About this many evaluation trade-offs w* (a Das-Dennis grid) define the Design Pareto set."""
    seeds: tuple[int, ...] = (0,)
    """One search per seed; with several, the summary gives mean and standard deviation."""
    steps: int = 500
    """Episode length of every rollout."""


def front_metrics(returns: np.ndarray) -> dict[str, float]:
    nd = returns[non_dominated(returns)]
    return {"hypervolume": hypervolume(returns), "spacing": spacing(returns), "front_size": int(len(nd))}


def select_and_reevaluate(archive: SearchResult, w_star: np.ndarray, objective: PolicyReturns,
                          tied: bool = False) -> dict:
    """Design Pareto set of `archive` for `w_star`, re-evaluated on fresh rollouts; with `tied`,
    also each chosen design conditioned on `w*` itself."""
    index = design_pareto_set(archive, w_star)  # [E]
    w_tilde, designs = archive.tradeoffs[index], archive.designs[index]
    fresh = objective(w_tilde, designs)
    result = {"index": index, "w_star": w_star, "w_tilde": w_tilde, "designs": designs, "returns": fresh,
              "search_returns": archive.returns[index], "metrics": front_metrics(fresh),
              "w_distance": np.abs(w_tilde - w_star).sum(-1) / 2}  # total-variation distance, in [0, 1]
    if tied:
        result["tied_returns"] = objective(w_star, designs)
        result["tied_metrics"] = front_metrics(result["tied_returns"])
    return result


def design_front(run: Run, cfg: ParetoConfig, progress=print, on_seed=None) -> dict:
    """Run the searches for every seed; returns per-seed results and a summary.

    `on_seed`, if given, gets the result so far after every seed, so a caller can save it
    before the next seed starts (a search stopped later keeps the seeds already done).
    """
    seeds = []

    def result() -> dict:
        return {"config": asdict(cfg), "seeds": list(seeds), "summary": summarize(seeds)}

    for seed in cfg.seeds:
        objective = PolicyReturns(run, cfg.pop_size, cfg.trials, seed=1000 + seed, steps=cfg.steps)
        n_obj, dim = objective.robot.n_obj, objective.robot.design_dim
        w_star = simplex_grid(n_obj, das_dennis_partitions(n_obj, cfg.eval_points))
        start = time.perf_counter()

        def report(generation, archive):
            best = front_metrics(archive.returns)
            progress(f"seed {seed} generation {generation}/{cfg.generations}: {len(archive.returns)} evaluated, "
                     f"archive hypervolume {best['hypervolume']:.4g}")

        archive = search_design_front(objective, n_obj, dim, cfg.pop_size, cfg.generations, seed, callback=report)
        search_s = time.perf_counter() - start
        nsga = select_and_reevaluate(archive, w_star, objective, tied=True)
        random = select_and_reevaluate(random_search(objective, n_obj, dim, len(archive.returns), seed), w_star, objective)
        seeds.append({"seed": seed, "search_s": search_s, "total_s": time.perf_counter() - start,
                      "evaluations": len(archive.returns), "nsga3": nsga, "random": random, "archive": archive})
        m = nsga["metrics"]
        progress(f"seed {seed}: NSGA-III hypervolume {m['hypervolume']:.4g}, spacing {m['spacing']:.4g} | "
                 f"random {random['metrics']['hypervolume']:.4g} | tied w~=w* {nsga['tied_metrics']['hypervolume']:.4g} "
                 f"| {search_s:.0f} s")
        if on_seed is not None and len(seeds) < len(cfg.seeds):
            on_seed(result())
    return result()


def summarize(seeds: list[dict]) -> dict:
    def spread(key, method="nsga3", metrics="metrics"):
        values = np.array([s[method][metrics][key] for s in seeds])
        return {"mean": float(values.mean()), "std": float(values.std(ddof=1)) if len(values) > 1 else 0.0,
                "values": values.tolist()}

    distances = np.concatenate([s["nsga3"]["w_distance"] for s in seeds])
    return {
        "nsga3": {k: spread(k) for k in ("hypervolume", "spacing")},
        "random": {k: spread(k, "random") for k in ("hypervolume", "spacing")},
        "tied": {k: spread(k, "nsga3", "tied_metrics") for k in ("hypervolume", "spacing")},
        "w_distance": {"mean": float(distances.mean()), "median": float(np.median(distances)),
                       "max": float(distances.max())},
        "search_seconds": [s["search_s"] for s in seeds],
    }


def design_columns(robot, d: np.ndarray) -> dict[str, float]:
    """A design as a designer reads it: d, each link's scale, and its capsule length in metres."""
    scales = design_to_scales(np.asarray(d))
    row = {f"d_{link.name}": float(v) for link, v in zip(robot.links, d)}
    row |= {f"scale_{link.name}": float(s) for link, s in zip(robot.links, scales)}
    row |= {f"length_m_{link.name}": float(2 * link.geom.half_length * s) for link, s in zip(robot.links, scales)}
    return row


def front_rows(result: dict, robot) -> list[dict]:
    """One row per evaluation trade-off: w*, w~, the design, returns (for JSON and CSV)."""
    names = robot.objective_names
    rows = []
    for e in range(len(result["w_star"])):
        row = {f"w_star_{n}": float(v) for n, v in zip(names, result["w_star"][e])}
        row |= {f"w_tilde_{n}": float(v) for n, v in zip(names, result["w_tilde"][e])}
        row |= design_columns(robot, result["designs"][e])
        row |= {f"return_{n}": float(v) for n, v in zip(names, result["returns"][e])}
        rows.append(row)
    return rows
