"""The saved sets of designs that `render --from-set` and `gallery` take: a Design Pareto front
(`pareto/front.json`, one entry per `w*`) or the generalist and specialists
(`generalist/generalist.json`)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch

from envs import ROBOTS, get_robot
from envs.parametric import ParametricRobot
from mocha_torch.checks import check_tradeoffs
from mocha_torch.files import read_text, reading

SET_USAGE = "take RUN_DIR/pareto/front.json or RUN_DIR/generalist/generalist.json"


def set_entries(path: str | Path) -> list[dict]:
    """The entries of a saved set, refused with `SET_USAGE` if the file is not one."""
    try:
        saved = json.loads(read_text(path))
        entries = saved.get("front", saved.get("designs"))
    except OSError as e:
        raise ValueError(f"cannot read the set {str(path)!r} ({e.strerror or e}); {SET_USAGE}") from None
    except (UnicodeDecodeError, json.JSONDecodeError, AttributeError):  # not text, not JSON, not an object
        entries = None
    if not isinstance(entries, list) or not entries:
        raise ValueError(f"{path} is not a saved set of designs; {SET_USAGE}")
    return entries


def set_robot(path: str | Path, entries: list[dict]) -> ParametricRobot:
    """The robot the set names (`robot`: a built-in name or a robot file's `path.py:NAME`), else the
    built-in robot whose design columns (`d_<link>`) the entries carry."""
    named = json.loads(read_text(path)).get("robot")
    if named is not None:
        return get_robot(named)
    for name in ROBOTS:
        robot = get_robot(name)
        if all(f"d_{link}" in entries[0] for link in robot.design_names):
            return robot
    raise ValueError(f"{path} holds no design of a known robot ({', '.join(ROBOTS)}); {SET_USAGE}")


def entry_design(entry: dict, robot: ParametricRobot) -> np.ndarray:
    design = np.array([entry[f"d_{name}"] for name in robot.design_names], dtype=np.float64)
    if not np.all((design >= 0) & (design <= 1)):  # NaN too
        raise ValueError(f"an entry's design {design.tolist()} lies outside [0, 1]")
    return design


def set_entry(path: str | Path, index: int, robot: ParametricRobot) -> tuple[np.ndarray, np.ndarray | None]:
    """Design and conditioning trade-off `w~` of entry `index` of a saved set (`set_entries`);
    generalist entries carry no trade-off: `None`."""
    entries = set_entries(path)
    if not 0 <= index < len(entries):
        raise ValueError(f"--index {index} is out of range: {path} holds {len(entries)} entries, "
                         f"choose 0..{len(entries) - 1}")
    with reading(path, SET_USAGE):
        named = set_robot(path, entries)
    if named is not robot:
        raise ValueError(f"{path} is not a set of {robot.name} designs; {SET_USAGE} of this run")
    with reading(path, SET_USAGE):
        entry = entries[index]
        tradeoff = [entry.get(f"w_tilde_{name}") for name in robot.objective_names]
        if None in tradeoff:
            return entry_design(entry, robot), None
        check_tradeoffs(torch.tensor([tradeoff], dtype=torch.float64), robot.n_obj)
        return entry_design(entry, robot), np.array(tradeoff, dtype=np.float64)


def gallery_entries(path: str | Path, limit: int) -> tuple[ParametricRobot, list[tuple[np.ndarray, str]]]:
    """Up to `limit` distinct designs of a saved set with a label each: the generalist file's
    labels, or a front's `w*` (of the first entry with that design), evenly spaced along the front."""
    entries = set_entries(path)
    distinct: dict[tuple, str] = {}
    with reading(path, SET_USAGE):
        robot = set_robot(path, entries)
        for entry in entries:
            key = tuple(entry_design(entry, robot))
            if key not in distinct:
                distinct[key] = entry.get("label") or "w* = (" + ", ".join(
                    f"{entry[f'w_star_{name}']:.2f}" for name in robot.objective_names) + ")"
    chosen = list(distinct.items())
    if len(chosen) > limit:
        chosen = [chosen[i] for i in np.linspace(0, len(chosen) - 1, limit).round().astype(int)]
    return robot, [(np.array(design), label) for design, label in chosen]
