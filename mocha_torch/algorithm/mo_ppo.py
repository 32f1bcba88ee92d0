"""Multi-objective PPO over a grid of contexts ``[w, d]``: acting, the loss and the update.

Worlds are laid out ``[M designs, K trade-offs, C trials]`` (docs/architecture.md). Actor and
critic parameters are generated once per context per rollout (``make_params``), and again,
with gradients, once per minibatch in the update (``PPOConfig.minibatch_mode``).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Any, Callable, Literal, NamedTuple, Sequence, get_args

import torch
from torch import Tensor

from mocha_torch.algorithm.normalization import normalize_per_design, scalarize
from mocha_torch.algorithm.sampling import world_contexts
from mocha_torch.algorithm.storage import RolloutStorage
from mocha_torch.checks import check_choices
from mocha_torch.networks import Actor, Critic, distributions

AdvantageNorm = Literal["per_design", "batch"]
ADVANTAGE_NORMS = get_args(AdvantageNorm)
"""``"per_design"``: MOCHA's normalisation within each design group; ``"batch"``: the ablation."""

MinibatchMode = Literal["contexts", "stratified"]
MINIBATCH_MODES = get_args(MinibatchMode)
"""``"contexts"``: each minibatch a set of whole contexts; ``"stratified"``: MOCHA's, every context
in every minibatch with the same random share of its trajectories."""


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
    """Advantages normalised per objective within each design group (per_design), or over the batch."""
    minibatch_mode: MinibatchMode = "stratified"
    """contexts: whole contexts per minibatch; stratified: a share of every context's trajectories."""

    def __post_init__(self) -> None:
        check_choices(self)


class PPOLoss(NamedTuple):
    """The loss and its terms, each a scalar tensor (only ``loss`` carries gradients)."""

    loss: Tensor
    """``policy_loss + value_coef * value_loss - entropy_coef * entropy``."""
    policy_loss: Tensor
    """Negated clipped surrogate, averaged over valid samples."""
    value_loss: Tensor
    """Squared error of vector values against vector returns, mean over objectives and samples."""
    entropy: Tensor
    """Mean entropy estimate."""
    approx_kl: Tensor
    """Mean of ``(ratio - 1) - log(ratio)``, an estimate of KL(old || new)."""
    clip_fraction: Tensor
    """Fraction of valid samples with ``|ratio - 1| > clip``."""


METRICS = (*PPOLoss._fields, "grad_norm")
"""Scalar metrics of ``MOPPO.update``, besides ``explained_variance [n_obj]``."""


class Minibatch(NamedTuple):
    """The samples of a set of whole contexts, ``[G_mb, T*C, ...]`` (fields as ``PPOBatch``)."""

    contexts: Tensor
    obs: Tensor
    u: Tensor
    log_prob: Tensor
    advantages: Tensor
    returns: Tensor
    valid: Tensor


@dataclass
class PPOBatch:
    """One rollout prepared for the update, per context: ``[G, T*C, ...]``.

    Invalid samples hold zeros (and ``valid`` False), so nothing non-finite reaches a network.
    """

    contexts: Tensor  # [G, ctx_dim]
    obs: Tensor  # [G, T*C, obs_dim]
    u: Tensor  # [G, T*C, A]
    log_prob: Tensor  # [G, T*C], of the rollout policy
    advantages: Tensor  # [G, T*C], normalised, then scalarised with the context's w
    returns: Tensor  # [G, T*C, n_obj]
    valid: Tensor  # [G, T*C] bool
    explained_variance: Tensor  # [n_obj], of the rollout values

    def select(self, idx: Tensor, out: Minibatch | None = None, dim: int = 0) -> Minibatch:
        """Contexts ``idx`` (``dim=0``), or samples ``idx`` of every context (``dim=1``), gathered
        on the device (into ``out``'s tensors if given)."""
        fields = [getattr(self, name) for name in Minibatch._fields]
        whole = [dim == 1 and name == "contexts" for name in Minibatch._fields]  # every context, as it is
        if out is None:
            return Minibatch(*(x if keep else x.index_select(dim, idx) for x, keep in zip(fields, whole)))
        for x, dst, keep in zip(fields, out, whole):
            dst.copy_(x) if keep else torch.index_select(x, dim, idx, out=dst)
        return out


def masked_mean(x: Tensor, valid: Tensor) -> Tensor:
    """Mean of ``x`` over the entries where ``valid`` (same shape, bool); 0 if there are none."""
    return torch.where(valid, x, 0.0).sum() / valid.sum().clamp_min(1)


def ppo_loss(
    log_prob: Tensor,
    old_log_prob: Tensor,
    advantages: Tensor,
    values: Tensor,
    returns: Tensor,
    entropy: Tensor,
    valid: Tensor,
    clip: float,
    value_coef: float,
    entropy_coef: float,
) -> PPOLoss:
    """Clipped PPO surrogate on scalar advantages plus the vector value loss, masked by ``valid``.

    ``log_prob, old_log_prob, advantages, entropy, valid: [...]``; ``values, returns:
    [..., n_obj]``. Invalid samples affect neither the loss nor its gradients, even where
    they hold NaN or inf.
    """
    log_ratio = torch.where(valid, log_prob - old_log_prob, 0.0)
    ratio = log_ratio.exp()
    surrogate = torch.minimum(ratio * advantages, ratio.clamp(1 - clip, 1 + clip) * advantages)
    policy_loss = -masked_mean(surrogate, valid)
    error = torch.where(valid.unsqueeze(-1), values - returns, 0.0)  # masked before squaring
    value_loss = masked_mean(error.square().mean(-1), valid)
    mean_entropy = masked_mean(entropy, valid)
    with torch.no_grad():
        approx_kl = masked_mean((ratio - 1) - log_ratio, valid)
        clip_fraction = masked_mean(((ratio - 1).abs() > clip).to(ratio.dtype), valid)
    loss = policy_loss + value_coef * value_loss - entropy_coef * mean_entropy
    return PPOLoss(loss, policy_loss, value_loss, mean_entropy, approx_kl, clip_fraction)


def normalize_advantages(adv: Tensor, valid: Tensor, M: int, mode: str) -> Tensor:
    """Normalise ``adv [T, N, n_obj]`` per objective over valid entries (``valid [T, N]``).

    ``"per_design"``: within each of the ``M`` design groups; ``"batch"``: over all worlds.
    Invalid entries come out as 0.
    """
    if mode not in ADVANTAGE_NORMS:
        raise ValueError(f"unknown advantage_norm {mode!r}; valid: {', '.join(ADVANTAGE_NORMS)}")
    return normalize_per_design(adv, M if mode == "per_design" else 1, mask=valid)


def explained_variance(values: Tensor, returns: Tensor, valid: Tensor) -> Tensor:
    """``1 - Var(returns - values) / Var(returns)`` per objective over valid entries: ``[n_obj]``.

    ``values, returns: [..., n_obj]``, ``valid: [...]``; NaN where the returns do not vary.
    """
    keep = valid.unsqueeze(-1).flatten(0, -2)  # [B, 1]
    count = keep.sum().clamp_min(1)

    def variance(x: Tensor) -> Tensor:  # [..., n_obj] -> [n_obj]
        x = x.flatten(0, -2)
        mean = torch.where(keep, x, 0.0).sum(0) / count
        return torch.where(keep, x - mean, 0.0).square().sum(0) / count

    var_returns = variance(returns)
    return torch.where(var_returns > 0, 1 - variance(returns - values) / var_returns, torch.nan)


def to_contexts(x: Tensor, G: int) -> Tensor:
    """Regroup ``x [T, N, ...]`` into ``[G, T*C, ...]``: each context's samples together."""
    return x.unflatten(1, (G, -1)).transpose(0, 1).flatten(1, 2)


def from_contexts(x: Tensor, T: int) -> Tensor:
    """The inverse of ``to_contexts``: ``x [G, T*C, ...]`` back to ``[T, N, ...]``."""
    return x.unflatten(1, (T, -1)).transpose(0, 1).flatten(1, 2)


class MOPPO:
    """Multi-objective PPO for an actor-critic pair of either architecture.

    Owns one Adam optimiser over actor and critic parameters and a ``torch.Generator`` on
    ``device`` for action noise, minibatch shuffles and entropy samples; ``state_dict``
    holds networks, optimiser and generator together.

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
        cuda_graph: bool = False,
        compile_loss: bool = False,
        fused_adam: bool = False,
    ) -> None:
        self.actor, self.critic, self.cfg = actor, critic, cfg
        self.cuda_graph, self.fused_adam = cuda_graph, fused_adam
        self.trajectory_length = trajectory_length
        self.reduce_gradients = reduce_gradients
        self.M, self.K, self.C = M, K, C
        self.G, self.N = M * K, M * K * C
        if cfg.minibatch_mode == "contexts" and self.G % cfg.minibatches != 0:
            raise ValueError(
                f"minibatches={cfg.minibatches} does not divide the G = M*K = {self.G} contexts; "
                "each minibatch must hold the same number of whole contexts"
            )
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
        self._rollout_params: tuple[Any, Any] | None = None  # (actor P, critic Q) for all G
        self._graph: _GraphedStep | None = None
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
        """Vector GAE, advantage normalisation and scalarisation, regrouped per context."""
        self._check_contexts(contexts)
        if storage.N != self.N:
            raise ValueError(f"storage holds N={storage.N} worlds, expected M*K*C = {self.N}")
        valid = storage.valid  # [T, N]
        keep = valid.unsqueeze(-1)  # [T, N, 1]
        adv, returns = storage.compute_gae(self.cfg.gamma, self.cfg.gae_lambda, self.trajectory_length)  # [T, N, n_obj]
        adv = normalize_advantages(adv, valid, self.M, self.cfg.advantage_norm)
        w_world = world_contexts(contexts[:, : self.n_obj], self.C)  # [N, n_obj]
        G = self.G
        return PPOBatch(
            contexts=contexts,
            obs=to_contexts(torch.where(keep, storage.obs, 0.0), G),
            u=to_contexts(torch.where(keep, storage.u, 0.0), G),
            log_prob=to_contexts(torch.where(valid, storage.log_prob, 0.0), G),
            advantages=to_contexts(scalarize(adv, w_world), G),
            returns=to_contexts(returns, G),
            valid=to_contexts(valid, G),
            explained_variance=explained_variance(torch.where(keep, storage.values, 0.0), returns, valid),
        )

    def minibatch_indices(self, samples: int) -> Tensor:
        """A fresh shuffle into ``minibatches`` rows, for ``samples`` (``T * C``) per context.

        Contexts mode: the ``G`` contexts, ``[minibatches, G // minibatches]``. Stratified mode:
        sample positions within every context ``[minibatches, S]``, whole trajectories of
        ``trajectory_length`` steps (one shuffle of the ``T / L * C`` trajectories, the same for
        every context; a context's sample ``t * C + c`` is step ``t`` of world ``c``).
        """
        mb = self.cfg.minibatches
        if self.cfg.minibatch_mode == "contexts":
            return torch.randperm(self.G, generator=self.generator, device=self.device).view(mb, -1)
        T = samples // self.C
        L = self.trajectory_length or T
        n = (T // L) * self.C  # trajectories per context
        if n % mb:
            raise ValueError(f"minibatches={mb} does not divide the {n} trajectories of each context "
                             f"(stratified minibatches: rollouts per update x C)")
        traj = torch.randperm(n, generator=self.generator, device=self.device).view(mb, -1, 1)  # [mb, n / mb, 1]
        steps = (traj // self.C) * L + torch.arange(L, device=self.device)  # [mb, n / mb, L]
        return (steps * self.C + traj % self.C).flatten(1)

    def select(self, batch: PPOBatch, idx: Tensor, out: Minibatch | None = None) -> Minibatch:
        """Minibatch row ``idx`` of ``minibatch_indices``, gathered from ``batch``."""
        return batch.select(idx, out, dim=0 if self.cfg.minibatch_mode == "contexts" else 1)

    def _noise_shape(self, batch: PPOBatch, idx: Tensor) -> tuple[int, ...]:
        """The entropy sample's shape for minibatch ``idx`` (its ``u``'s)."""
        if self.cfg.minibatch_mode == "contexts":
            return (len(idx), *batch.u.shape[1:])
        return (batch.u.shape[0], len(idx), batch.u.shape[2])

    def entropy_noise(self, shape: Sequence[int]) -> Tensor:
        """Standard normal noise of the minibatch's ``u`` shape for its entropy sample."""
        return torch.randn(tuple(shape), device=self.device, generator=self.generator)

    def minibatch_loss(self, mb: Minibatch, noise: Tensor) -> PPOLoss:
        """The PPO loss of one gathered minibatch, with parameters regenerated with grad.

        The entropy is Brax's estimate at a fresh reparameterised sample of the current policy,
        ``noise`` its ``N(0, 1)`` draw (``entropy_noise``).
        """
        loc, scale = self.actor.dist_params(self.actor.make_params(mb.contexts), mb.obs)
        entropy = distributions.entropy(scale, distributions.sample(loc, scale, noise=noise))
        return ppo_loss(
            log_prob=distributions.log_prob(loc, scale, mb.u),
            old_log_prob=mb.log_prob,
            advantages=mb.advantages,
            values=self.critic.values(self.critic.make_params(mb.contexts), mb.obs),
            returns=mb.returns,
            entropy=entropy,
            valid=mb.valid,
            clip=self.cfg.clip,
            value_coef=self.cfg.value_coef,
            entropy_coef=self.cfg.entropy_coef,
        )

    def minibatch_step(self, mb: Minibatch, noise: Tensor) -> Tensor:
        """One optimiser step on one minibatch; returns ``[len(METRICS)]`` (no host sync)."""
        terms = self._step_loss(mb, noise)
        self.optimizer.zero_grad(set_to_none=True)
        terms.loss.backward()
        if self.reduce_gradients is not None:  # e.g. averaged over data-parallel ranks
            self.reduce_gradients(self.params)
        grad_norm = torch.nn.utils.clip_grad_norm_(self.params, self.cfg.max_grad_norm)
        self.optimizer.step()
        return torch.stack([*terms, grad_norm]).detach()

    def update(self, storage: RolloutStorage, contexts: Tensor) -> dict[str, Tensor]:
        """``epochs`` passes of minibatch SGD over the rollout; returns metric tensors.

        Metrics (``PPOLoss`` fields and ``grad_norm``, the norm before clipping) are averaged
        over minibatches; ``explained_variance [n_obj]`` is of the rollout values. Nothing is
        read back to the host. The rollout parameters are stale afterwards: call
        ``begin_rollout`` again before acting.
        """
        batch = self.prepare(storage, contexts)
        history: list[Tensor] = []  # one [len(METRICS)] row per minibatch step
        for _ in range(self.cfg.epochs):
            for idx in self.minibatch_indices(batch.obs.shape[1]):
                noise = self.entropy_noise(self._noise_shape(batch, idx))  # an input of the step, as a graph needs
                if self.cuda_graph:
                    self._graph = self._graph or _GraphedStep(self)
                    history.append(self._graph.step(batch, idx, noise))
                else:
                    history.append(self.minibatch_step(self.select(batch, idx), noise))
        self._rollout_params = None
        means = torch.stack(history).mean(0).unbind()
        return dict(zip(METRICS, means)) | {"explained_variance": batch.explained_variance}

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
        _step_a_copy(saved, self.params)
        self.optimizer.load_state_dict(saved)
        self.generator.set_state(state["generator"])
        self._rollout_params = None
        self._graph = None  # it holds the optimiser's old state tensors

    # --- helpers ---------------------------------------------------------------------------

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


def on_side_stream(device: torch.device, fn, *args):
    """``fn(*args)`` on a fresh CUDA stream, ordered after and before the current stream's work:
    the warm-up a CUDA graph capture needs (libraries initialise per stream)."""
    side = torch.cuda.Stream(device)
    side.wait_stream(torch.cuda.current_stream(device))
    with torch.cuda.stream(side):
        out = fn(*args)
    torch.cuda.current_stream(device).wait_stream(side)
    return out


class _GraphedStep:
    """``MOPPO.minibatch_step`` captured once in a CUDA graph, then replayed per minibatch.

    The first ``WARMUP`` steps run eagerly on a side stream (they are real steps: cuBLAS,
    autograd and Adam's state initialise there, as graph capture requires); the next step is
    captured on static input tensors, and every step from then on copies its minibatch and
    noise into them and replays. Replays perform the same kernels as an eager step.
    """

    WARMUP = 3

    def __init__(self, ppo: MOPPO) -> None:
        self.ppo, self.warmed = ppo, 0
        self.graph: torch.cuda.CUDAGraph | None = None
        self.static: Minibatch | None = None
        self.noise = self.metrics = None

    def step(self, batch: PPOBatch, idx: Tensor, noise: Tensor) -> Tensor:
        ppo = self.ppo
        if self.warmed < self.WARMUP:
            self.warmed += 1
            return on_side_stream(ppo.device, ppo.minibatch_step, ppo.select(batch, idx), noise)
        if self.graph is None:
            self.static, self.noise = ppo.select(batch, idx), noise.clone()
            ppo.optimizer.zero_grad(set_to_none=True)  # gradients are allocated inside the graph
            self.graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(self.graph):
                self.metrics = ppo.minibatch_step(self.static, self.noise)
        ppo.select(batch, idx, out=self.static)
        self.noise.copy_(noise)
        self.graph.replay()
        return self.metrics.clone()


def _step_a_copy(optimizer_state: dict[str, Any], params) -> None:
    """One zero-gradient Adam step of copies of `params` from `optimizer_state`: a damaged state
    (moments of other shapes, missing entries) fails here, when it is loaded, not in an update."""
    copies = [p.detach().clone().requires_grad_() for p in params]
    trial = torch.optim.Adam(copies)
    trial.load_state_dict(copy.deepcopy(optimizer_state))  # the step changes the moments in place
    for p in copies:
        p.grad = torch.zeros_like(p)
    trial.step()
