"""benchmarks/soak_report.py on real tiny runs: one killed after a checkpoint and resumed, two not."""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent.parent / "benchmarks"))

import soak_report  # noqa: E402
from mocha_torch.runner import Trainer  # noqa: E402
from tiny_run import TINY_STEPS, tiny_config  # noqa: E402

pytestmark = pytest.mark.usefixtures("one_thread")  # conftest.py


def test_processes_and_running_mean_by_hand():
    rows = [{"iteration": i, "charts/scalarised_return": r} for i, r in
            ((1, 1.0), (2, float("nan")), (3, 3.0), (2, 5.0), (3, 7.0))]
    assert [[r["iteration"] for r in part] for part in soak_report.processes(rows)] == [[1, 2, 3], [2, 3]]
    assert [[r["iteration"] for r in part] for part in soak_report.processes(rows, [0, 1])] == [[1, 2, 3], [2, 3]]
    followed = [{"iteration": i} for i in range(1, 7)]  # killed just after the checkpoint of iteration 3
    assert [[r["iteration"] for r in part] for part in soak_report.processes(followed, [0, 3])] == [[1, 2, 3], [4, 5, 6]]
    assert soak_report.running_mean(rows[:3], window=2) == {1: 1.0, 3: 2.0}  # iteration 2 ended no episode
    curve, others = {1: 0.5, 2: 3.0, 3: 1.0, 4: 9.0}, [{1: 0.0, 2: 1.0, 3: 1.0}, {1: 1.0, 2: 2.0, 3: 2.0}]
    assert soak_report.within_spread(curve, others) == (3, 2 / 3)  # iteration 2 above both; 4 not shared


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Seeds 1 and 2 trained 5 iterations; seed 0 killed after iteration 3 (its checkpoint of
    iteration 2 the latest) and resumed to 5."""
    root = tmp_path_factory.mktemp("soak")
    for seed in (1, 2):
        Trainer(tiny_config(seed=seed, steps=5 * TINY_STEPS), root / f"seed{seed}").run()
    killed = root / "seed0"
    Trainer(tiny_config(steps=3 * TINY_STEPS, checkpoint_every=2, keep_checkpoints=2), killed).run()
    shutil.copy(killed / "checkpoint_000002.pt", killed / "checkpoint.pt")  # the save after iteration 3 never happened
    Trainer.resume(killed, {"steps": 5 * TINY_STEPS}).run()
    return root


def test_the_report_of_a_killed_run_and_its_siblings(runs, tmp_path, capsys):
    out = tmp_path / "soak.json"
    assert soak_report.main([str(runs), "--killed", str(runs / "seed0"), "--json", str(out)]) == 0
    figures = json.loads(out.read_text())
    killed = figures["killed"][str(runs / "seed0")]
    assert killed["resumed_at_iteration"] == 2 and killed["at_a_checkpoint"] and killed["iterations_redone"] == 1
    assert killed["compared_iterations"] == 0  # no tiny cheetah episode ends in 5 iterations of 8 steps
    by_run = {Path(f["run"]).name: f for f in figures["runs"]}
    assert [(p["from_iteration"], p["to_iteration"]) for p in by_run["seed0"]["processes"]] == [(0, 3), (2, 5)]
    assert all(p["host_rss_mib"]["first"] > 10 for f in by_run.values() for p in f["processes"])
    assert by_run["seed0"]["env_steps"] == 5 * TINY_STEPS
    assert {c["file"]: c["ok"] for c in by_run["seed0"]["checkpoints"]} == {
        "checkpoint.pt": True, "checkpoint_000002.pt": True, "checkpoint_000004.pt": True}
    assert "resumed at iteration 2 (a checkpoint's: True), 1 iterations trained again" in capsys.readouterr().out


def test_a_checkpoint_that_does_not_load_fails_the_report(runs, tmp_path):
    run = tmp_path / "seed1"
    shutil.copytree(runs / "seed1", run)
    (run / "checkpoint.pt").write_bytes(b"not a checkpoint")
    assert soak_report.main([str(run), "--json", str(tmp_path / "s.json")]) == 1
    (checkpoint,) = json.loads((tmp_path / "s.json").read_text())["runs"][0]["checkpoints"]
    assert not checkpoint["ok"] and "checkpoint" in checkpoint["error"]


def test_a_run_never_killed_is_refused_as_killed(runs):
    with pytest.raises(SystemExit):
        soak_report.main([str(runs / "seed1"), "--killed", str(runs / "seed1")])
