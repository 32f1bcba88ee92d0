"""The learning check of a speed change: runs with and without it, one per seed, searched alike.

  python benchmarks/learning_check.py MODE:SEED=RUN_DIR|MODE=RUN [...] [--baseline MODE]
                                      [--front pareto|eval_mocha] [--json FILE] [--figure FILE]

Every RUN_DIR holds what `mocha-torch train` and `mocha-torch pareto` wrote (history.jsonl,
pareto/summary.json); `MODE=RUN` names every seed run `RUN/seedN` of `train --seeds` at once. A
change passes when it does not lower the Design Pareto front's hypervolume at a fixed number of
env steps, so the runs of one check should share their env steps, configuration and search.
`--front eval_mocha` scores each run by its last MOCHA evaluation in history.jsonl instead (the
paper's table's metric; no search needed, and no random search to show). Prints, in Markdown: one
row per run (the front's hypervolume and spacing, the random search's hypervolume, the last
quick-evaluation hypervolume, median env steps/s, collection and update seconds); per mode the
mean and standard deviation over its seeds; and per mode other than the baseline, over the seeds
both have, the mean relative hypervolume change against the baseline, its standard error, and how
many seeds went up. The spread between seeds is the scale to read a change against. Where every
run has MOCHA evaluations, a last table gives each mode's MOCHA hypervolume at each env step all
runs evaluated: the mean over seeds with its percentile-bootstrap 95% interval
(`table_report.interval`); `--figure` draws it. Rates compare only between runs on one card
(compare_fronts.py names each run's card from its system.jsonl).
"""

from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import numpy as np

from mocha_torch.plots import median_over_iterations
from mocha_torch.run_dir import History, RunDir
from run_files import front_figures, labelled_run, pareto_file  # benchmarks/, the script's own directory
from table_report import interval


FRONTS = ("pareto", "eval_mocha")
"""What scores a run: its searched Design Pareto set (pareto/summary.json), or its last MOCHA evaluation."""


def run_arg(text: str) -> list[tuple[str, int, RunDir]]:
    """`MODE:SEED=RUN_DIR`, one run; or `MODE=RUN`, every seed run `RUN/seedN` of `train --seeds`."""
    form = "MODE:SEED=RUN_DIR (e.g. eager:0=runs/e0) or MODE=RUN, RUN holding seedN/ folders"
    mode, sep, where = text.partition("=")
    if sep and mode and where and ":" not in mode:
        seeds = RunDir(where).seed_runs(holding=RunDir.FILES["history_file"])
        if not seeds:
            raise argparse.ArgumentTypeError(f"{where} holds no seedN/history.jsonl: name a run trained with "
                                             f"--seeds, or one run as MODE:SEED=RUN_DIR")
        return [(mode, run.seed, run) for run in seeds]
    key, path = labelled_run(text, (lambda r: r.history_file,), "train, then run `mocha-torch pareto` first", form)
    mode, colon, seed = key.partition(":")
    if not colon or not mode or not seed.isdigit():
        raise argparse.ArgumentTypeError(f"expected {form}, got {text!r}")
    return [(mode, int(seed), path)]


def front_of(run: RunDir, history: History, front: str) -> dict:
    """The run's hypervolume, spacing and random search's hypervolume under `front` (one of `FRONTS`;
    `history`: the run's, read once); raises ValueError naming what is missing and what makes it."""
    if front == "pareto":
        if not run.pareto.summary.is_file():
            raise ValueError(f"{run.pareto.summary} does not exist: run `mocha-torch pareto` first, or score the "
                             "runs by --front eval_mocha")
        return front_figures(pareto_file(run).summary)
    evals = history.evaluations("eval_mocha")
    if not evals:
        raise ValueError(f"{run.history_file} holds no MOCHA evaluation: train with --mocha-eval-every N")
    return {"hypervolume": evals[-1]["eval_mocha/hypervolume"], "spacing": evals[-1]["eval_mocha/spacing"],
            "random_hypervolume": float("nan")}


def measure(run: RunDir, front: str = "pareto") -> dict:
    history = run.history()
    train, evals = history.iterations, history.evaluations("eval")
    return {**front_of(run, history, front), "env_steps": train[-1]["env_steps"],
            "quick_eval_hypervolume": evals[-1]["eval/hypervolume"] if evals else float("nan"),
            "env_steps_per_s": median_over_iterations(train),
            "collect_s": median_over_iterations(train, "charts/collect_s"),
            "update_s": median_over_iterations(train, "charts/learn_s"),
            "mocha_curve": [[r["env_steps"], r["eval_mocha/hypervolume"]] for r in history.evaluations("eval_mocha")]}


def curves(runs: dict[tuple[str, int], dict]) -> dict[str, list[dict]]:
    """Per mode, at each env step every run evaluated with MOCHA's grid: the mean hypervolume over the
    mode's seeds and its bootstrap 95% interval (empty where some run has no MOCHA evaluation)."""
    steps = set.intersection(*({step for step, _ in r["mocha_curve"]} for r in runs.values()))
    out = {}
    for mode in dict.fromkeys(m for m, _ in runs):
        seeds = [dict(r["mocha_curve"]) for (m, _), r in runs.items() if m == mode]
        out[mode] = []
        for step in sorted(steps):
            hv = np.array([seed[step] for seed in seeds])
            low, high = interval(hv)
            out[mode].append({"env_steps": step, "mean": float(hv.mean()), "low": low, "high": high})
    return out


def plot_curves(found: dict[str, list[dict]], path: Path) -> None:
    from mocha_torch.plots import pyplot, save

    fig, ax = pyplot().subplots(figsize=(6, 4))
    for mode, points in found.items():
        x = [p["env_steps"] for p in points]
        line, = ax.plot(x, [p["mean"] for p in points], marker="o", label=f"{mode} (mean, 95% bootstrap band)")
        ax.fill_between(x, [p["low"] for p in points], [p["high"] for p in points], color=line.get_color(), alpha=0.2)
    ax.set(xlabel="env steps", ylabel="MOCHA evaluation hypervolume")
    ax.legend(fontsize=8)
    save(fig, path)


def paired(runs: dict[tuple[str, int], dict], mode: str, baseline: str) -> dict | None:
    seeds = sorted(s for m, s in runs if m == mode and (baseline, s) in runs)
    if not seeds:
        return None
    change = [runs[mode, s]["hypervolume"] / runs[baseline, s]["hypervolume"] - 1 for s in seeds]
    sem = statistics.stdev(change) / len(change) ** 0.5 if len(change) > 1 else float("nan")
    return {"seeds": seeds, "mean_change": statistics.mean(change), "standard_error": sem,
            "seeds_up": sum(c > 0 for c in change)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=run_arg, metavar="MODE:SEED=RUN_DIR|MODE=RUN")
    parser.add_argument("--baseline", help="the mode the others are compared with (default: the first run's)")
    parser.add_argument("--front", choices=FRONTS, default="pareto",
                        help="score each run by its searched Design Pareto set (default) or its last MOCHA evaluation")
    parser.add_argument("--json", type=Path, help="also write every number here")
    parser.add_argument("--figure", type=Path, help="draw each mode's MOCHA hypervolume against env steps here (.png)")
    args = parser.parse_args()
    runs: dict[tuple[str, int], dict] = {}
    for mode, seed, path in (run for given in args.runs for run in given):
        if (mode, seed) in runs:
            parser.error(f"{mode}:{seed} is given twice")
        try:
            runs[mode, seed] = measure(path, args.front)
        except ValueError as e:
            parser.error(str(e))
    modes = list(dict.fromkeys(m for m, _ in runs))
    baseline = args.baseline or modes[0]
    if baseline not in modes:
        parser.error(f"--baseline {baseline!r} is none of the modes given: {', '.join(modes)}")
    found = curves(runs)
    if args.figure and not any(found.values()):
        parser.error("--figure draws MOCHA evaluations at env steps all runs share, and there are none: train with "
                     "--mocha-eval-every N")

    print("| mode | seed | hypervolume | spacing | random search HV | last quick-eval HV | env steps | "
          "env steps/s | collect s | update s |\n" + "|---" * 10 + "|")
    for (mode, seed), r in runs.items():
        print(f"| {mode} | {seed} | {r['hypervolume']:.4g} | {r['spacing']:.3g} | {r['random_hypervolume']:.4g} | "
              f"{r['quick_eval_hypervolume']:.3g} | {r['env_steps']:.4g} | {r['env_steps_per_s']:.3g} | "
              f"{r['collect_s']:.4f} | {r['update_s']:.4f} |")
    summary = {}
    print("\n| mode | seeds | hypervolume mean | std | env steps/s mean | HV change vs "
          f"{baseline} (mean +- s.e.) | seeds up |\n" + "|---" * 7 + "|")
    for mode in modes:
        hv = [r["hypervolume"] for (m, _), r in runs.items() if m == mode]
        rate = statistics.mean(r["env_steps_per_s"] for (m, _), r in runs.items() if m == mode)
        pair = paired(runs, mode, baseline) if mode != baseline else None
        summary[mode] = {"hypervolume_mean": statistics.mean(hv),
                         "hypervolume_std": statistics.stdev(hv) if len(hv) > 1 else float("nan"),
                         "env_steps_per_s_mean": rate, "paired": pair}
        change = (f"{pair['mean_change']:+.1%} +- {pair['standard_error']:.1%} | {pair['seeds_up']} of "
                  f"{len(pair['seeds'])}") if pair else "| "
        print(f"| {mode} | {len(hv)} | {summary[mode]['hypervolume_mean']:.4g} | "
              f"{summary[mode]['hypervolume_std']:.3g} | {rate:.3g} | {change} |")
    if any(found.values()):
        print("\n| env steps | " + " | ".join(f"{mode} MOCHA HV mean [95% CI]" for mode in found) + " |\n"
              + "|---" * (len(found) + 1) + "|")
        for i, point in enumerate(next(iter(found.values()))):
            cells = (f"{p[i]['mean']:.4g} [{p[i]['low']:.4g}, {p[i]['high']:.4g}]" for p in found.values())
            print(f"| {point['env_steps']:.4g} | " + " | ".join(cells) + " |")
    if args.figure:
        plot_curves(found, args.figure)
    if args.json:
        args.json.write_text(json.dumps({"baseline": baseline, "modes": summary, "curves": found,
                                         "runs": [{"mode": m, "seed": s, **r} for (m, s), r in runs.items()]},
                                        indent=1))


if __name__ == "__main__":
    main()
