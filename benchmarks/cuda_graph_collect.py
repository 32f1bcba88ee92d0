"""The rollout replayed from a CUDA graph (`collect_cuda_graph`) against the eager rollout.

  python benchmarks/cuda_graph_collect.py [--robot cheetah] [--arch mdh] [--rollouts 6] [--tf32] [--json FILE]

Two trainers at the `gpu` preset, the same seed, one eager and one graphed, each collect
`--rollouts` rollouts with the same initial networks (no updates in between). The graphed one
runs its first rollout eagerly, captures the second and replays every later one. After each
rollout the largest differences of the stored observations and rewards say whether both
computed the same steps; MuJoCo Warp's contact kernels are not bitwise deterministic on the
GPU, so a second eager trainer gives the run-to-run differences to compare them with.
Collection times: device-synchronised, median over the rollouts after the capture. GPU only.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
import time

import torch

from mocha_torch.runner.config import resolve
from mocha_torch.runner.trainer import Trainer
from mocha_torch.system import device_name, versions


def rollouts(cfg, run_dir: str, count: int) -> tuple[list[dict], list[float]]:
    trainer = Trainer(cfg, run_dir)
    trainer._start_epoch(0)
    stored, times = [], []
    for _ in range(count):
        torch.cuda.synchronize()
        start = time.perf_counter()
        trainer.collect()
        torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
        stored.append({"obs": trainer.storage.obs.clone(), "rewards": trainer.storage.rewards.clone()})
    return stored, times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="cheetah", choices=["cheetah", "walker"])
    parser.add_argument("--arch", default="mdh", choices=["mdh", "mlp"])
    parser.add_argument("--rollouts", type=int, default=6)
    parser.add_argument("--tf32", action="store_true")
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    if not torch.cuda.is_available():
        parser.error("CUDA graphs need a GPU; torch sees none")
    if args.rollouts < 3:
        parser.error("--rollouts must be at least 3: warm-up, capture, replay")
    runs = {}
    for name, graphed in (("eager", False), ("eager again", False), ("graphed", True)):
        overrides = {"arch": args.arch, "progress": False, "eval_every": 0, "tf32": args.tf32,
                     "collect_cuda_graph": graphed}
        with tempfile.TemporaryDirectory() as run_dir:
            runs[name] = rollouts(resolve(args.robot, "gpu", {}, overrides, True), run_dir, args.rollouts)
    diffs = {other: [{k: (a[k] - b[k]).abs().max().item() for k in a}
                     for a, b in zip(runs["eager"][0], runs[other][0])] for other in ("eager again", "graphed")}
    result = {"card": device_name(torch.device("cuda")), **versions(), "robot": args.robot,
              "arch": args.arch, "tf32": args.tf32, "rollouts": args.rollouts, "max_difference_from_eager": diffs,
              "collect_s": {name: statistics.median(times[2:]) for name, (_, times) in runs.items()}}
    for other, rows in diffs.items():
        print(f"{other} vs eager, per rollout: " + ", ".join(
            f"obs {r['obs']:.2e} rewards {r['rewards']:.2e}" for r in rows), flush=True)
    eager, graphed = result["collect_s"]["eager"], result["collect_s"]["graphed"]
    print(f"collect: eager {eager:.4f} s, graphed {graphed:.4f} s, speedup {eager / graphed:.2f}x")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
