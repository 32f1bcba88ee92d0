"""The rollout regrouped per context for the update, and its minibatches.

A context's ``S = C * T`` samples are laid out trajectory by trajectory: world ``c``'s step ``t`` is
sample ``c * T + t``, so with unrolls of ``L`` steps sample ``j * L + l`` is step ``l`` of
trajectory ``j`` (world ``j // (T / L)``, unroll ``j % (T / L)``), MOCHA's order.
"""

from __future__ import annotations

from typing import Literal, NamedTuple, Sequence, get_args

import torch
from torch import Tensor

MinibatchMode = Literal["contexts", "stratified"]
MINIBATCH_MODES = get_args(MinibatchMode)
"""``"contexts"``: each minibatch a set of whole contexts; ``"stratified"``: MOCHA's, every context
in every minibatch with the same random share of its trajectories."""


def to_contexts(x: Tensor, G: int) -> Tensor:
    """Regroup ``x [T, N, ...]`` into ``[G, C*T, ...]``: each context's samples together, in
    trajectory order (``c * T + t``)."""
    return x.unflatten(1, (G, -1)).movedim(0, 2).flatten(1, 2)


def from_contexts(x: Tensor, T: int) -> Tensor:
    """The inverse of ``to_contexts``: ``x [G, C*T, ...]`` back to ``[T, N, ...]``."""
    return x.unflatten(1, (-1, T)).movedim(2, 0).flatten(1, 2)


def trajectories(x: Tensor, L: int) -> Tensor:
    """``x [G, S, ...]`` as trajectories of ``L`` steps, ``[G, S / L, L, ...]`` (a view)."""
    return x.unflatten(1, (-1, L))


class PPOBatch(NamedTuple):
    """One rollout prepared for the update (``[G, S, ...]``), or a minibatch gathered from it.

    Invalid samples hold zeros (and ``valid`` False), so nothing non-finite reaches a network.
    Which of the optional fields are set depends on when advantages are computed
    (``PPOConfig.recompute``): in every minibatch (the raw transitions) or once per update
    (``advantages`` and ``returns``).
    """

    contexts: Tensor  # [G, ctx_dim]
    groups: Tensor  # [G] long: each context's design group
    obs: Tensor  # [G, S, obs_dim]: raw if advantages are recomputed per minibatch, else normalised
    u: Tensor  # [G, S, A]
    log_prob: Tensor  # [G, S], of the rollout policy
    valid: Tensor  # [G, S] bool
    next_obs: Tensor | None = None  # [G, S, obs_dim] raw: the transition's true next observation
    rewards: Tensor | None = None  # [G, S, n_obj]
    terminated: Tensor | None = None  # [G, S] bool
    truncated: Tensor | None = None  # [G, S] bool
    advantages: Tensor | None = None  # [G, S], normalised, then scalarised with the context's w
    returns: Tensor | None = None  # [G, S, n_obj]


PER_CONTEXT = ("contexts", "groups")
"""The fields with one row per context, not per sample."""


def select(batch: PPOBatch, idx: Tensor, dim: int, out: PPOBatch | None = None) -> PPOBatch:
    """Contexts ``idx`` (``dim=0``), or samples ``idx [S, n]`` of every context (``dim=1``: seed
    ``s``'s row for each of its contexts, the batch's ``S*G`` contexts seed-major), gathered on the
    device (into ``out``'s tensors if given)."""
    picked = []
    for name, x in zip(PPOBatch._fields, batch):
        whole = x is None or (dim == 1 and name in PER_CONTEXT)  # every context, as it is
        if out is None:
            picked.append(x if whole else _gather(x, idx, dim))
        elif x is not None:
            dst = getattr(out, name)
            dst.copy_(x) if whole else _gather(x, idx, dim, dst)
    return out if out is not None else PPOBatch(*picked)


def _gather(x: Tensor, idx: Tensor, dim: int, out: Tensor | None = None) -> Tensor:
    if dim == 0:
        return torch.index_select(x, 0, idx, out=out)
    S, n = idx.shape
    per_seed = x.unflatten(0, (S, -1))  # [S, G, samples, ...]
    index = idx.view(S, 1, n, *[1] * (x.dim() - 2))
    if out is None:
        return torch.take_along_dim(per_seed, index, dim=2).flatten(0, 1)
    torch.take_along_dim(per_seed, index, dim=2, out=out.unflatten(0, (S, -1)))
    return out


class MinibatchLayout:
    """Which samples each minibatch holds, drawn afresh every pass: each seed's from its own
    generator, as that seed alone draws them (``generators``, one per seed; the batch's ``S*G``
    contexts seed-major, ``G`` per seed)."""

    def __init__(self, mode: str, minibatches: int, G: int, generators: Sequence[torch.Generator]) -> None:
        if mode not in MINIBATCH_MODES:
            raise ValueError(f"unknown minibatch_mode {mode!r}; valid: {', '.join(MINIBATCH_MODES)}")
        if mode == "contexts" and G % minibatches != 0:
            raise ValueError(
                f"minibatches={minibatches} does not divide the G = M*K = {G} contexts; "
                "each minibatch must hold the same number of whole contexts"
            )
        self.mode, self.minibatches, self.G = mode, minibatches, G
        self.generators = generators

    @property
    def dim(self) -> int:
        """The dimension minibatches select along: contexts (0) or samples (1)."""
        return 0 if self.mode == "contexts" else 1

    def indices(self, samples: int, L: int) -> Tensor:
        """A fresh shuffle into ``minibatches`` rows, for ``samples`` (``C * T``) per context in
        trajectories of ``L`` steps.

        Contexts mode: each seed's ``G`` contexts shuffled, ``[minibatches, S * G // minibatches]``
        (each row seed-major: every seed's share of it). Stratified mode: whole trajectories of every
        context, ``[minibatches, S, samples // minibatches]``: per seed one shuffle of the
        ``C * T / L`` trajectories, the same for each of its contexts.
        """
        mb = self.minibatches
        if self.mode == "contexts":
            return torch.cat([torch.randperm(self.G, generator=g, device=g.device).view(mb, -1) + s * self.G
                              for s, g in enumerate(self.generators)], dim=1)
        n = samples // L  # trajectories per context
        if n % mb:
            raise ValueError(f"minibatches={mb} does not divide the {n} trajectories of each context "
                             f"(stratified minibatches: rollouts per update x C)")

        def trajectories(g: torch.Generator) -> Tensor:  # [mb, samples / mb]
            traj = torch.randperm(n, generator=g, device=g.device).view(mb, -1, 1)  # [mb, n / mb, 1]
            return (traj * L + torch.arange(L, device=g.device)).flatten(1)

        return torch.stack([trajectories(g) for g in self.generators], dim=1)

    def select(self, batch: PPOBatch, idx: Tensor, out: PPOBatch | None = None) -> PPOBatch:
        """Minibatch row ``idx`` of ``indices``, gathered from ``batch``."""
        return select(batch, idx, self.dim, out)

    def noise_shape(self, batch: PPOBatch, idx: Tensor) -> tuple[int, ...]:
        """The shape of the minibatch ``idx``'s ``u``."""
        if self.mode == "contexts":
            return (len(idx), *batch.u.shape[1:])
        return (batch.u.shape[0], idx.shape[-1], batch.u.shape[2])
