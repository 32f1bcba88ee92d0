"""The paper's table, one command per row: train, take MOCHA's evaluation front, search; then the report.

  python benchmarks/paper_table.py run --robot cheetah --arch mdh --seeds 0 1 2 --steps 3e9
                                       [--preset paper-fast] [--search] [--force] [--max-minutes M]
                                       [--work-dir runs/paper_table] [--results docs/results]
                                       [--pareto-options "..."] [--generalist-options "..."] [TRAIN OPTIONS]
  python benchmarks/paper_table.py report [--results docs/results] [--doc docs/results.md]

`run` trains the seeds as one batch with `mocha-torch train --seeds` (one process, into
WORK_DIR/ROW/seeds_S0_S1.../seedN: the checkpoints stay there), evaluates each seed's final policy on MOCHA's evaluation grid (the training's
`eval_mocha` front: 16 Sobol designs x 16 trade-offs x 4 rollouts, hypervolume at reference 0,
spacing after min-max normalisation; the paper's table), and, with `--search`, runs `mocha-torch
pareto` (NSGA-III, both fronts, against random search at the same budget) and `mocha-torch
generalist` on it, timing each. It writes `RESULTS/<robot>_<arch>_<steps>/seedN/`: `history.jsonl`
(every evaluation row and at most `HISTORY_ROWS` training rows), `front.json` (the final front,
in `pareto`'s format), `summary.json` (its hypervolume and spacing, env steps, wall-clock, card,
versions, the exact command, the searches' figures and seconds) and, when searched,
`pareto_summary.json`, `pareto_front.json` and `generalist.json`. A seed already saved is refused
unless `--force`. `--max-minutes` bounds the training of the whole invocation: the seeds still
training then are stopped (SIGTERM: they checkpoint) and saved with the env steps they reached,
marked `budget_reached: false`; the same command later continues them. Stacked seeds share their
wall-clock (`summary.json`'s `trained_together`). Options not named here go to `mocha-torch train`.

`report` (benchmarks/table_report.py) rebuilds docs/results.md's table and figures from the saved rows.
"""

from __future__ import annotations

import argparse
import json
import shlex
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from mocha_torch.files import write_text
from mocha_torch.run_dir import ITERATION_KEY, Folder, RunDir

HISTORY_ROWS = 400
"""Training rows kept per seed (evenly spaced); every evaluation row is kept."""


class SeedResults(Folder):
    """RESULTS/<robot>_<arch>_<steps>/seedN/: one seed's row of the table (`table_report` reads it)."""

    FILES = {"summary": "summary.json", "front": "front.json", "history": "history.jsonl",
             "pareto_summary": "pareto_summary.json", "pareto_front": "pareto_front.json",
             "generalist": "generalist.json"}
    SEARCHED = ("pareto_summary", "pareto_front", "generalist")


def steps_label(steps: int) -> str:
    """3000000000 -> '3e9', 250000000 -> '2.5e8', 4096 -> '4096'."""
    text = f"{steps:.3g}".replace("e+0", "e").replace("e+", "e")
    return text if float(text) == steps else str(steps)


def row_name(robot: str, arch: str, steps: int) -> str:
    return f"{robot}_{arch}_{steps_label(steps)}"


def read_steps(text: str) -> int:
    value = float(text)
    if not value.is_integer() or value < 1:
        raise argparse.ArgumentTypeError(f"--steps takes a whole number of env steps like 3e9, got {text!r}")
    return int(value)


def train_seeds(args, group: Path, train_options: list[str], deadline: float | None) -> bool:
    """Train the seeds as one batch in one process; True if they reached their budget, False if the
    deadline stopped them."""
    seeds = [str(seed) for seed in args.seeds]
    command = [sys.executable, "-m", "mocha_torch", "train", args.robot, "--arch", args.arch, "--seeds", *seeds,
               "--steps", str(args.steps), "--run-dir", str(group), *(["--preset", args.preset] if args.preset else []),
               *train_options]
    if all(RunDir(group).seed_dir(seed).checkpoint.exists() for seed in args.seeds):  # a run cut short earlier (--max-minutes)
        command = [sys.executable, "-m", "mocha_torch", "train", args.robot, "--resume", str(group),
                   "--steps", str(args.steps)]
    print("$", shlex.join(command), flush=True)
    process = subprocess.Popen(command)
    try:
        process.wait(timeout=None if deadline is None else max(1.0, deadline - time.monotonic()))
    except subprocess.TimeoutExpired:
        print(f"seeds {' '.join(seeds)}: --max-minutes reached, stopping the run (it checkpoints)", flush=True)
        process.send_signal(signal.SIGTERM)
        process.wait()
        return False
    if process.returncode != 0:
        raise SystemExit(f"error: training seeds {' '.join(seeds)} failed (exit {process.returncode}); their runs "
                         f"are in {group}")
    return True


def final_front(run_dir: RunDir) -> dict:
    """MOCHA's evaluation front of the run's final policy, as the training logs it (`eval_mocha`)."""
    from mocha_torch.evaluation import TrainingFronts
    from mocha_torch.runner.run import load_run

    run = load_run(run_dir)
    robot, policy = run.robot, run.policy
    fronts = TrainingFronts(run.config, policy, robot, policy.device, (policy.n_obj, policy.design_dim))
    start = time.perf_counter()
    result = fronts("eval_mocha")
    grid = fronts.fronts["eval_mocha"].grid
    return {"run": run, "robot": robot, "result": result, "eval_s": time.perf_counter() - start,
            "tradeoffs": grid.tradeoffs.cpu().numpy(), "designs": grid.designs.cpu().numpy(),
            "device": policy.device}


def front_file(front: dict) -> dict:
    """The non-dominated cells of MOCHA's evaluation grid in `pareto`'s front.json format (`SetFile`),
    with the number of cells evaluated."""
    from mocha_torch.columns import candidate_row
    from mocha_torch.metrics import non_dominated
    from mocha_torch.search.results import SetFile

    robot, returns = front["robot"], front["result"]["returns"]
    keep = non_dominated(returns)
    rows = [candidate_row(robot, front["tradeoffs"][i], front["designs"][i], returns[i]) for i in keep.nonzero()[0]]
    return SetFile(robot.name, list(robot.objective_names), [], rows).to_json() | {"cells": int(len(returns))}


def trimmed_history(run_dir: RunDir) -> list[dict]:
    """Every evaluation row and at most HISTORY_ROWS evenly spaced training rows (the last one kept)."""
    rows = run_dir.history().rows
    train = [i for i, r in enumerate(rows) if ITERATION_KEY in r]
    stride = max(1, -(-len(train) // HISTORY_ROWS))
    kept = set(train[::stride]) | set(train[-1:]) | {i for i, r in enumerate(rows) if ITERATION_KEY not in r}
    return [rows[i] for i in sorted(kept)]


def search(run_dir: RunDir, what: str, options: str) -> float:
    """`mocha-torch pareto|generalist RUN_DIR OPTIONS`; its wall-clock in seconds."""
    command = [sys.executable, "-m", "mocha_torch", what, str(run_dir), *shlex.split(options)]
    print("$", shlex.join(command), flush=True)
    start = time.perf_counter()
    subprocess.run(command, check=True)
    return time.perf_counter() - start


def search_figures(run_dir: RunDir) -> dict:
    """The NSGA-III archive front against random search at the same budget, and the Design Pareto sets
    (means over the search seeds)."""
    from run_files import pareto_file  # benchmarks/, the script's own directory

    summary = pareto_file(run_dir).summary
    return {front: {method: {m: getattr(getattr(getattr(summary, front), method), m).mean
                             for m in ("hypervolume", "spacing", "size")}
                    for method in ("nsga3", "random")}
            for front in ("archive_front", "design_pareto_set")}


def save_seed(args, seed: int, run_dir: RunDir, out: SeedResults, reached: bool, command: list[str]) -> dict:
    """Evaluate the seed's final policy on MOCHA's grid and write its row files."""
    from mocha_torch.system import device_name, versions

    front = final_front(run_dir)
    run, result = front["run"], front["result"]
    history = trimmed_history(run_dir)
    train_rows = [r for r in history if ITERATION_KEY in r]
    saved_front = front_file(front)
    summary = {"robot": args.robot, "arch": args.arch, "seed": seed, "trained_together": args.seeds,
               "steps_budget": args.steps,
               "env_steps": run.env_steps, "iterations": run.iteration, "budget_reached": reached,
               "hypervolume": result["hypervolume"], "spacing": result["spacing"],
               "front_points": len(saved_front["front"]), "final_eval_s": front["eval_s"],
               "wall_s": train_rows[-1]["charts/wall_s"] if train_rows else None,
               "preset": args.preset, "config": run_dir.config(),
               "card": device_name(front["device"]), "versions": versions(), "command": shlex.join(command)}
    out.path.mkdir(parents=True, exist_ok=True)
    for stale in SeedResults.SEARCHED:  # from a --force'd earlier row
        getattr(out, stale).unlink(missing_ok=True)
    write_text(out.history, "".join(json.dumps(r) + "\n" for r in history))
    write_text(out.front, json.dumps(saved_front, indent=1))
    write_text(out.summary, json.dumps(summary, indent=1))
    print(f"{out.path}: MOCHA hypervolume {summary['hypervolume']:.4g}, spacing {summary['spacing']:.4g} at "
          f"{summary['env_steps']:.4g} env steps", flush=True)
    return summary


def search_seed(args, run_dir: RunDir, out: SeedResults, summary: dict) -> None:
    """`pareto`, then `generalist`, on the seed's run; the row's files are rewritten after each, so a
    run stopped during the second keeps the first."""
    from mocha_torch.search.results import GeneralistFile

    summary["search_s"] = {"pareto": search(run_dir, "pareto", args.pareto_options)}
    summary["search"] = search_figures(run_dir)
    shutil.copyfile(run_dir.pareto.summary, out.pareto_summary)
    shutil.copyfile(run_dir.pareto.front_json, out.pareto_front)
    write_text(out.summary, json.dumps(summary, indent=1))
    summary["search_s"]["generalist"] = search(run_dir, "generalist", args.generalist_options)
    generalist = GeneralistFile.from_json(json.loads(run_dir.generalist.summary.read_text()))
    summary["generalist_hypervolume"] = next(d["hypervolume"] for d in generalist.designs if d["label"] == "generalist")
    shutil.copyfile(run_dir.generalist.summary, out.generalist)
    write_text(out.summary, json.dumps(summary, indent=1))


def done(out: SeedResults) -> bool:
    """Whether a seed is saved at its full budget (one stopped by --max-minutes may continue)."""
    return out.summary.exists() and json.loads(out.summary.read_text())["budget_reached"]


def cmd_run(args, train_options: list[str], command: list[str]) -> None:
    row = row_name(args.robot, args.arch, args.steps)
    outs = {seed: SeedResults(args.results / row / f"seed{seed}") for seed in args.seeds}
    saved = [str(out.path) for out in outs.values() if done(out)]
    if saved and not args.force:
        raise SystemExit(f"error: {', '.join(saved)} already saved; give --force to train them afresh, "
                         f"or choose other --seeds")
    deadline = time.monotonic() + 60 * args.max_minutes if args.max_minutes else None
    group = args.work_dir / row / f"seeds_{'_'.join(map(str, args.seeds))}"
    if args.force and saved:
        shutil.rmtree(group, ignore_errors=True)
    reached = train_seeds(args, group, train_options, deadline)
    for seed, out in outs.items():
        run_dir = RunDir(group).seed_dir(seed)
        if not run_dir.checkpoint.exists():  # --max-minutes came before the first checkpoint
            print(f"seed {seed}: stopped before its first checkpoint; nothing saved", flush=True)
            continue
        summary = save_seed(args, seed, run_dir, out, reached, command)
        if args.search:
            search_seed(args, run_dir, out, summary)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="train the seeds of one row, evaluate, search, save")
    run.add_argument("--robot", required=True)
    run.add_argument("--arch", choices=("mdh", "mlp"), required=True)
    run.add_argument("--seeds", type=int, nargs="+", required=True)
    run.add_argument("--steps", type=read_steps, required=True, help="env steps per seed, e.g. 3e9")
    run.add_argument("--preset", help="train's preset (default: train's: paper on a GPU, cpu on a CPU)")
    run.add_argument("--search", action="store_true", help="also run pareto and generalist on every seed")
    run.add_argument("--pareto-options", default="", help="options of mocha-torch pareto, one string")
    run.add_argument("--generalist-options", default="", help="options of mocha-torch generalist, one string")
    run.add_argument("--force", action="store_true", help="train seeds already saved afresh (their run directories too)")
    run.add_argument("--max-minutes", type=float, help="stop training after this many minutes (all seeds)")
    run.add_argument("--work-dir", type=Path, default=Path("runs/paper_table"), help="where the runs train")
    run.add_argument("--results", type=Path, default=Path("docs/results"))
    report = sub.add_parser("report", help="rebuild docs/results.md's table and figures from the saved rows")
    report.add_argument("--results", type=Path, default=Path("docs/results"))
    report.add_argument("--doc", type=Path, default=Path("docs/results.md"))
    argv = sys.argv[1:] if argv is None else argv
    args, rest = parser.parse_known_args(argv)
    if args.command == "run":
        cmd_run(args, rest, ["python", "benchmarks/paper_table.py", *argv])
    else:
        if rest:
            parser.error(f"unknown options {' '.join(rest)}")
        from table_report import write_report  # benchmarks/, the script's own directory

        write_report(args.results, args.doc)


if __name__ == "__main__":
    main()
