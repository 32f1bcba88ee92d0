"""The columns of the tables a designer reads (pareto's and generalist's CSV and JSON files,
export's bundle.json, the explorer's table): a design, its constraint values, an evaluated candidate."""

from __future__ import annotations

import numpy as np

from envs.parametric import design_to_scales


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
