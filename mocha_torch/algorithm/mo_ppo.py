"""Multi-objective PPO over a grid of contexts ``[w, d]``: acting and the update.

Worlds are laid out ``[M designs, K trade-offs, C trials]`` (docs/architecture.md). Actor and
critic parameters are generated once per context per rollout (``begin_rollout``), and again,
with gradients, once per minibatch in the update.
"""

from __future__ import annotations

import copy
from typing import Any, Callable, Sequence

import torch
from torch import Tensor

from mocha_torch.algorithm.acting import RolloutActing
from mocha_torch.algorithm.advantages import Advantages
from mocha_torch.algorithm.batch import MinibatchLayout, PPOBatch
from mocha_torch.algorithm.captured_step import GraphedStep, step_a_copy
from mocha_torch.algorithm.config import PPOConfig
from mocha_torch.algorithm.loss import METRICS, PPOLoss, explained_variance, ppo_loss
from mocha_torch.algorithm.storage import RolloutStorage
from mocha_torch.networks import Critic, distributions
from mocha_torch.networks.stacked import by_seed, in_memory_order, load_seed_states, seed_state
from mocha_torch.policy import ContextPolicy
from mocha_torch.streams import seed_draws


class MOPPO(RolloutActing):
    """Multi-objective PPO for a policy and critic of either architecture: acting as
    ``RolloutActing``, and the update; for one seed, or for the ``S = len(seeds)`` seeds of a
    policy and critic of stacked seeds (``networks/stacked.py``), each seed updated as it would be
    alone.

    Owns one Adam optimiser over actor and critic parameters (elementwise: a stacked seed's
    moments and steps are its own); each seed's generator also draws its minibatch shuffles and
    entropy samples. ``state_dicts`` holds, per seed, networks, optimiser and generator together.

    With ``cfg.recompute == "minibatch"`` the loss normalises the stored raw observations with the
    policy's statistics as they stand after the rollout's update.

    ``reduce_gradients``, if given, is called with the parameters after every ``backward``
    and before the gradient-norm clip: data-parallel training passes the all-reduce that
    averages the gradients over ranks (``runner/distributed.py``); ``M`` is then this rank's
    share of the designs.

    The speed switches (``TrainConfig.speed``) change how the update runs, not what it
    computes: ``cuda_graph`` replays each minibatch step (loss, backward, clip, Adam) from one
    captured CUDA graph (one GPU), ``compile_loss`` runs the loss, forward and backward,
    through ``torch.compile``, and ``fused_adam`` takes Adam's fused kernel.
    """

    def __init__(
        self,
        policy: ContextPolicy,
        critic: Critic,
        cfg: PPOConfig,
        M: int,
        K: int,
        C: int,
        device: torch.device | str,
        seeds: Sequence[int] = (0,),
        reduce_gradients: Callable[[Sequence[Tensor]], None] | None = None,
        trajectory_length: int | None = None,
        *,
        cuda_graph: bool = False,
        compile_loss: bool = False,
        fused_adam: bool = False,
    ) -> None:
        super().__init__(policy, critic, M * K, C, device, seeds)
        self.cfg, self.M, self.K = cfg, M, K
        self.cuda_graph, self.fused_adam = cuda_graph, fused_adam
        self.reduce_gradients = reduce_gradients
        self.params = [*policy.actor.parameters(), *critic.parameters()]
        if cuda_graph and (self.device.type != "cuda" or reduce_gradients is not None):
            raise ValueError("speed.update_cuda_graph needs one GPU: it is not available on the CPU or with "
                             "data-parallel training; leave it off there")
        # A captured Adam step reads its step count from the device: capturable.
        self.optimizer = torch.optim.Adam(self.params, lr=cfg.learning_rate, eps=cfg.adam_eps,
                                          capturable=cuda_graph, fused=fused_adam)
        self.layout = MinibatchLayout(cfg.minibatch_mode, cfg.minibatches, self.G, self.generators)
        self.advantages = Advantages(cfg, M, K, self.device, trajectory_length, self.S)
        self._graph: GraphedStep | None = None
        # fullgraph: a graph break could hide a host sync; shapes are fixed by the run's sizes.
        self._step_loss = torch.compile(self.minibatch_loss, fullgraph=True) if compile_loss else self.minibatch_loss

    # --- update ----------------------------------------------------------------------------

    def prepare(self, storage: RolloutStorage, contexts: Tensor) -> PPOBatch:
        """The rollout regrouped per context for the update (``Advantages.prepare``)."""
        self._check_contexts(contexts)
        if storage.N != self.S * self.N:
            raise ValueError(f"storage holds {storage.N} worlds, expected {self._worlds}")
        return self.advantages.prepare(storage, contexts)

    def entropy_noise(self, shape: Sequence[int]) -> Tensor:
        """Standard normal noise of the minibatch's ``u`` shape for its entropy sample, each seed's
        contexts from its own generator."""
        return seed_draws(torch.randn, self.generators, shape, self.device)

    def minibatch_loss(self, mb: PPOBatch, noise: Tensor) -> tuple[PPOLoss, Tensor]:
        """The PPO loss of one gathered minibatch, with parameters regenerated with grad, and the
        explained variance of its values before the step: each ``[S, ...]``, every seed's over its
        own contexts.

        The entropy is Brax's estimate at a fresh reparameterised sample of the current policy,
        ``noise`` its ``N(0, 1)`` draw (``entropy_noise``).
        """
        recompute = self.cfg.recompute == "minibatch"
        obs = self.policy.normalize(mb.obs) if recompute else mb.obs
        loc, scale = self.policy.actor.dist_params(self.policy.generate(mb.contexts), obs)
        critic_params = self.critic.make_params(mb.contexts)
        values = self.critic.values(critic_params, obs)
        if recompute:
            with torch.no_grad():
                next_values = self.critic.values(critic_params, self.policy.normalize(mb.next_obs))
                advantages, returns = self.advantages(mb, values.detach(), next_values)
        else:
            advantages, returns = mb.advantages, mb.returns
        entropy = distributions.entropy(scale, distributions.sample(loc, scale, noise=noise))
        per_seed = lambda x: by_seed(x, self.S)  # noqa: E731
        loss = ppo_loss(
            log_prob=per_seed(distributions.log_prob(loc, scale, mb.u)),
            old_log_prob=per_seed(mb.log_prob),
            advantages=per_seed(advantages),
            values=per_seed(values),
            returns=per_seed(returns),
            entropy=per_seed(entropy),
            valid=per_seed(mb.valid),
            clip=self.cfg.clip,
            value_coef=self.cfg.value_coef,
            entropy_coef=self.cfg.entropy_coef,
        )
        return loss, explained_variance(per_seed(values.detach()), per_seed(returns), per_seed(mb.valid))

    def minibatch_step(self, mb: PPOBatch, noise: Tensor) -> Tensor:
        """One optimiser step on one minibatch; returns ``[S, len(METRICS) + n_obj]`` (no host sync).
        The seeds' losses are summed, so that each seed's gradient is its own loss's."""
        terms, explained = self._step_loss(mb, noise)
        self.optimizer.zero_grad(set_to_none=True)
        terms.loss.sum().backward()
        if self.reduce_gradients is not None:  # e.g. averaged over data-parallel ranks
            self.reduce_gradients(self.params)
        grad_norm = clip_grad_norms(self.params, self.cfg.max_grad_norm, self.S)
        self.optimizer.step()
        return torch.cat([torch.stack([*terms, grad_norm], dim=1), explained], dim=1).detach()

    def update(self, storage: RolloutStorage, contexts: Tensor) -> dict[str, Tensor]:
        """``epochs`` passes of minibatch SGD over the rollout; returns metric tensors, one row per seed.

        Metrics (``PPOLoss`` fields and ``grad_norm``, the norm before clipping, each ``[S]``) are
        averaged over minibatches, and ``explained_variance [S, n_obj]`` (of each minibatch's values
        before its step) too, ignoring minibatches whose returns do not vary. Nothing is read back
        to the host. The rollout parameters are stale afterwards: call ``begin_rollout`` again
        before acting.
        """
        batch = self.prepare(storage, contexts)
        history: list[Tensor] = []  # one [S, ...] per minibatch step
        for _ in range(self.cfg.epochs):
            for idx in self.layout.indices(batch.obs.shape[1], self.advantages.steps):
                noise = self.entropy_noise(self.layout.noise_shape(batch, idx))  # an input of the step, as a graph needs
                if self.cuda_graph:
                    self._graph = self._graph or GraphedStep(self.minibatch_step, self.layout.select, self.optimizer,
                                                             self.device)
                    history.append(self._graph.step(batch, idx, noise))
                else:
                    history.append(self.minibatch_step(self.layout.select(batch, idx), noise))
        self._rollout_params = None
        rows = torch.stack(history)  # [steps, S, len(METRICS) + n_obj]
        means = rows[..., : len(METRICS)].mean(0).unbind(-1)
        return dict(zip(METRICS, means)) | {"explained_variance": rows[..., len(METRICS):].nanmean(0)}

    # --- checkpoints -----------------------------------------------------------------------

    def state_dicts(self) -> list[dict[str, Any]]:
        """Each seed's actor, critic, optimiser (learning rate included) and generator state, as
        that seed alone holds them."""
        optimizer = self.optimizer.state_dict()
        return [{"actor": seed_state(self.policy.actor, s), "critic": seed_state(self.critic, s),
                 "optimizer": self._seed_optimizer(optimizer, s), "generator": generator.get_state()}
                for s, generator in enumerate(self.generators)]

    def load_state_dicts(self, states: Sequence[dict[str, Any]]) -> None:
        """Restore what :meth:`state_dicts` saved, one state per seed; call ``begin_rollout`` before acting."""
        if len(states) != self.S:
            raise ValueError(f"{len(states)} states for {self.S} seeds")
        load_seed_states(self.policy.actor, [state["actor"] for state in states])
        load_seed_states(self.critic, [state["critic"] for state in states])
        # capturable and fused follow this run's config, not the saved run's: a graph needs Adam's
        # step count on the device, an eager step on the CPU wants it off.
        saved = self._stacked_optimizer([state["optimizer"] for state in states])
        mine = {"capturable": self.cuda_graph, "fused": self.fused_adam}
        saved = {**saved, "param_groups": [{**g, **mine} for g in saved["param_groups"]]}
        step_a_copy(saved, self.params)
        self.optimizer.load_state_dict(saved)
        for p in self.params:  # the moments in their parameter's layout (a stacked weight's is transposed),
            entry = self.optimizer.state[p]  # which the fused kernel's lists must share
            for key, value in entry.items():
                if key != "step" and value.stride() != p.stride():
                    entry[key] = torch.empty_like(p).copy_(value)
        for generator, state in zip(self.generators, states):
            generator.set_state(state["generator"])
        self._rollout_params = None
        self._graph = None  # it holds the optimiser's old state tensors

    def _seed_optimizer(self, state: dict[str, Any], s: int) -> dict[str, Any]:
        """Seed ``s``'s share of the optimiser's state: its rows of every moment (the step counts,
        shared by the seeds, whole)."""
        if self.policy.seeds is None:
            return state
        return {"state": {i: {k: v if k == "step" else v[s].clone() for k, v in entry.items()}
                          for i, entry in state["state"].items()},
                "param_groups": copy.deepcopy(state["param_groups"])}

    def _stacked_optimizer(self, states: Sequence[dict[str, Any]]) -> dict[str, Any]:
        """The optimiser state of stacked seeds from each seed's (``_seed_optimizer``'s inverse)."""
        if self.policy.seeds is None:
            return states[0]
        steps = {repr(state["state"].get(0, {}).get("step")) for state in states}
        if len(steps) > 1:
            raise ValueError(f"the seeds' optimiser states are at different steps ({', '.join(sorted(steps))}); "
                             "seeds trained together take their steps together")
        return {"state": {i: {k: v if k == "step" else torch.stack([state["state"][i][k] for state in states])
                              for k, v in entry.items()}
                          for i, entry in states[0]["state"].items()},
                "param_groups": states[0]["param_groups"]}


def clip_grad_norms(params: Sequence[Tensor], max_norm: float, seeds: int) -> Tensor:
    """``torch.nn.utils.clip_grad_norm_`` per seed: each seed's gradient norm over its own rows of
    every parameter ``[S, ...]``, each scaled by its own clip coefficient; returns the norms ``[S]``
    before clipping. Where the parameters have no seed axis (one seed's networks), the whole
    parameter is the one seed's."""
    grads = [in_memory_order(p.grad).view(seeds, -1) for p in params if p.grad is not None]  # views, as stored
    norms = torch.linalg.vector_norm(torch.stack([torch.linalg.vector_norm(g, dim=1) for g in grads], 1), dim=1)
    scale = (max_norm / (norms + 1e-6)).clamp(max=1.0)  # clip_grad_norm_'s coefficient
    for g in grads:
        g.mul_(scale[:, None])
    return norms
