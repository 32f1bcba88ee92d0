"""The training loop: epochs of (design, trade-off) grids, rollouts, MO-PPO updates, logging,
quick evaluation fronts, checkpoints and exact resume; on one process or data-parallel over
several (`runner/distributed.py`, docs/distributed.md)."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Any, Sequence

import torch

from envs import get_robot
from mocha_torch.algorithm import MOPPO
from mocha_torch.algorithm.sampling import context_grid, sample_designs, sample_tradeoffs
from mocha_torch.evaluation import TrainingFronts
from mocha_torch.networks import build_actor_critic, param_count
from mocha_torch.networks.normalizer import RunningMeanStd
from mocha_torch.runner.checkpoint import CHECKPOINT, damaged, load_checkpoint, save_checkpoint
from mocha_torch.runner.config import TrainConfig, saved_config
from mocha_torch.runner.distributed import Distributed, check_split, current, rank_seed
from mocha_torch.runner.logger import TrainLogger
from mocha_torch.runner.rollout import RolloutCollector
from mocha_torch.runner.run_lock import training_lock
from mocha_torch.runner.stopping import StopRequest


def epoch_grid(cfg: TrainConfig, n_obj: int, design_dim: int, epoch: int, device) -> tuple[torch.Tensor, torch.Tensor]:
    """Epoch `epoch`'s designs [M, D] and trade-offs [K, n_obj], a function of (seed, epoch) alone;
    the warm-up epochs keep epoch 0's designs."""
    seed = cfg.seed * 1_000_003 + epoch
    design_epoch = 0 if epoch < cfg.warmup_epochs else epoch
    designs = sample_designs(cfg.designs, design_dim, seed=cfg.seed * 1_000_003 + design_epoch, device=device)
    tradeoffs = sample_tradeoffs(cfg.tradeoffs, n_obj, torch.Generator(device=device).manual_seed(seed))
    return designs, tradeoffs


class Trainer:
    """Trains the MDH (or the MDMLP) on one robot; `run()` until `cfg.steps` env steps.

    Under `torchrun` (or any initialised process group; `dist` defaults to it) this process is
    one of R ranks: it simulates designs `r*M/R ... (r+1)*M/R - 1` of each epoch's grid, so
    `env` (if given) must have `M*K*C/R` worlds. Sizes in `cfg` stay global.

    `stop` may be shared by runs trained side by side (`runner/seeds.py`), and `stream` (a CUDA
    stream, set before the first iteration) runs this run's work beside theirs.
    """

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, env=None, dist: Distributed | None = None,
                 stop: StopRequest | None = None):
        self.cfg, self.run_dir = cfg, Path(run_dir)
        self.dist = dist = dist or current()
        check_split(cfg.designs, cfg.tradeoffs, cfg.ppo.minibatches, dist.world_size)
        self.device = dist.device(cfg.device)
        if self.device.type == "cuda":
            torch.backends.cuda.matmul.allow_tf32 = cfg.speed.tf32
            torch.backends.cudnn.allow_tf32 = cfg.speed.tf32
        elif cfg.cpu_threads:
            torch.set_num_threads(cfg.cpu_threads)
        torch.manual_seed(cfg.seed)  # the same on every rank: identical initial networks
        seed = rank_seed(cfg.seed, dist.rank)  # this rank's action-noise and reset-noise streams
        M, N = cfg.designs // dist.world_size, cfg.num_worlds // dist.world_size  # this rank's share
        robot = get_robot(cfg.robot)
        if env is None:
            from mocha_torch.env import MochaEnv, SimConfig

            env = MochaEnv(robot, N, self.device, seed, SimConfig(check_inputs=False, compile_step=cfg.speed.collect_compile))
        if env.num_worlds != N:
            raise ValueError(f"env has {env.num_worlds} worlds, config needs M*K*C = {cfg.num_worlds}"
                             + (f" / {dist.world_size} processes = {N}" if dist.enabled else ""))
        self.env, self.robot = env, robot
        self.n_obj = env.n_obj
        actor, critic = build_actor_critic(cfg.arch, env.obs_dim, env.action_dim, env.n_obj, env.design_dim,
                                           cfg.network, torch.bfloat16 if cfg.speed.bf16 else torch.float32,
                                           cfg.normalizer)
        self.actor, self.critic = actor.to(self.device), critic.to(self.device)
        self.normalizer = RunningMeanStd(env.obs_dim, clip=cfg.normalizer.clip).to(self.device)
        self.ppo = MOPPO(self.actor, self.critic, cfg.ppo, M, cfg.tradeoffs, cfg.trials, self.device, seed,
                         reduce_gradients=dist.average_gradients if dist.enabled else None,
                         trajectory_length=cfg.unroll, normalizer=self.normalizer,
                         cuda_graph=cfg.speed.update_cuda_graph, compile_loss=cfg.speed.update_compile,
                         fused_adam=cfg.speed.fused_adam)
        dist.check_identical(self.ppo.params, "initial network weights")
        self.collector = RolloutCollector(cfg, env, self.ppo, self.normalizer, dist)
        self.iteration = self.env_steps = 0
        self.contexts: torch.Tensor | None = None
        self.logger = TrainLogger(self.run_dir, cfg, env.objective_names, enabled=dist.is_main)
        self.fronts = TrainingFronts(cfg, self.actor, self.normalizer, robot, self.device, (env.n_obj, env.design_dim))
        self.stop = stop or StopRequest(several_ranks=dist.enabled, announce=dist.is_main)
        self.stream: torch.cuda.Stream | None = None

    @property
    def param_counts(self) -> dict[str, int]:
        return {"actor": param_count(self.actor), "critic": param_count(self.critic)}

    # --- the grid --------------------------------------------------------------------------
    def _start_epoch(self, epoch: int) -> None:
        designs, tradeoffs = epoch_grid(self.cfg, self.n_obj, self.env.design_dim, epoch, self.device)
        self.contexts = context_grid(self.dist.local_designs(designs), tradeoffs)  # [G / R, n_obj + D]
        self.collector.start_epoch(self.contexts)

    # --- one iteration ---------------------------------------------------------------------
    def on_stream(self):
        """Run this run's work on its own CUDA stream, if it has one, after the work already queued
        on the current stream (a checkpoint, an evaluation)."""
        if self.stream is None:
            return contextlib.nullcontext()
        self.stream.wait_stream(torch.cuda.current_stream(self.device))
        return torch.cuda.stream(self.stream)

    def collect(self) -> dict[str, torch.Tensor]:
        """One rollout of `unroll` steps in every world; returns episode statistics (tensors)
        over the worlds of every rank."""
        self.launch_rollout()
        return self.finish_rollout()

    def launch_rollout(self) -> None:
        """The rollout's control steps, with no host sync: on a GPU they are queued, not waited for."""
        if self.iteration % self.cfg.epoch_iterations == 0 or self.contexts is None:
            self._start_epoch(self.iteration // self.cfg.epoch_iterations)
        self.collector.launch(self.contexts)

    def finish_rollout(self) -> dict[str, torch.Tensor]:
        """The launched rollout's bootstrap values, normaliser update and episode statistics."""
        return self.collector.finish()

    def learn(self) -> dict[str, torch.Tensor]:
        """The MO-PPO update on the last rollout; its metrics averaged over ranks, for logging."""
        return self.dist.mean(self.ppo.update(self.collector.storage, self.contexts))

    def train_iteration(self) -> dict[str, Any]:
        return train_iterations([self])[0]

    # --- the loop --------------------------------------------------------------------------
    def run(self) -> None:
        """Train until `cfg.steps`; checkpoints every `checkpoint_every` iterations, at the end,
        and on SIGINT/SIGTERM (then returns). Under several ranks, every rank must call it."""
        run_side_by_side([self])

    def after_iteration(self, out: dict[str, Any]) -> None:
        """Log the iteration, evaluate and checkpoint when due."""
        cfg = self.cfg
        self.logger.iteration(self.iteration, self.env_steps, out)
        for kind, every in (("eval", cfg.eval_every), ("eval_mocha", cfg.mocha_eval_every)):
            if every and self.iteration % every == 0 and self.dist.is_main:
                self.logger.evaluation(self.iteration, self.env_steps, self.fronts(kind), kind)
        if self.iteration % cfg.checkpoint_every == 0:
            self.save()
        if cfg.keep_checkpoints and self.iteration % cfg.keep_checkpoints == 0:
            self.save(self.run_dir / f"checkpoint_{self.iteration:06d}.pt")

    @property
    def finished(self) -> bool:
        return self.iteration >= self.cfg.iterations

    def stop_agreed(self) -> bool:
        """Whether to stop now. Under several ranks all of them agree (a signal seen by any rank
        stops every rank after the same iteration): one all-reduce of the flag."""
        if not self.dist.enabled:
            return self.stop.requested
        agreed = self.dist.any(self.stop.requested)
        if agreed:
            self.stop.request()
        return agreed

    # --- checkpoints -----------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """The whole training state in the single-process world layout `[N, ...]`, whatever the
        number of ranks (a collective under several ranks: every rank must call it). The
        generators under `ppo` and `env` are rank 0's; `rank_generators` holds every rank's."""
        env, dist = self.env, self.dist
        dims = {"obs_dim": env.obs_dim, "action_dim": env.action_dim, "n_obj": env.n_obj, "design_dim": env.design_dim}
        ppo_state, env_state = self.ppo.state_dict(), env.state_dict()
        state = {"config": self.cfg.to_dict(), "dims": dims, "iteration": self.iteration, "env_steps": self.env_steps,
                 "ppo": ppo_state, "normalizer": self.normalizer.state_dict(),
                 "env": dist.gather_worlds(env_state), "episode_return": dist.gather_worlds(self.collector.episode_return.clone()),
                 "logger": self.logger.state_dict(), "world_size": dist.world_size}
        if dist.enabled:
            state["rank_generators"] = {"ppo": dist.all_gather(ppo_state["generator"]),
                                        "env": dist.all_gather(env_state["generator"])}
        return state

    def save(self, path: Path | None = None) -> Path:
        """Write a checkpoint. Under several ranks every rank must call it: rank 0 writes, and it
        returns on every rank once the file is written."""
        path = path or self.run_dir / CHECKPOINT
        state = self.state_dict()
        if self.dist.is_main:
            self.run_dir.mkdir(parents=True, exist_ok=True)
            save_checkpoint(path, state)
        self.dist.barrier()
        return path

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore `state_dict()`; each rank takes its share of the worlds. With the number of
        ranks that wrote it, the resume is exact; with another, every rank's random streams are
        reseeded from (seed, rank, iteration)."""
        dist = self.dist
        self.iteration, self.env_steps = state["iteration"], state["env_steps"]
        ppo_state, env_state = dict(state["ppo"]), dist.slice_worlds(state["env"])
        written_by = state.get("world_size", 1)  # checkpoints of one process may lack it
        if isinstance(written_by, bool) or not isinstance(written_by, int) or written_by < 1:
            raise ValueError(f"world_size is {type(written_by).__name__} {written_by!r:.40}, not a number of processes")
        same_ranks = written_by == dist.world_size
        if same_ranks and dist.enabled:
            ppo_state["generator"] = state["rank_generators"]["ppo"][dist.rank]
            env_state = {**env_state, "generator": state["rank_generators"]["env"][dist.rank]}
        self.ppo.load_state_dict(_to(ppo_state, self.device))
        self.normalizer.load_state_dict(state["normalizer"])
        self.logger.load_state_dict(state["logger"])
        epoch = self.iteration // self.cfg.epoch_iterations  # redrawn anyway if at a boundary
        designs, tradeoffs = epoch_grid(self.cfg, self.n_obj, self.env.design_dim, epoch, self.device)
        self.contexts = context_grid(dist.local_designs(designs), tradeoffs)
        self.collector.obs = self.env.load_state_dict(_to(env_state, self.device))
        self.collector.episode_return.copy_(dist.slice_worlds(state["episode_return"]))
        if not same_ranks:
            seed = rank_seed(self.cfg.seed, dist.rank, self.iteration)
            self.ppo.generator.manual_seed(seed)
            self.env.generator.manual_seed(seed)
            if dist.is_main:
                print(f"the checkpoint was written by {written_by} process(es), this run has "
                      f"{dist.world_size}: action-noise and reset-noise streams reseeded from (seed, rank, "
                      f"iteration {self.iteration}); the run continues, not bit-identically", flush=True)

    @classmethod
    def resume(cls, run_dir: str | Path, overrides: dict[str, Any] | None = None, env=None,
               dist: Distributed | None = None, stop: StopRequest | None = None) -> "Trainer":
        """Continue the run in `run_dir` from its checkpoint; `overrides` may change e.g. `steps`.
        Any number of ranks can resume a checkpoint written by any number of ranks."""
        state = load_checkpoint(Path(run_dir) / CHECKPOINT)
        cfg = saved_config(state["config"], overrides)
        trainer = cls(cfg, run_dir, env=env, dist=dist, stop=stop)
        try:  # a damaged entry fails here, before any training
            trainer.load_state_dict(state)
        except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as e:
            raise damaged(Path(run_dir) / CHECKPOINT, e) from None
        return trainer


def train_iterations(trainers: Sequence[Trainer]) -> list[dict[str, Any]]:
    """One iteration of each run: every rollout is launched before any is waited for, then every
    update, so that on a GPU the runs' work (each on its own stream) overlaps. Each run's
    `collect_s` and `learn_s` are those of all of them together."""
    t0 = time.perf_counter()
    _each(trainers, "launch_rollout")
    stats = _each(trainers, "finish_rollout")
    _sync(trainers[0].device)
    t1 = time.perf_counter()
    metrics = _each(trainers, "learn")
    _sync(trainers[0].device)
    t2 = time.perf_counter()
    for trainer in trainers:
        trainer.iteration += 1
        trainer.env_steps += trainer.cfg.steps_per_iteration
    return [{**s, **m, "collect_s": t1 - t0, "learn_s": t2 - t1} for s, m in zip(stats, metrics)]


def _each(trainers: Sequence[Trainer], method: str) -> list:
    """`trainer.<method>()` of each run in turn, each on the run's own stream."""
    out = []
    for trainer in trainers:
        with trainer.on_stream():
            out.append(getattr(trainer, method)())
    return out


def run_side_by_side(trainers: Sequence[Trainer]) -> None:
    """Train every run until its `cfg.steps`, iterating them together (`train_iterations`); they
    share one `StopRequest`, so a SIGINT/SIGTERM checkpoints all of them after the same iteration."""
    stop = trainers[0].stop
    assert all(t.stop is stop for t in trainers), "runs trained side by side share one StopRequest"
    with contextlib.ExitStack() as locks:
        for trainer in (t for t in trainers if t.dist.is_main):  # the rank that writes the run's files
            locks.enter_context(training_lock(trainer.run_dir))
        for trainer in trainers:
            trainer.logger.start(trainer.iteration, trainer.env_steps, trainer.device, trainer.dist.world_size,
                                 trainer.param_counts)
        with stop.handling_signals() as install_handlers:
            while not trainers[0].stop_agreed():
                active = [t for t in trainers if not t.finished]
                if not active:
                    break
                for trainer, out in zip(active, train_iterations(active)):
                    trainer.after_iteration(out)
                install_handlers()  # again: a library this iteration imported may have replaced them
            # Still under the handlers: a signal now (a job's time limit) lets the last
            # checkpoints and the curves finish instead of killing the process mid-save.
            for trainer in trainers:
                trainer.save()
                trainer.logger.close(interrupted=stop.requested)


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)


def _to(tree, device):
    """Move the tensors of a nested dict to `device` (generator states stay on the CPU)."""
    if isinstance(tree, dict):
        return {k: v if k == "generator" else _to(v, device) for k, v in tree.items()}
    if isinstance(tree, list):
        return [_to(v, device) for v in tree]
    return tree.to(device) if isinstance(tree, torch.Tensor) else tree
