"""Files a designer can use: JSON, CSV, MJCF and PNG under RUN_DIR/pareto and RUN_DIR/generalist,
and the searches' final metrics in the run's TensorBoard log."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
from torch.utils._pytree import tree_map

from envs import get_robot
from envs.builder import design_mjcf
from mocha_torch.files import write_text, writing
from mocha_torch.plots import plot_fixed_design_fronts, plot_front, plot_link_scales
from mocha_torch.runner.run import Run
from mocha_torch.search.design_front import (
    archive_front_rows, constraint_columns, design_columns, front_rows, seed_metrics,
)
from mocha_torch.search.constraints import mirrored_links
from mocha_torch.search.pareto import archive_front
from envs.parametric import design_to_scales


def _jsonable(x):
    """`x` with its NumPy arrays and scalars as Python lists and numbers."""
    return tree_map(lambda v: v.tolist() if isinstance(v, (np.ndarray, np.generic)) else v, x)


def _write_csv(path: Path, rows: list[dict]) -> None:
    with writing(path), open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


def _tensorboard(run: Run, scalars: dict[str, float]) -> None:
    from torch.utils.tensorboard import SummaryWriter

    with writing(run.path / "tensorboard"), SummaryWriter(str(run.path / "tensorboard")) as writer:
        for tag, value in scalars.items():
            writer.add_scalar(tag, value, run.env_steps)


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


def write_pareto(run: Run, result: dict, tensorboard: bool = True) -> Path:
    """Files of `RUN_DIR/pareto/` (docs/search.md) and, if `tensorboard`, the final metrics."""
    robot = get_robot(run.config.robot)
    out = run.path / "pareto"
    (out / "designs").mkdir(parents=True, exist_ok=True)
    best = max(result["seeds"], key=lambda s: s["design_pareto_set"]["nsga3"]["metrics"]["hypervolume"])
    front = best["design_pareto_set"]["nsga3"]
    rows = front_rows(front, robot)
    _write_csv(out / "front.csv", rows)
    archive = best["archive"]
    _write_csv(out / "archive_front.csv", archive_front_rows(archive, robot))
    _write_csv(out / "random_front.csv", archive_front_rows(best["random_archive"], robot))  # the baseline's, alike
    constraints = result["constraints"]
    summary = {"robot": robot.name, "arch": run.config.arch, "env_steps": run.env_steps, **result["summary"],
               "config": result["config"], "constraints": constraints, "best_seed": best["seed"],
               "per_seed": [{"seed": s["seed"], "search_s": s["search_s"], "evaluations": s["evaluations"],
                             "feasible_evaluations": s["feasible_evaluations"],
                             **seed_metrics(s)} for s in result["seeds"]],
               "leg_symmetry": leg_symmetry(robot.design_names, front["designs"])}
    write_text(out / "summary.json", json.dumps(_jsonable(summary), indent=2))
    write_text(out / "front.json", json.dumps(_jsonable({"robot": robot.name, "objectives": robot.objective_names,
                                                         "constraints": constraints, "front": rows}), indent=2))
    unique = np.unique(front["designs"], axis=0)
    for stale in (out / "designs").glob("design_*.xml"):  # from an earlier write with another best seed
        stale.unlink()
    for i, d in enumerate(unique):
        write_text(out / "designs" / f"design_{i:03d}.xml", design_mjcf(robot, d))
    names = robot.objective_names
    arch = "MDH" if run.config.arch == "mdh" else "MDMLP"
    plot_front({f"{arch} + NSGA-III archive front": archive.returns[archive_front(archive)],
                f"{arch} + NSGA-III Design Pareto set": front["returns"],
                "random search Design Pareto set": best["design_pareto_set"]["random"]["returns"]},
               names, out / "front.png", title=f"{robot.name} Design Pareto front")
    plot_link_scales(front["w_star"], design_to_scales(front["designs"]), robot.design_names, names,
                     out / "link_scales.png")
    if tensorboard:
        def mean(front_name, method, metric):
            return summary[front_name][method][metric]["mean"]

        _tensorboard(run, {"search/archive_front_hypervolume": mean("archive_front", "nsga3", "hypervolume"),
                           "search/archive_front_spacing": mean("archive_front", "nsga3", "spacing"),
                           "search/pareto_hypervolume": mean("design_pareto_set", "nsga3", "hypervolume"),
                           "search/pareto_spacing": mean("design_pareto_set", "nsga3", "spacing"),
                           "search/random_hypervolume": mean("design_pareto_set", "random", "hypervolume"),
                           "search/tied_hypervolume": mean("design_pareto_set", "tied", "hypervolume")})
    return out


def write_generalist(run: Run, result: dict) -> Path:
    """Files of `RUN_DIR/generalist/` (docs/search.md) and the generalist's hypervolume in TensorBoard."""
    robot = get_robot(run.config.robot)
    out = run.path / "generalist"
    out.mkdir(parents=True, exist_ok=True)
    chosen = []
    for label, d in result["chosen"].items():
        slug = label.replace(" ", "_")
        write_text(out / f"{slug}.xml", design_mjcf(robot, d))
        g = (result["constraint_values"] or {}).get(label)
        chosen.append({"label": label, "hypervolume": result["front_hypervolumes"][label], **design_columns(robot, d),
                       **constraint_columns(g), **({} if g is None else {"feasible": bool(np.all(g <= 0.0))})})
    _write_csv(out / "designs.csv", chosen)
    summary = {"robot": robot.name, "arch": run.config.arch, "env_steps": run.env_steps, "search_s": result["search_s"],
               "config": result["config"], "constraints": result["constraints"],
               "best_hypervolume_search": result["best_hypervolume_search"],
               "stopped": result["stopped"], "final_length": result["final_length"],
               "evaluated": len(result["designs"]), "feasible_evaluated": result["feasible_evaluated"],
               "tradeoffs": result["tradeoffs"], "designs": chosen}
    write_text(out / "generalist.json", json.dumps(_jsonable(summary), indent=2))
    plot_fixed_design_fronts(result["fronts"], result["front_hypervolumes"], robot.objective_names, out / "fronts.png")
    _tensorboard(run, {"search/generalist_hypervolume": result["front_hypervolumes"]["generalist"]})
    return out
