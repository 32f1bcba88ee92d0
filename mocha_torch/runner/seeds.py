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

import contextlib
from pathlib import Path
from typing import Any, Callable, Sequence

import torch

from mocha_torch.run_dir import CHECKPOINT, RunDir
from mocha_torch.runner.checkpoint import load_checkpoint
from mocha_torch.runner.config import TrainConfig, flatten
from mocha_torch.runner.migrations import saved_config
from mocha_torch.runner.options import build_config
from mocha_torch.runner.stopping import StopRequest
from mocha_torch.runner.trainer import Trainer, timed, training_session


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
        trainers.append(Trainer(seed_cfg, RunDir(run_dir).seed_dir(seed).path, env=env, stop=stop))
    return trainers


def resume_seeds(run_dir: str | Path, overrides: dict[str, Any] | None = None,
                 make_env: Callable[[TrainConfig], Any] | None = None) -> list[Trainer]:
    """Every seed run of `run_dir`, each from its own checkpoint."""
    runs = RunDir(run_dir).seed_runs()
    if not runs:
        raise ValueError(f"{run_dir} holds no seed runs (seedN/{CHECKPOINT}); start one with --seeds")
    configs = [saved_config(load_checkpoint(run.checkpoint)["config"], overrides=overrides) for run in runs]
    check_graphs(configs[0], len(runs))
    stop = StopRequest()
    return [Trainer.resume(run.path, overrides, stop=stop, env=make_env(cfg) if make_env else None)
            for run, cfg in zip(runs, configs)]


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
    """Train the runs side by side until each reaches its `cfg.steps`: `Trainer.run`'s loop, with
    each iteration the iteration of every run not yet finished (`train_iterations`)."""
    side_by_side(trainers)
    with training_session(trainers) as install_handlers:
        while not trainers[0].stop_agreed():
            active = [t for t in trainers if not t.finished]
            if not active:
                break
            for trainer, out in zip(active, train_iterations(active)):
                trainer.after_iteration(out)
            install_handlers()


def train_iterations(trainers: Sequence[Trainer]) -> list[dict[str, Any]]:
    """One iteration of each run: every rollout is launched before any is waited for, then every
    update, so that on a GPU the runs' work (each on its own stream) overlaps. Each run's
    `collect_s` and `learn_s` are those of all of them together."""
    def collect() -> list:
        _each(trainers, "launch_rollout")
        return _each(trainers, "finish_rollout")

    stats, collect_s = timed(collect, trainers[0].device)
    metrics, learn_s = timed(lambda: _each(trainers, "learn"), trainers[0].device)
    for trainer in trainers:
        trainer.advance()
    return [{**s, **m, "collect_s": collect_s, "learn_s": learn_s} for s, m in zip(stats, metrics)]


def _each(trainers: Sequence[Trainer], method: str) -> list:
    """`trainer.<method>()` of each run in turn, each on the run's own stream."""
    out = []
    for trainer in trainers:
        with _on_stream(trainer):
            out.append(getattr(trainer, method)())
    return out


def _on_stream(trainer: Trainer):
    """Run this run's work on its own CUDA stream, if it has one, after the work already queued on
    the current stream (a checkpoint, an evaluation)."""
    if trainer.stream is None:
        return contextlib.nullcontext()
    trainer.stream.wait_stream(torch.cuda.current_stream(trainer.device))
    return torch.cuda.stream(trainer.stream)
