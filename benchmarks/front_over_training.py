"""The Design Pareto front's hypervolume and spacing over training, from the checkpoints a run kept.

  python benchmarks/front_over_training.py LABEL=RUN_DIR [LABEL=RUN_DIR ...] -o curves.png
      [pareto's options: --pop-size, --generations, --seeds, ...] [--device cuda]

Train with `--keep-checkpoints N`: every N iterations a `checkpoint_ITERATION.pt` stays beside
the final `checkpoint.pt`. For each of them this runs the search of `mocha-torch pareto`
(NSGA-III, then the Design Pareto set re-evaluated; the options are pareto's, at its defaults
unless given), and records the env steps, the training wall-clock at that checkpoint (from
history.jsonl), the front's hypervolume and spacing, and the random search's hypervolume. They
go to `RUN_DIR/front_over_training.json` after every checkpoint; a checkpoint already there
with the same search options is not searched again, so a stopped command can be rerun. The
figure: hypervolume and spacing against env steps and against wall-clock, one line per run
(the quick evaluation's version of it is `compare_runs.py`). A RUN_DIR without checkpoints but
with its `front_over_training.json` (a run brought back from a GPU machine without its
checkpoints) is drawn from that file, with the options it was searched with.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
from pathlib import Path

from mocha_torch.cli import search_config
from mocha_torch.plots import plot_front_curves
from mocha_torch.run_dir import RunDir
from mocha_torch.runner.run import load_run
from mocha_torch.search.design_front import ParetoConfig, design_front
from run_files import front_figures, labelled_run  # benchmarks/, the script's own directory

RESULT_FILE = "front_over_training.json"
"""This script's file in a run directory."""


def run_arg(text: str) -> tuple[str, RunDir]:
    fix = "train it with `mocha-torch train ... --keep-checkpoints N` first"
    label, run = labelled_run(text, (lambda r: r.history_file,), fix)
    if not run.checkpoints() and not (run.path / RESULT_FILE).is_file():
        raise argparse.ArgumentTypeError(f"{run.path} holds no checkpoint and no {RESULT_FILE}: {fix}")
    return label, run


def series(run_dir: RunDir, cfg: ParetoConfig, device: str | None) -> list[dict]:
    """One row per distinct checkpoint (the final one is skipped where a kept one has its iteration)."""
    file = run_dir.path / RESULT_FILE
    saved = json.loads(file.read_text()) if file.is_file() else {}
    options = json.loads(json.dumps(dataclasses.asdict(cfg)))  # as saved: tuples become lists
    rows = {r["iteration"]: r for r in saved.get("rows", [])} if saved.get("search") == options else {}
    if not run_dir.checkpoints() and not rows:
        raise ValueError(f"{file} holds another search ({saved.get('search')}) and {run_dir.path} no checkpoint to "
                         "search again: pass the options that file was made with")
    wall = {r["iteration"]: r["charts/wall_s"] for r in run_dir.history().iterations}
    for checkpoint in run_dir.checkpoints():
        run = load_run(checkpoint, device=device)
        if run.iteration in rows:
            continue
        summary = design_front(run, cfg, progress=lambda message: None).summary
        rows[run.iteration] = {"checkpoint": checkpoint.name, "iteration": run.iteration, "env_steps": run.env_steps,
                               "wall_s": wall[run.iteration], **front_figures(summary)}
        print(f"{run_dir.path} {checkpoint.name}: {run.env_steps:.4g} env steps, hypervolume "
              f"{rows[run.iteration]['hypervolume']:.4g}, spacing {rows[run.iteration]['spacing']:.4g}", flush=True)
        file.write_text(json.dumps({"search": options, "rows": sorted(rows.values(), key=lambda r: r["iteration"])},
                                   indent=1))
    return sorted(rows.values(), key=lambda r: r["iteration"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=run_arg, metavar="LABEL=RUN_DIR")
    parser.add_argument("-o", "--output", required=True, type=Path, help="the figure (.png)")
    parser.add_argument("--device", help="torch device for the rollouts (default: the run's, or cpu without a GPU)")
    parser.add_argument("--constraint", dest="constraints", action="append", default=[], metavar="EXPR",
                        help="a design constraint, as pareto's")
    args, options = parser.parse_known_args()  # the rest are pareto's search options
    cfg = search_config(args, ParetoConfig, options, prog="benchmarks/front_over_training.py")
    try:
        rows = {label: series(path, cfg, args.device) for label, path in args.runs}
    except ValueError as e:
        parser.error(str(e))
    print(f"wrote {plot_front_curves(rows, args.output, 'Design Pareto front')}")
    for label, points in rows.items():
        print(f"{label}: " + ", ".join(f"{r['env_steps']:.3g} steps {r['hypervolume']:.4g}" for r in points))


if __name__ == "__main__":
    main()
