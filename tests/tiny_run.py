"""The tests' smallest real training run, shared by the reliability and fuzzing tests, the files
they make from it (a one-entry Design Pareto front, a hash of every file of a run), and what tests
compare of two runs (their histories, checkpoints, states)."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from mocha_torch.runner import Trainer
from mocha_torch.runner.checkpoint import load_checkpoint
from mocha_torch.runner.options import build_config
from mocha_torch.runner.options import to_options
from toy_env import SMALL_RECIPE

# 2 designs x 4 trade-offs x 2 trials = 16 worlds, 8 steps each per iteration (128 env steps),
# networks of a few thousand parameters.
TINY = {"designs": 2, "tradeoffs": 4, "trials": 2, "unroll": 8, "network.encoder_hidden": (16, 16),
        "network.embedding_dim": 8, "network.base_hidden": (16, 16), "network.mlp_widths": (), "ppo.minibatches": 2}
TINY_STEPS = 2 * 4 * 2 * 8
TINY_OPTIONS = ["--preset", "cpu", "--checkpoint-every", "1", "--eval-every", "0", "--progress", "false",
                *to_options(TINY)]


D6, W3 = "0.5,0.5,0.5,0.5,0.5,0.5", "0.2,0.3,0.5"
"""A cheetah design and trade-off, as the command line takes them."""


def tiny_config(robot: str = "cheetah", **overrides):
    return build_config({**SMALL_RECIPE, "robot": robot, "device": "cpu", "steps": TINY_STEPS, "eval_every": 0,
                         "progress": False, "checkpoint_every": 1, **TINY, **overrides})


def train_tiny(path: Path, robot: str = "cheetah", **overrides) -> Path:
    """A real run of one iteration in `path` (`overrides`: config fields, e.g. arch="mlp")."""
    Trainer(tiny_config(robot, **overrides), path).run()
    return path


def one_entry_front(robot_name: str = "cheetah") -> str:
    """A saved Design Pareto front (pareto/front.json) with one entry, the design 0.5 everywhere."""
    from envs import get_robot
    from mocha_torch.columns import design_columns

    robot = get_robot(robot_name)
    entry = design_columns(robot, np.full(robot.design_dim, 0.5)) | {f"w_tilde_{n}": 1 / robot.n_obj
                                                                      for n in robot.objective_names}
    return json.dumps({"objectives": robot.objective_names, "front": [entry]})


def snapshot(folder: Path) -> dict[str, str]:
    """SHA-256 of every file below `folder`, by its relative path."""
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


TIMINGS = ("charts/env_steps_per_s", "charts/collect_s", "charts/learn_s", "charts/wall_s")
MEMORY = "health/host_rss_gib"  # the process's (shared by stacked seeds)


def history(run_dir: Path) -> list[dict]:
    rows = [json.loads(line) for line in (run_dir / "history.jsonl").read_text().splitlines()]
    return [{k: v for k, v in row.items() if k not in TIMINGS and k != MEMORY} for row in rows]


def assert_same(a, b, where: str = "") -> None:
    """Nested dicts, lists and tensors equal, bit for bit."""
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same(x, y, f"{where}.{i}")
    elif isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype and a.shape == b.shape and torch.equal(a, b), where
    else:
        assert a == b, where


def checkpoint(run_dir: Path) -> dict:
    """A run's checkpoint but its wall-clock."""
    state = load_checkpoint(run_dir / "checkpoint.pt")
    state["logger"].pop("wall_s")
    return state
