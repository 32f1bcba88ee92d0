"""Design Pareto front: NSGA-III over `x = (w~, d)`, the archive front and the Design Pareto set.

The decision vector is `x = [w~ (n_obj, on the simplex), d (design_dim, in [0, 1])]`.
Candidates are scored by an evaluation callable that handles a whole population at once:

    evaluate(tradeoffs: [P, n_obj], designs: [P, design_dim]) -> returns [P, n_obj]

It receives float64 CPU torch tensors and may return torch or numpy; returns are
maximised (pymoo minimises, so the problem negates them).

Design constraints (`mocha_torch/search/constraints.py`) are a callable with a length,

    constraints(designs: [P, design_dim]) -> g [P, C],  len(constraints) == C,

satisfied where every `g <= 0`. NSGA-III passes `g` to pymoo as inequality constraints
(`out["G"]`): its survival keeps feasible candidates first and ranks the infeasible ones by
total violation, its tournament prefers the smaller violation. Every candidate is evaluated,
infeasible ones too, and the archive records `g`; the archive front and the Design Pareto
set hold feasible candidates only. Random search draws its designs by rejection.
"""

import functools
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch
from pymoo.algorithms.moo.nsga3 import NSGA3
from pymoo.core.problem import Problem
from pymoo.core.repair import Repair
from pymoo.util.ref_dirs import get_reference_directions
from scipy.stats import qmc

from mocha_torch.metrics import non_dominated

Evaluate = Callable[[torch.Tensor, torch.Tensor], torch.Tensor | np.ndarray]
DesignConstraints = Callable[[np.ndarray], np.ndarray]
"""`g [P, C]` of designs `[P, design_dim]`, satisfied where `g <= 0`; `len()` is C."""

_SIMPLEX_TOL = 1e-12
"""A trade-off within this of the simplex (sum and non-negativity) is left unrepaired."""
CONSTRAINED_POOL = 2**14
"""With constraints, the initial population's designs are the feasible ones among this many Sobol
designs (at least `pop_size`), in Sobol order, then the least violating."""
MAX_DRAWS_PER_CANDIDATE = 1000
"""Random search's rejection sampling gives up after `max(1000 n, 2^20)` designs drawn for `n`."""


@dataclass
class SearchResult:
    """Every candidate a search evaluated, in evaluation order."""

    tradeoffs: np.ndarray
    """Conditioning trade-offs `w~`: [N, n_obj]."""
    designs: np.ndarray
    """Designs `d`: [N, design_dim]."""
    returns: np.ndarray
    """Vector returns `R` (maximised): [N, n_obj]."""
    constraints: np.ndarray | None = None
    """Constraint values `g` of each design (satisfied where every `g <= 0`): [N, C]; None: unconstrained."""

    @property
    def feasible(self) -> np.ndarray:
        """Mask `[N]`: True where every constraint holds (all, without constraints)."""
        if self.constraints is None:
            return np.ones(len(self.returns), dtype=bool)
        return np.all(self.constraints <= 0.0, axis=1)


def project_to_simplex(v: np.ndarray) -> np.ndarray:
    """Euclidean projection of each row of `v: [P, n]` onto the probability simplex.

    Sort-based algorithm (Duchi et al. 2008; Condat 2016): with `u` the row sorted in
    decreasing order, `rho` the largest `k` with `u_k > (sum_{j<=k} u_j - 1) / k`, and
    `theta = (sum_{j<=rho} u_j - 1) / rho`, the projection is `max(v - theta, 0)`.
    """
    u = -np.sort(-v, axis=1)
    excess = np.cumsum(u, axis=1) - 1.0  # [P, n]
    k = np.arange(1, v.shape[1] + 1)
    rho = np.count_nonzero(u - excess / k > 0.0, axis=1)  # [P], >= 1
    theta = excess[np.arange(len(v)), rho - 1] / rho
    return np.maximum(v - theta[:, None], 0.0)


class SimplexRepair(Repair):
    """Projects `w~` onto the simplex and clips `d` to [0, 1]; valid rows stay bit-exact."""

    def __init__(self, n_obj: int) -> None:
        super().__init__()
        self.n_obj = n_obj

    def _do(self, problem: Problem, X: np.ndarray, **kwargs) -> np.ndarray:
        w, d = X[:, : self.n_obj], X[:, self.n_obj :]
        on_simplex = np.all(w >= 0.0, axis=1) & (np.abs(w.sum(axis=1) - 1.0) <= _SIMPLEX_TOL)
        w = np.where(on_simplex[:, None], w, project_to_simplex(w))
        return np.concatenate([w, np.clip(d, 0.0, 1.0)], axis=1)


def _evaluate_returns(evaluate: Evaluate, x: np.ndarray, n_obj: int) -> np.ndarray:
    """Returns `[P, n_obj]` of the decision vectors `x: [P, n_obj + design_dim]`."""
    x_t = torch.from_numpy(np.ascontiguousarray(x, dtype=np.float64))
    returns = evaluate(x_t[:, :n_obj], x_t[:, n_obj:])
    if isinstance(returns, torch.Tensor):
        returns = returns.detach().cpu().numpy()
    returns = np.asarray(returns, dtype=np.float64)
    if returns.shape != (len(x), n_obj):
        raise ValueError(f"evaluate returned shape {returns.shape}, expected {(len(x), n_obj)}")
    return returns


def _constraint_values(constraints: DesignConstraints | None, designs: np.ndarray) -> np.ndarray | None:
    """`g [P, C]` of `designs [P, design_dim]`, or None without constraints."""
    if constraints is None or len(constraints) == 0:
        return None
    g = np.asarray(constraints(designs), dtype=np.float64)
    if g.shape != (len(designs), len(constraints)):
        raise ValueError(f"constraints returned shape {g.shape}, expected {(len(designs), len(constraints))}")
    return g


class TradeoffDesignProblem(Problem):
    """pymoo problem over `x = (w~, d)` in [0, 1]^(n_obj + design_dim), one call per population;
    with `constraints`, their values on `d` are pymoo's inequality constraints `G <= 0`."""

    def __init__(self, evaluate: Evaluate, n_obj: int, design_dim: int,
                 constraints: DesignConstraints | None = None) -> None:
        n_constr = 0 if constraints is None else len(constraints)
        super().__init__(n_var=n_obj + design_dim, n_obj=n_obj, n_ieq_constr=n_constr, xl=0.0, xu=1.0,
                         elementwise=False)
        self.evaluate_fn, self.constraints = evaluate, constraints

    def _evaluate(self, x: np.ndarray, out: dict, *args, **kwargs) -> None:
        out["F"] = -_evaluate_returns(self.evaluate_fn, x, self.n_obj)
        if self.n_ieq_constr:
            out["G"] = _constraint_values(self.constraints, x[:, self.n_obj :])


def random_candidates(n_obj: int, design_dim: int, n: int, seed: int,
                      constraints: DesignConstraints | None = None) -> np.ndarray:
    """Random search's `n` decision vectors: `w~ ~ Dirichlet(1)`, `d ~ U[0, 1]` (one
    `default_rng(seed)`), designs drawn until feasible with `constraints`: [n, n_obj + design_dim].

    A ValueError if fewer than `n` of `max(MAX_DRAWS_PER_CANDIDATE n, 2^20)` drawn designs are feasible.
    """
    rng = np.random.default_rng(seed)
    w = rng.dirichlet(np.ones(n_obj), size=n)
    d = rng.uniform(size=(n, design_dim))
    if _constraint_values(constraints, d) is not None:
        kept, drawn, cap = [d[_feasible(constraints, d)]], n, max(MAX_DRAWS_PER_CANDIDATE * n, 2**20)
        while sum(map(len, kept)) < n and drawn < cap:
            chunk = rng.uniform(size=(max(n, 2**16), design_dim))
            kept.append(chunk[_feasible(constraints, chunk)])
            drawn += len(chunk)
        found = sum(map(len, kept))
        if found < n:
            raise ValueError(f"random search drew {drawn} designs and only {found} satisfy the constraints "
                             f"(a share of {found / drawn:.2g}), fewer than the {n} it needs; loosen the constraints")
        d = np.concatenate(kept)[:n]
    return np.concatenate([w, d], axis=1)


def _feasible(constraints: DesignConstraints, designs: np.ndarray) -> np.ndarray:
    return np.all(_constraint_values(constraints, designs) <= 0.0, axis=1)


def tradeoffs_with_corners(rng: np.random.Generator, n: int, n_obj: int) -> np.ndarray:
    """`n - n_obj` Dirichlet(1) trade-offs, then the `n_obj` simplex corners: [n, n_obj]."""
    if n < n_obj:
        raise ValueError(f"{n} trade-offs cannot hold the {n_obj} simplex corners; ask for at least {n_obj}")
    return np.concatenate([rng.dirichlet(np.ones(n_obj), size=n - n_obj), np.eye(n_obj)])


def sobol_designs(rng: np.random.Generator, n: int, design_dim: int) -> np.ndarray:
    """`n` scrambled Sobol points of [0, 1]^design_dim, scrambled by `rng`: [n, design_dim]."""
    with warnings.catch_warnings():  # any n is fine here; a power of 2 only balances the set best
        warnings.filterwarnings("ignore", message="The balance properties of Sobol")
        return qmc.Sobol(design_dim, scramble=True, rng=rng).random(n)


def initial_population(n_obj: int, design_dim: int, pop_size: int, seed: int,
                       constraints: DesignConstraints | None = None) -> np.ndarray:
    """NSGA-III's first population: Sobol designs paired one to one with `tradeoffs_with_corners`
    (the corners last), one `default_rng(seed)` drawing both: [pop_size, n_obj + design_dim].

    With `constraints`, the designs are the first feasible ones of `max(pop_size, CONSTRAINED_POOL)`
    Sobol designs (the same sequence), topped up by the least violating where too few are.
    """
    rng = np.random.default_rng(seed)
    if constraints is None or len(constraints) == 0:
        designs = sobol_designs(rng, pop_size, design_dim)
    else:
        pool = sobol_designs(rng, max(pop_size, CONSTRAINED_POOL), design_dim)
        violation = np.clip(_constraint_values(constraints, pool), 0.0, None).sum(axis=1)  # [pool]
        designs = pool[np.argsort(violation, kind="stable")[:pop_size]]  # feasible (0) first, in Sobol order
    return np.concatenate([tradeoffs_with_corners(rng, pop_size, n_obj), designs], axis=1)


def riesz_directions(n_obj: int, n_points: int, seed: int = 0) -> np.ndarray:
    """`n_points` Riesz s-energy reference directions on the simplex: [n_points, n_obj].

    pymoo optimises them iteratively (61 s for 1024 in 3-D on a 2-core CPU), so they are
    computed once per process; each call gets its own copy (pymoo's NSGA-III writes to it).
    """
    return _riesz_directions(n_obj, n_points, seed).copy()


@functools.cache
def _riesz_directions(n_obj: int, n_points: int, seed: int) -> np.ndarray:
    return get_reference_directions("energy", n_obj, n_points, seed=seed)


def _split(x: np.ndarray, returns: np.ndarray, n_obj: int, g: np.ndarray | None = None) -> SearchResult:
    return SearchResult(tradeoffs=x[:, :n_obj], designs=x[:, n_obj:], returns=returns, constraints=g)


def search_design_front(
    evaluate: Evaluate,
    n_obj: int,
    design_dim: int,
    pop_size: int,
    generations: int,
    seed: int,
    callback: Callable[[int, SearchResult], None] | None = None,
    constraints: DesignConstraints | None = None,
) -> SearchResult:
    """NSGA-III over `(w~, d)` with `SimplexRepair`; returns every candidate it evaluated.

    `generations` batches of `pop_size` evaluations: the initial population
    (`initial_population`), then `generations - 1` generations of `pop_size` offspring.
    Reference directions: `riesz_directions(n_obj, pop_size)`, one per population slot.
    Operators are pymoo's defaults (SBX, polynomial mutation, random tournament, duplicates
    eliminated). After each batch (1 = the initial population) `callback(generation,
    archive)` sees the archive so far. `constraints` on `d` are pymoo's inequality constraints
    (module docstring); every candidate is still evaluated, and the archive records `g`.
    """
    if n_obj < 2:
        raise ValueError(f"NSGA-III needs n_obj >= 2, got {n_obj}")
    algorithm = NSGA3(
        ref_dirs=riesz_directions(n_obj, pop_size),
        pop_size=pop_size,
        n_offsprings=pop_size,
        sampling=initial_population(n_obj, design_dim, pop_size, seed, constraints),
        repair=SimplexRepair(n_obj),
        eliminate_duplicates=True,
    )
    problem = TradeoffDesignProblem(evaluate, n_obj, design_dim, constraints)
    algorithm.setup(problem, termination=("n_gen", generations), seed=seed)

    xs: list[np.ndarray] = []  # [P, n_var] per generation
    returns: list[np.ndarray] = []  # [P, n_obj] per generation
    gs: list[np.ndarray] = []  # [P, C] per generation, with constraints

    def archive() -> SearchResult:
        return _split(np.concatenate(xs), np.concatenate(returns), n_obj, np.concatenate(gs) if gs else None)

    for generation in range(1, generations + 1):
        population = algorithm.ask()
        algorithm.evaluator.eval(problem, population)
        algorithm.tell(infills=population)
        xs.append(population.get("X"))
        returns.append(-population.get("F"))
        if problem.n_ieq_constr:
            gs.append(population.get("G"))
        if callback is not None:
            callback(generation, archive())
    return archive()


def evaluate_candidates(evaluate: Evaluate, x: np.ndarray, n_obj: int,
                        constraints: DesignConstraints | None = None) -> SearchResult:
    """The returns (and constraint values) of decision vectors `x: [P, n_obj + design_dim]`."""
    return _split(x, _evaluate_returns(evaluate, x, n_obj), n_obj, _constraint_values(constraints, x[:, n_obj:]))


def random_search(
    evaluate: Evaluate, n_obj: int, design_dim: int, n_evals: int, seed: int,
    constraints: DesignConstraints | None = None,
) -> SearchResult:
    """Baseline for equal budgets: `n_evals` candidates of `random_candidates`, every one feasible."""
    x = random_candidates(n_obj, design_dim, n_evals, seed, constraints)
    return evaluate_candidates(evaluate, x, n_obj, constraints)


def archive_front(archive: SearchResult) -> np.ndarray:
    """Indices of the archive's non-dominated feasible entries, over every evaluation of the search: [F]."""
    feasible = np.flatnonzero(archive.feasible)
    return feasible[non_dominated(archive.returns[feasible])]


def design_pareto_set(archive: SearchResult, eval_tradeoffs: np.ndarray) -> np.ndarray:
    """Design Pareto set: for each evaluation trade-off `w*` (row of `[E, n_obj]`), the
    archive index of `argmax_(w~, d) w* . R`: [E].

    A maximiser of a non-negative weighting is always non-dominated, so only the
    non-dominated archive entries are scored.
    """
    front = archive_front(archive)  # [F]
    if len(front) == 0:
        raise ValueError(f"none of the {len(archive.returns)} evaluated candidates satisfies the constraints, so there "
                         f"is no front; loosen the constraints or give the search more generations")
    scores = np.asarray(eval_tradeoffs, dtype=np.float64) @ archive.returns[front].T  # [E, F]
    return front[np.argmax(scores, axis=1)]
