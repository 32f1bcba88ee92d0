"""Where a training iteration's time goes: torch.profiler over one collection and one update.

  python benchmarks/profile_iteration.py [--robot cheetah] [--arch mdh] [--tf32] [--graphs] [--compile] [--fused-adam]
                                             [--bf16] [--top 15] [--out DIR]

Uses the training configuration of `--preset` (gpu on a GPU). Prints, for the collection and
for the PPO update separately, the wall time, the summed GPU kernel time (less than the wall
time where the GPU waits on the host: launches, Python) and the kernels that take the most
GPU time. `--graphs` profiles the captured rollout and update (both captured during the
warm-up iterations) instead of the eager ones; `--compile` runs the update's loss through
torch.compile (`ppo.compile`), `--fused-adam` uses the fused Adam (`ppo.fused_adam`), `--bf16`
computes the networks' hidden layers in bf16 (`bf16`). `--out` also writes each phase's full
table and a Chrome trace.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import torch
from torch.profiler import ProfilerActivity, profile

from mocha_torch.runner.config import resolve
from mocha_torch.runner.trainer import Trainer


def profiled(fn, device: torch.device, label: str, top: int, out: Path | None) -> None:
    activities = [ProfilerActivity.CPU] + ([ProfilerActivity.CUDA] if device.type == "cuda" else [])
    with profile(activities=activities) as prof:
        start = time.perf_counter()
        fn()
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        wall = time.perf_counter() - start
    events = prof.key_averages()
    key = "self_device_time_total" if device.type == "cuda" else "self_cpu_time_total"
    kernel_s = sum(getattr(e, key) for e in events if e.device_type.name == "CUDA") / 1e6 if device.type == "cuda" \
        else float("nan")
    print(f"\n== {label}: wall {wall:.4f} s, GPU kernel time {kernel_s:.4f} s", flush=True)
    table = events.table(sort_by=key, row_limit=top, max_name_column_width=70)
    print(table, flush=True)
    if out is not None:
        (out / f"{label}.txt").write_text(events.table(sort_by=key, row_limit=100, max_name_column_width=120))
        prof.export_chrome_trace(str(out / f"{label}_trace.json"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="cheetah", choices=["cheetah", "walker"])
    parser.add_argument("--arch", default="mdh", choices=["mdh", "mlp"])
    parser.add_argument("--device", default="cuda" if torch.cuda.is_available() else "cpu")
    parser.add_argument("--preset", default=None, help="training preset (default: gpu on a GPU, else cpu)")
    parser.add_argument("--tf32", action="store_true", help="TF32 matmuls")
    parser.add_argument("--graphs", action="store_true",
                        help="captured rollout and update (collect_cuda_graph, ppo.cuda_graph; GPU only)")
    parser.add_argument("--compile", action="store_true", help="torch.compile the update's loss (ppo.compile)")
    parser.add_argument("--fused-adam", action="store_true", help="the fused Adam (ppo.fused_adam)")
    parser.add_argument("--bf16", action="store_true", help="bf16 hidden layers (bf16)")
    parser.add_argument("--top", type=int, default=15, help="kernels shown per phase")
    parser.add_argument("--out", type=Path, help="write full tables and Chrome traces here")
    args = parser.parse_args()
    device = torch.device(args.device)
    cfg = resolve(args.robot, args.preset, {}, {"device": str(device), "arch": args.arch, "progress": False,
                                                 "eval_every": 0, "tf32": args.tf32, "collect_cuda_graph": args.graphs,
                                                 "ppo.cuda_graph": args.graphs, "ppo.compile": args.compile,
                                                 "ppo.fused_adam": args.fused_adam, "bf16": args.bf16},
                 device.type == "cuda")
    if args.out is not None:
        args.out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, run_dir)
        for _ in range(2):
            trainer.train_iteration()  # warm-up: first epoch, kernel loads, allocator
        print(f"{args.robot} {args.arch} tf32={args.tf32} graphs={args.graphs} compile={args.compile} "
              f"fused_adam={args.fused_adam} bf16={args.bf16}: "
              f"{cfg.num_worlds} worlds, {cfg.steps_per_iteration} steps per iteration, "
              f"{cfg.ppo.epochs} epochs x {cfg.ppo.minibatches} minibatches")
        profiled(trainer.collect, device, "collect", args.top, args.out)
        profiled(lambda: trainer.ppo.update(trainer.storage, trainer.contexts), device, "update", args.top, args.out)


if __name__ == "__main__":
    main()
