"""A training run: epochs of (design, trade-off) grids, rollouts, MO-PPO updates, logging, quick
evaluation fronts, checkpoints and exact resume; on one process or data-parallel over several
(`runner/distributed.py`, docs/distributed.md). `Trainer.run` is the loop of one run; several
seeds side by side wrap the same iterations (`runner/seeds.py`)."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import torch

from envs import get_robot
from mocha_torch.algorithm import MOPPO
from mocha_torch.algorithm.sampling import context_grid, sample_designs, sample_tradeoffs
from mocha_torch.evaluation import TrainingFronts
from mocha_torch.networks import param_count
from mocha_torch.run_dir import RunDir
from mocha_torch.runner.checkpoint import damaged, load_checkpoint, save_checkpoint
from mocha_torch.runner.config import TrainConfig
from mocha_torch.runner.distributed import Distributed, check_split, current, rank_seed
from mocha_torch.runner.logger import TrainLogger
from mocha_torch.runner.migrations import saved_config
from mocha_torch.runner.rollout import RolloutCollector
from mocha_torch.runner.run import DIMS, build_networks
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
    stream they set before the first iteration) runs this run's work beside theirs.
    """

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, env=None, dist: Distributed | None = None,
                 stop: StopRequest | None = None):
        self.cfg = cfg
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
        self.dir = RunDir(run_dir, robot)
        if env is None:
            from mocha_torch.env import MochaEnv, SimConfig

            env = MochaEnv(robot, N, self.device, seed, SimConfig(check_inputs=False, compile_step=cfg.speed.collect_compile))
        if env.num_worlds != N:
            raise ValueError(f"env has {env.num_worlds} worlds, config needs M*K*C = {cfg.num_worlds}"
                             + (f" / {dist.world_size} processes = {N}" if dist.enabled else ""))
        self.env, self.robot = env, robot
        self.n_obj = env.n_obj
        self.dims = {name: getattr(env, name) for name in DIMS}
        self.policy, critic = build_networks(cfg, self.dims, torch.bfloat16 if cfg.speed.bf16 else torch.float32)
        self.policy.to(self.device)
        self.critic = critic.to(self.device)
        self.ppo = MOPPO(self.policy, self.critic, cfg.ppo, M, cfg.tradeoffs, cfg.trials, self.device, seed,
                         reduce_gradients=dist.average_gradients if dist.enabled else None,
                         trajectory_length=cfg.unroll, cuda_graph=cfg.speed.update_cuda_graph,
                         compile_loss=cfg.speed.update_compile, fused_adam=cfg.speed.fused_adam)
        dist.check_identical(self.ppo.params, "initial network weights")
        self.collector = RolloutCollector(cfg, env, self.ppo, dist)
        self.iteration = self.env_steps = 0
        self.contexts: torch.Tensor | None = None
        self.logger = TrainLogger(self.dir, cfg, env.objective_names, enabled=dist.is_main)
        self.fronts = TrainingFronts(cfg, self.policy, robot, self.device, (env.n_obj, env.design_dim))
        self.stop = stop or StopRequest(several_ranks=dist.enabled, announce=dist.is_main)
        self.stream: torch.cuda.Stream | None = None

    @property
    def param_counts(self) -> dict[str, int]:
        return {"actor": param_count(self.policy.actor), "critic": param_count(self.critic)}

    # --- the grid --------------------------------------------------------------------------
    def _start_epoch(self, epoch: int) -> None:
        designs, tradeoffs = epoch_grid(self.cfg, self.n_obj, self.env.design_dim, epoch, self.device)
        self.contexts = context_grid(self.dist.local_designs(designs), tradeoffs)  # [G / R, n_obj + D]
        self.collector.start_epoch(self.contexts)

    # --- one iteration ---------------------------------------------------------------------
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
        """A rollout and the update on it: the rollout's statistics, the update's metrics and the
        seconds each took (`collect_s`, `learn_s`)."""
        stats, collect_s = timed(self.collect, self.device)
        metrics, learn_s = timed(self.learn, self.device)
        self.advance()
        return {**stats, **metrics, "collect_s": collect_s, "learn_s": learn_s}

    def advance(self) -> None:
        """Count the iteration just trained."""
        self.iteration += 1
        self.env_steps += self.cfg.steps_per_iteration

    # --- the loop --------------------------------------------------------------------------
    def run(self) -> None:
        """Train until `cfg.steps`: collect a rollout, update, log, evaluate and checkpoint when due,
        iteration after iteration; a checkpoint at the end and on SIGINT/SIGTERM (then returns).
        Under several ranks, every rank must call it."""
        with training_session([self]) as install_handlers:
            while not self.stop_agreed() and not self.finished:
                self.after_iteration(self.train_iteration())
                install_handlers()  # again: a library this iteration imported may have replaced them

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
            self.save(self.dir.kept_checkpoint(self.iteration))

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
        ppo_state, env_state = self.ppo.state_dict(), env.state_dict()
        state = {"config": self.cfg.to_dict(), "dims": self.dims, "iteration": self.iteration,
                 "env_steps": self.env_steps, "ppo": ppo_state, "normalizer": self.policy.normalizer.state_dict(),
                 "env": dist.gather_worlds(env_state), "episode_return": dist.gather_worlds(self.collector.episode_return.clone()),
                 "logger": self.logger.state_dict(), "world_size": dist.world_size}
        if dist.enabled:
            state["rank_generators"] = {"ppo": dist.all_gather(ppo_state["generator"]),
                                        "env": dist.all_gather(env_state["generator"])}
        return state

    def save(self, path: Path | None = None) -> Path:
        """Write a checkpoint. Under several ranks every rank must call it: rank 0 writes, and it
        returns on every rank once the file is written."""
        path = path or self.dir.checkpoint
        state = self.state_dict()
        if self.dist.is_main:
            self.dir.path.mkdir(parents=True, exist_ok=True)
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
        self.policy.normalizer.load_state_dict(state["normalizer"])
        self.logger.load_state_dict(state["logger"])
        epoch = self.iteration // self.cfg.epoch_iterations  # redrawn anyway if at a boundary
        designs, tradeoffs = epoch_grid(self.cfg, self.n_obj, self.env.design_dim, epoch, self.device)
        self.contexts = context_grid(dist.local_designs(designs), tradeoffs)
        self.collector.obs = self.env.load_state_dict(_to(env_state, self.device))
        self.collector.episode_return.copy_(dist.slice_worlds(state["episode_return"]))
        if not same_ranks:
            _reseed(self, written_by)

    @classmethod
    def resume(cls, run_dir: str | Path, overrides: dict[str, Any] | None = None, env=None,
               dist: Distributed | None = None, stop: StopRequest | None = None) -> "Trainer":
        """Continue the run in `run_dir` from its checkpoint; `overrides` may change e.g. `steps`.
        Any number of ranks can resume a checkpoint written by any number of ranks."""
        file = RunDir(run_dir).checkpoint
        state = load_checkpoint(file)
        trainer = cls(saved_config(state["config"], overrides=overrides), run_dir, env=env, dist=dist, stop=stop)
        try:  # a damaged entry fails here, before any training
            trainer.load_state_dict(state)
        except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as e:
            raise damaged(file, e) from None
        return trainer


@contextlib.contextmanager
def training_session(trainers: Sequence[Trainer]):
    """What every training has around its iterations: each run directory locked by the rank that
    writes it, the loggers started, SIGINT/SIGTERM handled (it yields the function that installs
    the handlers again). Then, still under the handlers, so that a signal now (a job's time limit)
    lets them finish instead of killing the process mid-save: the last checkpoints and the curves.
    Runs trained together share one `StopRequest`: a signal stops all of them after one iteration."""
    stop = trainers[0].stop
    assert all(t.stop is stop for t in trainers), "runs trained side by side share one StopRequest"
    with contextlib.ExitStack() as locks:
        for trainer in (t for t in trainers if t.dist.is_main):
            locks.enter_context(training_lock(trainer.dir.path))
        for trainer in trainers:
            trainer.logger.start(trainer.iteration, trainer.env_steps, trainer.device, trainer.dist.world_size,
                                 trainer.param_counts)
        with stop.handling_signals() as install_handlers:
            yield install_handlers
            for trainer in trainers:
                trainer.save()
                trainer.logger.close(interrupted=stop.requested)


def timed(work: Callable[[], Any], device: torch.device) -> tuple[Any, float]:
    """`work()` and the seconds it took, its queued GPU work included."""
    start = time.perf_counter()
    out = work()
    _sync(device)
    return out, time.perf_counter() - start


def _reseed(trainer: Trainer, written_by: int) -> None:
    """Every rank's random streams from (seed, rank, iteration), for a checkpoint of another number of ranks."""
    dist = trainer.dist
    seed = rank_seed(trainer.cfg.seed, dist.rank, trainer.iteration)
    trainer.ppo.generator.manual_seed(seed)
    trainer.env.generator.manual_seed(seed)
    if dist.is_main:
        print(f"the checkpoint was written by {written_by} process(es), this run has {dist.world_size}: "
              f"action-noise and reset-noise streams reseeded from (seed, rank, iteration {trainer.iteration}); "
              f"the run continues, not bit-identically", flush=True)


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
