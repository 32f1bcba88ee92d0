"""What one rollout of the trainer needs besides its storage: its random draws made ahead, its
episode tallies, and the optional CUDA graph that replays all its steps at once.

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

from mocha_torch.algorithm.mo_ppo import on_side_stream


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
    """Sums over one rollout's steps, on the device: rewards of valid steps, returns of the
    episodes that ended (per objective and scalarised), ended episodes, diverged worlds."""

    reward_sum: Tensor
    finished: Tensor
    finished_scalar: Tensor
    count: Tensor
    diverged: Tensor

    @classmethod
    def zeros(cls, n_obj: int, device) -> RolloutTally:
        return cls(*(torch.zeros(shape, device=device) for shape in ((n_obj,), (n_obj,), (), (), ())))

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
    tallies, normaliser) stays at fixed addresses.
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
