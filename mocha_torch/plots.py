"""Figures for designers: fronts, link scales along a front, fixed-design fronts (PNG)."""

from __future__ import annotations

from itertools import combinations
from pathlib import Path

import numpy as np

from mocha_torch.files import reading, writing
from mocha_torch.run_dir import EVAL_KINDS, ITERATION_KEY, History, RunDir


def pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save(fig, path: Path, **options) -> None:
    """Lay out `fig`, write it to `path` (an error names the file) and close it."""
    fig.tight_layout()
    try:
        with writing(path):
            fig.savefig(path, **options)
    finally:
        pyplot().close(fig)


def plot_front(fronts: dict[str, np.ndarray], objective_names, path: Path, title: str = "") -> list[Path]:
    """Design Pareto fronts (label -> returns [F, n_obj]), extremes marked: a 2-D plot, or a 3-D
    plot and its three 2-D slices. Returns the files written."""
    plt = pyplot()
    n = len(objective_names)
    written = []
    pairs = list(combinations(range(n), 2))
    if n == 3:
        fig = plt.figure(figsize=(6, 5))
        ax = fig.add_subplot(projection="3d")
        for label, r in fronts.items():
            ax.scatter(r[:, 0], r[:, 1], r[:, 2], s=12, label=label)
        ax.set_xlabel(objective_names[0]), ax.set_ylabel(objective_names[1]), ax.set_zlabel(objective_names[2])
        ax.set_title(title), ax.legend()
        save(fig, path)
        written.append(path)
    for i, j in pairs:
        fig, ax = plt.subplots(figsize=(5, 4))
        for label, r in fronts.items():
            color = ax.scatter(r[:, i], r[:, j], s=14, label=label).get_facecolor()[0]
            for k in (i, j):  # mark each objective's extreme, in its front's colour
                best = r[np.argmax(r[:, k])]
                ax.scatter(best[i], best[j], marker="*", s=160, color=color, edgecolor="k", zorder=3)
        ax.set_xlabel(f"{objective_names[i]} return"), ax.set_ylabel(f"{objective_names[j]} return")
        ax.set_title(title), ax.legend()
        out = path if n == 2 else path.with_name(f"{path.stem}_{objective_names[i]}_{objective_names[j]}.png")
        save(fig, out)
        written.append(out)
    return written


def plot_link_scales(w_star: np.ndarray, scales: np.ndarray, design_names, objective_names, path: Path) -> Path:
    """How each link's scale changes along the front: one panel per objective's weight in w*."""
    plt = pyplot()
    n = len(objective_names)
    fig, axes = plt.subplots(1, n, figsize=(4.5 * n, 3.8), sharey=True)
    for o, ax in enumerate(np.atleast_1d(axes)):
        order = np.argsort(w_star[:, o])
        for k, name in enumerate(design_names):
            ax.plot(w_star[order, o], scales[order, k], marker="o", ms=3, lw=1, label=name)
        ax.set_xlabel(f"weight of {objective_names[o]} in w*")
        ax.axhline(1.0, color="grey", lw=0.5, ls="--")
    np.atleast_1d(axes)[0].set_ylabel("link scale (1 = original)")
    np.atleast_1d(axes)[-1].legend(fontsize=7)
    save(fig, path)
    return path


def plot_fixed_design_fronts(fronts: dict[str, np.ndarray], hypervolumes: dict[str, float], objective_names,
                             path: Path) -> list[Path]:
    """Each chosen design's own front over trade-offs, its hypervolume in the legend."""
    labelled = {f"{label} (HV {hypervolumes[label]:.3g})": r for label, r in fronts.items()}
    return plot_front(labelled, objective_names, path, title="fixed-design fronts")


def median_over_iterations(train: list[dict], key: str = ITERATION_KEY) -> float:
    """The median of a training-row metric, skipping the first two iterations (compilation,
    kernel loads and graph capture slow them) where there are more."""
    import statistics

    return statistics.median(r[key] for r in train[2:] or train)


def plot_front_curves(series: dict[str, list[dict]], path: Path, what: str) -> Path:
    """Hypervolume and spacing of several runs' fronts against env steps and against training
    wall-clock, one line per run; each row has `env_steps`, `wall_s`, `hypervolume`, `spacing`."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for label, points in series.items():
        for i, metric in enumerate(("hypervolume", "spacing")):
            for j, x in enumerate(("env_steps", "wall_s")):
                axes[i, j].plot([p[x] for p in points], [p[metric] for p in points], marker="o", label=label)
    for i, metric in enumerate(("hypervolume", "spacing")):
        for j, x in enumerate(("env steps", "training wall-clock (s)")):
            axes[i, j].set(title=f"{what}: {metric}", xlabel=x)
    axes[0, 0].legend()
    save(fig, path)
    return Path(path)


def plot_run_comparison(histories: dict[str, Path], path: Path, kind: str = "eval") -> Path:
    """An evaluation front's (`kind`, one of `EVAL_KINDS`) hypervolume and spacing of several runs
    (their history.jsonl), against env steps and against training wall-clock."""
    what, option = EVAL_KINDS[kind]
    series = {}
    for label, history in histories.items():
        evals = History.read(history).evaluations(kind)
        if not evals:
            raise ValueError(f"{history} has no {what} rows: train with {option} N > 0")
        series[label] = [{"env_steps": r["env_steps"], "wall_s": r["charts/wall_s"],
                          "hypervolume": r[f"{kind}/hypervolume"], "spacing": r[f"{kind}/spacing"]} for r in evals]
    return plot_front_curves(series, path, what)


def plot_history(run_dir: RunDir, path: Path) -> Path:
    """Training curves from a run's history: per-step rewards, and the hypervolume and spacing of
    both evaluation fronts (ours, `eval/`, and MOCHA's, `eval_mocha/`), against env steps."""
    with reading(run_dir.history_file, "fix or delete it; the run's checkpoint does not need it"):
        history = run_dir.history()
        train = history.iterations
        steps = np.array([r["env_steps"] for r in train], dtype=np.float64)
        rewards = {key.removeprefix("charts/reward_per_step_"): np.array([r[key] for r in train], dtype=np.float64)
                   for key in sorted({k for r in train for k in r if k.startswith("charts/reward_per_step_")})}
        evals = {label: np.array([[r["env_steps"], r[f"{kind}/hypervolume"], r[f"{kind}/spacing"]]
                                  for r in history.evaluations(kind)], dtype=np.float64).reshape(-1, 3)
                 for kind, (label, _) in EVAL_KINDS.items()}
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(14, 3.8))
    for name, values in rewards.items():
        axes[0].plot(steps, values, label=name)
    axes[0].set_title("reward per step (shared terms included)"), axes[0].legend()
    for label, (e_steps, hypervolume, spacing) in ((label, e.T) for label, e in evals.items() if len(e)):
        axes[1].plot(e_steps, hypervolume, marker="o", label=label)
        axes[2].plot(e_steps, spacing, marker="o", label=label)
    for ax, what in ((axes[1], "hypervolume"), (axes[2], "spacing")):
        ax.set_title(f"evaluation fronts: {what}")
        if ax.lines:
            ax.legend()
    for ax in axes:
        ax.set_xlabel("env steps")
    save(fig, path)
    return path


def plot_gallery(images: list[np.ndarray], labels: list[str], path: Path, columns: int = 4, title: str = "") -> Path:
    """Pictures side by side in a grid, each titled with its label."""
    plt = pyplot()
    columns = min(columns, len(images))
    rows = -(-len(images) // columns)
    height, width = images[0].shape[:2]
    aspect = min(max(height / width, 0.1), 10.0)  # pictures of extreme proportions are letterboxed: a figure of inches
    fig, axes = plt.subplots(rows, columns, figsize=(3.2 * columns, 3.2 * rows * aspect + 0.3), squeeze=False)
    for ax in axes.flat:
        ax.axis("off")
    for ax, image, label in zip(axes.flat, images, labels):
        ax.imshow(image)
        ax.set_title(label, fontsize=9)
    if title:
        fig.suptitle(title)
    save(fig, path, dpi=100)
    return Path(path)
