"""A training run: epochs of (design, trade-off) grids, rollouts, MO-PPO updates, logging, quick
evaluation fronts, checkpoints and exact resume; on one process or data-parallel over several
(`runner/distributed.py`, docs/distributed.md); of one seed, or of several seeds trained as one
batch (`runner/seeds.py`, `networks/stacked.py`). `Trainer.run` is the loop."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Any, Callable, Sequence

import torch

from envs import get_robot
from mocha_torch.algorithm import MOPPO
from mocha_torch.algorithm.sampling import context_grid, sample_designs, sample_tradeoffs
from mocha_torch.networks import param_count
from mocha_torch.networks.stacked import seed_state
from mocha_torch.policy import ContextPolicy
from mocha_torch.run_dir import RunDir
from mocha_torch.runner.checkpoint import damaged, load_checkpoints, save_checkpoints
from mocha_torch.runner.config import TrainConfig
from mocha_torch.runner.distributed import Distributed, check_split, current, rank_seed
from mocha_torch.runner.migrations import saved_config
from mocha_torch.runner.rollout import RolloutCollector
from mocha_torch.runner.run import DIMS, build_networks, build_seed_networks
from mocha_torch.runner.run_lock import training_lock
from mocha_torch.runner.seeds import check_seeds, check_together, seed_runs
from mocha_torch.runner.stopping import StopRequest
from mocha_torch.runner.training_state import restore, seed_states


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

    `seeds` (`train --seeds`): those seeds trained as one batch, each into `run_dir/seedN` as the run
    that `--seed N` alone trains; without, the one seed `cfg.seed` into `run_dir`. One seed is the
    `S = 1` case of the same code: one simulator of `S*N` worlds (seed `s`'s designs in block `s`),
    networks whose every weight has a leading seed axis (`networks/stacked.py`), one optimiser step
    and one CUDA graph per phase for all seeds; each seed's input statistics, random streams, grids,
    minibatch draws and gradient clip its own (docs/training.md).

    Under `torchrun` (or any initialised process group; `dist` defaults to it) this process is
    one of R ranks: it simulates designs `r*M/R ... (r+1)*M/R - 1` of each seed's epoch grid, so
    `env` (if given) must have `S*M*K*C/R` worlds, in one block per seed. Sizes in `cfg` stay
    global, per seed.
    """

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, env=None, dist: Distributed | None = None,
                 seeds: Sequence[int] | None = None):
        self.cfg = cfg
        self.dist = dist = dist or current()
        check_split(cfg.designs, cfg.tradeoffs, cfg.ppo.minibatches, dist.world_size)
        self.device = dist.device(cfg.device)
        if self.device.type == "cuda":
            torch.backends.cuda.matmul.allow_tf32 = cfg.speed.tf32
            torch.backends.cudnn.allow_tf32 = cfg.speed.tf32
        elif cfg.cpu_threads:
            torch.set_num_threads(cfg.cpu_threads)
        self.seeds = [cfg.seed] if seeds is None else check_seeds(seeds)
        S = len(self.seeds)
        streams = [rank_seed(seed, dist.rank) for seed in self.seeds]  # this rank's action- and reset-noise streams
        M, N = cfg.designs // dist.world_size, cfg.num_worlds // dist.world_size  # this rank's share of each seed's
        robot = get_robot(cfg.robot)
        self.dir = RunDir(run_dir, robot)
        if env is None:
            from mocha_torch.env import MochaEnv, SimConfig

            env = MochaEnv(robot, S * N, self.device, streams, SimConfig(check_inputs=False,
                                                                         compile_step=cfg.speed.collect_compile))
        if env.num_worlds != S * N:
            raise ValueError(f"env has {env.num_worlds} worlds, config needs M*K*C = {cfg.num_worlds}"
                             + (f" / {dist.world_size} processes" if dist.enabled else "")
                             + (f" for each of {S} seeds" if S > 1 else "") + f" = {S * N}")
        self.env, self.robot = env, robot
        self.n_obj = env.n_obj
        self.dims = {name: getattr(env, name) for name in DIMS}
        hidden_dtype = torch.bfloat16 if cfg.speed.bf16 else torch.float32
        self.policy, critic = build_seed_networks(cfg, self.seeds, self.dims, hidden_dtype)  # the same on every rank
        self.policy.to(self.device)
        self.critic = critic.to(self.device)
        self.ppo = MOPPO(self.policy, self.critic, cfg.ppo, M, cfg.tradeoffs, cfg.trials, self.device, streams,
                         reduce_gradients=dist.average_gradients if dist.enabled else None,
                         trajectory_length=cfg.unroll, cuda_graph=cfg.speed.update_cuda_graph,
                         compile_loss=cfg.speed.update_compile, fused_adam=cfg.speed.fused_adam)
        dist.check_identical(self.ppo.params, "initial network weights")
        self.collector = RolloutCollector(cfg, env, self.ppo, dist)
        self.iteration = self.env_steps = 0
        self.contexts: torch.Tensor | None = None
        self._lone = build_networks(cfg, self.dims, hidden_dtype)[0].to(self.device)  # seed_policy's
        fronts = {"policy": self._lone, "robot": robot, "device": self.device, "dims": (env.n_obj, env.design_dim)}
        self.runs = seed_runs(cfg, None if seeds is None else self.seeds, self.dir, env.objective_names, fronts,
                              dist.is_main)
        self.stop = StopRequest(several_ranks=dist.enabled, announce=dist.is_main)

    @property
    def param_counts(self) -> dict[str, int]:
        """One seed's actor and critic parameters."""
        return {"actor": param_count(self._lone.actor), "critic": param_count(self.critic) // len(self.seeds)}

    def seed_policy(self, s: int = 0) -> ContextPolicy:
        """Seed `s`'s policy as its lone run holds it, at this iteration: one lone policy, loaded with
        that seed's weights and input statistics at every call (the evaluations take it)."""
        self._lone.actor.load_state_dict(seed_state(self.policy.actor, s))
        self._lone.normalizer.load_state_dict(seed_state(self.policy.normalizer, s))
        return self._lone

    # --- the grid --------------------------------------------------------------------------
    def _epoch_contexts(self, epoch: int) -> torch.Tensor:
        """Every seed's contexts of epoch `epoch`, seed-major: each seed's own grid (`epoch_grid`),
        this rank's designs of it; `[S * G / R, n_obj + D]`."""
        grids = [epoch_grid(run.cfg, self.n_obj, self.env.design_dim, epoch, self.device) for run in self.runs]
        return torch.cat([context_grid(self.dist.local_designs(designs), tradeoffs) for designs, tradeoffs in grids])

    # --- one iteration ---------------------------------------------------------------------
    def collect(self) -> dict[str, torch.Tensor]:
        """One rollout of `unroll` steps in every world (the grid redrawn first at an epoch's start);
        returns each seed's episode statistics (tensors `[S, ...]`) over its worlds of every rank."""
        if self.iteration % self.cfg.epoch_iterations == 0 or self.contexts is None:
            self.contexts = self._epoch_contexts(self.iteration // self.cfg.epoch_iterations)
            self.collector.start_epoch(self.contexts)
        self.collector.launch(self.contexts)
        return self.collector.finish()

    def learn(self) -> dict[str, torch.Tensor]:
        """The MO-PPO update on the last rollout; each seed's metrics averaged over ranks, for logging."""
        return self.dist.mean(self.ppo.update(self.collector.storage, self.contexts))

    def train_iteration(self) -> dict[str, Any]:
        """A rollout and the update on it: each seed's rollout statistics and update metrics (`[S, ...]`)
        and the seconds each took for all seeds (`collect_s`, `learn_s`)."""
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
        with training_session(self) as install_handlers:
            while not self.stop_agreed() and not self.finished:
                self.after_iteration(self.train_iteration())
                install_handlers()  # again: a library this iteration imported may have replaced them

    def after_iteration(self, out: dict[str, Any]) -> None:
        """Log each seed's iteration, evaluate and checkpoint when due."""
        cfg = self.cfg
        for s, run in enumerate(self.runs):
            run.logger.iteration(self.iteration, self.env_steps, {k: v[s] if isinstance(v, torch.Tensor) else v
                                                                  for k, v in out.items()})
            for kind, every in (("eval", cfg.eval_every), ("eval_mocha", cfg.mocha_eval_every)):
                if every and self.iteration % every == 0 and self.dist.is_main:
                    run.logger.evaluation(self.iteration, self.env_steps, self.evaluate(s, kind), kind)
        if self.iteration % cfg.checkpoint_every == 0:
            self.save()
        if cfg.keep_checkpoints and self.iteration % cfg.keep_checkpoints == 0:
            self.save(kept=True)

    def evaluate(self, s: int = 0, kind: str = "eval") -> dict:
        """Seed `s`'s evaluation front of kind `kind` (`evaluation.TrainingFronts`) under its policy now."""
        self.seed_policy(s)
        return self.runs[s].fronts(kind)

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
    def state_dicts(self) -> list[dict[str, Any]]:
        """Each seed's training state as its lone run's checkpoint holds it (`training_state.seed_states`)."""
        return seed_states(self)

    def save(self, kept: bool = False) -> None:
        """Write each seed's checkpoint (`kept`: its copy kept for this iteration). Under several ranks
        every rank must call it: rank 0 writes, and it returns on every rank once the files are written."""
        states = self.state_dicts()
        if self.dist.is_main:
            for run in self.runs:
                run.dir.path.mkdir(parents=True, exist_ok=True)
            save_checkpoints([run.dir.kept_checkpoint(self.iteration) if kept else run.dir.checkpoint
                              for run in self.runs], states)
        self.dist.barrier()

    def load_state_dicts(self, states: Sequence[dict[str, Any]]) -> None:
        """Restore `state_dicts()`, one state per seed (`training_state.restore`)."""
        restore(self, states)

    @classmethod
    def resume(cls, run_dir: str | Path, overrides: dict[str, Any] | None = None, env=None,
               dist: Distributed | None = None) -> "Trainer":
        """Continue the run in `run_dir` from its checkpoint, or every seed of a `--seeds` run
        directory together, each from its own; `overrides` may change e.g. `steps`. Any number of
        ranks can resume checkpoints written by any number of ranks."""
        root = RunDir(run_dir)
        runs = root.runs() or [root]  # an empty folder: load_checkpoints says its checkpoint is missing
        several = runs[0] is not root
        states = load_checkpoints([run.checkpoint for run in runs])
        configs = [saved_config(state["config"], overrides=overrides) for state in states]
        for run, cfg in zip(runs, configs):
            if several and run.path != root.seed_dir(cfg.seed).path:
                raise ValueError(f"{run.path} holds the run of seed {cfg.seed}; rename it "
                                 f"{root.seed_dir(cfg.seed).path}")
        check_together(configs, str(run_dir))
        trainer = cls(configs[0], run_dir, env=env, dist=dist, seeds=[cfg.seed for cfg in configs] if several else None)
        try:  # a damaged entry fails here, before any training
            trainer.load_state_dicts(states)
        except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as e:
            raise damaged(root.path if several else root.checkpoint, e) from None
        return trainer


@contextlib.contextmanager
def training_session(trainer: Trainer):
    """What every training has around its iterations: each seed's run directory locked by the rank
    that writes it, the loggers started, SIGINT/SIGTERM handled (it yields the function that installs
    the handlers again). Then, still under the handlers, so that a signal now (a job's time limit)
    lets them finish instead of killing the process mid-save: the last checkpoints and the curves. A
    signal stops every seed after the same iteration."""
    with contextlib.ExitStack() as locks:
        if trainer.dist.is_main:
            for run in trainer.runs:
                locks.enter_context(training_lock(run.dir.path))
        for run in trainer.runs:
            run.logger.start(trainer.iteration, trainer.env_steps, trainer.device, trainer.dist.world_size,
                             trainer.param_counts)
        with trainer.stop.handling_signals() as install_handlers:
            yield install_handlers
            trainer.save()
            for run in trainer.runs:
                run.logger.close(interrupted=trainer.stop.requested)


def timed(work: Callable[[], Any], device: torch.device) -> tuple[Any, float]:
    """`work()` and the seconds it took, its queued GPU work included."""
    start = time.perf_counter()
    out = work()
    _sync(device)
    return out, time.perf_counter() - start


def _sync(device: torch.device) -> None:
    if device.type == "cuda":
        torch.cuda.synchronize(device)
