"""Stacked seeds: the networks of `S` seeds as one, every weight with a leading seed axis `[S, ...]`.

A stacked network is the lone network's module with each `nn.Linear` replaced by a
`StackedLinear` (`weight [S, out, in]`, `bias [S, out]`: one batched product over the seeds) and
its context statistics (the MDMLP's) by those of `S` seeds, under the same names: seed `s`'s
slice of every entry of its state dict is the lone network's entry (`seed_state`). Its contexts
are `[S*G, ctx]`, seed-major; the MDH's encoder and head run per seed (`[S, G, ...]`), its
generated base networks over all `S*G` contexts at once (`functional.apply_base`), and the MDMLP's
layers per seed over the `G*B` samples of its contexts.
"""

from __future__ import annotations

from typing import Sequence

import torch
from torch import Tensor, nn

from mocha_torch.networks.functional import linear
from mocha_torch.networks.normalizer import RunningMeanStd


class StackedLinear(nn.Module):
    """`S` linear layers of one shape: `x [S, B, in] -> [S, B, out]`, seed `s`'s rows by its own weights.

    `weight` is `[S, out, in]`, as `nn.Linear`'s with a seed axis, stored transposed (`weight.mT` is
    contiguous): the product reads `weight.mT`, and `bmm`'s gradient of it then comes out in the
    weight's own layout and is kept as it is. A contiguous weight had its gradient copied into its
    layout, transposing, at every backward pass (docs/performance.md).
    """

    def __init__(self, seeds: int, in_features: int, out_features: int, device=None, dtype=None) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(seeds, in_features, out_features, device=device, dtype=dtype).mT)
        self.bias = nn.Parameter(torch.empty(seeds, out_features, device=device, dtype=dtype))

    def forward(self, x: Tensor) -> Tensor:
        return linear(x, self.weight, self.bias)


def in_memory_order(x: Tensor) -> Tensor:
    """A view of dense `x` with its dimensions permuted into the order of its memory (a stacked
    weight and its gradient are stored transposed), so that it flattens without a copy; the seed
    axis, outermost in memory, stays first."""
    order = sorted(range(x.dim()), key=lambda d: -x.stride(d))
    return x.permute(order)


def by_seed(x: Tensor, seeds: int | None) -> Tensor:
    """`x [S*G, ...]` as `[S, G, ...]` (a view); without stacked seeds (`seeds` None) `x` itself."""
    return x if seeds is None else x.unflatten(0, (seeds, -1))


def stack_networks(pairs: Sequence[tuple[nn.Module, nn.Module]]) -> tuple[nn.Module, nn.Module]:
    """The `(actor, critic)` of `S = len(pairs)` seeds as one stacked pair: seed `s`'s weights and
    statistics are those of `pairs[s]`. The stacked pair is `pairs[0]`'s modules, converted in place
    (pass networks built for this); a context normaliser the actor and critic share stays shared."""
    S = len(pairs)
    states = [stack_states([pair[i].state_dict() for pair in pairs]) for i in (0, 1)]
    converted: dict[int, nn.Module] = {}
    for network, state in zip(pairs[0], states):
        _stack_layers(network, S, converted)
        network.seeds = S
        network.load_state_dict(state)
    return pairs[0]


def _stack_layers(module: nn.Module, seeds: int, converted: dict[int, nn.Module]) -> None:
    """Replace every `nn.Linear` and `RunningMeanStd` under `module` by its stacked form (once per
    module object: `converted` maps the ones already replaced)."""
    for name, child in module.named_children():
        if id(child) not in converted:
            if isinstance(child, nn.Linear):
                w = child.weight
                converted[id(child)] = StackedLinear(seeds, child.in_features, child.out_features, w.device, w.dtype)
            elif isinstance(child, RunningMeanStd):
                converted[id(child)] = RunningMeanStd(child.mean.shape[-1], child.clip, seeds).to(child.mean.device)
            else:
                _stack_layers(child, seeds, converted)
                continue
        setattr(module, name, converted[id(child)])


def stack_states(states: Sequence[dict[str, Tensor]]) -> dict[str, Tensor]:
    """The state dict of stacked seeds from each seed's lone state dict (same keys)."""
    return {key: torch.stack([state[key] for state in states]) for key in states[0]}


def seed_state(module: nn.Module, s: int) -> dict[str, Tensor]:
    """Seed `s`'s state dict of `module` as the lone module holds it (copies); a module without
    stacked seeds has only seed 0: its own state dict."""
    state = module.state_dict()
    if getattr(module, "seeds", None) is None:
        if s != 0:
            raise IndexError(f"a network of one seed has no seed {s}")
        return state
    return {key: value[s].clone() for key, value in state.items()}


def load_seed_states(module: nn.Module, states: Sequence[dict[str, Tensor]]) -> None:
    """Load each seed's lone state dict into `module` (stacked, or of one seed)."""
    if getattr(module, "seeds", None) is None:
        if len(states) != 1:
            raise ValueError(f"a network of one seed takes one state, got {len(states)}")
        module.load_state_dict(states[0])
    else:
        module.load_state_dict(stack_states(states))
