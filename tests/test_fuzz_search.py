"""Fuzzing `mocha-torch pareto` and `generalist`: generated options and constraint expressions
on a copy of a tiny trained run. A search that passes every check stops where its first
rollouts would be prepared (`Accepted`), so no generated case runs a search."""

from __future__ import annotations

import dataclasses

from hypothesis import strategies as st

from envs import get_robot
from fuzzing import DEVICES, Command, accept, commands, fuzz, number_texts, option, run_command, scratch, small_ints
from mocha_torch.evaluation import PolicyEvaluator
from mocha_torch.search.design_front import ParetoConfig
from mocha_torch.search.generalist import GeneralistConfig

QUANTITIES = [*get_robot("cheetah").design_names, "mass", "length_bthigh", "length_ffoot", "asymmetry", "bthihg",
              "x", "nan", "inf", "True", "None", "__import__", "\u00e9", "\udcff"]
NUMBERS = st.one_of(st.floats(allow_nan=False, allow_infinity=False).map(repr), st.integers().map(str),
                    st.sampled_from(["0", "1e400", "1" + "0" * 400, "1e-400", "1j", "0x1f", "1_0", ".5", "5.", "'1'"]))
OPERATORS = ["+", "-", "*", "/", "**", "%", "//", "@", "&", "and", "if 1 else"]
COMPARISONS = ["<=", ">=", "<", ">", "==", "!=", "=", "in", "is", "=<"]
FUNCTIONS = ["min", "max", "abs", "sqrt", "print", "__import__('os').system", "(lambda: 1)"]


def _compound(parts: st.SearchStrategy[str]) -> st.SearchStrategy[str]:
    return st.one_of(
        st.tuples(parts, st.sampled_from(OPERATORS), parts).map(" ".join),
        parts.map(lambda p: f"-({p})"), parts.map(lambda p: f"({p})"),
        st.tuples(st.sampled_from(FUNCTIONS), st.lists(parts, max_size=3)).map(lambda t: f"{t[0]}({', '.join(t[1])})"),
        parts.map(lambda p: f"abs(x={p})"), parts.map(lambda p: f"{p}.real"), parts.map(lambda p: f"{p}[0]"))


EXPRESSIONS = st.recursive(st.one_of(st.sampled_from(QUANTITIES), NUMBERS), _compound, max_leaves=8)
CONSTRAINTS = st.one_of(
    st.tuples(EXPRESSIONS, st.sampled_from(COMPARISONS), EXPRESSIONS).map(" ".join),
    st.tuples(EXPRESSIONS, st.sampled_from(COMPARISONS), EXPRESSIONS, st.sampled_from(COMPARISONS),
              EXPRESSIONS).map(" ".join),
    EXPRESSIONS, st.text(max_size=30),
    st.integers(1, 250).map(lambda n: "(" * n + "bthigh" + ")" * n + " <= 1.5"),  # deep nesting
    st.integers(1, 300).map(lambda n: "bthigh" + " + bthigh" * n + " <= 100"),  # long, past the length limit
)
# A value that counts: cheap where valid (the search never starts anyway), else at or past a bound.
VALID = {"pop_size": small_ints(3, 6), "generations": small_ints(1, 2), "trials": small_ints(1, 2),
         "eval_points": small_ints(1, 10), "steps": small_ints(1, 5), "batch": small_ints(1, 2),
         "n_init": small_ints(1, 2), "budget": small_ints(1, 4), "tradeoffs": small_ints(3, 4),
         "front_tradeoffs": small_ints(3, 4), "front_steps": small_ints(1, 5), "seed": small_ints(0, 3),
         "seeds": small_ints(0, 3)}


def search_options(cls) -> list[st.SearchStrategy[tuple]]:
    """A generated value for each command-line option of search config `cls`, and `--device`."""
    options = [option("--device", DEVICES.map(lambda v: [v]), "device")]
    for f in dataclasses.fields(cls):
        if f.name == "constraints":  # --constraint EXPR, repeatable
            options.append(option("--constraint", CONSTRAINTS.map(lambda v: [v]), "constraint"))
            continue
        flag, values = f"--{f.name.replace('_', '-')}", number_texts(VALID[f.name])
        many = st.lists(values, max_size=3) if "tuple" in str(f.type) else values.map(lambda v: [v])
        options.append(option(flag, many, f.name))
    return options


def constraint_commands() -> st.SearchStrategy[Command]:
    """`pareto` or `generalist` with one or two generated constraints."""
    return st.tuples(st.sampled_from(["pareto", "generalist"]), st.lists(CONSTRAINTS, min_size=1, max_size=2)).map(
        lambda t: Command((t[0], "{run}", *(a for c in t[1] for a in ("--constraint", c))), ("constraint",)))


def check_search(tiny_run_dir, command):
    with scratch(tiny_run_dir) as (tmp, patch):
        patch.setattr(PolicyEvaluator, "__init__", accept)  # where the rollouts would be prepared
        run_command(command, tmp)


PARETO = commands(["pareto", "{run}"], search_options(ParetoConfig))
GENERALIST = commands(["generalist", "{run}"], search_options(GeneralistConfig))
test_pareto, test_pareto_long = fuzz(25, 600, command=PARETO)(check_search)
test_generalist, test_generalist_long = fuzz(25, 600, command=GENERALIST)(check_search)
test_constraints, test_constraints_long = fuzz(25, 1000, command=constraint_commands())(check_search)
