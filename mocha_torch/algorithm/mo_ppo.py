"""Multi-objective PPO over a grid of contexts ``[w, d]``: acting and the update.

Worlds are laid out ``[M designs, K trade-offs, C trials]`` (docs/architecture.md). Actor and
critic parameters are generated once per context per rollout (``begin_rollout``), and again,
with gradients, once per minibatch in the update.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Literal, Sequence, get_args

import torch
from torch import Tensor

from mocha_torch.algorithm.batch import MinibatchLayout, MinibatchMode, PPOBatch, from_contexts, to_contexts, trajectories
from mocha_torch.algorithm.captured_step import GraphedStep, step_a_copy
from mocha_torch.algorithm.gae import AdvantageEstimator, vector_gae
from mocha_torch.algorithm.loss import METRICS, PPOLoss, explained_variance, ppo_loss
from mocha_torch.algorithm.normalization import normalize_groups, scalarize
from mocha_torch.algorithm.storage import RolloutStorage
from mocha_torch.checks import check_choices
from mocha_torch.networks import Actor, Critic, distributions
from mocha_torch.networks.normalizer import RunningMeanStd

AdvantageNorm = Literal["per_design", "batch"]
ADVANTAGE_NORMS = get_args(AdvantageNorm)
"""``"per_design"``: MOCHA's normalisation within each design group; ``"batch"``: the ablation."""

Recompute = Literal["minibatch", "update"]
RECOMPUTES = get_args(Recompute)
"""When values, GAE and advantages are computed: in every minibatch's loss (Brax's, MOCHA's) or
once per update."""


@dataclass
class PPOConfig:
    """MO-PPO hyperparameters; defaults are MOCHA's (docs/fidelity.md)."""

    gamma: float = 0.98
    """Discount factor."""
    gae_lambda: float = 0.95
    """GAE trace decay."""
    clip: float = 0.2
    """PPO ratio clip range ``[1 - clip, 1 + clip]``."""
    entropy_coef: float = 0.01
    """Weight of the entropy bonus subtracted from the loss."""
    value_coef: float = 0.25
    """Weight of the value loss (mean squared error over objectives and samples; Brax's 0.5 * 0.5)."""
    learning_rate: float = 5e-6
    """Adam learning rate, shared by actor and critic (constant)."""
    adam_eps: float = 1e-8
    """Adam's epsilon (optax's default, as in Brax PPO)."""
    max_grad_norm: float = 1.0
    """Global gradient-norm clip over actor and critic parameters together."""
    epochs: int = 4
    """Passes over the rollout batch per update."""
    minibatches: int = 8
    """Minibatches per pass (see ``minibatch_mode``)."""
    advantage_norm: AdvantageNorm = "per_design"
    """Advantages normalised per objective within each design group (per_design), or over the (mini)batch."""
    minibatch_mode: MinibatchMode = "stratified"
    """contexts: whole contexts per minibatch; stratified: a share of every context's trajectories."""
    advantage: AdvantageEstimator = "brax"
    """Policy advantage: brax (Brax PPO's compute_gae: r + gamma vs' - V, a truncated step 0) or gae (GAE_t, bootstrapped)."""
    recompute: Recompute = "minibatch"
    """Values, GAE, advantages: in every minibatch with the current critic and normaliser (Brax's), or once per update."""

    def __post_init__(self) -> None:
        check_choices(self)


class MOPPO:
    """Multi-objective PPO for an actor-critic pair of either architecture.

    Owns one Adam optimiser over actor and critic parameters and a ``torch.Generator`` on
    ``device`` for action noise, minibatch shuffles and entropy samples; ``state_dict``
    holds networks, optimiser and generator together.

    ``normalizer``: the running observation normaliser the collector acts with. With
    ``cfg.recompute == "minibatch"`` the loss normalises the stored raw observations with it, as
    it stands after the rollout's update (none: observations enter the networks as they are).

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
        actor: Actor,
        critic: Critic,
        cfg: PPOConfig,
        M: int,
        K: int,
        C: int,
        device: torch.device | str,
        seed: int = 0,
        reduce_gradients: Callable[[Sequence[Tensor]], None] | None = None,
        trajectory_length: int | None = None,
        *,
        normalizer: RunningMeanStd | None = None,
        cuda_graph: bool = False,
        compile_loss: bool = False,
        fused_adam: bool = False,
    ) -> None:
        self.actor, self.critic, self.cfg, self.normalizer = actor, critic, cfg, normalizer
        self.cuda_graph, self.fused_adam = cuda_graph, fused_adam
        self.trajectory_length = trajectory_length
        self.reduce_gradients = reduce_gradients
        self.M, self.K, self.C = M, K, C
        self.G, self.N = M * K, M * K * C
        self.n_obj = critic.n_obj
        self.params = [*actor.parameters(), *critic.parameters()]
        self.device = torch.device(device)
        if cuda_graph and (self.device.type != "cuda" or reduce_gradients is not None):
            raise ValueError("speed.update_cuda_graph needs one GPU: it is not available on the CPU or with "
                             "data-parallel training; leave it off there")
        # A captured Adam step reads its step count from the device: capturable.
        self.optimizer = torch.optim.Adam(self.params, lr=cfg.learning_rate, eps=cfg.adam_eps,
                                          capturable=cuda_graph, fused=fused_adam)
        self.generator = torch.Generator(device=self.device).manual_seed(seed)
        self.layout = MinibatchLayout(cfg.minibatch_mode, cfg.minibatches, self.G, self.generator)
        self.groups = torch.arange(self.G, device=self.device) // K  # each context's design
        self.steps = trajectory_length  # of a trajectory; `prepare` sets it from the rollout if None
        self._rollout_params: tuple[Any, Any] | None = None  # (actor P, critic Q) for all G
        self._graph: GraphedStep | None = None
        # fullgraph: a graph break could hide a host sync; shapes are fixed by the run's sizes.
        self._step_loss = torch.compile(self.minibatch_loss, fullgraph=True) if compile_loss else self.minibatch_loss

    # --- acting ----------------------------------------------------------------------------

    @torch.no_grad()
    def begin_rollout(self, contexts: Tensor) -> None:
        """Generate actor and critic parameters for ``contexts [G, ctx_dim]``, once per rollout."""
        self._check_contexts(contexts)
        self._rollout_params = (self.actor.acting_params(contexts), self.critic.acting_params(contexts))

    def rollout_params(self) -> tuple[Any, Any]:
        """The actor's and critic's parameters generated by the last ``begin_rollout``."""
        return self._cached()

    @property
    def action_noise_shape(self) -> tuple[int, int, int]:
        return self.G, self.C, self.actor.action_dim

    def action_noise(self, out: Tensor | None = None) -> Tensor:
        """The standard normal draw ``[G, C, A]`` that one ``sample`` uses, from this algorithm's
        generator (a rollout may draw its steps' noise ahead: ``sample(obs, noise=)``)."""
        return torch.randn(self.action_noise_shape, device=self.device, generator=self.generator, out=out)

    @torch.no_grad()
    def sample(self, obs: Tensor, noise: Tensor | None = None) -> tuple[Tensor, Tensor, Tensor]:
        """Sample for ``obs [N, obs_dim]``: ``(tanh(u) [N, A], u [N, A], log_prob [N])``.
        ``noise``: this step's ``action_noise()`` drawn ahead."""
        loc, scale = self.actor.dist_params(self._cached()[0], self._group(obs))  # [G, C, A] each
        u = distributions.sample(loc, scale, self.generator, noise)
        log_prob = distributions.log_prob(loc, scale, u)  # [G, C]
        return torch.tanh(u).flatten(0, 1), u.flatten(0, 1), log_prob.flatten(0, 1)

    @torch.no_grad()
    def value(self, obs: Tensor) -> Tensor:
        """Vector values ``[N, n_obj]`` for ``obs [N, obs_dim]`` (e.g. bootstrap or final obs)."""
        return self.critic.values(self._cached()[1], self._group(obs)).flatten(0, 1)

    @torch.no_grad()
    def rollout_values(self, obs: Tensor) -> Tensor:
        """Vector values ``[T, N, n_obj]`` of a whole rollout's observations ``[T, N, obs_dim]``.

        One pass per context over its ``T*C`` samples: the generated critic weights are read
        once, where a ``value`` call per step reads them ``T`` times (acting is bound by that
        traffic, docs/performance.md).
        """
        if obs.dim() != 3 or obs.shape[1] != self.N:
            raise ValueError(f"obs: expected shape [T, N = M*K*C = {self.N}, obs_dim], got {tuple(obs.shape)}")
        grouped = to_contexts(obs, self.G)  # [G, T*C, obs_dim]
        return from_contexts(self.critic.values(self._cached()[1], grouped), obs.shape[0])

    # --- update ----------------------------------------------------------------------------

    @torch.no_grad()
    def prepare(self, storage: RolloutStorage, contexts: Tensor) -> PPOBatch:
        """The rollout regrouped per context; with ``recompute == "update"``, also its advantages
        (vector GAE from the rollout's values, normalised, scalarised) and value targets."""
        self._check_contexts(contexts)
        if storage.N != self.N:
            raise ValueError(f"storage holds N={storage.N} worlds, expected M*K*C = {self.N}")
        valid = storage.valid  # [T, N]
        self.steps = self.trajectory_length or storage.T  # one trajectory per world's rollout if not given

        def grouped(x: Tensor) -> Tensor:  # [T, N, ...] -> [G, C*T, ...], invalid entries 0
            return to_contexts(torch.where(valid.view(*valid.shape, *[1] * (x.dim() - 2)), x, 0), self.G)

        common = dict(contexts=contexts, groups=self.groups, u=grouped(storage.u), log_prob=grouped(storage.log_prob),
                      valid=to_contexts(valid, self.G))
        transitions = dict(rewards=grouped(storage.rewards), terminated=to_contexts(storage.terminated, self.G),
                           truncated=to_contexts(storage.truncated, self.G))
        if self.cfg.recompute == "minibatch":
            return PPOBatch(obs=grouped(storage.raw_obs), next_obs=grouped(storage.final_obs), **common, **transitions)
        advantages, returns = self.advantages(PPOBatch(obs=grouped(storage.obs), **common, **transitions),
                                              grouped(storage.values), grouped(storage.next_values))
        return PPOBatch(obs=grouped(storage.obs), advantages=advantages, returns=returns, **common)

    def advantages(self, batch: PPOBatch, values: Tensor, next_values: Tensor) -> tuple[Tensor, Tensor]:
        """Scalarised advantages ``[G, S]`` and vector value targets ``[G, S, n_obj]`` of ``batch``'s
        transitions (trajectories of ``steps`` steps, set by ``prepare``), from ``values`` and
        ``next_values [G, S, n_obj]``: vector GAE (``cfg.advantage``), normalised per objective
        within each design group (``cfg.advantage_norm``), scalarised with each context's ``w``."""
        cfg, L = self.cfg, self.steps
        if L is None:
            raise RuntimeError("the trajectory length is not known: give MOPPO trajectory_length, or prepare a batch first")
        adv, returns = vector_gae(*(trajectories(x, L) for x in (batch.rewards, values, next_values, batch.terminated,
                                                                 batch.truncated)),
                                  cfg.gamma, cfg.gae_lambda, cfg.advantage, valid=trajectories(batch.valid, L))
        adv, returns = adv.flatten(1, 2), returns.flatten(1, 2)
        per_design = cfg.advantage_norm == "per_design"
        groups = batch.groups if per_design else torch.zeros_like(batch.groups)
        adv = normalize_groups(adv, groups, self.M if per_design else 1, batch.valid)
        return scalarize(adv, batch.contexts[:, : self.n_obj]), returns

    def entropy_noise(self, shape: Sequence[int]) -> Tensor:
        """Standard normal noise of the minibatch's ``u`` shape for its entropy sample."""
        return torch.randn(tuple(shape), device=self.device, generator=self.generator)

    def minibatch_loss(self, mb: PPOBatch, noise: Tensor) -> tuple[PPOLoss, Tensor]:
        """The PPO loss of one gathered minibatch, with parameters regenerated with grad, and the
        explained variance ``[n_obj]`` of its values before the step.

        The entropy is Brax's estimate at a fresh reparameterised sample of the current policy,
        ``noise`` its ``N(0, 1)`` draw (``entropy_noise``).
        """
        recompute = self.cfg.recompute == "minibatch"
        obs = self._normalize(mb.obs) if recompute else mb.obs
        loc, scale = self.actor.dist_params(self.actor.make_params(mb.contexts), obs)
        critic_params = self.critic.make_params(mb.contexts)
        values = self.critic.values(critic_params, obs)
        if recompute:
            with torch.no_grad():
                next_values = self.critic.values(critic_params, self._normalize(mb.next_obs))
                advantages, returns = self.advantages(mb, values.detach(), next_values)
        else:
            advantages, returns = mb.advantages, mb.returns
        entropy = distributions.entropy(scale, distributions.sample(loc, scale, noise=noise))
        loss = ppo_loss(
            log_prob=distributions.log_prob(loc, scale, mb.u),
            old_log_prob=mb.log_prob,
            advantages=advantages,
            values=values,
            returns=returns,
            entropy=entropy,
            valid=mb.valid,
            clip=self.cfg.clip,
            value_coef=self.cfg.value_coef,
            entropy_coef=self.cfg.entropy_coef,
        )
        return loss, explained_variance(values.detach(), returns, mb.valid)

    def minibatch_step(self, mb: PPOBatch, noise: Tensor) -> Tensor:
        """One optimiser step on one minibatch; returns ``[len(METRICS) + n_obj]`` (no host sync)."""
        terms, explained = self._step_loss(mb, noise)
        self.optimizer.zero_grad(set_to_none=True)
        terms.loss.backward()
        if self.reduce_gradients is not None:  # e.g. averaged over data-parallel ranks
            self.reduce_gradients(self.params)
        grad_norm = torch.nn.utils.clip_grad_norm_(self.params, self.cfg.max_grad_norm)
        self.optimizer.step()
        return torch.cat([torch.stack([*terms, grad_norm]), explained]).detach()

    def update(self, storage: RolloutStorage, contexts: Tensor) -> dict[str, Tensor]:
        """``epochs`` passes of minibatch SGD over the rollout; returns metric tensors.

        Metrics (``PPOLoss`` fields and ``grad_norm``, the norm before clipping) are averaged
        over minibatches, and ``explained_variance [n_obj]`` (of each minibatch's values before
        its step) too, ignoring minibatches whose returns do not vary. Nothing is read back to
        the host. The rollout parameters are stale afterwards: call ``begin_rollout`` again
        before acting.
        """
        batch = self.prepare(storage, contexts)
        history: list[Tensor] = []  # one row per minibatch step
        for _ in range(self.cfg.epochs):
            for idx in self.layout.indices(batch.obs.shape[1], self.steps):
                noise = self.entropy_noise(self.layout.noise_shape(batch, idx))  # an input of the step, as a graph needs
                if self.cuda_graph:
                    self._graph = self._graph or GraphedStep(self.minibatch_step, self.layout.select, self.optimizer,
                                                             self.device)
                    history.append(self._graph.step(batch, idx, noise))
                else:
                    history.append(self.minibatch_step(self.layout.select(batch, idx), noise))
        self._rollout_params = None
        rows = torch.stack(history)
        means = rows[:, : len(METRICS)].mean(0).unbind()
        return dict(zip(METRICS, means)) | {"explained_variance": rows[:, len(METRICS):].nanmean(0)}

    # --- checkpoints -----------------------------------------------------------------------

    def state_dict(self) -> dict[str, Any]:
        """Actor, critic, optimiser (learning rate included) and generator state."""
        return {
            "actor": self.actor.state_dict(),
            "critic": self.critic.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "generator": self.generator.get_state(),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Restore what :meth:`state_dict` saved; call ``begin_rollout`` before acting."""
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        # capturable and fused follow this run's config, not the saved run's: a graph needs Adam's
        # step count on the device, an eager step on the CPU wants it off.
        saved, mine = state["optimizer"], {"capturable": self.cuda_graph, "fused": self.fused_adam}
        saved = {**saved, "param_groups": [{**g, **mine} for g in saved["param_groups"]]}
        step_a_copy(saved, self.params)
        self.optimizer.load_state_dict(saved)
        self.generator.set_state(state["generator"])
        self._rollout_params = None
        self._graph = None  # it holds the optimiser's old state tensors

    # --- helpers ---------------------------------------------------------------------------

    def _normalize(self, obs: Tensor) -> Tensor:
        return obs if self.normalizer is None else self.normalizer.normalize(obs)

    def _check_contexts(self, contexts: Tensor) -> None:
        if contexts.dim() != 2 or contexts.shape[0] != self.G:
            raise ValueError(
                f"contexts: expected shape [G = M*K = {self.G}, ctx_dim], got {tuple(contexts.shape)}"
            )

    def _cached(self) -> tuple[Any, Any]:
        if self._rollout_params is None:
            raise RuntimeError(
                "no rollout parameters: call begin_rollout(contexts) first (again after update "
                "or load_state_dict, which change the weights)"
            )
        return self._rollout_params

    def _group(self, obs: Tensor) -> Tensor:
        """``obs [N, obs_dim] -> [G, C, obs_dim]``."""
        if obs.dim() != 2 or obs.shape[0] != self.N:
            raise ValueError(f"obs: expected shape [N = M*K*C = {self.N}, obs_dim], got {tuple(obs.shape)}")
        return obs.unflatten(0, (self.G, self.C))
