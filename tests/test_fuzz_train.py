"""Fuzzing `mocha-torch train`: every config option, `--config` files, run directories and robot
names, for a new run and for `--resume` of a copy of a tiny run. A config the size of the tiny
run trains for real (about a second); a larger one stops where the trainer would be built
(`Accepted`), so no generated case trains for long."""

from __future__ import annotations

import dataclasses
import json

import pytest
from hypothesis import strategies as st

from fuzzing import (DEVICES, PATHS, ROBOT_FILES, ROBOTS, Accepted, Command, commands, fuzz, number_texts, one, option,
                     paths, run_command, scratch, small_ints)
from mocha_torch.runner import Trainer
from mocha_torch.runner.config import flat_fields
from tiny_run import TINY_OPTIONS, TINY_STEPS

WORDS = ["mdh", "mlp", "per_design", "batch", "contexts", "stratified", "zero", "random", "MDH", "", " ", "\udcff"]
BOOLEANS = st.sampled_from(["true", "false", "1", "0", "yes", "no", "TRUE", "maybe", "", "2", "nan", "\udcff"])
WIDTHS = st.one_of(st.lists(small_ints(1, 16), max_size=3),
                   st.sampled_from([[""], [","], ["16,16"], ["0"], ["-1", "16"], ["16", "x"], ["1e3"], ["16.5"], ["nan"],
                                    [str(2**63)], ["\udcff"]]))
"""Layer widths: one option, several values."""


def field_values(name: str, default) -> st.SearchStrategy[list[str]]:
    """The values of config field `name`'s option (default `default`): cheap where valid, else past a
    bound or of another type."""
    if isinstance(default, tuple):
        return WIDTHS
    if isinstance(default, bool):
        return one(BOOLEANS)
    if isinstance(default, int):
        return one(number_texts(small_ints(0, 3)))
    if isinstance(default, float):
        return one(number_texts(st.floats(0, 1).map(repr)))
    return one(DEVICES if name == "device" else st.one_of(st.sampled_from(WORDS), st.text(max_size=8)))


FIELDS = {name: f.default_factory() if f.default is dataclasses.MISSING else f.default
          for name, f in flat_fields().items() if name != "robot"}
CONFIG_OPTIONS = [option(f"--{name.replace('_', '-')}", field_values(name, default), name, name.split(".")[-1])
                  for name, default in FIELDS.items()]
JSON_VALUES = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=6),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=6), inner,
                                                                                        max_size=3), max_leaves=6)
CONFIG_FILES = st.one_of(
    st.dictionaries(st.sampled_from([*FIELDS, "robot", "ppo", "network", "designz"]), JSON_VALUES, max_size=3).map(
        lambda d: json.dumps(d).encode()),
    JSON_VALUES.map(lambda v: json.dumps(v).encode()),
    st.sampled_from([b"", b"{", b'{"designs": 4,}', b"\xff\xfe{}", b"\x00", b'{"designs": NaN}', b"[]" * 1000]),
    st.binary(max_size=64))
"""What `{tmp}/c.json` of `--config` holds: config fields with any JSON values, any JSON, no JSON."""
ROBOT = one(ROBOTS).map(lambda robot: (robot, ("robot", robot[0])))  # "... is a cheetah run, not walker"
NEW_RUN = ["--run-dir", "{tmp}/new", *TINY_OPTIONS, "--steps", str(TINY_STEPS)]
FIELD = commands(["train", "cheetah", *NEW_RUN], CONFIG_OPTIONS, most=1)
"""A new tiny run with one config option generated."""
TRAIN = st.tuples(commands(["train"], [
    st.one_of(CONFIG_OPTIONS),
    option("--preset", one(st.sampled_from(["paper", "paper-fast", "cpu", "xl", ""])), "preset"),
    option("--config", paths("{tmp}/c.json", "{run}/config.json"), "config"),
    option("--run-dir", paths("{tmp}/new2", "{run}/sub"), "run"),
], ROBOT, then=NEW_RUN, most=2), ROBOT_FILES, CONFIG_FILES).map(
    lambda t: dataclasses.replace(t[0], files=(("{tmp}/robot.py", t[1]), ("{tmp}/c.json", t[2]))))
"""A new tiny run with a generated robot, preset, config file or run directory (and maybe an option)."""
RESUME = st.tuples(commands(["train"], [
    option("--steps", one(st.one_of(st.sampled_from([str(TINY_STEPS), str(2 * TINY_STEPS)]),
                                    number_texts(small_ints()))), "steps"),
    option("--progress", one(BOOLEANS), "progress"),
    option("--resume", paths("{run}", "{run}/", "{run}/checkpoint.pt"), "checkpoint", "resume"),
    option("--run-dir", one(PATHS), "--resume"), option("--config", one(PATHS), "--resume"),
    st.one_of(CONFIG_OPTIONS),
], ROBOT, then=["--resume", "{run}", "--steps", str(2 * TINY_STEPS), "--progress", "false"], most=2),
    ROBOT_FILES).map(
    lambda t: dataclasses.replace(t[0], files=(("{tmp}/robot.py", t[1]),)))
"""`--resume` of the tiny run (one more iteration), with generated options (most may not change)."""


def cheap(cfg) -> bool:
    """A config that trains in about a second here: the tiny run's sizes at most, no compilation,
    no evaluation front, one or two threads."""
    network = cfg.network
    return (cfg.num_worlds * cfg.rollout_steps * cfg.iterations <= 4 * TINY_STEPS and cfg.ppo.epochs <= 8
            and max(*network.encoder_hidden, *network.base_hidden, network.embedding_dim) <= 64
            and network.mlp_hidden_layers <= 4 and max(network.mlp_widths, default=0) <= 64 and cfg.cpu_threads <= 2 and not (cfg.speed.update_compile or cfg.speed.collect_compile)
            and not any(every and every <= cfg.iterations for every in (cfg.eval_every, cfg.mocha_eval_every)))


pytestmark = pytest.mark.usefixtures("kept_threads")  # conftest.py


def check_train(tiny_run_dir, command: Command):
    real = Trainer.__init__

    def build_if_cheap(self, cfg, *args, **kwargs):
        if not cheap(cfg):
            raise Accepted
        real(self, cfg, *args, **kwargs)

    with scratch(tiny_run_dir) as (tmp, patch):
        patch.setattr(Trainer, "__init__", build_if_cheap)
        run_command(command, tmp)


test_config_field, test_config_field_long = fuzz(20, 500, command=FIELD)(check_train)
test_train, test_train_long = fuzz(10, 500, command=TRAIN)(check_train)
test_resume, test_resume_long = fuzz(10, 400, command=RESUME)(check_train)
