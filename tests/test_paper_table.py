"""benchmarks/paper_table.py on tiny budgets: `run` writes a row's files, `report` builds a table whose
numbers recompute, with pymoo's own indicators, from the saved fronts."""

from __future__ import annotations

import contextlib
import io
import json
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from pymoo.indicators.hv import HV
from scipy import stats

from tiny_run import TINY_OPTIONS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
import paper_table  # noqa: E402
import table_report  # noqa: E402

# MOCHA's evaluation grid shrunk to 2 designs x 3 trade-offs x 1 rollout; one training iteration.
SMALL = [*TINY_OPTIONS, "--mocha-eval-designs", "2", "--mocha-eval-tradeoffs", "3", "--mocha-eval-trials", "1",
         "--mocha-eval-every", "1"]
SEARCH = ["--search", "--pareto-options", "--pop-size 4 --generations 1 --eval-points 3 --steps 5",
          "--generalist-options", "--batch 2 --n-init 2 --budget 4 --tradeoffs 3 --steps 5 --front-tradeoffs 3 "
                                  "--front-steps 5"]


def run(tmp: Path, *args: str) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        paper_table.main(["run", "--robot", "cheetah", "--arch", "mdh", "--steps", "128", "--work-dir",
                          str(tmp / "runs"), "--results", str(tmp / "results"), *args, *SMALL])
    return out.getvalue()


@pytest.fixture(scope="module")
def rows(tmp_path_factory):
    """Seeds 0 and 1 trained as one batch, seed 2 from a second invocation and searched, then the report."""
    tmp = tmp_path_factory.mktemp("table")
    run(tmp, "--seeds", "0", "1")
    run(tmp, "--seeds", "2", *SEARCH)
    doc = tmp / "results.md"
    doc.write_text("# Results\n\nkept text\n")
    with contextlib.redirect_stdout(io.StringIO()):
        paper_table.main(["report", "--results", str(tmp / "results"), "--doc", str(doc)])
    return tmp


def saved_points(seed_dir: Path) -> np.ndarray:
    front = json.loads((seed_dir / "front.json").read_text())
    return np.array([[p[f"return_{n}"] for n in front["objectives"]] for p in front["front"]])


def pymoo_hypervolume(points: np.ndarray) -> float:
    positive = points[np.all(points > 0, axis=1)]
    return float(HV(ref_point=np.zeros(points.shape[1]))(-positive)) if len(positive) else 0.0


def test_row_files(rows):
    row = rows / "results" / "cheetah_mdh_128"
    assert sorted(p.name for p in row.iterdir()) == ["seed0", "seed1", "seed2"]
    assert {p.name for p in (row / "seed2").iterdir()} == {"summary.json", "front.json", "history.jsonl",
                                                           "pareto_summary.json", "pareto_front.json", "generalist.json"}
    assert {p.name for p in (row / "seed1").iterdir()} == {"summary.json", "front.json", "history.jsonl"}
    for seed, together in ((0, [0, 1]), (1, [0, 1]), (2, [2])):
        summary = json.loads((row / f"seed{seed}" / "summary.json").read_text())
        assert (summary["seed"], summary["env_steps"], summary["budget_reached"]) == (seed, 128, True)
        assert summary["trained_together"] == together
        assert summary["hypervolume"] == pytest.approx(pymoo_hypervolume(saved_points(row / f"seed{seed}")), rel=1e-9)
        assert "paper_table.py run" in summary["command"] and summary["versions"]["mujoco"]
        front = json.loads((row / f"seed{seed}" / "front.json").read_text())
        assert front["objectives"] == ["run", "energy", "height"] and front["cells"] == 6
        history = [json.loads(line) for line in (row / f"seed{seed}" / "history.jsonl").read_text().splitlines()]
        assert any("eval_mocha/hypervolume" in r for r in history)
    searched = json.loads((row / "seed2" / "summary.json").read_text())
    pareto = json.loads((row / "seed2" / "pareto_summary.json").read_text())
    assert searched["search"]["archive_front"]["random"]["hypervolume"] == \
        pareto["archive_front"]["random"]["hypervolume"]["mean"]
    assert set(searched["search_s"]) == {"pareto", "generalist"}
    assert (rows / "runs" / "cheetah_mdh_128" / "seeds_0_1" / "seed1" / "checkpoint.pt").is_file()
    assert (rows / "runs" / "cheetah_mdh_128" / "seeds_2" / "seed2" / "checkpoint.pt").is_file()


def test_table_recomputes_from_fronts(rows):
    text = (rows / "results.md").read_text()
    assert text.startswith("# Results\n\nkept text\n") and table_report.BEGIN in text
    line = next(li for li in text.splitlines() if li.startswith("| cheetah | MDH | 128 |"))
    hv = [pymoo_hypervolume(saved_points(rows / "results" / "cheetah_mdh_128" / f"seed{s}")) for s in (0, 1, 2)]
    pattern = r"\| 3 \(up to 2 stacked\) \| ([\d.e+-]+) \[([\d.e+-]+), ([\d.e+-]+)\]"
    mean, low, high = map(float, re.search(pattern, line).groups())
    assert mean == pytest.approx(np.mean(hv), rel=1e-3)
    if len(set(hv)) > 1:
        ci = stats.bootstrap((np.array(hv),), np.mean, method="percentile", n_resamples=10_000,
                             rng=np.random.default_rng(0)).confidence_interval
        assert (low, high) == (pytest.approx(ci.low, rel=1e-3), pytest.approx(ci.high, rel=1e-3))
    assert (rows / "results" / "paper_table_cheetah.png").stat().st_size > 10_000
    assert "NSGA-III denser and better than random sampling at the same budget:" in text
    # a second report replaces its section, keeping the rest
    with contextlib.redirect_stdout(io.StringIO()):
        paper_table.main(["report", "--results", str(rows / "results"), "--doc", str(rows / "results.md")])
    assert (rows / "results.md").read_text() == text


def test_a_stacked_seed_s_time_is_its_share_of_the_wall_clock(rows):
    row, = table_report.read_rows(rows / "results")
    for s in row.seeds:
        share = 2 if s.summary["seed"] in (0, 1) else 1
        assert s.together == share and all(e["seed_s"] == e["wall_s"] / share for e in s.evaluations)
        assert s.evaluations[-1]["wall_s"] == s.summary["wall_s"] > 0


def test_saved_seed_refused_without_force(rows):
    with pytest.raises(SystemExit, match="already saved; give --force"):
        run(rows, "--seeds", "1")


def test_report_refuses_a_summary_its_front_contradicts(rows, tmp_path):
    import shutil

    copy = tmp_path / "results"
    shutil.copytree(rows / "results", copy)
    summary = copy / "cheetah_mdh_128" / "seed1" / "summary.json"
    data = json.loads(summary.read_text())
    summary.write_text(json.dumps({**data, "hypervolume": data["hypervolume"] * 2 + 1}))
    with pytest.raises(ValueError, match="summary.json's hypervolume .* is not its front.json's"):
        table_report.read_rows(copy)


def test_steps_label():
    assert [paper_table.steps_label(n) for n in (3_000_000_000, 250_000_000, 4096, 128, 1_234_567)] == \
        ["3e9", "2.5e8", "4096", "128", "1234567"]


def test_stacked_seeds_share_their_wall_clock():
    """Four seeds trained in one process in 200 s took 50 s of the card each: 0.05 s per 1,000 env steps."""
    lone = table_report.Seed({"seed": 0, "wall_s": 100.0, "env_steps": 1000}, [])
    stacked = table_report.Seed({"seed": 1, "trained_together": [1, 2, 3, 4], "wall_s": 200.0, "env_steps": 1000}, [])
    row = table_report.Row("cheetah", "mdh", 1000, [lone, stacked])
    assert row.seconds_per_step == pytest.approx((100 / 1000 + 200 / 1000 / 4) / 2)
    assert row.seed_count == "2 (up to 4 stacked)"
    assert table_report.Row("cheetah", "mdh", 1000, [lone]).seed_count == "1"


def test_a_row_trains_its_seeds_in_one_process_and_a_run_cut_short_resumes(tmp_path, monkeypatch):
    """The command `run` starts: `train --seeds` for the row's seeds; `--resume` of their group once
    every seed has a checkpoint; and at the deadline SIGTERM, which makes the seeds checkpoint."""
    import argparse
    import signal
    import subprocess

    started, signals = [], []

    class Training:
        returncode = 0

        def __init__(self, command):
            started.append(command[3:])  # after python -m mocha_torch

        def wait(self, timeout=None):
            if timeout is not None and not signals:
                raise subprocess.TimeoutExpired("train", timeout)

        def send_signal(self, sig):
            signals.append(sig)

    monkeypatch.setattr(paper_table.subprocess, "Popen", Training)
    args = argparse.Namespace(robot="cheetah", arch="mdh", seeds=[0, 1], steps=4096, preset=None)
    group = tmp_path / "seeds_0_1"
    assert paper_table.train_seeds(args, group, ["--eval-every", "0"], None)
    assert started[0] == ["train", "cheetah", "--arch", "mdh", "--seeds", "0", "1", "--steps", "4096", "--run-dir",
                          str(group), "--eval-every", "0"]
    for seed in (0, 1):
        (group / f"seed{seed}").mkdir(parents=True)
        (group / f"seed{seed}" / "checkpoint.pt").write_bytes(b"")
    assert not paper_table.train_seeds(args, group, ["--eval-every", "0"], deadline=0.0)
    assert started[1] == ["train", "cheetah", "--resume", str(group), "--steps", "4096"]
    assert signals == [signal.SIGTERM]
