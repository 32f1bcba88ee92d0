"""The update's minibatch step captured once in a CUDA graph and replayed (``speed.update_cuda_graph``),
and the checks a restored optimiser state passes before an update uses it."""

from __future__ import annotations

import copy
from typing import Any, Callable

import torch
from torch import Tensor

from mocha_torch.algorithm.batch import PPOBatch


def on_side_stream(device: torch.device, fn, *args):
    """``fn(*args)`` on a fresh CUDA stream, ordered after and before the current stream's work:
    the warm-up a CUDA graph capture needs (libraries initialise per stream)."""
    side = torch.cuda.Stream(device)
    side.wait_stream(torch.cuda.current_stream(device))
    with torch.cuda.stream(side):
        out = fn(*args)
    torch.cuda.current_stream(device).wait_stream(side)
    return out


class GraphedStep:
    """``step(minibatch, noise) -> metrics`` captured once in a CUDA graph, then replayed per minibatch.

    The first ``WARMUP`` steps run eagerly on a side stream (they are real steps: cuBLAS,
    autograd and Adam's state initialise there, as graph capture requires); the next step is
    captured on static input tensors, and every step from then on copies its minibatch and
    noise into them and replays. Replays perform the same kernels as an eager step.
    """

    WARMUP = 3

    def __init__(self, step: Callable[[PPOBatch, Tensor], Tensor], select, optimizer: torch.optim.Optimizer,
                 device: torch.device) -> None:
        self.run_step, self.select, self.optimizer, self.device = step, select, optimizer, device
        self.warmed = 0
        self.graph: torch.cuda.CUDAGraph | None = None
        self.static: PPOBatch | None = None
        self.noise = self.metrics = None

    def step(self, batch: PPOBatch, idx: Tensor, noise: Tensor) -> Tensor:
        if self.warmed < self.WARMUP:
            self.warmed += 1
            return on_side_stream(self.device, self.run_step, self.select(batch, idx), noise)
        if self.graph is None:
            self.static, self.noise = self.select(batch, idx), noise.clone()
            self.optimizer.zero_grad(set_to_none=True)  # gradients are allocated inside the graph
            self.graph = torch.cuda.CUDAGraph()
            with torch.cuda.graph(self.graph):
                self.metrics = self.run_step(self.static, self.noise)
        self.select(batch, idx, out=self.static)
        self.noise.copy_(noise)
        self.graph.replay()
        return self.metrics.clone()


def step_a_copy(optimizer_state: dict[str, Any], params) -> None:
    """One zero-gradient Adam step of copies of `params` from `optimizer_state`: a damaged state
    (moments of other shapes, missing entries) fails here, when it is loaded, not in an update."""
    copies = [p.detach().clone().requires_grad_() for p in params]
    trial = torch.optim.Adam(copies)
    trial.load_state_dict(copy.deepcopy(optimizer_state))  # the step changes the moments in place
    for p in copies:
        p.grad = torch.zeros_like(p)
    trial.step()
