"""End to end on CPU: a tiny trained cheetah run, then `pareto`, `generalist` and `evaluate`
produce every file a designer uses."""

import csv
import json
import shutil
import subprocess
import sys
from pathlib import Path

import mujoco
import pytest

from mocha_torch.cli import main
from mocha_torch.runner import Trainer
from mocha_torch.runner.config import build_config


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    path = tmp_path_factory.mktemp("e2e") / "run"
    cfg = build_config({
        "robot": "cheetah", "device": "cpu", "designs": 2, "tradeoffs": 4, "trials": 2, "unroll": 8,
        "steps": 2 * 2 * 4 * 2 * 8, "eval_every": 0, "keep_checkpoints": 1, "progress": False, "ppo.minibatches": 2,
        "network.encoder_hidden": (16, 16), "network.embedding_dim": 8, "network.base_hidden": (16, 16),
    })
    Trainer(cfg, path).run()
    return path


def test_pareto_writes_the_front_designs_and_plots(run_dir, capsys):
    main(["pareto", str(run_dir), "--pop-size", "8", "--generations", "2", "--trials", "1",
          "--eval-points", "10", "--steps", "30", "--seeds", "0", "1"])
    assert "Design Pareto front: hypervolume" in capsys.readouterr().out
    out = run_dir / "pareto"
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["per_seed"]) == 2 and summary["nsga3"]["hypervolume"]["mean"] > 0
    assert {"random", "tied", "w_distance", "search_seconds"} <= set(summary)
    rows = list(csv.DictReader(open(out / "front.csv")))
    assert len(rows) == 10  # one per evaluation trade-off
    assert {"w_star_run", "w_tilde_energy", "d_bthigh", "scale_ffoot", "length_m_bshin", "return_height"} <= set(rows[0])
    assert json.loads((out / "front.json").read_text())["objectives"] == ["run", "height", "energy"]
    designs = sorted((out / "designs").glob("*.xml"))
    assert designs and all(mujoco.MjModel.from_xml_path(str(p)).nu == 6 for p in designs)
    for png in ("front.png", "front_run_height.png", "front_run_energy.png", "front_height_energy.png", "link_scales.png"):
        assert (out / png).stat().st_size > 1000, png


def test_pareto_hands_over_every_seed_but_the_last_as_it_finishes(run_dir):
    from mocha_torch.runner.run import load_run
    from mocha_torch.search.design_front import ParetoConfig, design_front

    partials = []
    cfg = ParetoConfig(pop_size=8, generations=1, trials=1, eval_points=10, steps=10, seeds=(0, 1, 2))
    result = design_front(load_run(run_dir), cfg, progress=lambda _: None, on_seed=partials.append)
    assert [[s["seed"] for s in p["seeds"]] for p in partials] == [[0], [0, 1]]
    assert partials[0]["summary"]["nsga3"]["hypervolume"]["values"] == [result["summary"]["nsga3"]["hypervolume"]["values"][0]]


def test_generalist_writes_the_generalist_and_specialists(run_dir, capsys):
    main(["generalist", str(run_dir), "--budget", "8", "--batch", "4", "--partitions", "1", "--trials", "1",
          "--steps", "30"])
    assert "fixed-design front hypervolumes" in capsys.readouterr().out
    out = run_dir / "generalist"
    summary = json.loads((out / "generalist.json").read_text())
    labels = [d["label"] for d in summary["designs"]]
    assert labels == ["generalist", "original", "run specialist", "height specialist", "energy specialist"]
    for label in labels:
        assert mujoco.MjModel.from_xml_path(str(out / f"{label.replace(' ', '_')}.xml")).nu == 6
    assert summary["evaluated"] == 8 and (out / "designs.csv").exists()
    assert (out / "fronts.png").stat().st_size > 1000


def test_evaluate_prints_returns_with_standard_errors(run_dir, capsys):
    main(["evaluate", str(run_dir), "--design", "0.5,0.5,0.5,0.5,0.5,0.5", "--tradeoff", "0.2,0.3,0.5",
          "--trials", "3", "--steps", "20"])
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(":")[0].strip() for line in lines] == ["run", "height", "energy"]
    assert all("+-" in line and "standard error over 3 rollouts" in line for line in lines)


def test_search_metrics_reach_tensorboard(run_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    main(["generalist", str(run_dir), "--budget", "4", "--batch", "4", "--partitions", "1", "--trials", "1",
          "--steps", "10"])
    events = EventAccumulator(str(run_dir / "tensorboard"))
    events.Reload()
    assert "search/generalist_hypervolume" in events.Tags()["scalars"]


def test_front_over_training_searches_every_kept_checkpoint_once(run_dir, tmp_path):
    script = Path(__file__).resolve().parent.parent / "benchmarks/front_over_training.py"
    command = [sys.executable, str(script), f"tiny={run_dir}", "-o", str(tmp_path / "curves.png"), "--pop-size", "8",
               "--generations", "1", "--trials", "1", "--eval-points", "10", "--steps", "10"]
    done = subprocess.run(command, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    saved = json.loads((run_dir / "front_over_training.json").read_text())
    # two iterations, each kept; the final checkpoint.pt is iteration 2 again and is not searched twice
    assert [r["iteration"] for r in saved["rows"]] == [1, 2] and [r["env_steps"] for r in saved["rows"]] == [128, 256]
    assert all(r["hypervolume"] > 0 for r in saved["rows"]) and (tmp_path / "curves.png").stat().st_size > 1000
    history = [json.loads(line) for line in (run_dir / "history.jsonl").read_text().splitlines()]
    assert saved["rows"][1]["wall_s"] == [r for r in history if r["iteration"] == 2][0]["charts/wall_s"]
    again = subprocess.run(command, capture_output=True, text=True)  # same search: nothing searched again
    assert again.returncode == 0 and "env steps, hypervolume" not in again.stdout
    assert json.loads((run_dir / "front_over_training.json").read_text()) == saved
    untrained = subprocess.run([sys.executable, str(script), f"x={tmp_path}", "-o", str(tmp_path / "c.png")],
                               capture_output=True, text=True)
    assert untrained.returncode != 0 and "--keep-checkpoints N" in untrained.stderr
    # without its checkpoints (as a GPU run comes back) the run is drawn from its saved rows
    copy = tmp_path / "no_checkpoints"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("checkpoint*.pt"))
    drawn = subprocess.run([*command[:2], f"tiny={copy}", *command[3:]], capture_output=True, text=True)
    assert drawn.returncode == 0, drawn.stderr
    assert json.loads((copy / "front_over_training.json").read_text()) == saved
    other = subprocess.run([*command[:2], f"tiny={copy}", *command[3:], "--pop-size", "9"], capture_output=True,
                           text=True)
    assert other.returncode != 0 and "holds another search" in other.stderr and "no checkpoint" in other.stderr
