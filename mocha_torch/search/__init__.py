"""Generic searches and metrics: NSGA-III Design Pareto front, TuRBO, hypervolume, spacing."""

from mocha_torch.search.metrics import front_metrics, hypervolume, non_dominated, spacing
from mocha_torch.search.pareto import (
    SearchResult,
    SimplexRepair,
    TradeoffDesignProblem,
    archive_front,
    design_pareto_set,
    initial_population,
    project_to_simplex,
    random_search,
    riesz_directions,
    search_design_front,
    simplex_grid,
    tradeoffs_with_corners,
)
from mocha_torch.search.turbo import TurboConfig, TurboHistory, TurboState, turbo_maximize

__all__ = [
    "SearchResult",
    "SimplexRepair",
    "TradeoffDesignProblem",
    "TurboConfig",
    "TurboHistory",
    "TurboState",
    "archive_front",
    "design_pareto_set",
    "front_metrics",
    "hypervolume",
    "initial_population",
    "non_dominated",
    "project_to_simplex",
    "random_search",
    "riesz_directions",
    "search_design_front",
    "simplex_grid",
    "spacing",
    "tradeoffs_with_corners",
    "turbo_maximize",
]
