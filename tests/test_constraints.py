"""Tests of design constraints (mocha_torch/search/constraints.py) and how both searches honour
them: parsing, the quantities against hand computations and `compile_design`, NSGA-III's and
random search's fronts, the feasibility check before any rollout, and SCBO."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from botorch.test_functions import Ackley

from envs import ROBOTS, get_robot
from envs.builder import compile_design
from mocha_torch.metrics import hypervolume
from mocha_torch.search import archive_front, initial_population, random_search, search_design_front
from mocha_torch.search import constraints as constraints_module
from mocha_torch.search.constraints import ConstraintSet, DesignQuantities
from mocha_torch.search.pareto import random_candidates
from mocha_torch.search.turbo import TurboConfig, TurboState, best_index, total_violation, turbo_maximize

CHEETAH, WALKER = get_robot("cheetah"), get_robot("walker")
THIRD = 1 / 3  # d of scale 1


def _g(robot, text: str, designs) -> np.ndarray:
    return ConstraintSet(robot, [text])(np.asarray(designs, dtype=np.float64))[:, 0]


# ----------------------------------------------------------------------------- parsing


def test_good_expressions_evaluate_as_written() -> None:
    d = np.array([[0.0, 0.2, 0.4, 0.6, 0.8, 1.0], [THIRD] * 6])  # scales 0.5, 0.8, 1.1, 1.4, 1.7, 2.0; all 1
    s = 0.5 + 1.5 * d  # fthigh, fshin, ffoot, bthigh, bshin, bfoot
    np.testing.assert_allclose(_g(CHEETAH, "bthigh + bshin <= 2.5", d), s[:, 3] + s[:, 4] - 2.5)
    np.testing.assert_allclose(_g(CHEETAH, "bthigh + bshin >= 2.5", d), 2.5 - s[:, 3] - s[:, 4])
    np.testing.assert_allclose(_g(CHEETAH, "bthigh < 2 * fthigh", d), s[:, 3] - 2 * s[:, 0])  # strict as non-strict
    np.testing.assert_allclose(_g(CHEETAH, "-(fshin - 1) / 2 > -0.1", d), -0.1 + (s[:, 1] - 1) / 2)
    np.testing.assert_allclose(_g(CHEETAH, "max(bthigh, bshin, bfoot) - min(fthigh, ffoot) <= abs(-1.25)", d),
                               s[:, 3:].max(1) - np.minimum(s[:, 0], s[:, 2]) - 1.25)
    np.testing.assert_allclose(_g(CHEETAH, "1e-1 * length_bthigh <= 0.03", d), 0.1 * 2 * 0.164 * s[:, 3] - 0.03)
    constraint = ConstraintSet(CHEETAH, ["  bthigh + bshin <= 2.5 "]).constraints[0]
    assert constraint.text == "bthigh + bshin <= 2.5" and constraint.names == ("bthigh", "bshin")
    assert _g(CHEETAH, "bthigh / (fthigh - fthigh) <= 1", d).tolist() == [math.inf, math.inf]  # x / 0: violated
    assert ConstraintSet(CHEETAH, ["bthigh <= 2"])(torch.full((3, 6), 0.5)).shape == (3, 1)  # torch designs


def test_unknown_quantity_names_it_and_lists_the_known_ones() -> None:
    with pytest.raises(ValueError) as info:
        ConstraintSet(CHEETAH, ["bthihg + bshin <= 2.5"])
    message = str(info.value)
    assert "unknown quantity 'bthihg'" in message and "did you mean bthigh?" in message
    assert "cheetah has: fthigh, fshin, ffoot, bthigh, bshin, bfoot, length_fthigh" in message and "mass" in message
    with pytest.raises(ValueError, match="unknown quantity 'asymmetry'"):  # no left/right links
        ConstraintSet(CHEETAH, ["asymmetry <= 0.1"])
    with pytest.raises(ValueError, match="unknown quantity 'length_torso'"):
        ConstraintSet(WALKER, ["length_torso <= 1"])


@pytest.mark.parametrize(("text", "why"), [
    ("bthigh <=", "invalid syntax"),
    ("mass = 30", "invalid syntax"),
    ("bthigh + 1", "it is not an inequality"),
    ("bthigh == 1", "Eq is no inequality"),
    ("1 < bthigh < 2", "it chains comparisons"),
    ("bthigh ** 2 <= 1", "(Pow) is not allowed"),
    ("bthigh % 2 <= 1", "(Mod) is not allowed"),
    ("'bthigh' <= 1", "(Constant) is not allowed"),
    ("True <= bthigh", "(Constant) is not allowed"),
    ("min(bthigh) <= 1", "min(...) takes two or more arguments"),
    ("abs(bthigh, bshin) <= 1", "abs(...) takes one argument"),
    ("x" * 600 + " <= 1", "longer than 500 characters"),
])
def test_bad_syntax_is_refused_with_an_example(text: str, why: str) -> None:
    with pytest.raises(ValueError) as info:
        ConstraintSet(CHEETAH, [text])
    assert why in str(info.value) and "such as 'bthigh + bshin <= 2.5'" in str(info.value)


@pytest.mark.parametrize("text", [
    "__import__('os').system('touch {marker}') <= 1",
    "bthigh.__class__.__mro__ <= 1",
    "(lambda: __import__('os').system('touch {marker}'))() <= 1",
    "[__import__('os').system('touch {marker}') for _ in (1,)] <= 1",
    "eval('1') <= 1",
    "globals() <= 1",
    "bthigh[0] <= 1",
    "min(*[bthigh, bshin]) <= 1",
    "max(bthigh, key=abs) <= 1",
])
def test_nothing_is_evaluated_as_python(text: str, tmp_path) -> None:
    marker = tmp_path / "ran"
    with pytest.raises(ValueError, match="is not allowed|takes two or more"):
        ConstraintSet(CHEETAH, [text.format(marker=marker)])
    assert not marker.exists()


# ----------------------------------------------------------------------------- quantities


def test_lengths_and_asymmetry_against_hand_computations() -> None:
    d = np.array([[1.0, THIRD, 0.0, THIRD, THIRD, 0.0],  # right thigh 2, left thigh 1; feet 0.5 and 0.5
                  [THIRD, THIRD, 0.0, THIRD, 1.0, 0.6]])  # legs 1 and 2 (gap 1/2); feet 0.5 and 1.4 (0.9 / 1.4)
    q = DesignQuantities(WALKER).values(d, ["length_right_thigh", "length_left_leg", "asymmetry"])
    np.testing.assert_allclose(q["length_right_thigh"], [2 * 0.225 * 2.0, 2 * 0.225 * 1.0])
    np.testing.assert_allclose(q["length_left_leg"], [2 * 0.25 * 1.0, 2 * 0.25 * 2.0])
    np.testing.assert_allclose(q["asymmetry"], [(2 - 1) / 2, max(1 / 2, 0.9 / 1.4)])
    assert DesignQuantities(WALKER).values(np.full((1, 6), 0.7), ["asymmetry"])["asymmetry"].tolist() == [0.0]


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_every_robot_names_its_links_and_mass_is_compile_designs(name: str) -> None:
    robot = get_robot(name)
    q = DesignQuantities(robot)
    assert set(robot.design_names) | {f"length_{x}" for x in robot.design_names} | {"mass"} <= set(q.names)
    assert ("asymmetry" in q.names) == any(x.startswith("right_") for x in robot.design_names)
    designs = np.concatenate([np.random.default_rng(0).uniform(size=(6, robot.design_dim)),
                              [robot.original_design(), np.zeros(robot.design_dim), np.ones(robot.design_dim)]])
    compiled = [compile_design(robot, d).body_mass.sum() for d in designs]
    np.testing.assert_allclose(q.mass(designs), compiled, rtol=1e-5)  # MJCF keeps 6 significant digits
    assert q._mass_slopes.size == robot.design_dim  # the closed form, not a compile per design


def test_mass_falls_back_to_compiling_each_design_where_the_closed_form_is_off(monkeypatch) -> None:
    monkeypatch.setattr(constraints_module, "robot_density", lambda robot: 1.0)  # a wrong slope
    q = DesignQuantities(CHEETAH)
    designs = np.random.default_rng(1).uniform(size=(3, 6))
    np.testing.assert_allclose(q.mass(designs), [compile_design(CHEETAH, d).body_mass.sum() for d in designs])
    assert q._mass_slopes.size == 0 and len(q._mass_cache) == 3 + 3  # original, the 2 checks, the 3 designs
    q.mass(designs)
    assert len(q._mass_cache) == 6  # cached per design


# ----------------------------------------------------------------------------- NSGA-III and random search

D_STAR = torch.linspace(0.2, 0.8, 6, dtype=torch.float64)
"""The synthetic problem's best design; its bthigh + bshin is 1.52 + 1.7 = 3.22."""
CUT = "bthigh + bshin <= 2.5"


def _sphere(tradeoffs: torch.Tensor, designs: torch.Tensor) -> torch.Tensor:
    """`R(w, d) = (1 - |d - d*|^2) sqrt(w)`: the front is the positive unit sphere, at `d = d*`."""
    return (1.0 - ((designs - D_STAR) ** 2).sum(dim=1))[:, None] * tradeoffs.sqrt()


def test_the_fronts_hold_only_feasible_designs_and_a_cut_changes_them() -> None:
    constraints = ConstraintSet(CHEETAH, [CUT, "mass <= 28"])
    assert not constraints.feasible(D_STAR.numpy()[None])[0]
    free = search_design_front(_sphere, 2, 6, 40, 20, seed=0)
    cut = search_design_front(_sphere, 2, 6, 40, 20, seed=0, constraints=constraints)
    assert cut.constraints.shape == (800, 2)
    np.testing.assert_allclose(cut.constraints, constraints(cut.designs))  # pymoo's G is the constraint values
    front_free, front_cut = archive_front(free), archive_front(cut)
    assert not constraints.feasible(free.designs[front_free]).any()  # the free front sits at d*, cut off
    assert constraints.feasible(cut.designs[front_cut]).all() and len(front_cut) > 0
    assert cut.feasible.mean() > 0.5  # pymoo keeps the feasible candidates
    assert hypervolume(cut.returns[front_cut]) < hypervolume(free.returns[front_free])
    # the cut front presses against the bound: bthigh + bshin close to 2.5
    sums = constraints(cut.designs[front_cut])[:, 0]
    assert np.median(sums) > -0.05
    baseline = random_search(_sphere, 2, 6, 800, seed=0, constraints=constraints)
    assert constraints.feasible(baseline.designs).all() and len(baseline.returns) == 800


def test_the_initial_population_is_feasible_first_and_unchanged_without_constraints() -> None:
    constraints = ConstraintSet(CHEETAH, [CUT])
    plain = initial_population(2, 6, 32, seed=3)
    np.testing.assert_array_equal(initial_population(2, 6, 32, seed=3, constraints=ConstraintSet(CHEETAH, [])), plain)
    constrained = initial_population(2, 6, 32, seed=3, constraints=constraints)
    np.testing.assert_array_equal(constrained[:, :2], plain[:, :2])  # the same trade-offs
    assert constraints.feasible(constrained[:, 2:]).all()
    # the feasible designs of the same Sobol sequence, in its order
    feasible_plain = plain[constraints.feasible(plain[:, 2:]), 2:]
    np.testing.assert_array_equal(constrained[: len(feasible_plain), 2:], feasible_plain)


def test_random_search_rejection_gives_up_with_a_clear_error() -> None:
    x = random_candidates(2, 6, 50, seed=0, constraints=ConstraintSet(CHEETAH, [CUT]))
    assert x.shape == (50, 8) and ConstraintSet(CHEETAH, [CUT]).feasible(x[:, 2:]).all()
    np.testing.assert_array_equal(random_candidates(2, 6, 50, seed=0, constraints=ConstraintSet(CHEETAH, [])),
                                  random_candidates(2, 6, 50, seed=0))
    with pytest.raises(ValueError, match=r"random search drew \d+ designs and only \d+ satisfy the constraints .* "
                                         r"fewer than the 50 it needs; loosen the constraints"):
        random_candidates(2, 6, 50, seed=0, constraints=ConstraintSet(CHEETAH, ["bthigh <= 0.5000001"]))


def test_an_infeasible_set_is_refused_before_any_rollout(monkeypatch) -> None:
    from mocha_torch.search import design_front, generalist
    from mocha_torch.search.design_front import ParetoConfig
    from mocha_torch.search.generalist import GeneralistConfig

    def no_rollouts(*args, **kwargs):
        raise AssertionError("a rollout was prepared")

    monkeypatch.setattr(design_front, "RunEvaluator", no_rollouts)
    monkeypatch.setattr(generalist, "RunEvaluator", no_rollouts)
    run = SimpleNamespace(robot=CHEETAH)
    texts = ("bthigh >= 1.5", "bthigh + bshin <= 2", "mass <= 40")
    with pytest.raises(ValueError) as info:
        design_front.design_front(run, ParetoConfig(constraints=texts), progress=lambda _: None)
    message = str(info.value)
    assert message.startswith("no design satisfies every constraint (none of 16384 Sobol designs does): "
                              "'bthigh + bshin <= 2' fails most")
    assert "'mass <= 40' fails for 0.0%" in message and "loosen or drop it" in message
    with pytest.raises(ValueError, match="'mass >= 100' fails most"):
        generalist.generalist(run, GeneralistConfig(constraints=("mass >= 100",)), progress=lambda _: None)
    assert ConstraintSet(CHEETAH, [CUT]).check_feasible(6) == pytest.approx(0.5, abs=0.01)  # d_bthigh + d_bshin <= 1


# ----------------------------------------------------------------------------- SCBO


def test_scbo_state_counts_feasibility_then_improvement() -> None:
    Y = torch.tensor([5.0, 3.0, 4.0])
    C = torch.tensor([[0.5, 0.0], [-1.0, -2.0], [0.0, -0.1]])
    assert best_index(Y, C) == 2 and best_index(Y, None) == 0  # the best feasible (g <= 0)
    assert best_index(Y, C + 1.0) == 1  # none feasible: the least total violation (0 + 0 + ...)
    torch.testing.assert_close(total_violation(C), torch.tensor([0.5, 0.0, 0.0]))
    state = TurboState(TurboConfig(), failure_tolerance=10, best_value=9.0, length=0.8, best_violation=2.0)
    state.update(torch.tensor([20.0]), torch.tensor([[1.5]]))  # still infeasible, less violation: success
    assert (state.success_counter, state.best_value, state.best_violation) == (1, 20.0, 1.5)
    state.update(torch.tensor([30.0]), torch.tensor([[1.6]]))  # more violation: failure, whatever y
    assert (state.failure_counter, state.best_value, state.best_violation) == (1, 20.0, 1.5)
    state.update(torch.tensor([1.0, 50.0]), torch.tensor([[-0.1], [0.1]]))  # first feasible: success at y = 1
    assert (state.success_counter, state.best_value, state.best_violation) == (1, 1.0, 0.0)
    state.update(torch.tensor([100.0]), torch.tensor([[0.1]]))  # infeasible after feasible: failure
    assert (state.failure_counter, state.best_value) == (1, 1.0)
    state.update(torch.tensor([2.0]), torch.tensor([[0.0]]))  # feasible improvement (g = 0 holds)
    assert (state.success_counter, state.best_value) == (1, 2.0)


ACKLEY_DIM, ACKLEY_BUDGET = 4, 80


def _ackley_problem():
    """BoTorch's SCBO tutorial problem in 4-D: maximise -Ackley on [-5, 10]^4 subject to
    `sum(x) <= 0` and `|x| <= 5` (optimum 0 at the origin, which is feasible), scaled to [0, 1]^4."""
    ackley = Ackley(dim=ACKLEY_DIM, negate=True)

    def unit(X):
        return -5.0 + 15.0 * X

    return (lambda X: ackley(unit(X))), (lambda X: torch.stack([unit(X).sum(-1), unit(X).norm(dim=-1) - 5.0], -1))


@pytest.mark.usefixtures("one_thread")
@pytest.mark.parametrize("seed", [0, 1])
def test_scbo_beats_random_search_on_constrained_ackley(seed: int) -> None:
    f, c = _ackley_problem()
    best_x, best_y, history = turbo_maximize(f, ACKLEY_DIM, ACKLEY_BUDGET, 8, seed,
                                             TurboConfig(n_init=8, n_candidates=500), constraints=c)
    assert len(history.Y) == ACKLEY_BUDGET and history.C.shape == (ACKLEY_BUDGET, 2)
    assert (c(best_x[None]) <= 0).all() and best_y == pytest.approx(f(best_x[None]).item())
    X = torch.rand(ACKLEY_BUDGET, ACKLEY_DIM, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)
    feasible = (c(X) <= 0).all(-1)
    random_best = f(X)[feasible].max().item() if feasible.any() else -math.inf
    # measured for seeds 0 to 3: SCBO -1.09, -0.81, -0.63, -2.17; random -7.22, -7.16, -9.65, -7.10 (1 to 3 feasible)
    assert best_y > -3.0 and best_y > random_best + 3.0
    assert (total_violation(history.C) == 0).float().mean() > 0.5  # most of its points are feasible


@pytest.mark.usefixtures("one_thread")
def test_scbo_without_constraints_is_turbo() -> None:
    def bowl(X):
        return -((X - 0.3) ** 2).sum(dim=1)

    plain = turbo_maximize(bowl, 2, 24, 4, seed=7, config=TurboConfig(n_candidates=200))
    none_binding = turbo_maximize(bowl, 2, 24, 4, seed=7, config=TurboConfig(n_candidates=200),
                                  constraints=lambda X: X[:, :1] - 2.0)  # always satisfied
    assert plain[2].C is None and torch.equal(plain[2].X[:4], none_binding[2].X[:4])  # the same Sobol start
    assert none_binding[1] > -1e-2


# ----------------------------------------------------------------------------- the command line


def test_constraint_option_is_repeatable_and_reaches_both_configs() -> None:
    from mocha_torch.cli import build_parser, search_config
    from mocha_torch.search.design_front import ParetoConfig
    from mocha_torch.search.generalist import GeneralistConfig

    args = build_parser().parse_args(["pareto", "RUN", "--constraint", CUT, "--constraint", "mass < 30"])
    cfg = search_config(args, ParetoConfig, [], "cpu")
    assert cfg.constraints == (CUT, "mass < 30") and cfg.describe().endswith(f"subject to {CUT} and mass < 30")
    assert search_config(build_parser().parse_args(["pareto", "RUN"]), ParetoConfig, [], "cpu").constraints == ()
    args = build_parser().parse_args(["generalist", "RUN", "--constraint", "asymmetry <= 0.1"])
    cfg = search_config(args, GeneralistConfig, [], "gpu")
    assert cfg.constraints == ("asymmetry <= 0.1",) and cfg.describe().startswith("SCBO batches")
    assert "--constraint EXPR" in build_parser().commands["generalist"].format_help()
