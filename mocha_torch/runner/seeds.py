"""The seeds of one training: what each seed has of its own beside the stacked networks and worlds.

`mocha-torch train ROBOT --seeds 0 1 2 3 --run-dir RUN` trains four seeds as one batch
(`Trainer`, docs/training.md) and writes `RUN/seed0` ... `RUN/seed3`, each the run directory of a
lone run: its config, history, TensorBoard logs and a checkpoint in the lone run's format (resume,
search and explore each on its own). A lone run is the one seed of its own run directory. Here:
each seed's config, run directory, logger and evaluation fronts (`SeedRun`), and its share of
the stacked environment state as a lone run's checkpoint holds it.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Sequence

import torch

from mocha_torch.evaluation import TrainingFronts
from mocha_torch.run_dir import RunDir
from mocha_torch.runner.config import TrainConfig
from mocha_torch.runner.logger import TrainLogger


def check_seeds(seeds: Sequence[int]) -> list[int]:
    seeds = list(seeds)
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"--seeds takes distinct non-negative integers, e.g. --seeds 0 1 2 3; got {seeds}")
    return seeds


@dataclass
class SeedRun:
    """One seed of a training: its config (the training's, with this seed), its run directory, its
    logger and its evaluation fronts (of the lone policy the trainer loads with this seed's weights)."""

    cfg: TrainConfig
    dir: RunDir
    logger: TrainLogger
    fronts: TrainingFronts


def seed_runs(cfg: TrainConfig, seeds: Sequence[int] | None, run_dir: RunDir, objective_names: tuple[str, ...],
              fronts: dict[str, Any], is_main: bool) -> list[SeedRun]:
    """The runs of `seeds` under `run_dir` (`RUN/seedN`), or (`seeds` None) the one run of
    `cfg.seed` in `run_dir` itself. `fronts`: `TrainingFronts`' arguments but the config. Only the
    first run prints the start-up line, for all seeds, and shows a progress bar: the seeds advance
    together."""
    runs, together = [], tuple([cfg.seed] if seeds is None else seeds)
    for i, seed in enumerate(together):
        seed_cfg = dataclasses.replace(cfg, seed=seed)
        folder = run_dir if seeds is None else run_dir.seed_dir(seed)
        logger = TrainLogger(folder, seed_cfg, objective_names, enabled=is_main)
        logger.progress = logger.progress and i == 0
        logger.announces = together if i == 0 else ()
        logger.prefix = f"seed {seed} " if len(together) > 1 else ""
        runs.append(SeedRun(seed_cfg, folder, logger, TrainingFronts(seed_cfg, **fronts)))
    return runs


def check_together(configs: Sequence[TrainConfig], where: str) -> None:
    """Refuse seed runs whose configs differ in more than their seed: they cannot train as one batch."""
    first = {**configs[0].to_dict(), "seed": None}
    for cfg in configs[1:]:
        other = {**cfg.to_dict(), "seed": None}
        differ = sorted(k for k in first if first[k] != other[k])
        if differ:
            raise ValueError(f"the seed runs of {where} differ in {', '.join(differ)} (seed {configs[0].seed}: "
                             f"{[first[k] for k in differ]}, seed {cfg.seed}: {[other[k] for k in differ]}): "
                             f"seeds trained together share every other field; resume each seed's run directory "
                             f"on its own")


def seed_worlds(env_state: dict[str, Any], s: int, seeds: int) -> dict[str, Any]:
    """Seed `s`'s share of an environment state of `seeds` stacked seeds (`env.state_dict()`: every
    tensor per world, seed-major; `generators`, one per seed), as one seed's env holds it, with its
    generator's state as `generator` (a lone run's checkpoint)."""
    state = {k: v.unflatten(0, (seeds, -1))[s].clone() for k, v in env_state.items() if k != "generators"}
    return {**state, "generator": env_state["generators"][s]}


def stacked_worlds(states: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """The environment state of stacked seeds from each seed's (`seed_worlds`' inverse)."""
    per_world = {k: torch.cat([state[k] for state in states]) for k in states[0] if k != "generator"}
    return {**per_world, "generators": [state["generator"] for state in states]}
