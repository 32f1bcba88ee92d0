"""Figures from run histories: what each one draws comes from the rows, and bad input is named."""

import json

import numpy as np
import pytest

from mocha_torch.plots import plot_gallery, plot_run_comparison, pyplot
from mocha_torch.run_dir import History
from scripts import run_script


def write_history(path, hypervolumes):
    rows = []
    for i, hv in enumerate(hypervolumes, start=1):
        rows.append({"iteration": i, "env_steps": 1000 * i, "charts/env_steps_per_s": 1.0, "charts/wall_s": 2.0 * i,
                     "charts/collect_s": 0.25 * i, "charts/learn_s": 0.5})
        rows.append({"iteration": i, "env_steps": 1000 * i, "eval/hypervolume": hv, "eval/spacing": 0.1,
                     "charts/wall_s": 2.0 * i + 1})
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_history_splits_training_and_evaluation_rows(tmp_path):
    history = History.read(write_history(tmp_path / "h.jsonl", [1.0, 2.0]))
    train, evals = history.iterations, history.evaluations("eval")
    assert [r["iteration"] for r in train] == [1, 2] and [r["eval/hypervolume"] for r in evals] == [1.0, 2.0]


def test_comparison_draws_one_line_per_run_against_steps_and_wall_clock(tmp_path, monkeypatch):
    a, b = write_history(tmp_path / "a.jsonl", [1.0, 2.0, 3.0]), write_history(tmp_path / "b.jsonl", [2.0, 1.0])
    plt = pyplot()
    figures = []
    monkeypatch.setattr(plt, "close", figures.append)  # keep the figure to look at its lines
    plot_run_comparison({"mdh": a, "mlp": b}, tmp_path / "c.png")
    assert (tmp_path / "c.png").stat().st_size > 1000
    axes = figures[0].axes
    hv_steps, hv_wall = axes[0].lines, axes[1].lines
    assert [line.get_label() for line in hv_steps] == ["mdh", "mlp"]
    assert list(hv_steps[0].get_xdata()) == [1000, 2000, 3000] and list(hv_steps[1].get_ydata()) == [2.0, 1.0]
    assert list(hv_wall[0].get_xdata()) == [3.0, 5.0, 7.0]


def test_comparison_of_a_run_without_evaluations_names_the_fix(tmp_path):
    path = tmp_path / "h.jsonl"
    path.write_text(json.dumps({"iteration": 1, "env_steps": 10, "charts/env_steps_per_s": 1.0}) + "\n")
    with pytest.raises(ValueError, match="--eval-every N > 0"):
        plot_run_comparison({"x": path}, tmp_path / "c.png")


def fake_searched_run(path, objectives, returns, leg_symmetry=None):
    """A run directory as `train` and `pareto` leave it: history, saved front, summary."""
    (path / "pareto").mkdir(parents=True)
    write_history(path / "history.jsonl", [1.0, 2.0, 3.0])
    front = [{f"return_{o}": r for o, r in zip(objectives, row)} for row in returns]
    (path / "pareto/front.json").write_text(json.dumps({"objectives": objectives, "front": front}))
    metric = lambda x: {"mean": x, "std": 0.0, "values": [x]}  # noqa: E731
    summary = {"robot": "walker" if len(objectives) == 2 else "cheetah", "nsga3": {"hypervolume": metric(12.5),
               "spacing": metric(0.25)}, "random": {"hypervolume": metric(10.0)}, "leg_symmetry": leg_symmetry}
    (path / "pareto/summary.json").write_text(json.dumps(summary))
    return path


def compare_fronts(*args):
    return run_script("compare_fronts.py", *args)


def test_front_comparison_overlays_runs_and_tabulates_their_files(tmp_path):
    legs = {"designs": 4, "relative_difference": {}, "share_within_10_percent": 0.75}
    a = fake_searched_run(tmp_path / "a", ["run", "energy"], [[3.0, 1.0], [1.0, 3.0]], legs)
    b = fake_searched_run(tmp_path / "b", ["run", "energy"], [[2.0, 2.0]], legs)
    starts = [{"iteration": 0, "device": "NVIDIA H100"}, {"iteration": 5, "device": "NVIDIA H200"},
              {"iteration": 9, "device": "NVIDIA H100"}]  # started, resumed on another card, and back
    (b / "system.jsonl").write_text("".join(json.dumps(row) + "\n" for row in starts))
    done = compare_fronts(f"MDH={a}", f"MDMLP={b}", "-o", tmp_path / "f.png", "--card", "H200")
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "f.png").stat().st_size > 1000
    rows = [line for line in done.stdout.splitlines() if line.startswith("| MD")]
    # hypervolume, spacing, random HV from summary.json; last env steps, wall-clock from the history;
    # the median rate skips the first two iterations; the legs' share from leg_symmetry
    assert rows[0] == "| MDH | walker | 12.5 | 0.25 | 10 | 3000 | 6 s | 1 | H200 | 0.75 |"
    # the card: --card for a run without system.jsonl, else each card its starts recorded, once
    assert rows[1].startswith("| MDMLP |") and "| NVIDIA H100 + NVIDIA H200 |" in rows[1]


def test_front_comparison_of_two_robots_is_refused(tmp_path):
    a = fake_searched_run(tmp_path / "a", ["run", "energy"], [[1.0, 1.0]])
    b = fake_searched_run(tmp_path / "b", ["run", "height", "energy"], [[1.0, 1.0, 1.0]])
    done = compare_fronts(f"a={a}", f"b={b}", "-o", tmp_path / "f.png")
    assert done.returncode != 0 and "compare one robot" in done.stderr
    missing = compare_fronts(f"a={tmp_path}", "-o", tmp_path / "f.png")
    assert missing.returncode != 0 and "mocha-torch pareto" in missing.stderr


def learning_check(*args):
    return run_script("learning_check.py", *args)


def searched_run_with_hypervolume(path, hypervolume):
    path = fake_searched_run(path, ["run", "energy"], [[1.0, 1.0]])
    summary = json.loads((path / "pareto/summary.json").read_text())
    summary["nsga3"]["hypervolume"]["mean"] = hypervolume
    (path / "pareto/summary.json").write_text(json.dumps(summary))
    return path


def test_learning_check_pairs_seeds_against_the_baseline(tmp_path):
    hv = {("eager", 0): 10.0, ("eager", 1): 20.0, ("graphs", 0): 12.0, ("graphs", 1): 18.0, ("graphs", 2): 30.0}
    runs = [f"{m}:{s}={searched_run_with_hypervolume(tmp_path / f'{m}{s}', v)}" for (m, s), v in hv.items()]
    done = learning_check(*runs, "--json", tmp_path / "check.json")
    assert done.returncode == 0, done.stderr
    # one row per run: its hypervolume, the last quick evaluation (3.0), the median collect time
    # without the first two iterations (the third's, 0.75)
    assert "| graphs | 2 | 30 | 0.25 | 10 | 3 | 3000 | 1 | 0.7500 | 0.5000 |" in done.stdout
    # graphs vs eager over seeds 0 and 1 only: +20% and -10%, mean +5%, s.e. 0.212 / sqrt(2) = 15%
    assert "| graphs | 3 | 20 | 9.17 | 1 | +5.0% +- 15.0% | 1 of 2 |" in done.stdout
    saved = json.loads((tmp_path / "check.json").read_text())
    assert saved["baseline"] == "eager" and saved["modes"]["graphs"]["paired"]["seeds"] == [0, 1]
    assert saved["modes"]["eager"]["hypervolume_mean"] == 15.0


def test_learning_check_scores_runs_by_their_last_mocha_evaluation(tmp_path):
    """`--front eval_mocha`: each run's last `eval_mocha/` row, from the history alone (no search)."""
    runs = []
    for mode, seed, last in (("tf32", 0, 12.0), ("tf32", 1, 18.0), ("fp32", 0, 10.0), ("fp32", 1, 20.0)):
        path = tmp_path / mode / f"seed{seed}"  # as `train --seeds 0 1` writes them
        path.mkdir(parents=True)
        history = write_history(path / "history.jsonl", [1.0, 2.0])
        rows = [{"iteration": i, "env_steps": 1000 * i, "eval_mocha/hypervolume": hv, "eval_mocha/spacing": 0.5 / i,
                 "charts/wall_s": 9.0} for i, hv in ((1, 3.0), (2, last))]
        history.write_text(history.read_text() + "".join(json.dumps(r) + "\n" for r in rows))
        runs.append(f"{mode}:{seed}={path}")
    done = learning_check(*runs, "--front", "eval_mocha", "--baseline", "fp32", "--figure", tmp_path / "hv.png")
    assert done.returncode == 0, done.stderr
    assert "| tf32 | 1 | 18 | 0.25 | nan | 2 | 2000 |" in done.stdout  # the last row's, not the first's
    # tf32 against fp32: +20% (12 / 10) and -10% (18 / 20), mean +5%, s.e. 15%
    assert "| tf32 | 2 | 15 | 4.24 | 1 | +5.0% +- 15.0% | 1 of 2 |" in done.stdout
    # the curves: at 1000 steps every seed has 3 (an interval of one point); at 2000 the bootstrap means
    # of two seeds are 12, 15 or 18 (tf32) and 10, 15 or 20 (fp32), so the intervals are their extremes
    assert "| 1000 | 3 [3, 3] | 3 [3, 3] |" in done.stdout
    assert "| 2000 | 15 [12, 18] | 15 [10, 20] |" in done.stdout
    assert (tmp_path / "hv.png").read_bytes().startswith(b"\x89PNG")
    grouped = learning_check(f"tf32={tmp_path / 'tf32'}", f"fp32={tmp_path / 'fp32'}", "--front", "eval_mocha",
                             "--baseline", "fp32")  # MODE=RUN: every seedN/ of the run
    assert grouped.returncode == 0 and grouped.stdout == done.stdout
    searched = learning_check(runs[0], runs[2])  # the default front needs the search
    assert searched.returncode != 0 and "mocha-torch pareto" in searched.stderr
    assert "--front eval_mocha" in searched.stderr
    bare = tmp_path / "bare"
    bare.mkdir()
    write_history(bare / "history.jsonl", [1.0])
    missing = learning_check(f"a:0={bare}", "--front", "eval_mocha")
    assert missing.returncode != 0 and "--mocha-eval-every" in missing.stderr
    no_seeds = learning_check(f"a={bare}", "--front", "eval_mocha")
    assert no_seeds.returncode != 0 and "holds no seedN/history.jsonl" in no_seeds.stderr
    searched_run = searched_run_with_hypervolume(tmp_path / "searched", 1.0)  # no MOCHA evaluation to draw
    unplotted = learning_check(f"a:0={searched_run}", "--figure", tmp_path / "none.png")
    assert unplotted.returncode != 0 and "--figure draws MOCHA evaluations" in unplotted.stderr
    assert not (tmp_path / "none.png").exists()


def test_learning_check_names_bad_runs(tmp_path):
    run = searched_run_with_hypervolume(tmp_path / "r", 1.0)
    assert "MODE:SEED=RUN_DIR" in learning_check(f"eager={run}").stderr
    assert "given twice" in learning_check(f"a:0={run}", f"a:0={run}").stderr
    assert "--baseline 'x'" in learning_check(f"a:0={run}", "--baseline", "x").stderr
    assert "mocha-torch pareto" in learning_check(f"a:0={tmp_path}").stderr


def test_throughput_plot_draws_each_stage_of_each_variant(tmp_path):
    rows = [{"robot": "cheetah", "worlds": 4096, "physics_steps_per_s": 1e6, "train_mdh_steps_per_s": 2e5,
             "train_mdh_collect_s": 0.5},  # seconds, not a stage: not drawn
            {"robot": "cheetah", "worlds": 16384, "physics_steps_per_s": 3e6, "train_mdh_steps_per_s_bf16": 5e5}]
    result = tmp_path / "t.json"
    result.write_text(json.dumps({"system": {"device": "cuda", "card": "H100"}, "rows": rows}))
    done = run_script("plot_throughput.py", result, "-o", tmp_path / "t.png")
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[:3] == ["cheetah (a) physics (H100): 4096 worlds 1e+06, 16384 worlds 3e+06",
                                            "cheetah (d) training, MDH (H100): 4096 worlds 2e+05",
                                            "cheetah (d) training, MDH, bf16 (H100): 16384 worlds 5e+05"]
    assert (tmp_path / "t.png").stat().st_size > 1000


def test_a_gallery_of_pictures_of_extreme_proportions_stays_small(tmp_path):
    """A 1 x 1000 pixel picture is letterboxed: the figure's height was 3.2 inches per unit of
    aspect ratio (a 640 x 320,030 pixel PNG here)."""
    from PIL import Image

    path = plot_gallery([np.zeros((1000, 1, 3), dtype=np.uint8)] * 2, ["a", "b"], tmp_path / "g.png")
    assert max(Image.open(path).size) <= 6400
