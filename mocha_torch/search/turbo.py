"""TuRBO-1 (Eriksson et al. 2019) with BoTorch: maximise a black box over [0, 1]^dim.

Structure follows BoTorch's TuRBO-1 tutorial: a trust region centred on the best point
so far, its side lengths scaled by the GP's ARD lengthscales, Thompson sampling over a
Sobol perturbation set inside it, and a region that doubles after `success_tolerance`
successes in a row and halves after `failure_tolerance` failures. The search stops once
the length falls below `length_min` (or at the evaluation budget); with `restarts` it
starts again from a fresh Sobol design instead (the GP sees only the current run's points)
until the budget is spent. The best point over all runs is returned.

The black box takes a batch, `f(X: [q, dim] float64 CPU tensor) -> [q]` (torch or numpy).

With constraints, `c(X) -> [q, m]` satisfied where every value is `<= 0`, the search is SCBO
(Eriksson and Poloczek 2021, as in BoTorch's "scalable constrained Bayesian optimization"
tutorial): one GP per constraint beside the objective's, constrained Thompson sampling
(`ConstrainedMaxPosteriorSampling`: the best sampled feasible candidate, or the least total
sampled violation where none is), the trust region centred on the best feasible point (the
least violating one while none is feasible), and a batch is a success when it improves the
best feasible value, reaches feasibility, or, still infeasible, lowers the least total
violation.
"""

import math
from collections.abc import Callable, Iterator
from dataclasses import dataclass

import gpytorch
import numpy as np
import torch
from botorch.fit import fit_gpytorch_mll
from botorch.generation.sampling import ConstrainedMaxPosteriorSampling, MaxPosteriorSampling
from botorch.models import ModelListGP, SingleTaskGP
from gpytorch.constraints import Interval
from gpytorch.kernels import MaternKernel, ScaleKernel
from gpytorch.likelihoods import GaussianLikelihood
from gpytorch.mlls import ExactMarginalLogLikelihood
from torch.quasirandom import SobolEngine

Objective = Callable[[torch.Tensor], torch.Tensor | np.ndarray]
Constraints = Callable[[torch.Tensor], torch.Tensor | np.ndarray]
"""`c(X [q, dim]) -> [q, m]`, satisfied where every value is `<= 0`."""
DTYPE = torch.float64


@dataclass(frozen=True)
class TurboConfig:
    """TuRBO-1 hyperparameters. The defaults are the MOCHA authors' generalist settings, which
    are BoTorch's TuRBO-1 tutorial's (its `min(5000, max(2000, 200 * dim))` candidates are 2000
    up to 10 dimensions)."""

    n_init: int | None = None
    """Sobol points that start each run; None: `2 * dim`."""
    length_init: float = 0.8
    """Initial side length of the trust region (before lengthscale weighting), in [0, 1] units."""
    length_min: float = 0.5**7
    """A run ends once the length falls below this."""
    length_max: float = 1.6
    success_tolerance: int = 10
    """Successful batches in a row that double the length."""
    failure_tolerance: int | None = None
    """Failed batches in a row that halve the length; None: `ceil(max(4, dim) / batch_size)`
    (1 for 6 dimensions and batches of 6 or more)."""
    n_candidates: int = 2000
    """Thompson-sampling candidates per batch."""
    restarts: bool = False
    """Start a fresh run when the trust region collapses, until the budget is spent."""


@dataclass
class TurboState:
    """Trust-region state of one TuRBO-1 run."""

    config: TurboConfig
    failure_tolerance: int
    """`config.failure_tolerance`, resolved for this dimension and batch size."""
    best_value: float
    """Best value of this run (with constraints: of the best point, `best_violation`'s)."""
    length: float
    success_counter: int = 0
    failure_counter: int = 0
    best_violation: float = 0.0
    """Total constraint violation `sum max(c, 0)` of the run's best point (0: feasible)."""

    @property
    def collapsed(self) -> bool:
        return self.length < self.config.length_min

    def update(self, y_next: torch.Tensor, c_next: torch.Tensor | None = None) -> None:
        """Record a batch `y_next [q]` (with constraints `c_next [q, m]`): a success if its best
        feasible value beats the run's best feasible one by 1e-3 relative, if it is the run's
        first feasible point, or, with no feasible point in it, if its least total violation is
        below the run's best point's."""
        best = best_index(y_next, c_next)
        y_best, violation = y_next[best].item(), total_violation(c_next)[best].item() if c_next is not None else 0.0
        if violation == 0.0:
            success = y_best > self.best_value + 1e-3 * math.fabs(self.best_value) or self.best_violation > 0.0
            if success or self.best_violation == 0.0:
                self.best_value = y_best if self.best_violation > 0.0 else max(self.best_value, y_best)
                self.best_violation = 0.0
        else:
            success = violation < self.best_violation
            if success:
                self.best_value, self.best_violation = y_best, violation
        if success:
            self.success_counter += 1
            self.failure_counter = 0
        else:
            self.success_counter = 0
            self.failure_counter += 1
        if self.success_counter == self.config.success_tolerance:
            self.length = min(2.0 * self.length, self.config.length_max)
            self.success_counter = 0
        elif self.failure_counter == self.failure_tolerance:
            self.length /= 2.0
            self.failure_counter = 0


def total_violation(C: torch.Tensor) -> torch.Tensor:
    """`sum_j max(c_j, 0)` of each row of `C [n, m]`: [n]."""
    return C.clamp(min=0.0).sum(dim=-1)


def best_index(Y: torch.Tensor, C: torch.Tensor | None) -> int:
    """The best of `Y [n]` among the feasible rows of `C [n, m]`, or the least total violation
    where none is feasible (SCBO's choice); `argmax Y` without constraints."""
    if C is None:
        return int(Y.argmax())
    violation = total_violation(C)
    feasible = violation == 0.0
    if feasible.any():
        return int(torch.where(feasible, Y, torch.full_like(Y, -math.inf)).argmax())
    return int(violation.argmin())


STOP_COLLAPSED, STOP_BUDGET = "trust region collapsed", "evaluation budget"
"""Why `turbo_maximize` stopped (`TurboHistory.stopped`)."""


@dataclass
class TurboHistory:
    """Every evaluation, in order."""

    X: torch.Tensor
    """Points: [N, dim]."""
    Y: torch.Tensor
    """Values: [N]."""
    C: torch.Tensor | None
    """Constraint values (satisfied where every one is `<= 0`): [N, m]; None without constraints."""
    run: torch.Tensor
    """Trust-region run of each point (0, then +1 after each restart): [N]."""
    stopped: str
    """`STOP_COLLAPSED` (the last run's region fell below `length_min`) or `STOP_BUDGET`."""
    length: float
    """The last run's trust-region length when it stopped."""


def _evaluate(f: Objective, X: torch.Tensor) -> torch.Tensor:
    """`f(X)` as a float64 tensor `[q]`, checked for shape and finiteness."""
    y = torch.as_tensor(f(X), dtype=DTYPE).cpu().reshape(-1)
    if y.shape != (len(X),) or not torch.isfinite(y).all():
        raise ValueError(f"f must return {len(X)} finite values for X {tuple(X.shape)}, got {y}")
    return y


def _evaluate_constraints(c: Constraints | None, X: torch.Tensor) -> torch.Tensor | None:
    """`c(X)` as a float64 tensor `[q, m]`, checked for shape and finiteness; None without `c`."""
    if c is None:
        return None
    C = torch.as_tensor(c(X), dtype=DTYPE).cpu()
    if C.ndim != 2 or len(C) != len(X) or not torch.isfinite(C).all():
        raise ValueError(f"the constraints must return [{len(X)}, m] finite values for X {tuple(X.shape)}, got {C}")
    return C


def _fit_gp(X: torch.Tensor, Y: torch.Tensor) -> SingleTaskGP:
    """The tutorial's GP: Matern-5/2 ARD, near-noiseless, on Y standardised by BoTorch."""
    covar_module = ScaleKernel(
        MaternKernel(nu=2.5, ard_num_dims=X.shape[-1], lengthscale_constraint=Interval(0.005, 4.0))
    )
    likelihood = GaussianLikelihood(noise_constraint=Interval(1e-8, 1e-3))
    model = SingleTaskGP(X, Y.unsqueeze(-1), covar_module=covar_module, likelihood=likelihood)
    # Keep L-BFGS-B's last iterate when it stops short (an ABNORMAL line search is common on
    # near-noiseless data): BoTorch retries from hyperparameters resampled from their
    # priors, and this GP has none, so a retry would only repeat the same fit.
    fit_gpytorch_mll(
        ExactMarginalLogLikelihood(model.likelihood, model), warning_handler=lambda warning: True
    )
    return model


def _thompson_batch(
    state: TurboState,
    model: SingleTaskGP,
    X: torch.Tensor,
    Y: torch.Tensor,
    batch_size: int,
    sobol: SobolEngine,
    C: torch.Tensor | None = None,
    constraint_models: list[SingleTaskGP] | None = None,
) -> torch.Tensor:
    """`batch_size` Thompson samples in the trust region around the run's best: [q, dim]
    (constrained Thompson sampling with `C [n, m]` and one GP per constraint)."""
    dim = X.shape[-1]
    n_candidates = state.config.n_candidates
    x_center = X[best_index(Y, C)]
    weights = model.covar_module.base_kernel.lengthscale.detach().reshape(dim)
    weights = weights / weights.mean()
    weights = weights / weights.pow(1.0 / dim).prod()  # geometric mean 1
    tr_lb = (x_center - weights * state.length / 2.0).clamp(0.0, 1.0)
    tr_ub = (x_center + weights * state.length / 2.0).clamp(0.0, 1.0)
    pert = tr_lb + (tr_ub - tr_lb) * sobol.draw(n_candidates).to(DTYPE)  # [n_candidates, dim]
    # Each candidate perturbs every coordinate with probability min(20 / dim, 1), at least one.
    mask = torch.rand(n_candidates, dim, dtype=DTYPE) <= min(20.0 / dim, 1.0)
    none = torch.nonzero(~mask.any(dim=1)).squeeze(-1)
    mask[none, torch.randint(0, dim, (len(none),))] = True
    X_cand = torch.where(mask, pert, x_center.expand(n_candidates, dim))
    with torch.no_grad():
        if constraint_models:
            thompson = ConstrainedMaxPosteriorSampling(model=model, constraint_model=ModelListGP(*constraint_models),
                                                       replacement=False)
        else:
            thompson = MaxPosteriorSampling(model=model, replacement=False)
        return thompson(X_cand, num_samples=batch_size)


def _turbo_run(
    f: Objective, dim: int, max_evals: int, batch_size: int, config: TurboConfig, c: Constraints | None = None
) -> Iterator[tuple[torch.Tensor, torch.Tensor, torch.Tensor | None, TurboState]]:
    """One TuRBO-1 (SCBO with `c`) run, from a fresh Sobol design until its trust region collapses
    or `max_evals` evaluations.

    Yields each evaluated batch `(X [q, dim], Y [q], C [q, m] or None, state)`, the Sobol design first.
    """
    n_init = 2 * dim if config.n_init is None else config.n_init
    failure_tolerance = config.failure_tolerance
    if failure_tolerance is None:
        failure_tolerance = math.ceil(max(4, dim) / batch_size)
    sobol = SobolEngine(dim, scramble=True, seed=int(torch.randint(0, 2**31 - 1, ())))
    X = sobol.draw(min(n_init, max_evals)).to(DTYPE)  # [n, dim]
    Y, C = _evaluate(f, X), _evaluate_constraints(c, X)  # [n], [n, m]
    best = best_index(Y, C)
    state = TurboState(config, failure_tolerance, Y[best].item(), length=config.length_init,
                       best_violation=0.0 if C is None else total_violation(C)[best].item())
    yield X, Y, C, state
    while len(Y) < max_evals and not state.collapsed:
        model = _fit_gp(X, Y)
        constraint_models = None if C is None else [_fit_gp(X, C[:, j]) for j in range(C.shape[1])]
        X_next = _thompson_batch(state, model, X, Y, batch_size, sobol, C, constraint_models)[: max_evals - len(Y)]
        Y_next, C_next = _evaluate(f, X_next), _evaluate_constraints(c, X_next)
        state.update(Y_next, C_next)
        X, Y = torch.cat([X, X_next]), torch.cat([Y, Y_next])
        C = None if C is None else torch.cat([C, C_next])
        yield X_next, Y_next, C_next, state


def turbo_maximize(
    f: Objective,
    dim: int,
    budget: int,
    batch_size: int,
    seed: int,
    config: TurboConfig = TurboConfig(),
    callback: Callable[[int, float, TurboState], None] | None = None,
    constraints: Constraints | None = None,
) -> tuple[torch.Tensor, float, TurboHistory]:
    """Maximise `f` over [0, 1]^dim, `batch_size` points per call, at most `budget` in all;
    with `constraints`, subject to them (SCBO, module docstring).

    The search ends when the trust region collapses below `config.length_min`, or, with
    `config.restarts`, when the budget is spent. The result depends only on `seed` (and
    `f`): the global torch CPU RNG is forked, seeded and restored on return.
    `callback(n_evals, best_y, state)` is called after every batch (`best_y`: the best
    feasible value so far, -inf while none is feasible).
    Returns `(best_x [dim], best_y, history)`: the best feasible point (`best_index`; the least
    violating one if none is feasible).
    """
    xs: list[torch.Tensor] = []  # [q, dim] per batch
    ys: list[torch.Tensor] = []  # [q] per batch
    cs: list[torch.Tensor] = []  # [q, m] per batch, with constraints
    runs: list[torch.Tensor] = []  # [q] per batch
    n_evals, best_y, run = 0, -math.inf, 0
    with torch.random.fork_rng(devices=[]), gpytorch.settings.max_cholesky_size(float("inf")):
        torch.manual_seed(seed)
        while n_evals < budget:
            for X, Y, C, state in _turbo_run(f, dim, budget - n_evals, batch_size, config, constraints):
                xs.append(X)
                ys.append(Y)
                runs.append(torch.full((len(Y),), run))
                feasible = Y if C is None else Y[total_violation(C) == 0.0]
                if C is not None:
                    cs.append(C)
                n_evals, best_y = n_evals + len(Y), max([best_y, *feasible.tolist()])
                if callback is not None:
                    callback(n_evals, best_y, state)
            run += 1
            if not config.restarts:
                break
    stopped = STOP_COLLAPSED if state.collapsed and not config.restarts else STOP_BUDGET
    history = TurboHistory(X=torch.cat(xs), Y=torch.cat(ys), C=torch.cat(cs) if cs else None, run=torch.cat(runs),
                           stopped=stopped, length=state.length)
    best = best_index(history.Y, history.C)
    return history.X[best], history.Y[best].item(), history
