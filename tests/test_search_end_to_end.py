"""End to end on CPU: a tiny trained cheetah run, then `pareto`, `generalist` and `evaluate`
produce every file a designer uses."""

import csv
import json
import shutil
from itertools import combinations

import mujoco
import pytest
import torch

from envs import get_robot
from mocha_torch.cli import main
from mocha_torch.runner.options import build_config
from scripts import run_script

OBJECTIVES = list(get_robot("cheetah").objective_names)
TINY = {"robot": "cheetah", "device": "cpu", "designs": 2, "tradeoffs": 4, "trials": 2, "unroll": 8, "eval_every": 0,
        "keep_checkpoints": 1, "progress": False, "ppo.minibatches": 2, "network.encoder_hidden": (16, 16),
        "network.embedding_dim": 8, "network.base_hidden": (16, 16), "network.mlp_widths": ()}
STEPS_PER_ITERATION = build_config(TINY).steps_per_iteration
PARETO_TINY = ["--pop-size", "8", "--generations", "2", "--trials", "1", "--eval-points", "10", "--steps", "10"]
GENERALIST_TINY = ["--budget", "8", "--batch", "4", "--n-init", "4", "--tradeoffs", "4", "--front-tradeoffs", "5",
                   "--steps", "10", "--front-steps", "10"]


@pytest.fixture(scope="module")
def run_dir(kept_run_dir, tmp_path_factory):
    """A copy of the tiny run of two kept iterations (conftest.py), which this module's searches write into."""
    path = tmp_path_factory.mktemp("e2e") / "run"
    shutil.copytree(kept_run_dir, path)
    return path


def test_pareto_writes_both_fronts_the_designs_and_plots(run_dir, capsys):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    main(["pareto", str(run_dir), *PARETO_TINY, "--seeds", "0", "1"])
    printed = capsys.readouterr().out
    assert "budget (cpu): population 8 x 2 generations (16 evaluations), 1 rollout of 10 steps, 2 seeds" in printed
    assert "archive front (every evaluation): hypervolume" in printed and "Design Pareto set (re-evaluated)" in printed
    out = run_dir / "pareto"
    summary = json.loads((out / "summary.json").read_text())
    assert len(summary["per_seed"]) == 2 and summary["per_seed"][0]["evaluations"] == 16
    for front, methods in (("archive_front", {"nsga3", "random"}), ("design_pareto_set", {"nsga3", "random", "tied"})):
        assert methods <= set(summary[front]) and methods <= set(summary["per_seed"][1][front])
        assert all(set(summary[front][m]) == {"hypervolume", "spacing", "size"} for m in methods)
    assert summary["archive_front"]["nsga3"]["hypervolume"]["mean"] > 0
    assert summary["design_pareto_set"]["nsga3"]["size"]["mean"] <= 10  # at most one point per w*
    assert {"w_distance"} <= set(summary["design_pareto_set"]) and len(summary["search_seconds"]) == 2
    rows = list(csv.DictReader(open(out / "front.csv")))
    assert len(rows) == 10  # one per evaluation trade-off
    assert {"w_star_run", f"w_tilde_{OBJECTIVES[1]}", "d_bthigh", "scale_ffoot", "length_m_bshin",
            f"return_{OBJECTIVES[2]}"} <= set(rows[0])
    archive_rows = list(csv.DictReader(open(out / "archive_front.csv")))  # the best seed's archive front
    best = summary["per_seed"][[s["seed"] for s in summary["per_seed"]].index(summary["best_seed"])]
    assert len(archive_rows) == best["archive_front"]["nsga3"]["size"] and "w_star_run" not in archive_rows[0]
    assert json.loads((out / "front.json").read_text())["objectives"] == OBJECTIVES
    designs = sorted((out / "designs").glob("*.xml"))
    assert designs and all(mujoco.MjModel.from_xml_path(str(p)).nu == 6 for p in designs)
    slices = [f"front_{a}_{b}.png" for a, b in combinations(OBJECTIVES, 2)]
    for png in ("front.png", *slices, "link_scales.png"):
        assert (out / png).stat().st_size > 1000, png
    events = EventAccumulator(str(run_dir / "tensorboard"))
    events.Reload()
    assert {"search/archive_front_hypervolume", "search/pareto_hypervolume"} <= set(events.Tags()["scalars"])


def test_pareto_hands_over_every_seed_but_the_last_as_it_finishes(run_dir):
    from mocha_torch.runner.run import load_run
    from mocha_torch.search.design_front import ParetoConfig, design_front

    partials = []
    cfg = ParetoConfig(pop_size=8, generations=1, trials=1, eval_points=10, steps=10, seeds=(0, 1, 2))
    result = design_front(load_run(run_dir), cfg, progress=lambda _: None, on_seed=partials.append)
    assert [[s.seed for s in p.seeds] for p in partials] == [[0], [0, 1]]
    for front in ("archive_front", "design_pareto_set"):
        first = getattr(partials[0].summary, front).nsga3.hypervolume.values
        assert first == getattr(result.summary, front).nsga3.hypervolume.values[:1]


@pytest.mark.skipif(torch.cuda.is_available(), reason="the cpu preset is the default only without a GPU")
@pytest.mark.parametrize("command", ["pareto", "generalist"])
def test_without_a_gpu_the_cpu_budget_is_chosen_and_printed(run_dir, command, capsys):
    from mocha_torch.cli import build_parser, search_run
    from mocha_torch.search.design_front import ParetoConfig
    from mocha_torch.search.generalist import GeneralistConfig
    from mocha_torch.search.presets import preset_config

    cls, option = {"pareto": (ParetoConfig, "--pop-size"), "generalist": (GeneralistConfig, "--batch")}[command]
    _, cfg = search_run(build_parser().parse_args([command, str(run_dir)]), cls, [], option)
    assert cfg == preset_config(cls, "cpu")
    assert capsys.readouterr().out == (f"device cpu (torch sees no GPU); budget (cpu): {cfg.describe()}; pass {option} "
                                       f"etc. to change it\n")
    _, cfg = search_run(build_parser().parse_args([command, str(run_dir)]), cls, ["--steps", "7"], option)
    assert cfg == preset_config(cls, "cpu", steps=7) and "of 7 steps" in capsys.readouterr().out


def test_generalist_writes_the_generalist_and_specialists(run_dir, capsys):
    main(["generalist", str(run_dir), *GENERALIST_TINY])
    printed = capsys.readouterr().out
    assert "budget (cpu): TuRBO batches of 4 designs after 4 Sobol designs" in printed
    assert "fixed-design front hypervolumes" in printed
    out = run_dir / "generalist"
    summary = json.loads((out / "generalist.json").read_text())
    labels = [d["label"] for d in summary["designs"]]
    assert labels == ["generalist", "original", *(f"{name} specialist" for name in OBJECTIVES)]
    for label in labels:
        assert mujoco.MjModel.from_xml_path(str(out / f"{label.replace(' ', '_')}.xml")).nu == 6
    assert summary["evaluated"] <= 8 and summary["stopped"] in ("trust region collapsed", "evaluation budget")
    assert summary["tradeoffs"][-3:] == [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    assert (out / "designs.csv").exists() and (out / "fronts.png").stat().st_size > 1000


CONSTRAINTS = ["bthigh + bshin <= 2.5", "mass < 24"]
"""Each cuts off a share of the cheetah's designs (mass runs from 16.7 to 31.0 kg)."""


def constraint_options(constraints: list[str]) -> list[str]:
    return [option for pair in zip(["--constraint"] * len(constraints), constraints) for option in pair]


def test_constrained_pareto_records_every_constraint_and_keeps_to_them(constrained_run_dir):
    from envs.builder import compile_design

    run, printed = constrained_run_dir  # conftest.py: searched with PARETO_TINY under CONSTRAINTS
    assert f"subject to {CONSTRAINTS[0]} and {CONSTRAINTS[1]}" in printed and "of the design space satisfies" in printed
    out = run / "pareto"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["constraints"] == CONSTRAINTS and summary["config"]["constraints"] == CONSTRAINTS
    assert 0 < summary["per_seed"][0]["feasible_evaluations"] <= summary["per_seed"][0]["evaluations"]
    saved = json.loads((out / "front.json").read_text())
    assert saved["constraints"] == CONSTRAINTS
    cheetah = get_robot("cheetah")
    for rows in (saved["front"], list(csv.DictReader(open(out / "front.csv"))),
                 list(csv.DictReader(open(out / "archive_front.csv")))):
        for row in rows:
            g = [float(row["constraint_0"]), float(row["constraint_1"])]
            assert max(g) <= 0.0
            scale = {name: float(row[f"scale_{name}"]) for name in cheetah.design_names}
            assert g[0] == pytest.approx(scale["bthigh"] + scale["bshin"] - 2.5, abs=1e-9)
            mass = compile_design(cheetah, [float(row[f"d_{n}"]) for n in cheetah.design_names]).body_mass.sum()
            assert g[1] == pytest.approx(mass - 24, abs=1e-3)


def test_constrained_generalist_chooses_feasible_designs_and_records_them(run_dir, tmp_path, capsys):
    run = tmp_path / "run"
    shutil.copytree(run_dir, run, ignore=shutil.ignore_patterns("pareto", "generalist"))
    main(["generalist", str(run), *GENERALIST_TINY, *constraint_options(CONSTRAINTS)])
    assert "budget (cpu): SCBO batches of 4 designs" in capsys.readouterr().out
    summary = json.loads((run / "generalist" / "generalist.json").read_text())
    assert summary["constraints"] == CONSTRAINTS and 0 < summary["feasible_evaluated"] <= summary["evaluated"]
    for design in summary["designs"]:
        g = [design["constraint_0"], design["constraint_1"]]
        assert design["feasible"] == (max(g) <= 0.0)
        assert design["label"] == "original" or design["feasible"]  # the original robot is only a reference
    rows = list(csv.DictReader(open(run / "generalist" / "designs.csv")))
    assert {"constraint_0", "constraint_1", "feasible"} <= set(rows[0])


def test_generalist_refuses_too_few_tradeoffs_for_the_corners(run_dir):
    with pytest.raises(SystemExit, match="--tradeoffs must be at least the 3 objectives of cheetah"):
        main(["generalist", str(run_dir), *GENERALIST_TINY, "--tradeoffs", "2"])


def test_evaluate_prints_returns_with_standard_errors(run_dir, capsys):
    main(["evaluate", str(run_dir), "--design", "0.5,0.5,0.5,0.5,0.5,0.5", "--tradeoff", "0.2,0.3,0.5",
          "--trials", "3", "--steps", "20"])
    device, *lines = capsys.readouterr().out.strip().splitlines()
    assert device.startswith("device cpu")  # the run's own
    assert [line.split(":")[0].strip() for line in lines] == OBJECTIVES
    assert all("+-" in line and "standard error over 3 rollouts" in line for line in lines)


def test_search_metrics_reach_tensorboard(run_dir):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    main(["generalist", str(run_dir), *GENERALIST_TINY, "--budget", "4", "--steps", "10"])
    events = EventAccumulator(str(run_dir / "tensorboard"))
    events.Reload()
    assert "search/generalist_hypervolume" in events.Tags()["scalars"]


def test_front_over_training_searches_every_kept_checkpoint_once(run_dir, tmp_path):
    options = ["-o", tmp_path / "curves.png", "--pop-size", "8", "--generations", "1", "--trials", "1",
               "--eval-points", "10", "--steps", "10"]
    done = run_script("front_over_training.py", f"tiny={run_dir}", *options)
    assert done.returncode == 0, done.stderr
    saved = json.loads((run_dir / "front_over_training.json").read_text())
    # two iterations, each kept; the final checkpoint.pt is iteration 2 again and is not searched twice
    assert [r["iteration"] for r in saved["rows"]] == [1, 2]
    assert [r["env_steps"] for r in saved["rows"]] == [STEPS_PER_ITERATION, 2 * STEPS_PER_ITERATION]
    assert all(r["hypervolume"] > 0 for r in saved["rows"]) and (tmp_path / "curves.png").stat().st_size > 1000
    history = [json.loads(line) for line in (run_dir / "history.jsonl").read_text().splitlines()]
    assert saved["rows"][1]["wall_s"] == [r for r in history if r["iteration"] == 2][0]["charts/wall_s"]
    again = run_script("front_over_training.py", f"tiny={run_dir}", *options)  # same search: nothing searched again
    assert again.returncode == 0 and "env steps, hypervolume" not in again.stdout
    assert json.loads((run_dir / "front_over_training.json").read_text()) == saved
    untrained = run_script("front_over_training.py", f"x={tmp_path}", "-o", tmp_path / "c.png")
    assert untrained.returncode != 0 and "--keep-checkpoints N" in untrained.stderr
    # without its checkpoints (as a GPU run comes back) the run is drawn from its saved rows
    copy = tmp_path / "no_checkpoints"
    shutil.copytree(run_dir, copy, ignore=shutil.ignore_patterns("checkpoint*.pt"))
    drawn = run_script("front_over_training.py", f"tiny={copy}", *options)
    assert drawn.returncode == 0, drawn.stderr
    assert json.loads((copy / "front_over_training.json").read_text()) == saved
    other = run_script("front_over_training.py", f"tiny={copy}", *options, "--pop-size", "9")
    assert other.returncode != 0 and "holds another search" in other.stderr and "no checkpoint" in other.stderr
