"""A run's rollouts: `RolloutCollector` (the steps, the storage and every buffer at a fixed
address), their random draws made ahead, their episode tallies, and the optional CUDA graph that
replays all of a rollout's steps at once.

Drawing a rollout's action and reset noise before its first step (each generator's draws in the
order the steps would make them) leaves the rollout's numbers unchanged and leaves the steps
with no random draws of their own, so that they can be captured.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Callable

import torch
from torch import Tensor
from torch.utils._pytree import tree_leaves

from mocha_torch.algorithm.captured_step import on_side_stream
from mocha_torch.algorithm.sampling import world_contexts
from mocha_torch.algorithm.storage import RolloutStorage


@dataclass
class RolloutNoise:
    """Every step's action noise ``[T, G, C, A]`` and reset noise ``[T, N, nq - 3]``."""

    action: Tensor
    reset: Tensor

    @classmethod
    def allocate(cls, steps: int, ppo, env) -> RolloutNoise:
        return cls(torch.empty(steps, *ppo.action_noise_shape, device=ppo.device),
                   torch.empty(steps, *env.reset_noise_shape, device=env.device))

    def draw(self, ppo, env) -> None:
        for t in range(self.action.shape[0]):
            ppo.action_noise(out=self.action[t])
            env.reset_noise(out=self.reset[t])


@dataclass
class RolloutTally:
    """Sums over one rollout's steps, on the device, per seed (`[S, ...]`): rewards of valid steps,
    returns of the episodes that ended (per objective and scalarised), ended episodes, diverged worlds."""

    reward_sum: Tensor
    finished: Tensor
    finished_scalar: Tensor
    count: Tensor
    diverged: Tensor

    @classmethod
    def zeros(cls, seeds: int, n_obj: int, device) -> RolloutTally:
        return cls(*(torch.zeros(seeds, *shape, device=device) for shape in ((n_obj,), (n_obj,), (), (), ())))

    def zero_(self) -> None:
        for f in fields(self):
            getattr(self, f.name).zero_()

    def values(self) -> tuple[Tensor, ...]:
        return tuple(getattr(self, f.name) for f in fields(self))


class GraphedRollout:
    """``steps(obs) -> obs`` (all of a rollout's control steps) captured once in a CUDA graph,
    then replayed: one launch per rollout instead of a few hundred kernels per step.

    The first rollout runs eagerly on a side stream (it loads Warp's kernels and sets up cuBLAS,
    as capture requires); the second is captured and then replayed, like every later one. The
    graph reads the policy parameters captured with it, so later rollouts copy theirs into
    those; everything else it reads or writes (the env's state and designs, storage, noise,
    tallies, the policy's statistics) stays at fixed addresses.
    """

    def __init__(self, steps: Callable[[Tensor], Tensor]) -> None:
        self.steps, self.warmed = steps, False
        self.graph: torch.cuda.CUDAGraph | None = None
        self.obs_in = self.obs_out = self.params = None

    def __call__(self, obs: Tensor, params) -> Tensor:
        if not self.warmed:
            self.warmed = True
            return on_side_stream(obs.device, self.steps, obs)
        if self.graph is None:
            self.obs_in, self.params = obs.clone(), params
            self.graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(self.graph, capture_error_mode="thread_local"):
                self.obs_out = self.steps(self.obs_in)
        else:
            for captured, fresh in zip(tree_leaves(self.params), tree_leaves(params)):
                captured.copy_(fresh)
        self.obs_in.copy_(obs)
        self.graph.replay()
        return self.obs_out.clone()


class RolloutCollector:
    """The rollouts of one run (one rank's worlds; with stacked seeds, every seed's, `S*N` worlds
    seed-major): the environment's current observations, the storage, and every buffer a rollout
    reads or writes besides the env's own.

    The rule for all of them: allocated once, here, and written in place, never rebound, so that a
    captured rollout (`GraphedRollout`, `TrainConfig.speed.collect_cuda_graph`) replays the addresses it
    captured. The policy parameters are the one input copied in before each replay.
    """

    def __init__(self, cfg, env, ppo, dist) -> None:
        self.cfg, self.env, self.ppo, self.dist = cfg, env, ppo, dist
        self.device, n_obj = ppo.device, env.n_obj
        T, N = cfg.rollout_steps, env.num_worlds
        self.storage = RolloutStorage(T, N, env.obs_dim, env.action_dim, n_obj, self.device)
        self.rollout_values = cfg.ppo.recompute == "update"  # else the update computes every value itself
        self.world_contexts = torch.zeros(N, ppo.policy.actor.ctx_dim, device=self.device)
        self.episode_return = torch.zeros(N, n_obj, device=self.device)
        self.noise = RolloutNoise.allocate(T, ppo, env)
        self.tally = RolloutTally.zeros(ppo.S, n_obj, self.device)
        self.w_world = torch.zeros(N, n_obj, device=self.device)  # each world's trade-off
        self.graphed_rollout = GraphedRollout(self._rollout_steps) if cfg.speed.collect_cuda_graph else None
        # fullgraph: a graph break could hide a host sync. The step index t compiles twice
        # (as a constant, then as a symbol once it changes).
        compiled = (lambda fn: torch.compile(fn, fullgraph=True)) if cfg.speed.collect_compile else (lambda fn: fn)
        self._act, self._record = compiled(self._act_step), compiled(self._record_step)
        self._values = compiled(self._values_step)
        self.obs: Tensor | None = None

    def start_epoch(self, contexts: Tensor) -> None:
        """Give the worlds the designs of `contexts` ``[S*G, n_obj + D]`` and start new episodes."""
        self.env.set_designs(world_contexts(contexts[:, self.env.n_obj:], self.cfg.trials))
        self.obs = self.env.reset()
        self.episode_return.zero_()

    @torch.no_grad()
    def launch(self, contexts: Tensor) -> None:
        """The rollout's control steps, with no host sync: on a GPU they are queued, not waited for."""
        env, ppo = self.env, self.ppo
        ppo.begin_rollout(contexts)
        self.noise.draw(ppo, env)
        self.world_contexts.copy_(world_contexts(contexts, self.cfg.trials))
        self.w_world.copy_(self.world_contexts[:, : env.n_obj])
        self.tally.zero_()
        if self.graphed_rollout is None:
            self.obs = self._rollout_steps(self.obs)
        else:
            self.obs = self.graphed_rollout(self.obs, ppo.rollout_params())

    @torch.no_grad()
    def finish(self) -> dict[str, torch.Tensor]:
        """The launched rollout's bootstrap values (if the update takes the rollout's values), the
        policy's statistics updated and each seed's episode statistics (tensors `[S, ...]`) over its
        worlds of every rank."""
        cfg, env, st = self.cfg, self.env, self.storage
        if self.rollout_values:
            self._next_values()
        contexts = self.world_contexts.expand(cfg.rollout_steps, -1, -1)  # [T, S*N, ctx]: every sample's
        self.ppo.policy.update_statistics(st.raw_obs, contexts, st.valid, self.dist.update_normalizer)  # every rank's
        env.check_overflow()
        reward_sum, finished, finished_scalar, count, diverged = self.dist.sum(*self.tally.values())
        nan = torch.tensor(float("nan"), device=self.device)
        per_objective = count[:, None]  # [S, 1]
        return {"episode_return": torch.where(per_objective > 0, finished / per_objective.clamp_min(1), nan),
                "scalar_return": torch.where(count > 0, finished_scalar / count, nan),
                "reward_per_step": reward_sum / (cfg.rollout_steps * cfg.num_worlds),
                "episodes": count.clone(), "diverged": diverged.clone()}  # clones: the tally is reused

    def _next_values(self) -> None:
        """V(s_{t+1}) of every step: the next step's value, the bootstrap at the end, the final obs
        where truncated (one pass per step that holds a truncation: a host sync)."""
        st, ppo, normalize = self.storage, self.ppo, self.ppo.policy.normalize
        st.next_values[:-1] = st.values[1:]
        st.next_values[-1] = ppo.value(normalize(self.obs))
        for t in torch.nonzero(st.truncated.any(1)).flatten().tolist():
            final = ppo.value(normalize(st.final_obs[t]))
            st.next_values[t] = torch.where(st.truncated[t, :, None], final, st.next_values[t])

    def _rollout_steps(self, obs: torch.Tensor) -> torch.Tensor:
        """The `rollout_steps` control steps of a rollout from `obs`, then the values of all its
        steps if the update takes them; returns the last observation. No random draws, host syncs
        or new inputs of its own: `GraphedRollout` can capture it."""
        for t in range(self.cfg.rollout_steps):
            obs_n, action, u, log_prob = self._act(obs, self.noise.action[t])
            next_obs, rewards, terminated, truncated, info = self.env.step(action, self.noise.reset[t])
            self._record(t, obs, obs_n, u, log_prob, rewards, terminated, truncated, info)
            obs = next_obs
        if self.rollout_values:
            self._values()
        return obs

    def _values_step(self) -> None:
        """V(s_t) of every step of the rollout, in one pass (``MOPPO.rollout_values``)."""
        self.storage.values.copy_(self.ppo.rollout_values(self.storage.obs))

    def _act_step(self, obs: torch.Tensor, noise: torch.Tensor):
        """One step's normalised observation and the policy's sample (``MOPPO.act``)."""
        return self.ppo.act(obs, noise)

    def _record_step(self, t: int, obs, obs_n, u, log_prob, rewards, terminated, truncated, info) -> None:
        """Step ``t`` into the storage, the normaliser's rows and the rollout's tallies."""
        st, tally, S = self.storage, self.tally, self.ppo.S
        valid = ~info["diverged"]
        st.add(t, obs=obs_n, raw_obs=obs, final_obs=info["final_obs"], u=u, log_prob=log_prob, rewards=rewards,
               terminated=terminated, truncated=truncated, valid=valid)

        def per_seed(x: Tensor) -> Tensor:  # [S*N, ...] -> each seed's sum over its worlds, [S, ...]
            return x.unflatten(0, (S, -1)).sum(1)

        valid_rewards = torch.where(valid[:, None], rewards, 0.0)
        tally.reward_sum += per_seed(valid_rewards)
        self.episode_return += valid_rewards
        done = (terminated | truncated).float()
        tally.finished += per_seed(self.episode_return * done[:, None])
        tally.finished_scalar += per_seed((self.episode_return * self.w_world).sum(-1) * done)
        tally.count += per_seed(done)
        tally.diverged += per_seed(info["diverged"].float())
        self.episode_return *= 1.0 - done[:, None]
