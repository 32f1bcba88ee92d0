"""Generic searches: NSGA-III Design Pareto front, TuRBO."""

from mocha_torch.search.pareto import (
    SearchResult, SimplexRepair, TradeoffDesignProblem, archive_front, design_pareto_set, initial_population,
    project_to_simplex, random_search, riesz_directions, search_design_front, tradeoffs_with_corners,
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
    "initial_population",
    "project_to_simplex",
    "random_search",
    "riesz_directions",
    "search_design_front",
    "tradeoffs_with_corners",
    "turbo_maximize",
]
