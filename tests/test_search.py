"""Tests of mocha_torch.search: metrics, the NSGA-III Design Pareto front, TuRBO, the presets."""

import math
from types import SimpleNamespace

import moocore
import numpy as np
import pytest
import torch
from botorch.test_functions import Hartmann
from pymoo.indicators.hv import HV
from pymoo.indicators.spacing import SpacingIndicator

from mocha_torch.algorithm.sampling import simplex_grid
from mocha_torch.metrics import front_metrics, hypervolume, non_dominated, spacing
from mocha_torch.search import (
    SearchResult,
    SimplexRepair,
    TurboConfig,
    TurboState,
    archive_front,
    design_pareto_set,
    initial_population,
    project_to_simplex,
    random_search,
    riesz_directions,
    search_design_front,
    tradeoffs_with_corners,
    turbo_maximize,
)
from mocha_torch.search.turbo import STOP_BUDGET, STOP_COLLAPSED

# ----------------------------------------------------------------------------- metrics


def _random_front(rng: np.random.Generator, n: int, n_obj: int) -> np.ndarray:
    """Strictly positive points near the positive unit sphere: [n, n_obj]."""
    directions = np.abs(rng.normal(size=(n, n_obj))) + 1e-3
    radii = rng.uniform(0.5, 1.0, size=(n, 1))
    return radii * directions / np.linalg.norm(directions, axis=1, keepdims=True)


@pytest.mark.parametrize("n_obj", [2, 3])
def test_hypervolume_matches_pymoo_and_moocore(n_obj: int) -> None:
    rng = np.random.default_rng(n_obj)
    for _ in range(5):
        points = _random_front(rng, 50, n_obj)
        expected_pymoo = HV(ref_point=np.zeros(n_obj))(-points)  # pymoo minimises
        expected_moocore = moocore.hypervolume(-points, ref=np.zeros(n_obj))
        assert hypervolume(points) == pytest.approx(expected_pymoo, rel=1e-12)
        assert hypervolume(points) == pytest.approx(expected_moocore, rel=1e-12)
        assert hypervolume(torch.from_numpy(points)) == pytest.approx(expected_pymoo, rel=1e-12)


@pytest.mark.parametrize("n_obj", [2, 3])
def test_hypervolume_ignores_non_positive_points(n_obj: int) -> None:
    rng = np.random.default_rng(10 + n_obj)
    points = _random_front(rng, 30, n_obj)
    big = np.full((3, n_obj), 10.0)
    big[0, 0], big[1, -1], big[2, :] = 0.0, -1.0, -5.0  # on or below the reference point
    with_big = np.concatenate([points, big])
    assert hypervolume(with_big) == pytest.approx(hypervolume(points), rel=1e-12)
    assert hypervolume(big) == 0.0
    assert hypervolume(np.zeros((0, n_obj))) == 0.0


def test_hypervolume_hand_computed() -> None:
    # Staircase under (1, 3), (2, 2), (3, 1): x in [0,1] up to 3, [1,2] up to 2, [2,3] up to 1.
    assert hypervolume(np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0]])) == pytest.approx(6.0)
    # A dominated point and a duplicate change nothing.
    points = np.array([[1.0, 3.0], [2.0, 2.0], [3.0, 1.0], [1.0, 1.0], [2.0, 2.0]])
    assert hypervolume(points) == pytest.approx(6.0)
    # 3-D: boxes [0,2]x[0,1]x[0,1] and [0,1]x[0,2]x[0,1] overlap in the unit cube: 2 + 2 - 1.
    assert hypervolume(np.array([[2.0, 1.0, 1.0], [1.0, 2.0, 1.0]])) == pytest.approx(3.0)


def test_non_dominated_mask() -> None:
    points = np.array([[1.0, 3.0], [2.0, 2.0], [1.0, 1.0], [2.0, 2.0], [3.0, 0.5]])
    assert non_dominated(points).tolist() == [True, True, False, True, True]
    assert non_dominated(np.zeros((0, 2))).shape == (0,)


# Front (0, 8), (1, 4), (4, 0), plus a dominated point and a duplicate that spacing drops.
# Min-max normalised: x / 4 and y / 8 give (0, 1), (0.25, 0.5), (1, 0).
# L1 nearest-neighbour distances: 0.25 + 0.5 = 0.75, 0.75, and 0.75 + 0.5 = 1.25 (p3 to p2).
# Mean 2.75 / 3 = 11/12; deviations -1/6, -1/6, +1/3; squares sum 1/36 + 1/36 + 4/36 = 1/6.
# Spacing = sqrt((1/6) / 3) = sqrt(1/18) = sqrt(2) / 6 = 0.2357...
_HAND_FRONT = np.array([[0.0, 8.0], [1.0, 4.0], [4.0, 0.0], [0.5, 2.0], [1.0, 4.0]])
_HAND_SPACING = math.sqrt(2.0) / 6.0


def test_spacing_hand_computed() -> None:
    assert spacing(_HAND_FRONT) == pytest.approx(_HAND_SPACING, rel=1e-12)


def test_spacing_matches_pymoo_on_normalised_front() -> None:
    rng = np.random.default_rng(3)
    points = _random_front(rng, 200, 3) * np.array([1.0, 100.0, 1e4])  # objectives of mixed scale
    front = np.unique(points[non_dominated(points)], axis=0)
    normalised = (front - front.min(axis=0)) / (front.max(axis=0) - front.min(axis=0))
    assert spacing(points) == pytest.approx(SpacingIndicator()(normalised), rel=1e-12)


def test_spacing_degenerate_fronts() -> None:
    assert spacing(np.array([[1.0, 2.0]])) == 0.0
    assert spacing(np.array([[1.0, 2.0], [1.0, 2.0], [0.5, 1.0]])) == 0.0  # one distinct point
    # An objective constant over the front normalises to 0 and adds no distance.
    with_constant = np.concatenate([_HAND_FRONT, np.full((len(_HAND_FRONT), 1), 5.0)], axis=1)
    assert spacing(with_constant) == pytest.approx(_HAND_SPACING, rel=1e-12)


# ----------------------------------------------------------------------------- repair


def _bisection_projection(v: np.ndarray) -> np.ndarray:
    """Reference simplex projection: solve sum(max(v - theta, 0)) = 1 for theta by bisection."""
    lo, hi = v.min(axis=1) - 1.0, v.max(axis=1)
    for _ in range(200):
        theta = (lo + hi) / 2.0
        too_big = np.maximum(v - theta[:, None], 0.0).sum(axis=1) > 1.0
        lo, hi = np.where(too_big, theta, lo), np.where(too_big, hi, theta)
    return np.maximum(v - ((lo + hi) / 2.0)[:, None], 0.0)


@pytest.mark.parametrize("n_obj", [2, 3, 5])
def test_repair_projects_onto_simplex(n_obj: int) -> None:
    rng = np.random.default_rng(n_obj)
    design_dim, n = 6, 2000
    w = rng.dirichlet(np.ones(n_obj), size=n) + rng.normal(scale=0.3, size=(n, n_obj))
    w[::7] *= 20.0  # far-off points too
    d = rng.normal(0.5, 0.8, size=(n, design_dim))
    repaired = SimplexRepair(n_obj)._do(None, np.concatenate([w, d], axis=1))
    w_rep, d_rep = repaired[:, :n_obj], repaired[:, n_obj:]
    assert np.all(w_rep >= 0.0)
    np.testing.assert_allclose(w_rep.sum(axis=1), 1.0, atol=1e-9)
    np.testing.assert_allclose(w_rep, _bisection_projection(w), atol=1e-9)
    np.testing.assert_array_equal(d_rep, np.clip(d, 0.0, 1.0))


def test_repair_leaves_valid_points_unchanged() -> None:
    rng = np.random.default_rng(0)
    x = np.concatenate([rng.dirichlet(np.ones(3), size=500), rng.uniform(size=(500, 6))], axis=1)
    x[:3, :3] = np.eye(3)  # simplex corners
    np.testing.assert_array_equal(SimplexRepair(3)._do(None, x.copy()), x)


def test_project_to_simplex_hand_computed() -> None:
    # (2, 0): theta = (2 - 1) / 1 = 1 -> (1, 0); (0.5, 0.7): theta = 0.1 -> (0.4, 0.6).
    np.testing.assert_allclose(project_to_simplex(np.array([[2.0, 0.0], [0.5, 0.7]])),
                               [[1.0, 0.0], [0.4, 0.6]])


# ----------------------------------------------------------------------------- Pareto search

_DESIGN_DIM = 6
_D_STAR = torch.linspace(0.2, 0.8, _DESIGN_DIM, dtype=torch.float64)
_TRUE_HV = {2: math.pi / 4.0, 3: math.pi / 6.0}
"""Closed-form hypervolume of the known front: the positive part of the unit ball."""


def _sphere_problem(tradeoffs: torch.Tensor, designs: torch.Tensor) -> torch.Tensor:
    """`R(w, d) = g(d) sqrt(w)` with `g(d) = 1 - |d - d*|^2`, returns [P, n_obj].

    For any w, `g` is largest (1) at `d = d*`, and `sqrt(w)` is a point of the positive
    unit sphere (`sum_i R_i^2 = sum_i w_i = 1`); any `d != d*` scales it strictly inside.
    So the Pareto set is `{(w, d*) : w on the simplex}`, the front is the positive part
    of the unit sphere, and its hypervolume is the positive part of the unit ball:
    pi / 4 in 2-D, pi / 6 in 3-D.
    """
    g = 1.0 - ((designs - _D_STAR) ** 2).sum(dim=1)  # [P]
    return g[:, None] * tradeoffs.sqrt()


@pytest.mark.parametrize(("n_obj", "pop_size", "generations"), [(2, 100, 100), (3, 150, 300)])
def test_nsga3_recovers_known_front(n_obj: int, pop_size: int, generations: int) -> None:
    seen: list[int] = []
    result = search_design_front(
        _sphere_problem, n_obj, _DESIGN_DIM, pop_size, generations, seed=0,
        callback=lambda generation, archive: seen.append(len(archive.returns)),
    )
    assert len(seen) == generations and seen[-1] == len(result.returns)
    assert result.tradeoffs.shape == (len(result.returns), n_obj)
    assert result.designs.shape == (len(result.returns), _DESIGN_DIM)
    assert np.all(result.tradeoffs >= 0.0)
    np.testing.assert_allclose(result.tradeoffs.sum(axis=1), 1.0, atol=1e-9)

    hv = hypervolume(result.returns)
    assert hv <= _TRUE_HV[n_obj] * (1.0 + 1e-12)
    assert hv >= 0.98 * _TRUE_HV[n_obj]
    baseline = random_search(_sphere_problem, n_obj, _DESIGN_DIM, len(result.returns), seed=0)
    assert len(baseline.returns) == len(result.returns)
    assert hv > hypervolume(baseline.returns)


def test_random_search_accepts_numpy_returns() -> None:
    result = random_search(lambda w, d: (w * (1.0 - d[:, :1])).numpy(), 2, 3, n_evals=64, seed=1)
    assert result.returns.shape == (64, 2) and result.designs.shape == (64, 3)
    np.testing.assert_allclose(result.tradeoffs.sum(axis=1), 1.0)
    np.testing.assert_allclose(result.returns, result.tradeoffs * (1.0 - result.designs[:, :1]))


def test_design_pareto_set_picks_argmax_of_weighted_returns() -> None:
    returns = np.array([[1.0, 0.0], [0.0, 1.0], [0.6, 0.6], [0.2, 0.2], [0.9, 0.1]])
    archive = SearchResult(tradeoffs=np.zeros((5, 2)), designs=np.zeros((5, 1)), returns=returns)
    eval_tradeoffs = np.array([[1.0, 0.0], [0.0, 1.0], [0.5, 0.5], [0.8, 0.2]])
    # w* = (0.8, 0.2) scores 0.8, 0.2, 0.6, 0.2, 0.74: index 0.
    assert design_pareto_set(archive, eval_tradeoffs).tolist() == [0, 1, 2, 0]
    rng = np.random.default_rng(0)
    archive.returns = rng.uniform(size=(300, 2))
    many = simplex_grid(2, 40)
    np.testing.assert_array_equal(design_pareto_set(archive, many),
                                  np.argmax(many @ archive.returns.T, axis=1))


def test_simplex_grid() -> None:
    grid = simplex_grid(3, 12)
    assert grid.shape == (math.comb(12 + 2, 2), 3)
    np.testing.assert_allclose(grid.sum(axis=1), 1.0)
    assert np.all(grid >= 0.0)


@pytest.mark.parametrize("n_obj", [2, 3])
def test_initial_population_pairs_sobol_designs_with_tradeoffs_corners_last(n_obj: int) -> None:
    pop = initial_population(n_obj, _DESIGN_DIM, 16, seed=0)
    assert pop.shape == (16, n_obj + _DESIGN_DIM)
    w, d = pop[:, :n_obj], pop[:, n_obj:]
    assert np.all(w >= 0.0)
    np.testing.assert_allclose(w.sum(axis=1), 1.0)
    np.testing.assert_array_equal(w[-n_obj:], np.eye(n_obj))  # the corners, last
    assert not np.any(np.isclose(w[:-n_obj], 1.0))  # the others Dirichlet(1) draws
    # 16 scrambled Sobol points: every coordinate has exactly one point in each [k/16, (k+1)/16)
    assert np.all((d >= 0.0) & (d < 1.0))
    for column in d.T:
        assert sorted(np.floor(column * 16).astype(int)) == list(range(16))
    np.testing.assert_array_equal(initial_population(n_obj, _DESIGN_DIM, 16, seed=0), pop)
    assert not np.array_equal(initial_population(n_obj, _DESIGN_DIM, 16, seed=1), pop)


def test_tradeoffs_with_corners_needs_room_for_the_corners() -> None:
    assert tradeoffs_with_corners(np.random.default_rng(0), 3, 3).tolist() == np.eye(3).tolist()
    with pytest.raises(ValueError, match="cannot hold the 3 simplex corners"):
        tradeoffs_with_corners(np.random.default_rng(0), 2, 3)


def test_riesz_directions_one_per_population_slot() -> None:
    # 7 is no Das-Dennis count for 3 objectives (3, 6, 10, ...): Riesz s-energy takes any
    directions = riesz_directions(3, 7)
    assert directions.shape == (7, 3)
    assert np.all(directions >= 0.0)
    np.testing.assert_allclose(directions.sum(axis=1), 1.0)
    assert len(np.unique(directions.round(6), axis=0)) == 7


def test_nsga3_evaluates_the_initial_population_then_pop_size_offspring_per_generation() -> None:
    batches: list[torch.Tensor] = []

    def evaluate(tradeoffs: torch.Tensor, designs: torch.Tensor) -> torch.Tensor:
        batches.append(torch.cat([tradeoffs, designs], dim=1))
        return _sphere_problem(tradeoffs, designs)

    result = search_design_front(evaluate, 3, _DESIGN_DIM, pop_size=12, generations=3, seed=4)
    assert [len(b) for b in batches] == [12, 12, 12] and len(result.returns) == 36
    np.testing.assert_array_equal(batches[0].numpy(), initial_population(3, _DESIGN_DIM, 12, seed=4))


def test_archive_front_is_the_non_dominated_set_of_every_evaluation() -> None:
    # Hand-computed: (1, 3), (2, 2) twice and (3, 0.5) are non-dominated; (1, 1) and (0.5, 2.9) are not.
    returns = np.array([[1.0, 3.0], [2.0, 2.0], [1.0, 1.0], [3.0, 0.5], [2.0, 2.0], [0.5, 2.9]])
    archive = SearchResult(tradeoffs=np.zeros((6, 2)), designs=np.zeros((6, 1)), returns=returns)
    assert archive_front(archive).tolist() == [0, 1, 3, 4]
    # Staircase: x in [0, 1] up to 3, [1, 2] up to 2, [2, 3] up to 0.5.
    assert front_metrics(returns) == {"hypervolume": pytest.approx(5.5), "spacing": spacing(returns[[0, 1, 3]]),
                                      "size": 4}


def test_search_seed_scores_both_fronts_and_the_summary_holds_them() -> None:
    from mocha_torch.search.design_front import ParetoConfig, search_seed
    from mocha_torch.search.results import FrontMetrics, ParetoSummary

    class SphereReturns:  # a RunEvaluator stand-in: the synthetic problem, no rollouts
        robot = SimpleNamespace(n_obj=2, design_dim=_DESIGN_DIM, name="sphere")

        def __call__(self, tradeoffs, designs):
            return _sphere_problem(torch.as_tensor(tradeoffs), torch.as_tensor(designs)).numpy()

    cfg = ParetoConfig(pop_size=16, generations=3, eval_points=10, seeds=(0,))
    seed = search_seed(SphereReturns(), cfg, 0, progress=lambda _: None)
    returns = seed.archive.returns
    assert len(returns) == seed.evaluations == 48
    brute = [i for i, r in enumerate(returns) if not np.any(np.all(returns >= r, axis=1) & np.any(returns > r, axis=1))]
    assert archive_front(seed.archive).tolist() == brute
    assert seed.archive_front.nsga3 == FrontMetrics(**front_metrics(returns))
    assert seed.archive_front.random == FrontMetrics(**front_metrics(seed.random_archive.returns))
    dps = seed.design_pareto_set.nsga3
    assert len(dps.w_star) == 10 and dps.metrics == FrontMetrics(**front_metrics(dps.returns))
    assert dps.tied_metrics == FrontMetrics(**front_metrics(dps.tied_returns))
    summary = ParetoSummary.of([seed]).to_json()
    for front, methods in (("archive_front", ("nsga3", "random")), ("design_pareto_set", ("nsga3", "random", "tied"))):
        for method in methods:
            assert set(summary[front][method]) == {"hypervolume", "spacing", "size"}
    assert summary["archive_front"]["nsga3"]["hypervolume"]["values"] == [front_metrics(returns)["hypervolume"]]
    assert summary["nsga3"] == summary["design_pareto_set"]["nsga3"]  # where benchmarks/ read it
    with pytest.raises(ValueError, match="--pop-size must be at least the 2 objectives"):
        search_seed(SphereReturns(), ParetoConfig(pop_size=1), 0)


def test_generalist_tradeoffs_dirichlet_draws_then_the_corners() -> None:
    from mocha_torch.search.generalist import generalist_tradeoffs

    for n_obj in (2, 3):
        w = generalist_tradeoffs(32, n_obj)
        assert w.shape == (32, n_obj) and np.all(w >= 0.0)
        np.testing.assert_allclose(w.sum(axis=1), 1.0)
        np.testing.assert_array_equal(w[-n_obj:], np.eye(n_obj))
        np.testing.assert_array_equal(w[:-n_obj], np.random.default_rng(0).dirichlet(np.ones(n_obj), 32 - n_obj))
    np.testing.assert_array_equal(generalist_tradeoffs(32, 3), generalist_tradeoffs(32, 3))  # fixed


# ----------------------------------------------------------------------------- presets


def _pareto_config(*options: str, preset: str | None = None):
    """`mocha-torch pareto RUN_DIR OPTIONS`'s search config."""
    from mocha_torch.cli import build_parser, search_config
    from mocha_torch.search.design_front import ParetoConfig

    args, rest = build_parser().parse_known_args(["pareto", "RUN_DIR", *options])
    return search_config(args, ParetoConfig, rest, preset)


def test_presets_follow_the_device_and_options_override_them(monkeypatch) -> None:
    from mocha_torch.search.design_front import ParetoConfig
    from mocha_torch.search.generalist import GeneralistConfig
    from mocha_torch.search.presets import preset_config, preset_name

    gpu, cpu = ParetoConfig(), preset_config(ParetoConfig, "cpu")
    assert (gpu.pop_size, gpu.generations, gpu.trials, gpu.steps) == (1024, 32, 1, 500)  # the authors' budget
    assert cpu.pop_size * cpu.generations < gpu.pop_size * gpu.generations
    g = GeneralistConfig()
    assert (g.batch, g.n_init, g.tradeoffs, g.steps, g.trials) == (16, 16, 32, 200, 1)
    assert TurboConfig() == TurboConfig(length_init=0.8, length_min=0.5**7, length_max=1.6, success_tolerance=10,
                                        n_candidates=2000, restarts=False)
    assert preset_name("cpu") == "cpu" and preset_name(torch.device("cuda:1")) == "gpu"

    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert _pareto_config() == cpu
    monkeypatch.setattr(torch.cuda, "is_available", lambda: True)
    assert _pareto_config() == gpu
    assert _pareto_config("--device", "cpu") == cpu
    overridden = _pareto_config("--device", "cpu", "--pop-size", "32", "--seeds", "1", "2")
    assert overridden == preset_config(ParetoConfig, "cpu", pop_size=32, seeds=(1, 2))
    assert _pareto_config("--steps", "50", preset="cpu").steps == 50
    with pytest.raises(ValueError, match="generations must be a positive integer, got 0"):
        _pareto_config("--generations", "0")
    with pytest.raises(ValueError, match="seeds needs at least one value"):  # the library checks as the CLI does
        ParetoConfig(seeds=())
    with pytest.raises(ValueError, match="seed must be a non-negative integer, got -1"):
        GeneralistConfig(seed=-1)
    assert ParetoConfig(seeds=(0,)).seeds == (0,) and GeneralistConfig(seed=0).seed == 0  # a seed may be 0


def test_pareto_help_names_both_presets_defaults(capsys) -> None:
    from mocha_torch.cli import build_parser, search_config
    from mocha_torch.search.design_front import ParetoConfig

    with pytest.raises(SystemExit) as done:
        search_config(build_parser().parse_args(["pareto"]), ParetoConfig, ["--help"], "cpu")
    assert done.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "The presets differ in: --pop-size gpu 1024, cpu 128; --generations gpu 32, cpu 8" in text


# ----------------------------------------------------------------------------- TuRBO

_HARTMANN_MAX = 3.32237
_HARTMANN_LOCAL_MAX = 3.20316
"""Hartmann-6's second-best local maximum."""
_FAST = TurboConfig(n_candidates=200)
"""The defaults with fewer Thompson-sampling candidates, for speed. The TuRBO tests run on one
torch thread (`one_thread`): the GP fits' small operations slow down many times over with two
threads on two busy cores."""


def _bowl(X: torch.Tensor) -> torch.Tensor:
    return -((X - 0.3) ** 2).sum(dim=1)


@pytest.mark.usefixtures("one_thread")
def test_turbo_state_doubles_after_successes_and_halves_after_failures() -> None:
    config = TurboConfig()
    state = TurboState(config, failure_tolerance=1, best_value=0.0, length=config.length_init)
    for value in range(1, 10):
        state.update(torch.tensor([float(value)]))
    assert state.length == 0.8  # 9 successes in a row
    state.update(torch.tensor([10.0]))
    assert state.length == 1.6 and state.success_counter == 0  # the 10th doubles it
    state.update(torch.tensor([20.0]))
    state.update(torch.tensor([5.0]))  # a success breaks, a failure halves at once
    assert state.length == 0.8 and state.failure_counter == 0
    for _ in range(7):
        state.update(torch.tensor([0.0]))
    assert state.length == 0.8 / 2**7 and state.collapsed  # 0.00625 < 0.5^7 = 0.0078125


@pytest.mark.usefixtures("one_thread")
def test_turbo_stops_when_the_trust_region_collapses() -> None:
    seen: list[int] = []
    best_x, best_y, history = turbo_maximize(_bowl, dim=2, budget=1000, batch_size=4, seed=0,
                                             config=TurboConfig(n_init=4, n_candidates=200),
                                             callback=lambda n, y, state: seen.append(n))
    assert history.stopped == STOP_COLLAPSED and history.length < 0.5**7
    assert len(history.Y) < 1000 and seen == list(range(4, len(history.Y) + 1, 4))
    assert len(seen) >= 8  # the Sobol design, then at least 7 halvings from 0.8
    assert best_y > -1e-3 and torch.all(history.run == 0)


@pytest.mark.usefixtures("one_thread")
def test_turbo_stops_at_the_budget() -> None:
    _, _, history = turbo_maximize(_bowl, dim=2, budget=10, batch_size=4, seed=0, config=TurboConfig(n_candidates=200))
    assert len(history.Y) == 10 and history.stopped == STOP_BUDGET


@pytest.mark.usefixtures("one_thread")
def test_turbo_with_restarts_spends_the_budget_over_several_runs() -> None:
    # length_min 0.25: a run ends at its second failed batch (0.8 -> 0.4 -> 0.2)
    config = TurboConfig(n_init=4, n_candidates=200, length_min=0.25, restarts=True)
    _, _, history = turbo_maximize(_bowl, dim=2, budget=40, batch_size=4, seed=0, config=config)
    assert len(history.Y) == 40 and history.stopped == STOP_BUDGET and history.run.max() >= 1


@pytest.mark.usefixtures("one_thread")
def test_turbo_climbs_hartmann6_to_one_of_its_two_best_maxima() -> None:
    hartmann = Hartmann(dim=6, negate=True)
    best_x, best_y, history = turbo_maximize(hartmann, dim=6, budget=1000, batch_size=8, seed=0,
                                             config=TurboConfig(n_init=8, n_candidates=500))
    assert history.stopped == STOP_COLLAPSED and len(history.Y) < 300
    assert best_y >= _HARTMANN_LOCAL_MAX - 1e-3 and best_y <= _HARTMANN_MAX
    assert best_y == pytest.approx(hartmann(best_x.unsqueeze(0)).item())
    assert torch.all((history.X >= 0.0) & (history.X <= 1.0))


@pytest.mark.usefixtures("one_thread")
def test_turbo_is_deterministic_and_leaves_global_rng() -> None:
    rng_state = torch.get_rng_state()
    first = turbo_maximize(_bowl, dim=2, budget=24, batch_size=4, seed=7, config=_FAST)
    assert torch.equal(torch.get_rng_state(), rng_state)
    second = turbo_maximize(_bowl, dim=2, budget=24, batch_size=4, seed=7, config=_FAST)
    assert torch.equal(first[2].X, second[2].X) and first[1] == second[1]
    assert len(first[2].Y) == 24


def test_leg_symmetry_hand_computed() -> None:
    from envs import get_robot
    from mocha_torch.search.reports import leg_symmetry

    names = get_robot("walker").design_names  # right thigh, leg, foot, then left
    third = 1 / 3  # scale 1
    designs = np.array([[third] * 6,  # symmetric
                        [1.0, third, 0.0, third, third, 0.0],  # thighs 2 and 1: |2 - 1| / 1.5; feet equal
                        [1.0, third, 0.0, third, third, 0.0]])  # a duplicate counts once
    out = leg_symmetry(names, designs)
    assert out["designs"] == 2
    assert out["relative_difference"]["thigh"] == pytest.approx({"mean": (0 + 2 / 3) / 2, "max": 2 / 3})
    assert out["relative_difference"]["leg"] == {"mean": 0.0, "max": 0.0}
    assert out["relative_difference"]["foot"] == {"mean": 0.0, "max": 0.0}
    assert out["share_within_10_percent"] == 0.5
    assert leg_symmetry(get_robot("cheetah").design_names, designs) is None  # no mirrored links
