"""The training presets, and the config of a new run: defaults (MOCHA's recipe) < preset < config
file < command-line options."""

from __future__ import annotations

from typing import Any

from mocha_torch.runner.config import TrainConfig
from mocha_torch.runner.migrations import current_names
from mocha_torch.runner.options import build_config

PRESETS: dict[str, dict[str, Any]] = {
    # The defaults: MOCHA's training configs (docs/fidelity.md), with the float32 products in TF32 as JAX's
    # DEFAULT precision computes them on the authors' card (docs/fidelity.md, "matmul precision").
    "paper": {"speed.tf32": True},
    # The same recipe, with the rollout and the update captured and compiled (the same arithmetic up to
    # the order of float operations; docs/performance.md).
    "paper-fast": {"speed.tf32": True, **{f"speed.{name}": True for name in (
        "collect_cuda_graph", "collect_compile", "update_cuda_graph", "update_compile", "fused_adam")}},
    # Small enough to learn visibly on a 2-core CPU in a few minutes.
    "cpu": {
        "device": "cpu", "steps": 400_000, "designs": 4, "tradeoffs": 4, "trials": 4, "unroll": 32, "unrolls": 1,
        "epoch_iterations": 16, "warmup_epochs": 0, "checkpoint_every": 20, "eval_every": 20, "eval_designs": 2,
        "eval_partitions": 2, "eval_steps": 200, "mocha_eval_every": 0, "ppo.minibatches": 2,
        "ppo.minibatch_mode": "contexts", "ppo.learning_rate": 1e-3, "ppo.clip": 0.1, "ppo.value_coef": 0.5,
        "ppo.advantage": "gae",  # the quickstart learned best with GAE_t (docs/training.md)
        "network.encoder_hidden": (64, 64), "network.embedding_dim": 16, "network.base_hidden": (64, 64),
        "network.mlp_widths": (),
    },
}


def default_preset(cuda_available: bool) -> str:
    """The preset of a run that names none: paper where torch sees a GPU, else cpu."""
    return "paper" if cuda_available else "cpu"


def resolve(robot: str, preset: str | None, file_overrides: dict[str, Any], cli_overrides: dict[str, Any],
            cuda_available: bool) -> TrainConfig:
    """Defaults (MOCHA's recipe) < preset (`default_preset` if None) < file < command line. A file
    may name fields as earlier versions did (an older run's config.json)."""
    if preset is None:
        preset = default_preset(cuda_available)
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of: {', '.join(PRESETS)}")
    if file_overrides.get("robot", robot) != robot:
        raise ValueError(f"the config file is for robot {file_overrides['robot']!r} but the command line asks for "
                         f"{robot!r}; drop \"robot\" from the file or train {file_overrides['robot']}")
    merged = {"robot": robot, **PRESETS[preset], **current_names(file_overrides), **cli_overrides}
    return build_config(merged)
