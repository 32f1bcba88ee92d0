"""Runs saved by an earlier mocha-torch (tests/fixtures/: checkpoint format version 1, with the
files of its searches) load, resume, search and export; their search files read back as they
were written; and every config field is either saved by the runs kept here or given by a
migration (runner/migrations.py)."""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from pathlib import Path

import pytest
import torch

from mocha_torch.cli import main
from mocha_torch.explorer import explorer_data
from mocha_torch.render.design_sets import gallery_entries, set_entry
from mocha_torch.run_dir import RunDir
from mocha_torch.runner.checkpoint import CheckpointError, load_checkpoint
from mocha_torch.runner.config import TrainConfig, flat_fields, flatten
from mocha_torch.runner.migrations import FORMAT_VERSION, MIGRATIONS, migrate, saved_config
from mocha_torch.runner.run import load_run
from mocha_torch.search.results import GeneralistFile, ParetoFile, SetFile
from tiny_run import D6, W3

FIXTURES = Path(__file__).parent / "fixtures"
MDH, MLP = FIXTURES / "run-v1", FIXTURES / "run-v1-mlp"
SAVED_CONFIGS = {1: MDH / "config.json", 2: FIXTURES / "config-v2.json"}
"""The config of a run of each format version, as it saved it."""
ITERATION_STEPS = 2 * 4 * 2 * 8  # the fixtures' worlds x steps per iteration


def quiet(argv: list[str]) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        main(argv)
    return out.getvalue()


def copied(fixture: Path, tmp_path: Path) -> Path:
    return Path(shutil.copytree(fixture, tmp_path / fixture.name))


@pytest.mark.parametrize("fixture", [MDH, MLP], ids=["mdh", "mlp"])
def test_a_version_1_run_loads_with_its_config_and_statistics(fixture):
    state = torch.load(fixture / "checkpoint.pt", weights_only=True)
    assert state["format_version"] == 1
    run = load_run(fixture)
    saved = json.loads((fixture / "config.json").read_text())
    assert json.loads(json.dumps(run.config.to_dict())) == saved  # every field as the run saved it
    assert (run.iteration, run.env_steps, run.robot.name, run.policy.arch) == (state["iteration"], state["env_steps"],
                                                                        "cheetah", saved["arch"])
    torch.testing.assert_close(run.policy.normalizer.mean, state["normalizer"]["mean"], rtol=0, atol=0)
    if run.policy.arch == "mlp":  # the MDMLP's context statistics, inside its actor's saved state
        torch.testing.assert_close(run.policy.actor.context_norm.count, state["ppo"]["actor"]["context_norm.count"])
        assert run.policy.actor.context_norm.count > 0
    action = run.policy([0.2, 0.3, 0.5], [0.5] * 6)(torch.zeros(2, 17))
    assert action.shape == (2, 6) and bool(torch.isfinite(action).all())


def test_a_version_1_run_resumes_and_is_written_in_the_current_format(tmp_path):
    run = copied(MDH, tmp_path)
    before = load_checkpoint(run / "checkpoint.pt")
    quiet(["train", "cheetah", "--resume", str(run), "--steps", str(5 * ITERATION_STEPS), "--progress", "false"])
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    assert state["format_version"] == FORMAT_VERSION and state["iteration"] == before["iteration"] + 2 == 5
    assert state["config"] == {**before["config"], "steps": 5 * ITERATION_STEPS}
    history = RunDir(run).history()
    assert [r["iteration"] for r in history.iterations] == [1, 2, 3, 4, 5]
    assert [r["iteration"] for r in history.evaluations("eval")] == [1, 2, 3, 4, 5]


def test_a_version_1_run_searches_and_exports(tmp_path):
    run = copied(MDH, tmp_path)
    quiet(["pareto", str(run), "--pop-size", "4", "--generations", "1", "--eval-points", "3", "--steps", "5"])
    written, kept = (json.loads((folder / "pareto/summary.json").read_text()) for folder in (run, MDH))

    def keys(tree):  # the file's layout: its keys, those of a list's first entry
        if isinstance(tree, dict):
            return {k: keys(v) for k, v in tree.items()}
        return [keys(tree[0])] if isinstance(tree, list) and tree and isinstance(tree[0], dict) else None

    assert keys(written) == keys(kept)
    assert written["config"]["pop_size"] == 4 and written["env_steps"] == kept["env_steps"] == 384
    printed = quiet(["export", str(run), "--design", D6, "--tradeoff", W3, "--trials", "1", "--steps", "5",
                     "-o", str(tmp_path / "bundle")])
    assert "policy.onnx" in printed and (tmp_path / "bundle" / "policy.onnx").stat().st_size > 1000
    bundle = json.loads((tmp_path / "bundle" / "bundle.json").read_text())
    assert bundle["source"]["iteration"] == 3 and bundle["policy"]["onnx_check"]["max_abs_difference"] <= 1e-4


def test_saved_search_files_read_back_as_they_were_written():
    """summary.json, front.json and generalist.json of a version-1 run: read as results, written
    again, the same JSON; and the readers of saved sets take them."""
    for file, read in (("pareto/summary.json", ParetoFile.from_json), ("generalist/generalist.json",
                                                                      GeneralistFile.from_json),
                       ("pareto/front.json", lambda saved: SetFile(**saved))):
        text = (MDH / file).read_text()
        assert json.dumps(read(json.loads(text)).to_json(), indent=2) == text, file  # key for key, in order
    summary = ParetoFile.from_json(json.loads((MDH / "pareto/summary.json").read_text()))
    assert summary.summary.design_pareto_set.nsga3.hypervolume.mean == summary.to_json()["nsga3"]["hypervolume"]["mean"]
    assert [s.seed for s in summary.per_seed] == [0, 1] and summary.best_seed in (0, 1)
    robot = RunDir(MDH).robot
    design, w_tilde = set_entry(MDH / "pareto/front.json", 0, robot)
    assert design.shape == (6,) and abs(w_tilde.sum() - 1) < 1e-6
    assert len(gallery_entries(MDH / "generalist/generalist.json", 12)[1]) == 5
    page = explorer_data(MDH)
    assert page["summary"]["best_seed"] == summary.best_seed and len(page["generalist"]["designs"]) == 5
    assert set(page["summary"]["means"]["design_pareto_set"]) == {"nsga3", "random", "tied"}


def test_every_config_field_is_saved_by_each_version_or_given_by_a_migration():
    """A field added to TrainConfig needs, for the runs saved before it, the value they trained
    with: a `Migration.added` entry of a version at least that of every saved config it is missing
    from (and a version raised to reach it)."""
    assert set(MIGRATIONS) == set(range(1, FORMAT_VERSION)), "MIGRATIONS leads from every version to the current"
    assert set(SAVED_CONFIGS) == set(range(1, FORMAT_VERSION + 1)), (
        f"keep a saved config of format version {FORMAT_VERSION} in tests/fixtures/ (a new run's config.json)")
    for version, file in SAVED_CONFIGS.items():
        saved = set(flatten(json.loads(file.read_text())))
        added = {name for v, m in MIGRATIONS.items() if v >= version for name in m.added}
        missing = sorted(set(flat_fields()) - saved - added)
        assert not missing, (f"{missing}: runs of format version {version} lack them; raise FORMAT_VERSION and "
                             f"say in MIGRATIONS what those runs trained with")
        assert saved_config(json.loads(file.read_text()), version).robot == "cheetah"


def test_a_version_1_config_that_lacks_later_fields_trains_as_it_did():
    saved = json.loads((MDH / "config.json").read_text())
    older = {k: v for k, v in flatten(saved).items() if k not in MIGRATIONS[1].added and k != "keep_checkpoints"}
    fields = migrate(older, 1)
    assert {name: fields[name] for name in MIGRATIONS[1].added} == MIGRATIONS[1].added
    assert fields["keep_checkpoints"] == TrainConfig.keep_checkpoints == 0  # today's default


def test_a_current_config_that_lacks_a_field_is_refused(tmp_path):
    run = copied(MDH, tmp_path)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    state["format_version"] = FORMAT_VERSION
    del state["config"]["ppo"]["advantage"]
    torch.save(state, run / "checkpoint.pt")
    with pytest.raises(CheckpointError, match="it lacks the field.s. ppo.advantage of format version"):
        load_checkpoint(run / "checkpoint.pt")
