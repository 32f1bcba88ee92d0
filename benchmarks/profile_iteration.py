"""Where a training iteration's time goes: torch.profiler over one collection and one update.

  python benchmarks/profile_iteration.py [--robot cheetah] [--preset paper] [--seeds 0 1 2 3] [any train option]
                                        [--top 15] [--shapes] [--out DIR]

Uses the training configuration of `--preset` (paper on a GPU) with any of `mocha-torch train`'s
config options over it (the same options, e.g. `--arch mlp`, `--speed.collect-cuda-graph true
--speed.update-cuda-graph true`). Prints, for the collection and for the PPO update separately, the wall
time, the summed GPU kernel time (less than the wall time where the GPU waits on the host:
launches, Python) and the kernels that take the most GPU time. With the CUDA graphs on, the
captured rollout and update (both captured during the warm-up iterations) are profiled. `--seeds`
profiles the iteration of those seeds trained as one batch (`train --seeds`). `--shapes` groups
the tables by the operators' input shapes as well (which product, which copy); a captured phase
replays its kernels without operators, so turn its CUDA graph off to see them
(`--speed.update-cuda-graph false`).
`--out` also writes each phase's full
table, a Chrome trace and a summary of the trace's kernels (`kernel_summary`: how many of each
kind, their time, the products' kernels by architecture and alignment, and the time the GPU ran
none).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import re
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

from mocha_torch.cli import train_config
from mocha_torch.runner.trainer import Trainer


KERNEL_KINDS = (("warp", ("wp_", "_cuda_kernel")), ("gemm", ("gemm", "cutlass", "sm80_", "sm90_", "cublas")),
                ("triton", ("triton_",)))
"""Kinds of kernel by name: the first whose name contains one of the markers; otherwise torch."""


def kernel_kind(name: str) -> str:
    return next((kind for kind, marks in KERNEL_KINDS if any(m in name for m in marks)), "torch")


def gemm_family(name: str) -> str:
    """A product kernel's architecture from its name (cuBLAS's `sm90_xmma_*`, CUTLASS's `cutlass_80_*`:
    `sm90`, `sm80`; else `other`), marked `_align1` where it reads operands aligned to one element only
    (no vectorised loads: an operand's leading dimension or offset is not a multiple of 16 bytes)."""
    found = re.search(r"sm(\d{2,3})_|cutlass_(\d{2,3})_", name)
    arch = f"sm{found.group(1) or found.group(2)}" if found else "other"
    return arch + ("_align1" if "align1" in name else "")


def kernel_summary(trace: Path) -> dict:
    """From a Chrome trace: per kind of kernel, the count and the summed seconds, and the same per
    family of product kernel (`gemm_family`); the span from the first kernel's start to the last
    one's end; and ``idle_s``, the part of the span in which no kernel ran (gaps between a graph's
    kernels, work waiting on the host)."""
    kernels = sorted((e["ts"], e["dur"], e["name"]) for e in json.loads(trace.read_text())["traceEvents"]
                     if e.get("cat") == "kernel")
    if not kernels:
        return {}
    busy, end = 0.0, kernels[0][0]
    kinds: dict[str, list[float]] = defaultdict(lambda: [0, 0.0])  # kind: [count, seconds]
    families: dict[str, list[float]] = defaultdict(lambda: [0, 0.0])
    for ts, dur, name in kernels:
        busy += max(0.0, ts + dur - max(ts, end))  # the union of the kernels' intervals
        end = max(end, ts + dur)
        kind = kernel_kind(name)
        for table, key in [(kinds, kind)] + ([(families, gemm_family(name))] if kind == "gemm" else []):
            table[key][0] += 1
            table[key][1] += dur / 1e6
    span = (end - kernels[0][0]) / 1e6
    return {"kernels": len(kernels), "span_s": span, "idle_s": span - busy / 1e6,
            **{label: {k: {"count": c, "seconds": t} for k, (c, t) in sorted(table.items())}
               for label, table in (("kinds", kinds), ("gemm_families", families))}}


def profiled(fn, device: torch.device, label: str, top: int, out: Path | None, shapes: bool = False) -> None:
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if device.type == "cuda" else [])
    with profile(activities=activities, record_shapes=shapes) as prof:
        start = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        wall = time.perf_counter() - start
    events = prof.key_averages(group_by_input_shape=shapes)
    key = "self_device_time_total" if device.type == "cuda" else "self_cpu_time_total"
    kernel_s = sum(getattr(e, key) for e in events if e.device_type.name == "CUDA") / 1e6 if device.type == "cuda" \
        else float("nan")
    print(f"\n== {label}: wall {wall:.4f} s, GPU kernel time {kernel_s:.4f} s", flush=True)
    table = events.table(sort_by=key, row_limit=top, max_name_column_width=70)
    print(table, flush=True)
    if out is not None:
        (out / f"{label}.txt").write_text(events.table(sort_by=key, row_limit=100, max_name_column_width=120))
        prof.export_chrome_trace(str(out / f"{label}_trace.json"))
        summary = kernel_summary(out / f"{label}_trace.json")
        (out / f"{label}_kernels.json").write_text(json.dumps(summary, indent=1))
        print(f"== {label} kernels: {json.dumps(summary)}", flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="cheetah", choices=["cheetah", "walker", "hopper", "ant"])
    parser.add_argument("--seeds", type=int, nargs="+", metavar="S", help="seeds trained as one batch")
    parser.add_argument("--preset", default=None, help="training preset (default: paper on a GPU, else cpu)")
    parser.add_argument("--top", type=int, default=15, help="kernels shown per phase")
    parser.add_argument("--shapes", action="store_true", help="group the tables by input shapes too")
    parser.add_argument("--out", type=Path, help="write full tables and Chrome traces here")
    args, options = parser.parse_known_args()  # the rest are train's config options
    device = "cuda" if torch.cuda.is_available() else "cpu"
    try:
        cfg, _ = train_config(args.robot, args.preset, None, ["--device", device, "--progress", "false", "--eval-every",
                                                              "0", "--mocha-eval-every", "0", *options],
                              prog="benchmarks/profile_iteration.py")
    except ValueError as e:
        parser.error(str(e))
    device = torch.device(cfg.device)
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, run_dir, seeds=args.seeds)
        for _ in range(2):
            trainer.train_iteration()  # warm-up: first epoch, kernel loads, allocator
        speed = " ".join(f"{name}={on}" for name, on in dataclasses.asdict(cfg.speed).items())
        seeds = len(args.seeds or [cfg.seed])
        print(f"{args.robot} {cfg.arch} {speed}: {seeds} seed(s) x {cfg.num_worlds} worlds, "
              f"{seeds * cfg.steps_per_iteration} steps per iteration, "
              f"{cfg.ppo.epochs} epochs x {cfg.ppo.minibatches} minibatches")
        profiled(trainer.collect, device, "collect", args.top, args.out, args.shapes)
        profiled(lambda: trainer.ppo.update(trainer.collector.storage, trainer.contexts), device, "update", args.top,
                 args.out, args.shapes)


if __name__ == "__main__":
    main()
