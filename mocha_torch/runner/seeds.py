"""Several independent runs, one per seed, trained side by side in one process.

`mocha-torch train ROBOT --seeds 0 1 2 3 --run-dir RUN` writes `RUN/seed0` ... `RUN/seed3`, each a
complete run directory (resume, search and explore each on its own). Each run is the run that
`--seed N` alone would train: its own simulator, networks, optimiser, normaliser, random streams,
logs and checkpoints; nothing is shared but the process, the iteration loop and the stop request.
On a GPU each run queues its work on its own CUDA stream (and its simulator on its own Warp
stream), and every rollout is launched before any is waited for, so the runs' kernels overlap on
the card (docs/performance.md).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any, Callable, Sequence

import torch

from mocha_torch.runner.checkpoint import CHECKPOINT
from mocha_torch.runner.config import TrainConfig, build_config, flatten, load_config_file, saved_config
from mocha_torch.runner.stopping import StopRequest
from mocha_torch.runner.trainer import Trainer, run_side_by_side

SEED_DIR = re.compile(r"seed(\d+)")


def seed_dir(run_dir: str | Path, seed: int) -> Path:
    return Path(run_dir) / f"seed{seed}"


def seed_runs(run_dir: str | Path) -> list[Path]:
    """The seed runs of a multi-seed run directory that hold a checkpoint, in seed order; empty
    if `run_dir` is not one."""
    found = [(int(m.group(1)), d) for d in Path(run_dir).glob("seed*")
             if (m := SEED_DIR.fullmatch(d.name)) and (d / CHECKPOINT).is_file()]
    return [d for _, d in sorted(found)]


def check_seeds(seeds: Sequence[int]) -> list[int]:
    seeds = list(seeds)
    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"--seeds takes distinct non-negative integers, e.g. --seeds 0 1 2 3; got {seeds}")
    return seeds


def check_graphs(cfg: TrainConfig, runs: int) -> None:
    """Refuse both CUDA graphs for several runs side by side: two seeds with both stopped with an
    illegal memory access on an H200 (docs/performance.md), while each graph alone ran."""
    if runs > 1 and cfg.speed.collect_cuda_graph and cfg.speed.update_cuda_graph:
        raise ValueError(f"{runs} seeds in one process cannot use both speed.collect_cuda_graph and "
                         "speed.update_cuda_graph (it fails with an illegal memory access on the GPU); turn one off, "
                         "e.g. --speed.update-cuda-graph false, or train each seed in its own process")


def start_seeds(cfg: TrainConfig, seeds: Sequence[int], run_dir: str | Path,
                make_env: Callable[[TrainConfig], Any] | None = None) -> list[Trainer]:
    """A new run per seed under `run_dir`, each `cfg` with its own `seed`. `make_env(cfg)` may
    supply each run's environment (default: the robot's simulator)."""
    check_graphs(cfg, len(check_seeds(seeds)))
    stop = StopRequest()
    trainers = []
    for seed in seeds:
        seed_cfg = build_config({**flatten(cfg.to_dict()), "seed": seed})
        env = make_env(seed_cfg) if make_env else None
        trainers.append(Trainer(seed_cfg, seed_dir(run_dir, seed), env=env, stop=stop))
    return trainers


def resume_seeds(run_dir: str | Path, overrides: dict[str, Any] | None = None,
                 make_env: Callable[[TrainConfig], Any] | None = None) -> list[Trainer]:
    """Every seed run of `run_dir`, each from its own checkpoint."""
    runs = seed_runs(run_dir)
    if not runs:
        raise ValueError(f"{run_dir} holds no seed runs (seedN/{CHECKPOINT}); start one with --seeds")
    configs = [saved_config(load_config_file(path / "config.json"), overrides) for path in runs]
    check_graphs(configs[0], len(runs))
    stop = StopRequest()
    return [Trainer.resume(path, overrides, stop=stop, env=make_env(cfg) if make_env else None)
            for path, cfg in zip(runs, configs)]


def side_by_side(trainers: Sequence[Trainer]) -> None:
    """Give each run its own CUDA stream (on a GPU) and all but the first run no progress bar
    (they advance together)."""
    if trainers[0].device.type == "cuda":
        torch.cuda.synchronize(trainers[0].device)  # buffers were made on the default stream
        for trainer in trainers:
            trainer.stream = torch.cuda.Stream(trainer.device)
    for trainer in trainers[1:]:
        trainer.logger.progress = False


def train_seeds(trainers: Sequence[Trainer]) -> None:
    """Train the runs side by side until each reaches its `cfg.steps`."""
    side_by_side(trainers)
    run_side_by_side(trainers)
