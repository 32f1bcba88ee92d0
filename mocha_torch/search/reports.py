"""Files a designer can use: JSON, CSV, MJCF and PNG under RUN_DIR/pareto and RUN_DIR/generalist,
and the searches' final metrics in the run's TensorBoard log."""

from __future__ import annotations

import csv
import dataclasses
import json
from pathlib import Path

import numpy as np

from envs.builder import design_mjcf
from envs.parametric import design_to_scales
from mocha_torch.columns import candidate_row, constraint_columns, design_columns
from mocha_torch.files import write_text, writing
from mocha_torch.plots import plot_fixed_design_fronts, plot_front, plot_link_scales
from mocha_torch.policy import TrainedPolicy
from mocha_torch.search.constraints import mirrored_links
from mocha_torch.search.pareto import SearchResult, archive_front
from mocha_torch.search.results import (
    DesignParetoSet, GeneralistFile, GeneralistResult, ParetoFile, ParetoResult, SetFile,
)


def _write_csv(path: Path, rows: list[dict]) -> None:
    with writing(path), open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _write_json(path: Path, content) -> None:
    write_text(path, json.dumps(content.to_json(), indent=2))


def _tensorboard(run: TrainedPolicy, scalars: dict[str, float]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    with writing(run.dir.tensorboard), SummaryWriter(str(run.dir.tensorboard)) as writer:
        for tag, value in scalars.items():
            writer.add_scalar(tag, value, run.env_steps)


def front_rows(front: DesignParetoSet, robot) -> list[dict]:
    """One row per evaluation trade-off of a Design Pareto set: w*, then `candidate_row` with
    the re-evaluated returns (for JSON and CSV)."""
    names, g = robot.objective_names, front.g
    return [{f"w_star_{n}": float(v) for n, v in zip(names, front.w_star[e])}
            | candidate_row(robot, front.w_tilde[e], front.designs[e], front.returns[e], None if g is None else g[e])
            for e in range(len(front.w_star))]


def archive_front_rows(archive: SearchResult, robot) -> list[dict]:
    """One `candidate_row` per entry of the archive front, with the returns the search saw."""
    g = archive.constraints
    return [candidate_row(robot, archive.tradeoffs[i], archive.designs[i], archive.returns[i],
                          None if g is None else g[i])
            for i in archive_front(archive)]


def leg_symmetry(link_names, designs: np.ndarray) -> dict | None:
    """How alike mirrored links (`left_X` and `right_X`) are across `designs [n, design_dim]`:
    per segment X, the mean and largest |s_left - s_right| / ((s_left + s_right) / 2) of the
    link scales, and the share of designs whose segments all differ by under 10%. None for a
    robot without mirrored links (the cheetah)."""
    pairs = mirrored_links(link_names)
    if not pairs:
        return None
    scales = design_to_scales(np.unique(np.asarray(designs), axis=0))
    gaps = {x: np.abs(scales[:, i] - scales[:, j]) / ((scales[:, i] + scales[:, j]) / 2) for x, i, j in pairs}
    return {"designs": len(scales),
            "relative_difference": {x: {"mean": float(g.mean()), "max": float(g.max())} for x, g in gaps.items()},
            "share_within_10_percent": float(np.mean(np.all(np.stack(list(gaps.values())) < 0.1, axis=0)))}


def write_pareto(run: TrainedPolicy, result: ParetoResult, tensorboard: bool = True) -> Path:
    """Files of `RUN_DIR/pareto/` (docs/search.md) and, if `tensorboard`, the final metrics."""
    robot, files = run.robot, run.dir.pareto
    files.designs.mkdir(parents=True, exist_ok=True)
    best = result.best
    front = best.design_pareto_set.nsga3
    rows = front_rows(front, robot)
    _write_csv(files.front_csv, rows)
    archive = best.archive
    _write_csv(files.archive_csv, archive_front_rows(archive, robot))
    _write_csv(files.random_csv, archive_front_rows(best.random_archive, robot))  # the baseline's, alike
    constraints = list(result.constraints)
    summary = result.summary
    _write_json(files.summary, ParetoFile(robot.name, run.policy.arch, run.env_steps, summary,
                                          dataclasses.asdict(result.config), constraints, best.seed,
                                          [s.figures() for s in result.seeds],
                                          leg_symmetry(robot.design_names, front.designs)))
    _write_json(files.front_json, SetFile(robot.name, list(robot.objective_names), constraints, rows))
    for stale in files.design_files():  # from an earlier write with another best seed
        stale.unlink()
    for i, d in enumerate(np.unique(front.designs, axis=0)):
        write_text(files.design_file(i), design_mjcf(robot, d))
    names = robot.objective_names
    arch = "MDH" if run.policy.arch == "mdh" else "MDMLP"
    plot_front({f"{arch} + NSGA-III archive front": archive.returns[archive_front(archive)],
                f"{arch} + NSGA-III Design Pareto set": front.returns,
                "random search Design Pareto set": best.design_pareto_set.random.returns},
               names, files.front_png, title=f"{robot.name} Design Pareto front")
    plot_link_scales(front.w_star, design_to_scales(front.designs), robot.design_names, names, files.link_scales_png)
    if tensorboard:
        fronts, sets = summary.archive_front, summary.design_pareto_set
        _tensorboard(run, {"search/archive_front_hypervolume": fronts.nsga3.hypervolume.mean,
                           "search/archive_front_spacing": fronts.nsga3.spacing.mean,
                           "search/pareto_hypervolume": sets.nsga3.hypervolume.mean,
                           "search/pareto_spacing": sets.nsga3.spacing.mean,
                           "search/random_hypervolume": sets.random.hypervolume.mean,
                           "search/tied_hypervolume": sets.tied.hypervolume.mean})
    return files.path


def write_generalist(run: TrainedPolicy, result: GeneralistResult) -> Path:
    """Files of `RUN_DIR/generalist/` (docs/search.md) and the generalist's hypervolume in TensorBoard."""
    robot, files = run.robot, run.dir.generalist
    files.path.mkdir(parents=True, exist_ok=True)
    chosen = []
    for label, d in result.chosen.items():
        write_text(files.design_file(label), design_mjcf(robot, d))
        g = (result.constraint_values or {}).get(label)
        chosen.append({"label": label, "hypervolume": result.front_hypervolumes[label], **design_columns(robot, d),
                       **constraint_columns(g), **({} if g is None else {"feasible": bool(np.all(g <= 0.0))})})
    _write_csv(files.designs_csv, chosen)
    _write_json(files.summary, GeneralistFile(
        robot.name, run.policy.arch, run.env_steps, result.search_s, dataclasses.asdict(result.config),
        list(result.constraints), result.best_hypervolume_search, result.stopped, result.final_length,
        len(result.designs), result.feasible_evaluated, result.tradeoffs, chosen))
    plot_fixed_design_fronts(result.fronts, result.front_hypervolumes, robot.objective_names, files.fronts_png)
    _tensorboard(run, {"search/generalist_hypervolume": result.front_hypervolumes["generalist"]})
    return files.path
