"""What the explorer page shows, read from a run's files into one JSON-able dict."""

from __future__ import annotations

import base64
import csv
import json
import math
from pathlib import Path

import numpy as np
from torch.utils._pytree import tree_map

from envs import get_robot
from envs.builder import design_mjcf
from envs.parametric import ParametricRobot
from mocha_torch.files import read_text, reading
from mocha_torch.plots import EVAL_KINDS, read_jsonl
from mocha_torch.search.design_front import design_columns
from mocha_torch.metrics import non_dominated

SETS = (("front", "Design Pareto set (re-evaluated)", "front.csv"),
        ("archive", "archive front (returns as the search saw them)", "archive_front.csv"),
        ("random", "random search's archive front (the baseline at the same budget)", "random_front.csv"))
"""The point sets of RUN_DIR/pareto/ the page plots: key, label, file (each optional but the first)."""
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


def check_run(run_dir: Path) -> tuple[dict, ParametricRobot]:
    """The run's config and robot; `NoSearchError` if it is not a run, or has not been searched yet."""
    run_dir = Path(run_dir)
    if not (run_dir / "config.json").is_file():
        raise NoSearchError(f"{run_dir} is not a trained run (it has no config.json). Train one first with "
                            f"`mocha-torch train ROBOT --run-dir {run_dir}`, search it with "
                            f"`mocha-torch pareto {run_dir}`, then run `mocha-torch explore {run_dir}` again.")
    with reading(run_dir / "config.json", f"`mocha-torch train ROBOT --resume {run_dir}` writes it again from "
                                          f"checkpoint.pt"):
        config = json.loads(read_text(run_dir / "config.json"))
        robot = get_robot(config["robot"])
    if not (run_dir / "pareto" / SETS[0][2]).is_file():
        raise NoSearchError(
            f"{run_dir} has no Design Pareto front yet ({run_dir / 'pareto' / SETS[0][2]} is missing): the explorer "
            f"shows the results of a search of the trained run, so search it first with `mocha-torch pareto "
            f"{run_dir}` (and, for the generalist's and specialists' fronts, `mocha-torch generalist {run_dir}`), "
            f"then run `mocha-torch explore {run_dir}` again. Nothing was written.")
    return config, robot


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


def _search_summary(pareto: Path) -> dict | None:
    path = pareto / "summary.json"
    if not path.is_file():
        return None
    with reading(path, SEARCH_AGAIN):
        s = json.loads(read_text(path))
        mean = {front: {m: {k: s[front][m][k]["mean"] for k in ("hypervolume", "size")} for m in s[front]
                        if isinstance(s[front][m], dict) and "hypervolume" in s[front][m]}
                for front in ("archive_front", "design_pareto_set") if front in s}
        return {"means": mean, "config": s.get("config", {}), "best_seed": s.get("best_seed"),
                "constraints": s.get("constraints", [])}


def _generalist(run_dir: Path, robot: ParametricRobot, designs: Designs) -> dict | None:
    path = run_dir / "generalist" / "generalist.json"
    if not path.is_file():
        return None
    figures = sorted((run_dir / "generalist").glob("fronts*.png"), key=lambda p: (p.name != "fronts.png", p.name))
    with reading(path, f"run `mocha-torch generalist {run_dir}` again"):
        g = json.loads(read_text(path))
        return {"stopped": g.get("stopped"), "evaluated": g.get("evaluated"),
                "designs": [{"label": e["label"], "hypervolume": e["hypervolume"],
                             "design": designs.add([e[f"d_{n}"] for n in robot.design_names])} for e in g["designs"]],
                "figures": [data_url(p.read_bytes(), "image/png") for p in figures]}


def _history(run_dir: Path) -> dict | None:
    path = run_dir / "history.jsonl"
    if not path.is_file():
        return None
    with reading(path, "delete it (the page then has no training curves)"):
        rows = read_jsonl(path)
        train = [r for r in rows if "charts/env_steps_per_s" in r]
        rewards = sorted({k for r in train for k in r if k.startswith("charts/reward_per_step_")})
        evals = {}
        for kind, (label, _) in EVAL_KINDS.items():
            kept = [r for r in rows if f"{kind}/hypervolume" in r]
            evals[kind] = {"label": label, "env_steps": [r["env_steps"] for r in kept],
                           "hypervolume": [r[f"{kind}/hypervolume"] for r in kept]}
        return {"env_steps": [r["env_steps"] for r in train],
                "reward_per_step": {k.removeprefix("charts/reward_per_step_"): [r.get(k) for r in train]
                                    for k in rewards},
                "eval": evals}


def explorer_data(run_dir: str | Path) -> dict:
    """Everything the page shows (pictures left empty: `pictures.add_pictures` fills them)."""
    run_dir = Path(run_dir)
    config, robot = check_run(run_dir)
    pareto = run_dir / "pareto"
    designs = Designs(robot)
    arch = "MDH" if config.get("arch") == "mdh" else "MDMLP"
    sets, points = {}, []
    for key, label, name in SETS:
        if (pareto / name).is_file():
            with reading(pareto / name, SEARCH_AGAIN):
                rows = _read_csv(pareto / name)
                points += _points(rows, key, robot, designs, len(points))
            method = "" if key == "random" else f"{arch} + NSGA-III "
            sets[key] = {"label": f"{method}{label}", "file": f"pareto/{name}", "size": len(rows)}
    names = robot.objective_names
    return _finite({
        "robot": robot.name, "arch": arch, "run_dir": str(run_dir), "env_steps": config.get("steps"),
        "objectives": list(names), "links": list(robot.design_names),
        "axis_labels": [f"{n} return (sum of {PER_STEP_UNITS.get(n, 'its reward')})" for n in names],
        "sets": sets, "points": points, "summary": _search_summary(pareto),
        "generalist": _generalist(run_dir, robot, designs), "history": _history(run_dir),
        "designs": designs.entries, "pictures_note": ""})
