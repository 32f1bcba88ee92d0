"""The training loop: epochs of (design, trade-off) grids, rollouts, MO-PPO updates, logging,
quick evaluation fronts, checkpoints and exact resume; on one process or data-parallel over
several (`runner/distributed.py`, docs/distributed.md)."""

from __future__ import annotations

import json
import signal
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import torch

from envs import get_robot
from mocha_torch.algorithm import MOPPO, RolloutStorage, RunningMeanStd
from mocha_torch.algorithm.sampling import context_grid, sample_designs, sample_tradeoffs, world_contexts
from mocha_torch.networks import build_actor_critic, param_count
from mocha_torch.runner.checkpoint import damaged, load_checkpoint, save_checkpoint
from mocha_torch.runner.config import TrainConfig, build_config, flatten
from mocha_torch.runner.distributed import Distributed, check_split, current, rank_seed
from mocha_torch.runner.logger import TrainLogger
from mocha_torch.runner.rollout import GraphedRollout, RolloutNoise, RolloutTally

CHECKPOINT = "checkpoint.pt"
SIGNAL_REPEAT_S = 10.0
"""Under several ranks, a signal this soon after the stop began is the same request delivered
twice (SLURM signals every process of a step, and torchrun forwards the signal it got too)."""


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
    """

    def __init__(self, cfg: TrainConfig, run_dir: str | Path, env=None, dist: Distributed | None = None):
        self.cfg, self.run_dir = cfg, Path(run_dir)
        self.dist = dist = dist or current()
        check_split(cfg.designs, cfg.tradeoffs, cfg.ppo.minibatches, dist.world_size)
        self.device = dist.device(cfg.device)
        if self.device.type == "cuda":
            torch.backends.cuda.matmul.allow_tf32 = cfg.tf32
            torch.backends.cudnn.allow_tf32 = cfg.tf32
        elif cfg.cpu_threads:
            torch.set_num_threads(cfg.cpu_threads)
        torch.manual_seed(cfg.seed)  # the same on every rank: identical initial networks
        seed = rank_seed(cfg.seed, dist.rank)  # this rank's action-noise and reset-noise streams
        M, N = cfg.designs // dist.world_size, cfg.num_worlds // dist.world_size  # this rank's share
        robot = get_robot(cfg.robot)
        if env is None:
            from mocha_torch.env import MochaEnv, SimConfig

            env = MochaEnv(robot, N, self.device, seed, SimConfig(check_inputs=False, compile_step=cfg.collect_compile))
        if env.num_worlds != N:
            raise ValueError(f"env has {env.num_worlds} worlds, config needs M*K*C = {cfg.num_worlds}"
                             + (f" / {dist.world_size} processes = {N}" if dist.enabled else ""))
        self.env, self.robot = env, robot
        self.n_obj = env.n_obj
        actor, critic = build_actor_critic(cfg.arch, env.obs_dim, env.action_dim, env.n_obj, env.design_dim,
                                           cfg.network, torch.bfloat16 if cfg.bf16 else torch.float32)
        self.actor, self.critic = actor.to(self.device), critic.to(self.device)
        self.ppo = MOPPO(self.actor, self.critic, cfg.ppo, M, cfg.tradeoffs, cfg.trials, self.device, seed,
                         reduce_gradients=dist.average_gradients if dist.enabled else None,
                         trajectory_length=cfg.unroll)
        dist.check_identical(self.ppo.params, "initial network weights")
        self.normalizer = RunningMeanStd(env.obs_dim).to(self.device)
        T = cfg.rollout_steps
        self.storage = RolloutStorage(T, N, env.obs_dim, env.action_dim, env.n_obj, self.device)
        self.raw_obs = torch.zeros(T, N, env.obs_dim, device=self.device)  # for the normaliser
        self.final_obs = torch.zeros(T, N, env.obs_dim, device=self.device)  # raw, for truncations
        self.episode_return = torch.zeros(N, env.n_obj, device=self.device)
        self.noise = RolloutNoise.allocate(T, self.ppo, env)
        self.tally = RolloutTally.zeros(env.n_obj, self.device)
        self.w_world = torch.zeros(N, env.n_obj, device=self.device)  # each world's trade-off
        self.graphed_rollout = GraphedRollout(self._rollout_steps) if cfg.collect_cuda_graph else None
        # fullgraph: a graph break could hide a host sync. The step index t compiles twice
        # (as a constant, then as a symbol once it changes).
        compiled = (lambda fn: torch.compile(fn, fullgraph=True)) if cfg.collect_compile else (lambda fn: fn)
        self._act, self._record = compiled(self._act_step), compiled(self._record_step)
        self._values = compiled(self._values_step)
        self.iteration = self.env_steps = 0
        self.contexts: torch.Tensor | None = None
        self.obs: torch.Tensor | None = None
        self.logger = TrainLogger(self.run_dir, cfg, enabled=dist.is_main)
        self.evaluations: dict = {}  # kind -> FrontEvaluation, made at the first evaluation
        self._stop = False
        self._stop_since = 0.0  # time.monotonic() when stopping began

    @property
    def param_counts(self) -> dict[str, int]:
        return {"actor": param_count(self.actor), "critic": param_count(self.critic)}

    # --- the grid --------------------------------------------------------------------------
    def _start_epoch(self, epoch: int) -> None:
        designs, tradeoffs = epoch_grid(self.cfg, self.n_obj, self.env.design_dim, epoch, self.device)
        self.contexts = context_grid(self.dist.local_designs(designs), tradeoffs)  # [G / R, n_obj + D]
        self.env.set_designs(world_contexts(self.contexts[:, self.n_obj:], self.cfg.trials))
        self.obs = self.env.reset()
        self.episode_return.zero_()

    # --- one iteration ---------------------------------------------------------------------
    @torch.no_grad()
    def collect(self) -> dict[str, torch.Tensor]:
        """One rollout of `unroll` steps in every world; returns episode statistics (tensors)
        over the worlds of every rank."""
        cfg, env, st, ppo = self.cfg, self.env, self.storage, self.ppo
        ppo.begin_rollout(self.contexts)
        self.noise.draw(ppo, env)
        self.w_world.copy_(world_contexts(self.contexts[:, : self.n_obj], cfg.trials))
        self.tally.zero_()
        if self.graphed_rollout is None:
            obs = self._rollout_steps(self.obs)
        else:
            obs = self.graphed_rollout(self.obs, ppo.rollout_params())
        self.obs = obs
        # V(s_{t+1}): the next step's value, the bootstrap at the end, the final obs where truncated.
        st.next_values[:-1] = st.values[1:]
        st.next_values[-1] = ppo.value(self.normalizer.normalize(obs))
        for t in torch.nonzero(st.truncated.any(1)).flatten().tolist():
            final = ppo.value(self.normalizer.normalize(self.final_obs[t]))
            st.next_values[t] = torch.where(st.truncated[t, :, None], final, st.next_values[t])
        self.dist.update_normalizer(self.normalizer, self.raw_obs, mask=st.valid)  # with every rank's rows
        env.check_overflow()
        reward_sum, finished, finished_scalar, count, diverged = self.dist.sum(*self.tally.values())
        nan = torch.tensor(float("nan"), device=self.device)
        return {"episode_return": torch.where(count > 0, finished / count.clamp_min(1), nan),
                "scalar_return": torch.where(count > 0, finished_scalar / count, nan),
                "reward_per_step": reward_sum / (cfg.rollout_steps * cfg.num_worlds),
                "episodes": count.clone(), "diverged": diverged.clone()}  # clones: the tally is reused

    def _rollout_steps(self, obs: torch.Tensor) -> torch.Tensor:
        """The `rollout_steps` control steps of a rollout from `obs`, then the values of all its
        steps; returns the last observation. No random draws, host syncs or new inputs of its own:
        `GraphedRollout` can capture it."""
        for t in range(self.cfg.rollout_steps):
            obs_n, action, u, log_prob = self._act(obs, self.noise.action[t])
            next_obs, rewards, terminated, truncated, info = self.env.step(action, self.noise.reset[t])
            self._record(t, obs, obs_n, u, log_prob, rewards, terminated, truncated, info)
            obs = next_obs
        self._values()
        return obs

    def _values_step(self) -> None:
        """V(s_t) of every step of the rollout, in one pass (``MOPPO.rollout_values``)."""
        self.storage.values.copy_(self.ppo.rollout_values(self.storage.obs))

    def _act_step(self, obs: torch.Tensor, noise: torch.Tensor):
        """One step's normalised observation and ``MOPPO.sample`` of it."""
        obs_n = self.normalizer.normalize(obs)
        return obs_n, *self.ppo.sample(obs_n, noise)

    def _record_step(self, t: int, obs, obs_n, u, log_prob, rewards, terminated, truncated, info) -> None:
        """Step ``t`` into the storage, the normaliser's rows and the rollout's tallies."""
        st, tally = self.storage, self.tally
        valid = ~info["diverged"]
        st.add(t, obs=obs_n, u=u, log_prob=log_prob, rewards=rewards, terminated=terminated,
               truncated=truncated, valid=valid)
        self.raw_obs[t] = obs
        self.final_obs[t] = info["final_obs"]
        valid_rewards = torch.where(valid[:, None], rewards, 0.0)
        tally.reward_sum += valid_rewards.sum(0)
        self.episode_return += valid_rewards
        done = (terminated | truncated).float()
        tally.finished += (self.episode_return * done[:, None]).sum(0)
        tally.finished_scalar += ((self.episode_return * self.w_world).sum(-1) * done).sum()
        tally.count += done.sum()
        tally.diverged += info["diverged"].sum()
        self.episode_return *= 1.0 - done[:, None]

    def train_iteration(self) -> dict[str, Any]:
        if self.iteration % self.cfg.epoch_iterations == 0 or self.contexts is None:
            self._start_epoch(self.iteration // self.cfg.epoch_iterations)
        t0 = time.perf_counter()
        stats = self.collect()
        _sync(self.device)
        t1 = time.perf_counter()
        metrics = self.dist.mean(self.ppo.update(self.storage, self.contexts))  # averaged over ranks, for logging
        _sync(self.device)
        t2 = time.perf_counter()
        self.iteration += 1
        self.env_steps += self.cfg.steps_per_iteration
        return {**stats, **metrics, "collect_s": t1 - t0, "learn_s": t2 - t1}

    # --- the loop --------------------------------------------------------------------------
    def run(self) -> None:
        """Train until `cfg.steps`; checkpoints every `checkpoint_every` iterations, at the end,
        and on SIGINT/SIGTERM (then returns). Under several ranks, every rank must call it."""
        cfg = self.cfg
        self.logger.start(self)
        with self._signals() as install_handlers:
            while self.iteration < cfg.iterations and not self._stop_agreed():
                out = self.train_iteration()
                self.logger.iteration(self, out)
                for kind, every in (("eval", cfg.eval_every), ("eval_mocha", cfg.mocha_eval_every)):
                    if every and self.iteration % every == 0 and self.dist.is_main:
                        self.logger.evaluation(self, self.evaluate_front(kind), kind)
                if self.iteration % cfg.checkpoint_every == 0:
                    self.save()
                if cfg.keep_checkpoints and self.iteration % cfg.keep_checkpoints == 0:
                    self.save(self.run_dir / f"checkpoint_{self.iteration:06d}.pt")
                install_handlers()  # again: a library this iteration imported may have replaced them
            # Still under the handlers: a signal now (a job's time limit) lets the last
            # checkpoint and the curves finish instead of killing the process mid-save.
            interrupted = self._stop
            self.save()
            self.logger.close(interrupted=interrupted)

    def _stop_agreed(self) -> bool:
        """Whether to stop now. Under several ranks all of them agree (a signal seen by any rank
        stops every rank after the same iteration): one all-reduce of the flag."""
        if not self.dist.enabled:
            return self._stop
        agreed = self.dist.any(self._stop)
        if agreed and not self._stop:
            self._stop, self._stop_since = True, time.monotonic()
        return agreed

    @contextmanager
    def _signals(self):
        """SIGINT / SIGTERM finish the current iteration, write a checkpoint and stop. Yields a
        function that installs the handlers again: a native library imported mid-run may replace
        them. Triton, which the first compiled update imports on a GPU, installs LLVM's signal
        handlers, under which a SIGTERM has ended processes at once (triton-lang/triton#4129);
        a GPU run with ``ppo.compile`` stopped that way without its checkpoint."""
        def handler(signum, frame):
            now = time.monotonic()
            if self._stop:  # a second signal: stop now
                if self.dist.enabled and now - self._stop_since < SIGNAL_REPEAT_S:
                    return  # the first one again, through another route
                raise KeyboardInterrupt
            self._stop, self._stop_since = True, now
            if self.dist.is_main:
                print(f"\nreceived {signal.Signals(signum).name}: writing a checkpoint after this iteration "
                      f"(send again to stop at once)", flush=True)
        def install() -> dict:
            return {s: signal.signal(s, handler) for s in (signal.SIGINT, signal.SIGTERM)}
        previous = install()
        try:
            yield install
        finally:
            for s, h in previous.items():
                signal.signal(s, h)

    def evaluate_front(self, kind: str = "eval") -> dict[str, Any]:
        """The front of a fixed evaluation grid: `eval` (ours: the original and Sobol designs x a
        Das-Dennis grid) or `eval_mocha` (MOCHA's: Sobol designs x sampled trade-offs, the
        non-dominated cell means); its hypervolume, spacing and cell returns."""
        from mocha_torch.evaluation import FrontEvaluation, mocha_grid, quick_grid

        if kind not in self.evaluations:
            grid = (quick_grid if kind == "eval" else mocha_grid)(self.cfg, self.n_obj, self.env.design_dim, self.device)
            self.evaluations[kind] = FrontEvaluation(grid, self.actor, self.normalizer, self.robot, self.device,
                                                     seed=self.cfg.seed + 1)
        return self.evaluations[kind]()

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
                 "env": dist.gather_worlds(env_state), "episode_return": dist.gather_worlds(self.episode_return.clone()),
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
        same_ranks = state.get("world_size", 1) == dist.world_size
        if same_ranks and dist.enabled:
            ppo_state["generator"] = state["rank_generators"]["ppo"][dist.rank]
            env_state = {**env_state, "generator": state["rank_generators"]["env"][dist.rank]}
        self.ppo.load_state_dict(_to(ppo_state, self.device))
        self.normalizer.load_state_dict(state["normalizer"])
        self.logger.load_state_dict(state["logger"])
        epoch = self.iteration // self.cfg.epoch_iterations  # redrawn anyway if at a boundary
        designs, tradeoffs = epoch_grid(self.cfg, self.n_obj, self.env.design_dim, epoch, self.device)
        self.contexts = context_grid(dist.local_designs(designs), tradeoffs)
        self.obs = self.env.load_state_dict(_to(env_state, self.device))
        self.episode_return.copy_(dist.slice_worlds(state["episode_return"]))
        if not same_ranks:
            seed = rank_seed(self.cfg.seed, dist.rank, self.iteration)
            self.ppo.generator.manual_seed(seed)
            self.env.generator.manual_seed(seed)
            if dist.is_main:
                print(f"the checkpoint was written by {state.get('world_size', 1)} process(es), this run has "
                      f"{dist.world_size}: action-noise and reset-noise streams reseeded from (seed, rank, "
                      f"iteration {self.iteration}); the run continues, not bit-identically", flush=True)

    @classmethod
    def resume(cls, run_dir: str | Path, overrides: dict[str, Any] | None = None, env=None,
               dist: Distributed | None = None) -> "Trainer":
        """Continue the run in `run_dir` from its checkpoint; `overrides` may change e.g. `steps`.
        Any number of ranks can resume a checkpoint written by any number of ranks."""
        state = load_checkpoint(Path(run_dir) / CHECKPOINT)
        cfg = build_config({**flatten(state["config"]), **(overrides or {})})
        trainer = cls(cfg, run_dir, env=env, dist=dist)
        try:  # a damaged entry fails here, before any training
            trainer.load_state_dict(state)
        except (KeyError, IndexError, TypeError, ValueError, RuntimeError, AttributeError) as e:
            raise damaged(Path(run_dir) / CHECKPOINT, e) from None
        return trainer

    def save_config(self) -> None:
        self.run_dir.mkdir(parents=True, exist_ok=True)
        (self.run_dir / "config.json").write_text(json.dumps(self.cfg.to_dict(), indent=2))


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
