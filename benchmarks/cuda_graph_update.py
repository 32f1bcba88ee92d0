"""The PPO update replayed from a CUDA graph against the eager update: same weights, less time.

  python benchmarks/cuda_graph_update.py [--robot cheetah] [--arch mdh] [--repeats 5] [--json FILE]

One trainer at the `gpu` preset collects a real rollout. From one snapshot of networks,
optimiser and generator, the eager update (`ppo.cuda_graph=false`) and the graphed one
(`true`) each run once on that rollout; the largest difference of any parameter afterwards
says whether they compute the same step. Then each update is timed `--repeats` times on the
same rollout (device-synchronised, median), for fp32 and TF32 matmuls. GPU only.
"""

from __future__ import annotations

import argparse
import copy
import dataclasses
import json
import statistics
import tempfile
import time

import torch

from mocha_torch.algorithm.mo_ppo import MOPPO
from mocha_torch.runner.config import resolve
from mocha_torch.runner.trainer import Trainer
from mocha_torch.system import device_name, versions


def timed_update(ppo: MOPPO, trainer: Trainer) -> float:
    torch.cuda.synchronize()
    start = time.perf_counter()
    ppo.update(trainer.storage, trainer.contexts)
    torch.cuda.synchronize()
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="cheetah", choices=["cheetah", "walker"])
    parser.add_argument("--arch", default="mdh", choices=["mdh", "mlp"])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json", help="write the results here")
    args = parser.parse_args()
    if not torch.cuda.is_available():
        parser.error("CUDA graphs need a GPU; torch sees none")
    cfg = resolve(args.robot, "gpu", {}, {"arch": args.arch, "progress": False, "eval_every": 0}, True)
    rows = []
    with tempfile.TemporaryDirectory() as run_dir:
        trainer = Trainer(cfg, run_dir)
        for _ in range(2):
            trainer.train_iteration()
        trainer.collect()
        snapshot = copy.deepcopy(trainer.ppo.state_dict())
        eager = trainer.ppo
        graphed = MOPPO(copy.deepcopy(eager.actor), copy.deepcopy(eager.critic),
                        dataclasses.replace(cfg.ppo, cuda_graph=True), eager.M, eager.K, eager.C, eager.device)
        for ppo in (eager, graphed):
            ppo.load_state_dict(copy.deepcopy(snapshot))
            ppo.update(trainer.storage, trainer.contexts)
        diff = max((a - b).abs().max().item() for a, b in zip(eager.params, graphed.params))
        scale = max(p.abs().max().item() for p in eager.params)
        print(f"after one update from the same snapshot: max |eager - graphed| = {diff:.3e} "
              f"(largest parameter {scale:.3e})", flush=True)
        for tf32 in (False, True):
            torch.backends.cuda.matmul.allow_tf32 = tf32
            graphed._graph = None  # a graph replays the kernels it captured: capture again at this precision
            times = {name: [timed_update(ppo, trainer) for _ in range(args.repeats)]
                     for name, ppo in (("eager", eager), ("graphed", graphed))}
            row = {"tf32": tf32, **{f"{k}_s": statistics.median(v) for k, v in times.items()}}
            row["speedup"] = row["eager_s"] / row["graphed_s"]
            rows.append(row)
            print(f"tf32={tf32}: update eager {row['eager_s']:.4f} s, graphed {row['graphed_s']:.4f} s, "
                  f"speedup {row['speedup']:.2f}x", flush=True)
    result = {"card": device_name(torch.device("cuda")), **versions(), "robot": args.robot,
              "arch": args.arch, "worlds": cfg.num_worlds, "steps_per_iteration": cfg.steps_per_iteration,
              "max_param_difference": diff, "largest_parameter": scale, "rows": rows}
    if args.json:
        with open(args.json, "w") as f:
            json.dump(result, f, indent=2)


if __name__ == "__main__":
    main()
