"""What the explorer page shows, read from a run's files into one JSON-able dict."""

from __future__ import annotations

import base64
import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
from torch.utils._pytree import tree_map

from envs.builder import design_mjcf
from envs.parametric import ParametricRobot
from mocha_torch.columns import design_columns
from mocha_torch.files import read_text, reading
from mocha_torch.metrics import non_dominated
from mocha_torch.run_dir import EVAL_KINDS, ParetoFiles, RunDir
from mocha_torch.search.results import GeneralistFile, ParetoFile

SETS = (("front", "Design Pareto set (re-evaluated)", "front_csv"),
        ("archive", "archive front (returns as the search saw them)", "archive_csv"),
        ("random", "random search's archive front (the baseline at the same budget)", "random_csv"))
"""The point sets of RUN_DIR/pareto/ the page plots: key, label, file (`ParetoFiles`; each optional
but the first)."""
PICTURED = ("front",)
"""The sets whose designs get a picture (with the generalist's): an archive front may hold thousands."""
PER_STEP_UNITS = {"run": "forward speed, m/s", "energy": "-3e-5 x squared joint torques, N^2 m^2", "height": "10 (z + 0.2 m)"}
"""What each objective's reward counts per control step, its unit where it has one (the alive terms
of envs/ are added to each); a return sums it over the episode."""


SEARCH_AGAIN = "search the run again with `mocha-torch pareto RUN_DIR` (it rewrites pareto/)"


class NoSearchError(ValueError):
    """The run has nothing to explore yet: the message says which command to run first."""


def data_url(payload: bytes | str, mime: str) -> str:
    raw = payload.encode() if isinstance(payload, str) else payload
    return f"data:{mime};base64,{base64.b64encode(raw).decode()}"


def _finite(x):
    """JSON has no NaN or infinity: None instead, anywhere in `x`."""
    return tree_map(lambda v: None if isinstance(v, float) and not math.isfinite(v) else v, x)


def _number(text: str) -> float | str:
    try:
        return float(text)
    except ValueError:
        return text


def _read_csv(path: Path) -> list[dict[str, float | str]]:
    """Rows of a search's CSV file, numbers as floats (other columns kept as text)."""
    with open(path, newline="") as f:
        return [{k: _number(v) for k, v in row.items()} for row in csv.DictReader(f)]


def check_run(run_dir: RunDir) -> dict:
    """The run's config (its robot read); `NoSearchError` if it is not a run, or has not been searched yet."""
    where = run_dir.path
    if not run_dir.config_file.is_file():
        raise NoSearchError(f"{where} is not a trained run (it has no {run_dir.config_file.name}). Train one first "
                            f"with `mocha-torch train ROBOT --run-dir {where}`, search it with "
                            f"`mocha-torch pareto {where}`, then run `mocha-torch explore {where}` again.")
    config = run_dir.config()
    run_dir.robot  # noqa: B018: an unknown robot is refused here
    if not run_dir.pareto.front_csv.is_file():
        raise NoSearchError(
            f"{where} has no Design Pareto front yet ({run_dir.pareto.front_csv} is missing): the explorer "
            f"shows the results of a search of the trained run, so search it first with `mocha-torch pareto "
            f"{where}` (and, for the generalist's and specialists' fronts, `mocha-torch generalist {where}`), "
            f"then run `mocha-torch explore {where}` again. Nothing was written.")
    return config


class Designs:
    """The distinct designs of the page, each once: its scales, lengths and MJCF (a data: URL)."""

    def __init__(self, robot: ParametricRobot):
        self.robot, self.index, self.entries = robot, {}, []

    def add(self, d, pictured: bool = True) -> int:
        """The index of design `d`; `pictured`: the page shows a picture of it (`pictures.add_pictures`)."""
        key = tuple(np.round(np.asarray(d, dtype=float), 12))
        if key not in self.index:
            row = design_columns(self.robot, np.array(key))
            names = self.robot.design_names
            self.index[key] = len(self.entries)
            self.entries.append({"d": list(key), "scale": [row[f"scale_{n}"] for n in names],
                                 "length_m": [row[f"length_m_{n}"] for n in names],
                                 "mjcf": data_url(design_mjcf(self.robot, np.array(key)), "application/xml"),
                                 "pictured": False, "picture": None})
        entry = self.entries[self.index[key]]
        entry["pictured"] |= pictured
        return self.index[key]


def _points(rows: list[dict], set_key: str, robot: ParametricRobot, designs: Designs, start: int) -> list[dict]:
    names = robot.objective_names
    returns = np.array([[r[f"return_{n}"] for n in names] for r in rows])
    dominated = ~non_dominated(returns) if rows else []
    points = []
    for i, r in enumerate(rows):
        w_star = [r[f"w_star_{n}"] for n in names] if f"w_star_{names[0]}" in r else None
        sem = [r[f"sem_{n}"] for n in names] if f"sem_{names[0]}" in r else None
        constraints = [r[k] for k in sorted((k for k in r if k.startswith("constraint_")), key=lambda k: int(k[11:]))]
        points.append({"id": start + i, "set": set_key, "index": i, "w_star": w_star,
                       "w_tilde": [r[f"w_tilde_{n}"] for n in names], "returns": list(returns[i]), "sem": sem,
                       "constraints": constraints,
                       "dominated": bool(dominated[i]),
                       "design": designs.add([r[f"d_{n}"] for n in robot.design_names], set_key in PICTURED)})
    return points


def _means(methods) -> dict:
    """`{method: {hypervolume, size}}` (their means over the seeds) of a front's methods the file holds."""
    held = {f.name: getattr(methods, f.name) for f in dataclasses.fields(methods)}
    return {name: {k: getattr(spreads, k).mean for k in ("hypervolume", "size") if getattr(spreads, k) is not None}
            for name, spreads in held.items() if spreads is not None}


def _search_summary(files: ParetoFiles) -> dict | None:
    if not files.summary.is_file():
        return None
    with reading(files.summary, SEARCH_AGAIN):
        s = ParetoFile.from_json(json.loads(read_text(files.summary)))
        fronts = {"archive_front": s.summary.archive_front, "design_pareto_set": s.summary.design_pareto_set}
        return {"means": {name: _means(methods) for name, methods in fronts.items() if methods is not None},
                "config": s.config, "best_seed": s.best_seed, "constraints": s.constraints}


def _generalist(run_dir: RunDir, designs: Designs) -> dict | None:
    files, names = run_dir.generalist, run_dir.robot.design_names
    if not files.summary.is_file():
        return None
    with reading(files.summary, f"run `mocha-torch generalist {run_dir.path}` again"):
        g = GeneralistFile.from_json(json.loads(read_text(files.summary)))
        return {"stopped": g.stopped, "evaluated": g.evaluated,
                "designs": [{"label": e["label"], "hypervolume": e["hypervolume"],
                             "design": designs.add([e[f"d_{n}"] for n in names])} for e in g.designs],
                "figures": [data_url(p.read_bytes(), "image/png") for p in files.figures()]}


def _history(run_dir: RunDir) -> dict | None:
    if not run_dir.history_file.is_file():
        return None
    with reading(run_dir.history_file, "delete it (the page then has no training curves)"):
        history = run_dir.history()
        train = history.iterations
        rewards = sorted({k for r in train for k in r if k.startswith("charts/reward_per_step_")})
        evals = {}
        for kind, (label, _) in EVAL_KINDS.items():
            kept = history.evaluations(kind)
            evals[kind] = {"label": label, "env_steps": [r["env_steps"] for r in kept],
                           "hypervolume": [r[f"{kind}/hypervolume"] for r in kept]}
        return {"env_steps": [r["env_steps"] for r in train],
                "reward_per_step": {k.removeprefix("charts/reward_per_step_"): [r.get(k) for r in train]
                                    for k in rewards},
                "eval": evals}


def explorer_data(run_dir: str | Path) -> dict:
    """Everything the page shows (pictures left empty: `pictures.add_pictures` fills them)."""
    run_dir = RunDir(run_dir)
    config = check_run(run_dir)
    robot, pareto = run_dir.robot, run_dir.pareto
    designs = Designs(robot)
    arch = "MDH" if config.get("arch") == "mdh" else "MDMLP"
    sets, points = {}, []
    for key, label, name in SETS:
        file = getattr(pareto, name)
        if file.is_file():
            with reading(file, SEARCH_AGAIN):
                rows = _read_csv(file)
                points += _points(rows, key, robot, designs, len(points))
            method = "" if key == "random" else f"{arch} + NSGA-III "
            sets[key] = {"label": f"{method}{label}", "file": str(file.relative_to(run_dir.path)), "size": len(rows)}
    names = robot.objective_names
    return _finite({
        "robot": robot.name, "arch": arch, "run_dir": str(run_dir.path), "env_steps": config.get("steps"),
        "objectives": list(names), "links": list(robot.design_names),
        "axis_labels": [f"{n} return (sum of {PER_STEP_UNITS.get(n, 'its reward')})" for n in names],
        "sets": sets, "points": points, "summary": _search_summary(pareto),
        "generalist": _generalist(run_dir, designs), "history": _history(run_dir),
        "designs": designs.entries, "pictures_note": ""})
