"""Several runs' Design Pareto fronts overlaid, and one results-table row per run (docs/results.md).

  python benchmarks/compare_fronts.py LABEL=RUN_DIR [LABEL=RUN_DIR ...] -o fronts.png [--card NAME]

Every RUN_DIR holds what `mocha-torch train` and `mocha-torch pareto` wrote (history.jsonl,
pareto/front.json, pareto/summary.json) for one robot. The figure is `plots.plot_front` of the
saved fronts (3-D and its slices for three objectives, each objective's extreme starred). The
table row of each run, in Markdown: the front's hypervolume and spacing (NSGA-III, and the
random search of the same evaluations), env steps, training wall-clock (the last history row's,
quick evaluations included), median env steps/s, the card (from the run's system.jsonl, else
`--card`), and the walker's leg symmetry where there is one.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from mocha_torch.plots import median_over_iterations, plot_front
from mocha_torch.run_dir import RunDir
from run_files import front_figures, labelled_run, pareto_file  # benchmarks/, the script's own directory


def run_dir(text: str) -> tuple[str, RunDir]:
    return labelled_run(text, (lambda r: r.history_file, lambda r: r.pareto.front_json, lambda r: r.pareto.summary),
                        "train and run `mocha-torch pareto` first")


def table_cells(label: str, run: RunDir, card: str) -> list[str]:
    saved = pareto_file(run)
    train = run.history().iterations
    rate = median_over_iterations(train)
    front = front_figures(saved.summary)
    cells = [label, saved.robot, f"{front['hypervolume']:.4g}", f"{front['spacing']:.4g}",
             f"{front['random_hypervolume']:.4g}", f"{train[-1]['env_steps']:.4g}",
             f"{train[-1]['charts/wall_s']:.0f} s", f"{rate:.3g}", trained_on(run) or card]
    if saved.leg_symmetry:
        cells.append(f"{saved.leg_symmetry['share_within_10_percent']:.2f}")
    return cells


def trained_on(run: RunDir) -> str:
    """The devices the run's starts recorded (its system rows, written by runs since they existed)."""
    return " + ".join(dict.fromkeys(row["device"] for row in run.system_rows()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=run_dir, metavar="LABEL=RUN_DIR")
    parser.add_argument("-o", "--output", required=True, type=Path, help="the figure (.png)")
    parser.add_argument("--card", default="", help="the card, for runs without system.jsonl")
    parser.add_argument("--title", default="")
    args = parser.parse_args()
    fronts, names = {}, None
    for label, run in args.runs:
        saved = json.loads(run.pareto.front_json.read_text())
        if names is not None and saved["objectives"] != names:
            parser.error(f"{run.path} has objectives {saved['objectives']}, the first run {names}: compare one robot")
        names = saved["objectives"]
        fronts[label] = np.array([[row[f"return_{o}"] for o in names] for row in saved["front"]])
    for written in plot_front(fronts, names, args.output, title=args.title):
        print(f"wrote {written}")
    rows = [table_cells(label, run, args.card) for label, run in args.runs]
    header = ["run", "robot", "hypervolume", "spacing", "random search HV", "env steps", "train wall-clock",
              "env steps/s", "card", "designs with legs within 10%"][:max(map(len, rows))]
    for cells in [header, ["---"] * len(header), *rows]:
        print("| " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
