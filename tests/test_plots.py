"""Figures from run histories: what each one draws comes from the rows, and bad input is named."""

import json

import pytest

from mocha_torch.plots import plot_run_comparison, pyplot, read_history


def write_history(path, hypervolumes):
    rows = []
    for i, hv in enumerate(hypervolumes, start=1):
        rows.append({"iteration": i, "env_steps": 1000 * i, "charts/env_steps_per_s": 1.0, "charts/wall_s": 2.0 * i})
        rows.append({"iteration": i, "env_steps": 1000 * i, "eval/hypervolume": hv, "eval/spacing": 0.1,
                     "charts/wall_s": 2.0 * i + 1})
    path.write_text("".join(json.dumps(r) + "\n" for r in rows))
    return path


def test_history_splits_training_and_evaluation_rows(tmp_path):
    train, evals = read_history(write_history(tmp_path / "h.jsonl", [1.0, 2.0]))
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
