"""Design constraints of the searches: inequalities over named quantities of a robot's designs.

A constraint is text such as `bthigh + bshin <= 2.5` or `mass < 30`: one comparison (`<=`,
`>=`, `<`, `>`) between arithmetic expressions of numbers, quantities, `+ - * /`, unary minus,
parentheses and `min(...)`, `max(...)`, `abs(...)`. It is parsed with `ast` and checked node by
node against that whitelist; nothing is ever evaluated as Python.

The quantities (`DesignQuantities`) come from the robot description:

- each link's scale by the link's name (`bthigh`: `0.5 + 1.5 d`);
- `length_<link>`: the link capsule's length in metres between its two end-cap centres,
  `2 * half_length * scale` (the caps add one radius at each end);
- `mass`: the model's total mass in kg, `body_mass.sum()` of `compile_design`;
- `asymmetry`, for robots with `left_X` / `right_X` links: the largest over segments X of
  `|s_right - s_left| / max(s_right, s_left)`.

`Constraint.evaluate(designs [P, D]) -> g [P]` with `g <= 0` where the design satisfies it
(`lhs - rhs` for `<` and `<=`, `rhs - lhs` for `>` and `>=`; a strict inequality is scored as
its non-strict one).
"""

from __future__ import annotations

import ast
import difflib
import math
import sys
from dataclasses import dataclass

import numpy as np
import torch

from envs.builder import compile_design, robot_density
from envs.parametric import ParametricRobot, design_to_scales
from mocha_torch.search.pareto import sobol_designs

EXAMPLE = "bthigh + bshin <= 2.5"
"""An inequality that the error messages show."""
FUNCTIONS = {"min": np.minimum, "max": np.maximum, "abs": np.abs}
_BINARY = {ast.Add: np.add, ast.Sub: np.subtract, ast.Mult: np.multiply, ast.Div: np.divide}
_UNARY = {ast.USub: np.negative, ast.UAdd: np.positive}
_COMPARISONS = {ast.LtE: "<=", ast.Lt: "<", ast.GtE: ">=", ast.Gt: ">"}
MAX_TEXT = 500
"""Longest constraint text accepted (deep nesting would otherwise exhaust Python's parser)."""
FEASIBILITY_SAMPLE = 2**14
"""Sobol designs on which `check_feasible` looks for a design satisfying every constraint."""


def mirrored_links(link_names) -> list[tuple[str, int, int]]:
    """`(segment X, index of right_X, index of left_X)` for every mirrored pair of links."""
    names = list(link_names)
    return [(x.removeprefix("right_"), names.index(x), names.index("left_" + x.removeprefix("right_")))
            for x in names if x.startswith("right_") and "left_" + x.removeprefix("right_") in names]


class DesignQuantities:
    """The named quantities of `robot`'s designs, each evaluated for a batch `[P, D] -> [P]`.

    `mass` is closed form: the mass of the original robot plus, for each link, the density
    times the capsule's cylinder volume `pi r^2 2 h` times `s - 1` (a capsule's mass is linear
    in its half-length; its end caps do not scale). The form is checked against
    `compile_design` on two designs when the object is built; a robot where it disagrees (by
    more than 1e-5 relative) gets `compile_design` per design instead, cached per design.
    """

    def __init__(self, robot: ParametricRobot) -> None:
        self.robot = robot
        links = robot.design_names
        self.lengths = np.array([2.0 * link.geom.half_length for link in robot.links])  # [D] at scale 1
        self.pairs = mirrored_links(links)
        names = [*links, *(f"length_{x}" for x in links), "mass"] + (["asymmetry"] if self.pairs else [])
        clashes = sorted({n for n in names if names.count(n) > 1 or n in FUNCTIONS})
        if clashes:
            raise ValueError(f"{robot.name}'s link names clash with constraint quantities or functions "
                             f"({', '.join(clashes)}); constraints cannot name them apart")
        self.names: tuple[str, ...] = tuple(names)
        self._mass_slopes: np.ndarray | None = None  # [D] kg per unit of scale
        self._mass_original = 0.0
        self._mass_cache: dict[bytes, float] = {}

    def values(self, designs: np.ndarray, names) -> dict[str, np.ndarray]:
        """`{name: [P]}` for the quantities `names` of `designs [P, D]`."""
        scales = design_to_scales(designs)  # [P, D]
        column = {name: i for i, name in enumerate(self.robot.design_names)}
        out = {}
        for name in names:
            if name in column:
                out[name] = scales[:, column[name]]
            elif name.startswith("length_") and name.removeprefix("length_") in column:
                i = column[name.removeprefix("length_")]
                out[name] = self.lengths[i] * scales[:, i]
            elif name == "mass":
                out[name] = self.mass(designs)
            elif name == "asymmetry" and self.pairs:
                gaps = [np.abs(scales[:, r] - scales[:, l]) / np.maximum(scales[:, r], scales[:, l])
                        for _, r, l in self.pairs]
                out[name] = np.max(np.stack(gaps), axis=0)
            else:
                raise KeyError(name)
        return out

    def mass(self, designs: np.ndarray) -> np.ndarray:
        """Total mass in kg of each design `[P, D] -> [P]` (the sum of `compile_design`'s `body_mass`)."""
        if self._mass_slopes is None:
            self._fit_mass()
        if self._mass_slopes.size:
            return self._mass_original + (design_to_scales(designs) - 1.0) @ self._mass_slopes
        return np.array([self._compiled_mass(d) for d in designs])

    def _compiled_mass(self, design: np.ndarray) -> float:
        key = np.ascontiguousarray(design, dtype=np.float64).tobytes()
        if key not in self._mass_cache:
            self._mass_cache[key] = float(compile_design(self.robot, design).body_mass.sum())
        return self._mass_cache[key]

    def _fit_mass(self) -> None:
        robot = self.robot
        radii = np.array([link.geom.radius for link in robot.links])
        slopes = robot_density(robot) * math.pi * radii**2 * self.lengths  # d mass / d scale, [D]
        self._mass_original = self._compiled_mass(robot.original_design())
        self._mass_slopes = slopes
        checks = np.stack([np.zeros(robot.design_dim), np.ones(robot.design_dim)])
        compiled = np.array([self._compiled_mass(d) for d in checks])
        if not np.allclose(self.mass(checks), compiled, rtol=1e-5, atol=0.0):
            self._mass_slopes = np.zeros(0)  # not a capsule-at-one-density robot: compile each design


def _syntax_error(text: str, why: str) -> ValueError:
    return ValueError(f"cannot read constraint {text!r}: {why}; write one inequality such as {EXAMPLE!r} "
                      f"(numbers, quantities, + - * /, parentheses, min/max/abs; <=, >=, <, >)")


@dataclass(frozen=True)
class Constraint:
    """One parsed inequality; `evaluate(designs [P, D]) -> g [P]`, satisfied where `g <= 0`."""

    text: str
    """The inequality as given."""
    quantities: DesignQuantities
    expression: ast.expr
    """`lhs - rhs` (`<`, `<=`) or `rhs - lhs` (`>`, `>=`), checked against the whitelist."""
    names: tuple[str, ...]
    """The quantities it uses."""

    @classmethod
    def parse(cls, text: str, quantities: DesignQuantities) -> Constraint:
        """Parse `text`; a ValueError names the unknown quantity (listing the known ones) or the bad syntax."""
        text = text.strip()
        if len(text) > MAX_TEXT:
            raise _syntax_error(text[:40] + "...", f"it is longer than {MAX_TEXT} characters")
        try:
            tree = ast.parse(text, mode="eval").body
        except SyntaxError as e:
            raise _syntax_error(text, f"invalid syntax ({e.msg})") from None
        except ValueError:  # a NUL byte, or a lone surrogate (command-line bytes that are not UTF-8)
            raise _syntax_error(text, "it holds a NUL byte or characters that are not UTF-8") from None
        if not isinstance(tree, ast.Compare):
            raise _syntax_error(text, "it is not an inequality")
        if len(tree.ops) != 1:
            raise _syntax_error(text, "it chains comparisons; give each as its own --constraint")
        if type(tree.ops[0]) not in _COMPARISONS:
            raise _syntax_error(text, f"{type(tree.ops[0]).__name__} is no inequality, only <=, >=, < and >")
        lhs, rhs = tree.left, tree.comparators[0]
        names: list[str] = []
        for side in (lhs, rhs):
            _check(side, text, quantities, names)
        less = isinstance(tree.ops[0], (ast.Lt, ast.LtE))
        expression = ast.BinOp(lhs, ast.Sub(), rhs) if less else ast.BinOp(rhs, ast.Sub(), lhs)
        return cls(text, quantities, expression, tuple(dict.fromkeys(names)))

    def evaluate(self, designs: np.ndarray | torch.Tensor) -> np.ndarray:
        """`g [P]` of `designs [P, D]`: satisfied where `g <= 0`; NaN (0 / 0) counts as violated (inf)."""
        if isinstance(designs, torch.Tensor):
            designs = designs.detach().cpu().numpy()
        designs = np.atleast_2d(np.asarray(designs, dtype=np.float64))
        values = self.quantities.values(designs, self.names)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            g = np.broadcast_to(_evaluate(self.expression, values), (len(designs),)).astype(np.float64)
        return np.where(np.isnan(g), np.inf, g)


def _check(node: ast.AST, text: str, quantities: DesignQuantities, names: list[str]) -> None:
    """Refuse any node outside the grammar; collect the quantity names used."""
    if isinstance(node, ast.Constant) and type(node.value) in (int, float):
        if abs(node.value) > sys.float_info.max:  # an integer no float holds: evaluating it would overflow
            raise _syntax_error(text, f"the number {str(node.value)[:20]}... is too large")
        return
    if isinstance(node, ast.Name):
        if node.id not in quantities.names:
            close = difflib.get_close_matches(node.id, quantities.names, 1)
            hint = f" (did you mean {close[0]}?)" if close else ""
            raise ValueError(f"unknown quantity {node.id!r} in constraint {text!r}{hint}; "
                             f"{quantities.robot.name} has: {', '.join(quantities.names)}")
        names.append(node.id)
        return
    if isinstance(node, ast.BinOp) and type(node.op) in _BINARY:
        _check(node.left, text, quantities, names)
        _check(node.right, text, quantities, names)
        return
    if isinstance(node, ast.UnaryOp) and type(node.op) in _UNARY:
        _check(node.operand, text, quantities, names)
        return
    if isinstance(node, ast.Call):
        function = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
        if function not in FUNCTIONS:
            raise _syntax_error(text, f"{function}(...) is not allowed, only min, max and abs")
        arity_ok = len(node.args) == 1 if function == "abs" else len(node.args) >= 2
        if node.keywords or not arity_ok:
            wanted = "one argument" if function == "abs" else "two or more arguments"
            raise _syntax_error(text, f"{function}(...) takes {wanted}")
        for arg in node.args:
            _check(arg, text, quantities, names)
        return
    if isinstance(node, ast.Compare):
        raise _syntax_error(text, "it holds more than one comparison")
    shown = ast.unparse(node) if len(ast.unparse(node)) <= 40 else ast.unparse(node)[:40] + "..."
    kind = type(node.op if isinstance(node, (ast.BinOp, ast.UnaryOp)) else node).__name__
    raise _syntax_error(text, f"{shown!r} ({kind}) is not allowed")


def _evaluate(node: ast.AST, values: dict[str, np.ndarray]):
    """The value of a checked expression over arrays `[P]` of quantities."""
    if isinstance(node, ast.Constant):
        return float(node.value)
    if isinstance(node, ast.Name):
        return values[node.id]
    if isinstance(node, ast.BinOp):
        return _BINARY[type(node.op)](_evaluate(node.left, values), _evaluate(node.right, values))
    if isinstance(node, ast.UnaryOp):
        return _UNARY[type(node.op)](_evaluate(node.operand, values))
    args = [_evaluate(a, values) for a in node.args]  # a checked ast.Call: abs(x), min(x, y, ...), max(...)
    out = FUNCTIONS[node.func.id](args[0]) if node.func.id == "abs" else args[0]
    for arg in args[1:]:
        out = FUNCTIONS[node.func.id](out, arg)
    return out


class ConstraintSet:
    """The constraints of one search: `constraints(designs [P, D]) -> g [P, C]`, `len()` = C."""

    def __init__(self, robot: ParametricRobot, texts) -> None:
        texts = tuple(texts)
        self.quantities = DesignQuantities(robot) if texts else None
        self.constraints = tuple(Constraint.parse(t, self.quantities) for t in texts)

    @property
    def texts(self) -> list[str]:
        return [c.text for c in self.constraints]

    def __len__(self) -> int:
        return len(self.constraints)

    def __call__(self, designs: np.ndarray | torch.Tensor) -> np.ndarray:
        if isinstance(designs, torch.Tensor):
            designs = designs.detach().cpu().numpy()
        designs = np.atleast_2d(np.asarray(designs, dtype=np.float64))
        if not self.constraints:
            return np.zeros((len(designs), 0))
        return np.stack([c.evaluate(designs) for c in self.constraints], axis=1)

    def feasible(self, designs: np.ndarray | torch.Tensor) -> np.ndarray:
        """Mask `[P]`: True where every constraint holds."""
        return np.all(self(designs) <= 0.0, axis=1)

    def check_feasible(self, design_dim: int, n: int = FEASIBILITY_SAMPLE, seed: int = 0) -> float:
        """The share of `n` scrambled Sobol designs satisfying every constraint; a ValueError if none
        does, naming the constraint that fails most often."""
        if not self.constraints:
            return 1.0
        g = self(sobol_designs(np.random.default_rng(seed), n, design_dim))  # [n, C]
        share = float(np.mean(np.all(g <= 0.0, axis=1)))
        if share == 0.0:
            fails = np.mean(g > 0.0, axis=0)  # [C]
            worst = int(np.argmax(fails))
            each = "; ".join(f"{c.text!r} fails for {f:.1%}" for c, f in zip(self.constraints, fails))
            raise ValueError(f"no design satisfies every constraint (none of {n} Sobol designs does): "
                             f"{self.constraints[worst].text!r} fails most ({fails[worst]:.1%} of them; {each}); "
                             f"loosen or drop it")
        return share
