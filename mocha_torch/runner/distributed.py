"""Data-parallel training over several processes with ``torch.distributed`` (docs/distributed.md).

``torchrun --nproc-per-node R -m mocha_torch train ...`` starts ``R`` processes (ranks), one GPU
each. Every rank simulates whole design groups of the same per-epoch grid a single process
would draw: rank ``r`` owns designs ``r*M/R ... (r+1)*M/R - 1``, that is worlds
``r*N/R ... (r+1)*N/R - 1`` of the single-process layout ``[M, K, C]``, so per-design advantage
normalisation stays local and exact. What crosses ranks:

- gradients: one all-reduce of all gradients, flattened, after ``backward`` and before the
  norm clip (the ``reduce_gradients`` hook of ``MOPPO``), averaged over ranks;
- observation-normaliser statistics: each rank's batch (mean, var, count), all-gathered and
  merged in rank order with ``merge_stats`` every update, so every rank keeps the same normaliser;
- logging sums and metrics, and the stop flag of Ctrl-C / SIGTERM (any rank stops all ranks);
- at checkpoints, the per-rank environment state, gathered into the single-process world layout.

A plain command (no ``WORLD_SIZE > 1`` in the environment) is world size 1: no process group,
and every helper here returns its input without touching it.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass
from datetime import timedelta
from typing import Any, Iterable

import torch
import torch.distributed as tdist
from torch import Tensor
from torch.utils._pytree import MappingKey, tree_map_with_path

from mocha_torch.networks.normalizer import RunningMeanStd, merge_stats
from mocha_torch.networks.stacked import in_memory_order


def setup(timeout: timedelta | None = None) -> "Distributed":
    """Join the process group that ``torchrun`` describes in the environment, if any.

    Reads ``WORLD_SIZE``, ``RANK``, ``LOCAL_RANK`` (and ``MASTER_ADDR`` / ``MASTER_PORT``, via
    ``env://``). With ``WORLD_SIZE > 1`` it selects ``cuda:LOCAL_RANK`` as this process's GPU
    and initialises the default group: gloo for CPU tensors and, where torch sees a GPU, NCCL
    for CUDA tensors. NCCL's NVLink multicast (NVLS) is left off unless ``NCCL_NVLS_ENABLE`` is
    set (docs/distributed.md). Without ``WORLD_SIZE > 1`` nothing is initialised.
    """
    world_size = int(os.environ.get("WORLD_SIZE", "1"))
    if world_size > 1 and not tdist.is_initialized():
        local_rank = int(os.environ.get("LOCAL_RANK", "0"))
        if torch.cuda.is_available():
            if local_rank >= torch.cuda.device_count():
                raise ValueError(f"LOCAL_RANK={local_rank} but torch sees {torch.cuda.device_count()} GPU(s) on this "
                                 f"host; start at most one process per GPU (torchrun --nproc-per-node "
                                 f"{torch.cuda.device_count()})")
            torch.cuda.set_device(local_rank)
            os.environ.setdefault("NCCL_NVLS_ENABLE", "0")
            backend = "cpu:gloo,cuda:nccl"
        else:
            backend = "gloo"
        kwargs = {"timeout": timeout} if timeout is not None else {}
        tdist.init_process_group(backend, **kwargs)
    return current()


def teardown() -> None:
    """Leave the default process group, if one was initialised (safe to call in any case)."""
    if tdist.is_available() and tdist.is_initialized():
        tdist.destroy_process_group()


def current() -> "Distributed":
    """This process's rank and world size: from the default process group, else world size 1."""
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if tdist.is_available() and tdist.is_initialized() and tdist.get_world_size() > 1:
        return Distributed(tdist.get_rank(), tdist.get_world_size(), local_rank)
    return Distributed(0, 1, local_rank)


def rank_seed(seed: int, rank: int, iteration: int | None = None) -> int:
    """Seed of rank ``rank``'s random streams (action noise, minibatch shuffles, reset noise).

    A function of ``(seed, rank)``, or of ``(seed, rank, iteration)`` for streams reseeded on a
    resume with another number of ranks. Rank 0 of a fresh run keeps ``seed`` itself, so a
    one-process run draws exactly what it always did.
    """
    if rank == 0 and iteration is None:
        return seed
    key = repr((seed, rank) if iteration is None else (seed, rank, iteration)).encode()
    return int.from_bytes(hashlib.sha256(key).digest()[:8], "little") >> 1  # 63 bits


def check_split(designs: int, tradeoffs: int, minibatches: int, world_size: int) -> None:
    """Raise ``ValueError`` unless ``world_size`` ranks can share the grid in whole design groups,
    each rank's ``M/R * K`` contexts falling into ``minibatches`` equal minibatches."""
    if world_size == 1:
        return
    if designs % world_size:
        hint = -(-designs // world_size) * world_size
        raise ValueError(f"designs M={designs} must be divisible by the {world_size} processes: each process "
                         f"simulates whole design groups (so per-design advantage normalisation stays exact); "
                         f"train with a multiple of {world_size} designs (e.g. --designs {hint}) or launch a "
                         f"number of processes that divides {designs}")
    local_contexts = designs // world_size * tradeoffs
    if local_contexts % minibatches:
        raise ValueError(f"ppo.minibatches={minibatches} must divide each process's M/R*K = {designs // world_size}"
                         f"*{tradeoffs} = {local_contexts} contexts: every process takes the same number of "
                         f"minibatch steps over its own contexts")


@dataclass(frozen=True)
class Distributed:
    """One process's place among ``world_size`` data-parallel ranks, and the collectives the
    trainer needs. With ``world_size == 1`` every method returns its input unchanged."""

    rank: int = 0
    world_size: int = 1
    local_rank: int = 0

    @property
    def enabled(self) -> bool:
        """Whether there are other ranks to talk to."""
        return self.world_size > 1

    @property
    def is_main(self) -> bool:
        """Rank 0: the one that writes logs, config.json, the progress bar and checkpoints."""
        return self.rank == 0

    def device(self, name: str) -> torch.device:
        """The torch device of config value ``name``: under several ranks, ``cuda`` means this
        rank's GPU ``cuda:LOCAL_RANK`` (an index in ``name`` is then ignored)."""
        device = torch.device(name)
        if self.enabled and device.type == "cuda":
            return torch.device("cuda", self.local_rank)
        return device

    # --- the world split -------------------------------------------------------------------
    def local_designs(self, designs: Tensor) -> Tensor:
        """This rank's whole design groups ``[M/R, D]`` of an epoch's designs ``[M, D]``."""
        return self.slice_worlds(designs)

    def slice_worlds(self, x: Any) -> Any:
        """This rank's share of ``x [R*n, ...]`` along dim 0 (a dict: of every tensor but its
        ``generator``), e.g. a checkpoint's environment state in the single-process layout."""
        def share(t: Tensor) -> Tensor:
            if t.shape[0] % self.world_size:
                raise ValueError(f"{t.shape[0]} rows do not split evenly over {self.world_size} processes")
            n = t.shape[0] // self.world_size
            return t[self.rank * n:(self.rank + 1) * n]

        return _per_world(share, x) if self.enabled else x

    def gather_worlds(self, x: Any) -> Any:
        """Inverse of :meth:`slice_worlds`: every rank's ``x [n, ...]`` concatenated in rank
        order along dim 0 (a dict: every tensor but ``generator``, which stays this rank's)."""
        return _per_world(lambda t: torch.cat(self.all_gather(t), dim=0), x) if self.enabled else x

    # --- collectives -----------------------------------------------------------------------
    def all_gather(self, x: Tensor) -> list[Tensor]:
        """Every rank's ``x`` (same shape and dtype on all ranks), in rank order, on ``x``'s device."""
        if not self.enabled:
            return [x]
        sent = _comm(x.contiguous())
        parts = [torch.empty_like(sent) for _ in range(self.world_size)]
        tdist.all_gather(parts, sent)
        return [part.to(x.device) for part in parts]

    def sum(self, *tensors: Tensor) -> tuple[Tensor, ...]:
        """Element-wise sums over ranks of ``tensors`` (any shapes), in one all-reduce (float64)."""
        if not self.enabled:
            return tensors
        flat = _comm(torch.cat([t.reshape(-1).to(torch.float64) for t in tensors]))
        tdist.all_reduce(flat)
        out, offset = [], 0
        for t in tensors:
            out.append(flat[offset:offset + t.numel()].view(t.shape).to(device=t.device, dtype=t.dtype))
            offset += t.numel()
        return tuple(out)

    def mean(self, metrics: dict[str, Tensor]) -> dict[str, Tensor]:
        """Means over ranks of a dict of metric tensors, in one all-reduce (for logging)."""
        if not self.enabled:
            return metrics
        sums = self.sum(*metrics.values())
        return {k: v / self.world_size for k, v in zip(metrics, sums)}

    def any(self, flag: bool) -> bool:
        """True on every rank if ``flag`` is True on any rank (e.g. a Ctrl-C seen by one of them)."""
        if not self.enabled:
            return flag
        (total,) = self.sum(torch.tensor([float(flag)]))
        return bool(total.item() > 0)

    def barrier(self) -> None:
        """Wait until every rank gets here (e.g. until rank 0 has written a checkpoint)."""
        if self.enabled:
            self.sum(torch.zeros(1))

    def average_gradients(self, params: Iterable[Tensor]) -> None:
        """Replace every ``.grad`` of ``params`` by its mean over ranks: one all-reduce of all
        gradients flattened into one buffer. ``MOPPO``'s ``reduce_gradients`` hook, between
        ``backward`` and the norm clip. Parameters without a gradient are skipped (on every rank
        alike, since all ranks run the same graph)."""
        if not self.enabled:
            return
        grads = [in_memory_order(p.grad) for p in params if p.grad is not None]
        if not grads:
            return
        flat = _comm(torch.cat([g.view(-1) for g in grads]))
        tdist.all_reduce(flat)
        flat = flat.to(grads[0].device).div_(self.world_size)
        offset = 0
        for g in grads:
            g.view(-1).copy_(flat[offset:offset + g.numel()])
            offset += g.numel()

    def update_normalizer(self, normalizer: RunningMeanStd, x: Tensor, mask: Tensor | None = None) -> None:
        """``normalizer.update(x, mask)`` with the rows of every rank: each rank's batch
        statistics are all-gathered and merged in rank order (Chan et al.), then folded into the
        running statistics, so every rank ends with the same normaliser (equal, to float64
        rounding, to one process updating with the union of the rows)."""
        if not self.enabled:
            normalizer.update(x, mask)
            return
        D = normalizer.mean.shape[0]
        batch = RunningMeanStd(D).to(normalizer.mean.device)
        batch.update(x, mask)  # from empty statistics: exactly this rank's batch mean, var, count
        parts = self.all_gather(torch.cat([batch.mean, batch.var, batch.count[None]]))  # [2D + 1] each
        stats = None
        for p in parts:
            rank_stats = (p[:D], p[D:2 * D], p[2 * D])
            stats = rank_stats if stats is None else merge_stats(stats, rank_stats)
        merged = merge_stats((normalizer.mean, normalizer.var, normalizer.count), stats)
        for buffer, value in zip((normalizer.mean, normalizer.var, normalizer.count), merged):
            buffer.copy_(value)

    def check_identical(self, tensors: Iterable[Tensor], what: str) -> None:
        """Raise ``RuntimeError`` unless ``tensors`` hold bitwise the same values on every rank
        (compares a BLAKE2 digest of their bytes; meant for a one-off check, e.g. initial weights)."""
        if not self.enabled:
            return
        digest = hashlib.blake2b(digest_size=32)
        for t in tensors:
            digest.update(t.detach().cpu().contiguous().reshape(-1).view(torch.uint8).numpy())
        mine = torch.frombuffer(bytearray(digest.digest()), dtype=torch.uint8)
        parts = self.all_gather(mine)
        if not all(torch.equal(parts[0], p) for p in parts[1:]):
            raise RuntimeError(f"{what} differ between ranks; every rank must build them identically "
                               f"(same seed, same config, same code)")


def _comm(x: Tensor) -> Tensor:
    """``x`` on a device the default group's backend handles (gloo: CPU, NCCL: the current GPU)."""
    backend = str(tdist.get_backend())
    if x.device.type == "cpu" and "gloo" not in backend:
        return x.to(torch.device("cuda", torch.cuda.current_device()))
    if x.device.type == "cuda" and "nccl" not in backend:
        return x.cpu()
    return x


def _per_world(fn, x: Any) -> Any:
    """``fn`` of every tensor in ``x`` (a tensor, or nested dicts of them) but those under a
    ``generator`` key: a random-generator state is per rank, not per world."""
    def leaf(path, v):
        per_rank = MappingKey("generator") in path
        return fn(v) if isinstance(v, Tensor) and not per_rank else v

    return tree_map_with_path(leaf, x)
