"""The soak figures of long training runs, read from their run directories afterwards.

  python benchmarks/soak_report.py RUN_DIR [RUN_DIR ...] [--killed RUN_DIR ...] [--growth-mib 256] [--json FILE]

For each run (a `--seeds` directory stands for its seed runs): its training wall-clock and env
steps; per process that trained it (a resume starts another), the host and GPU memory after
its first iteration, at most and at the end, and whether it stayed within `--growth-mib` of
the first (the `health/` memory of history.jsonl); the worlds reset after diverging; and every
checkpoint (checkpoint.pt, checkpoint_<iteration>.pt) loaded back and its policy run once.

`--killed` names the runs killed (SIGKILL) and resumed, among the runs given (a `--seeds`
directory: each of its seeds). For each, the report says where its second process started, that this is a checkpoint's iteration (`checkpoint_every`),
how many iterations it trained again, and the share of its later iterations whose scalarised
return (a 10-iteration running mean) lies within the spread of the runs not killed at that
iteration. Exits 1 if memory grew or a checkpoint failed to load.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
from pathlib import Path
from typing import Sequence

import torch

from mocha_torch.run_dir import RunDir
from mocha_torch.runner.run import load_run

MEMORY = ("health/host_rss_gib", "health/gpu_used_gib")
RETURN = "charts/scalarised_return"


def training_rows(run: Path) -> list[dict]:
    return RunDir(run).history().iterations


def run_processes(run: Path, rows: list[dict]) -> list[list[dict]]:
    """A run's training rows `rows`, one list per process that trained it."""
    return processes(rows, [row["iteration"] for row in RunDir(run).system_rows()])


def processes(rows: list[dict], starts: Sequence[int] = ()) -> list[list[dict]]:
    """The training rows split where a process started: a row whose iteration does not follow the
    previous row's (a resume from an earlier checkpoint repeats iterations), or, for each later
    start that system.jsonl records (`starts`, the iteration each process began from), the last
    row of the iteration after it (a kill just after a checkpoint repeats none; rows are appended
    in time order, so a repeated iteration's last row is the resumed process's)."""
    last_row = {row["iteration"]: i for i, row in enumerate(rows)}
    splits = {last_row[start + 1] for start in starts[1:] if start + 1 in last_row}
    parts: list[list[dict]] = []
    for i, row in enumerate(rows):
        if not parts or row["iteration"] != parts[-1][-1]["iteration"] + 1 or i in splits:
            parts.append([])
        parts[-1].append(row)
    return parts


def memory_figures(part: list[dict], growth_mib: float) -> dict:
    """Per memory key of one process's rows: the value after its first iteration, the largest, the
    last (MiB), and `flat`: the largest within `growth_mib` of the first."""
    out = {}
    for key in MEMORY:
        values = [r[key] * 1024 for r in part if key in r]
        if values:
            out[key.split("/")[1].removesuffix("_gib") + "_mib"] = {
                "first": values[0], "max": max(values), "last": values[-1],
                "flat": max(values) - values[0] <= growth_mib}
    return out


def checkpoint_figures(run: Path) -> list[dict]:
    """Every checkpoint of `run` loaded onto the CPU and its policy run on a zero observation."""
    out = []
    for file in sorted(run.glob("checkpoint*.pt")):
        try:
            loaded = load_run(file, device="cpu")
            n_obj = loaded.critic.n_obj
            obs = torch.zeros(1, loaded.policy.actor.obs_dim)
            action = loaded.policy([1 / n_obj] * n_obj, [0.5] * loaded.policy.design_dim)(obs)
            out.append({"file": file.name, "iteration": loaded.iteration, "ok": bool(torch.isfinite(action).all())})
        except (ValueError, RuntimeError, OSError) as e:
            out.append({"file": file.name, "ok": False, "error": str(e)[:200]})
    return out


def run_figures(run: Path, growth_mib: float) -> dict:
    rows = training_rows(run)
    config = RunDir(run).config()
    return {"run": str(run), "iterations": rows[-1]["iteration"] if rows else 0,
            "env_steps": rows[-1]["env_steps"] if rows else 0, "wall_s": rows[-1]["charts/wall_s"] if rows else 0.0,
            "checkpoint_every": config["checkpoint_every"],
            "diverged_worlds": sum(r.get("health/diverged_worlds", 0) for r in rows),
            "processes": [memory_figures(part, growth_mib) | {"from_iteration": part[0]["iteration"] - 1,
                                                               "to_iteration": part[-1]["iteration"]}
                          for part in run_processes(run, rows)],
            "checkpoints": checkpoint_figures(run)}


def running_mean(rows: list[dict], window: int = 10) -> dict[int, float]:
    """`{iteration: mean scalarised return over the last `window` iterations in which episodes ended}`."""
    ended = [(r["iteration"], r[RETURN]) for r in rows if r.get(RETURN, math.nan) == r.get(RETURN, math.nan)]
    returns = [value for _, value in ended]
    return {it: statistics.fmean(returns[max(0, i - window + 1):i + 1]) for i, (it, _) in enumerate(ended)}


def kill_figures(killed: Path, siblings: list[Path], checkpoint_every: int) -> dict:
    """Where the killed run's second process started, whether that is a checkpoint's iteration, the
    iterations trained twice, and the share of later iterations within the siblings' spread."""
    parts = run_processes(killed, training_rows(killed))
    if len(parts) < 2:
        raise ValueError(f"{killed} was trained by one process: it was not killed and resumed")
    resumed_at = parts[1][0]["iteration"] - 1
    compared, share = within_spread(running_mean(parts[-1]), [running_mean(training_rows(s)) for s in siblings])
    return {"resumed_at_iteration": resumed_at, "at_a_checkpoint": resumed_at % checkpoint_every == 0,
            "iterations_redone": parts[0][-1]["iteration"] - resumed_at, "compared_iterations": compared,
            "within_spread": share}


def within_spread(curve: dict[int, float], others: list[dict[int, float]]) -> tuple[int, float]:
    """(iterations that `curve` and every one of `others` have, the share of them where `curve`
    lies between the least and the largest of `others`; NaN for none)."""
    shared = [it for it in curve if all(it in o for o in others)]
    within = [min(o[it] for o in others) <= curve[it] <= max(o[it] for o in others) for it in shared]
    return len(shared), sum(within) / len(within) if within else float("nan")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("runs", nargs="+", type=Path)
    parser.add_argument("--killed", nargs="+", type=Path, default=[], help="the runs killed and resumed, among RUN_DIR's")
    parser.add_argument("--growth-mib", type=float, default=256.0, help="memory growth allowed after the first iteration")
    parser.add_argument("--json", type=Path, help="also write the figures here")
    args = parser.parse_args(argv)
    def expand(paths: list[Path]) -> list[Path]:
        return [r for path in paths for r in ([s.path for s in RunDir(path).seed_runs()] or [path])]

    runs, killed = expand(args.runs), expand(args.killed)
    for run in runs:
        files = RunDir(run).history_file, RunDir(run).config_file
        if not all(file.is_file() for file in files):
            parser.error(f"{run} holds no {files[0].name} and {files[1].name}: give the run directory of "
                         f"mocha-torch train")
    figures = {"runs": [run_figures(run, args.growth_mib) for run in runs]}
    unkilled = [r for r in runs if r not in killed]
    for run in killed:
        if run not in runs:
            parser.error(f"--killed {run} is not among the runs given")
        every = RunDir(run).config()["checkpoint_every"]
        try:
            figures.setdefault("killed", {})[str(run)] = kill_figures(run, unkilled, every)
        except ValueError as e:
            parser.error(str(e))
    for f in figures["runs"]:
        memory = "; ".join(f"iterations {p['from_iteration']}-{p['to_iteration']}: " + ", ".join(
            f"{k} {v['first']:.0f} -> max {v['max']:.0f} MiB{'' if v['flat'] else ' (GREW)'}"
            for k, v in p.items() if isinstance(v, dict)) for p in f["processes"])
        loaded = sum(c["ok"] for c in f["checkpoints"])
        print(f"{f['run']}: {f['env_steps']:,} env steps, {f['iterations']} iterations in {f['wall_s'] / 60:.1f} min; "
              f"{f['diverged_worlds']:.0f} diverged worlds reset; checkpoints loaded {loaded}/{len(f['checkpoints'])}; "
              f"memory {memory}")
    for run, k in figures.get("killed", {}).items():
        print(f"{run} (killed): resumed at iteration {k['resumed_at_iteration']} (a checkpoint's: {k['at_a_checkpoint']}), "
              f"{k['iterations_redone']} iterations trained again; {k['within_spread']:.0%} of its "
              f"{k['compared_iterations']} later iterations within the spread of the runs not killed")
    if args.json:
        args.json.write_text(json.dumps(figures, indent=2))
    bad = any(not all(v["flat"] for p in f["processes"] for v in p.values() if isinstance(v, dict))
              or not all(c["ok"] for c in f["checkpoints"]) for f in figures["runs"])
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
