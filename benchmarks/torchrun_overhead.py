"""Does one rank under torchrun cost anything against the plain command? Same training, both ways.

  python benchmarks/torchrun_overhead.py [--robot cheetah] [--steps 1e7] [--json FILE] [-- extra train options]

Runs `python -m mocha_torch train ROBOT ...` and `torchrun --standalone --nproc-per-node 1 -m
mocha_torch train ROBOT ...` one after the other with identical options, then reads each run's
history.jsonl: the median env steps/s over iterations after the first `--skip` (warm-up), the
command's wall time, and whether the two runs logged the same returns (they should: world size
1 takes the same code path, so only the launcher differs).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mocha_torch.run_dir import RunDir


def train(launcher: list[str], robot: str, steps: str, run_dir: Path, extra: list[str]) -> dict:
    command = [*launcher, "-m", "mocha_torch", "train", robot, "--steps", steps, "--run-dir", str(run_dir),
               "--progress", "false", "--eval-every", "0", "--checkpoint-every", "1000000", *extra]
    start = time.perf_counter()
    subprocess.run(command, check=True)
    wall = time.perf_counter() - start
    return {"command": " ".join(command), "wall_s": wall, "rows": RunDir(run_dir).history().iterations}


def summary(result: dict, skip: int) -> dict:
    rates = [row["charts/env_steps_per_s"] for row in result["rows"][skip:]]
    return {"command": result["command"], "wall_s": result["wall_s"], "iterations": len(result["rows"]),
            "median_env_steps_per_s": statistics.median(rates)}


def learning(row: dict) -> str:
    """A history row without its timings, as text (so NaN equals NaN)."""
    return json.dumps({k: v for k, v in row.items() if k not in TIMINGS}, sort_keys=True)


TIMINGS = ("charts/env_steps_per_s", "charts/collect_s", "charts/learn_s", "charts/wall_s")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--robot", default="cheetah", choices=["cheetah", "walker"])
    parser.add_argument("--steps", default="1e7", help="env steps of each run")
    parser.add_argument("--skip", type=int, default=3, help="warm-up iterations left out of the median")
    parser.add_argument("--json", help="write the results here")
    parser.add_argument("extra", nargs="*", help="more `train` options, after --")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        plain = train([sys.executable], args.robot, args.steps, Path(tmp) / "plain", args.extra)
        launched = train([sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "1"],
                         args.robot, args.steps, Path(tmp) / "torchrun", args.extra)
    if len(plain["rows"]) <= args.skip:
        parser.error(f"only {len(plain['rows'])} iterations: raise --steps above --skip={args.skip} iterations")
    same = [learning(a) == learning(b) for a, b in zip(plain["rows"], launched["rows"])]
    result = {"plain": summary(plain, args.skip), "torchrun": summary(launched, args.skip),
              "identical_returns": all(same) and len(plain["rows"]) == len(launched["rows"])}
    result["ratio_torchrun_over_plain"] = (result["torchrun"]["median_env_steps_per_s"]
                                           / result["plain"]["median_env_steps_per_s"])
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    for name in ("plain", "torchrun"):
        r = result[name]
        print(f"{name:9} {r['iterations']:4d} iterations  {r['median_env_steps_per_s']:.4e} env steps/s  "
              f"wall {r['wall_s']:.1f} s")
    print(f"torchrun / plain = {result['ratio_torchrun_over_plain']:.4f}; identical returns: "
          f"{result['identical_returns']}")


if __name__ == "__main__":
    main()
