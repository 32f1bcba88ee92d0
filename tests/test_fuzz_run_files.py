"""Fuzzing the files of a run directory: `checkpoint.pt`, `config.json`, `history.jsonl` and the
files of `pareto/` truncated, overwritten in places, edited (JSON values, checkpoint entries) or
taken from a walker run, then read by each command that reads them."""

from __future__ import annotations

import io
import json
import random
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch
from hypothesis import strategies as st

from fuzzing import Accepted, Command, fuzz, run_command, scratch
from mocha_torch.evaluation import PolicyEvaluator
from tiny_run import D6, TINY_STEPS, W3, one_entry_front, train_tiny

VIDEO = ["--steps", "2", "-o", "{tmp}/v.gif", "--width", "16", "--height", "16"]
RESUME = ["train", "cheetah", "--resume", "{run}", "--steps", str(2 * TINY_STEPS), "--progress", "false"]
EXPLORE = ["explore", "{run}", "-o", "{tmp}/e.html", "--no-pictures"]
READERS = {
    "checkpoint.pt": [["evaluate", "{run}", "--design", D6, "--tradeoff", W3, "--trials", "1", "--steps", "2"],
                      ["render", "{run}", "--design", D6, "--tradeoff", W3, *VIDEO], ["pareto", "{run}"], RESUME],
    "config.json": [EXPLORE, RESUME],
    "history.jsonl": [EXPLORE, RESUME],
    "pareto/front.json": [["render", "{run}", "--from-set", "{run}/pareto/front.json", "--index", "0", *VIDEO],
                          ["gallery", "{run}/pareto/front.json", "-o", "{tmp}/g.png", "--width", "16",
                           "--height", "16"]],
    "pareto/front.csv": [EXPLORE],
    "pareto/summary.json": [EXPLORE],
}
"""Each file, and the commands that read it."""
GARBAGE = [None, "x", -1, 2**64, float("nan"), [], {}, torch.zeros(3), torch.full((2, 2), float("nan"))]
"""What an edited checkpoint entry or JSON value becomes (tensors only in checkpoints)."""


@dataclass(frozen=True)
class Damage:
    """What is done to a file: `kind`, where (`at`, a fraction of its length or entries) and `seed`."""

    kind: str
    at: float
    seed: int

    def apply(self, data: bytes, walker: bytes) -> bytes:
        rng = random.Random(self.seed)
        cut = int(self.at * len(data))
        if self.kind == "truncate":
            return data[:cut]
        if self.kind == "overwrite":
            return data[:cut] + rng.randbytes(rng.randint(1, 64)) + data[cut + 64:]
        if self.kind == "walker":
            return walker
        return _edited(data, rng, self.at)


def _edited(data: bytes, rng: random.Random, at: float) -> bytes:
    """One entry of a checkpoint or JSON value (one row of a JSON-lines or CSV file) dropped or replaced."""
    if data.startswith(b"PK"):  # a torch checkpoint: a zip
        state = torch.load(io.BytesIO(data), weights_only=True)
        _edit(state, rng, at)
        out = io.BytesIO()
        torch.save(state, out)
        return out.getvalue()
    try:
        value = json.loads(data)
    except ValueError:  # JSON lines or CSV: a line replaced
        lines = data.split(b"\n")
        lines[int(at * len(lines))] = json.dumps(rng.choice(GARBAGE[:7])).encode()
        return b"\n".join(lines)
    _edit(value, rng, at)
    return json.dumps(value).encode()


def _edit(tree, rng: random.Random, at: float) -> None:
    """Drop or replace the entry at fraction `at` of the nested dicts and lists of `tree`."""
    places = []

    def walk(node):
        for key in (node if isinstance(node, dict) else range(len(node))):
            places.append((node, key))
            if isinstance(node[key], (dict, list)):
                walk(node[key])
    walk(tree)
    if places:
        node, key = places[int(at * len(places))]
        garbage = [g for g in GARBAGE if not isinstance(g, torch.Tensor) or isinstance(node[key], torch.Tensor)]
        if isinstance(node, dict) and rng.random() < 0.3:
            del node[key]
        else:
            node[key] = rng.choice(garbage)


DAMAGE = st.builds(Damage, st.sampled_from(["truncate", "overwrite", "edit", "edit", "walker"]),
                   st.floats(0, 1, exclude_max=True), st.integers(0, 2**16))
DAMAGED_FILES = st.sampled_from(list(READERS)).flatmap(
    lambda name: st.tuples(st.just(name), st.sampled_from(READERS[name]), DAMAGE))


@pytest.fixture(scope="module")
def walker_run_dir(tmp_path_factory) -> Path:
    """A tiny walker run, with a one-entry front as pareto/front.json."""
    run = train_tiny(tmp_path_factory.mktemp("walker") / "run", "walker")
    (run / "pareto").mkdir()
    (run / "pareto" / "front.json").write_text(one_entry_front("walker"))
    return run


pytestmark = pytest.mark.usefixtures("kept_threads")  # conftest.py


def check_damaged_file(tiny_searched_run_dir, walker_run_dir, case):
    name, argv, damage = case
    with scratch(tiny_searched_run_dir) as (tmp, patch):
        patch.setattr(PolicyEvaluator, "__init__", _accept_search(PolicyEvaluator.__init__, argv))
        path, walker = tmp / "run" / name, walker_run_dir / name
        path.write_bytes(damage.apply(path.read_bytes(), walker.read_bytes() if walker.is_file() else b""))
        # a walker run has other objectives: the command's trade-off or design may not fit it
        names = (name.split("/")[-1], "{run}") + (("trade-off", "design") if damage.kind == "walker" else ())
        run_command(Command(tuple(argv), names), tmp)


def _accept_search(real, argv):
    """The evaluator, but a search stops where its rollouts would start."""
    def init(self, *args, **kwargs):
        if argv[0] == "pareto":
            raise Accepted
        real(self, *args, **kwargs)
    return init


test_damaged_file, test_damaged_file_long = fuzz(30, 600, case=DAMAGED_FILES)(check_damaged_file)
