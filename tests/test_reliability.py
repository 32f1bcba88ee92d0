"""Reliability: every bad input gets one clear error, corrupt checkpoints are refused, a killed
run resumes from its last checkpoint, and a simulation blow-up never reaches the weights.

`CASES` is the bad-input table: each row both parametrizes `test_bad_input_gets_a_clear_error`
and is a row of docs/reliability.md. Regenerate the document's tables after editing it:

    python tests/test_reliability.py --write     # or --table to print them
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import json
import os
import random
import re
import shlex
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Callable

import gymnasium
import numpy as np
import pytest
import torch

sys.path.insert(0, str(Path(__file__).parent))  # toy_env, also when run as a script

import mocha_torch as mt  # noqa: E402
import mocha_torch.gym as mg  # noqa: E402
from mocha_torch.cli import main  # noqa: E402
from mocha_torch.runner import Trainer  # noqa: E402
from mocha_torch.runner.checkpoint import CheckpointError, load_checkpoint  # noqa: E402
from mocha_torch.env import SimConfig  # noqa: E402
from mocha_torch.extras import MissingExtraError  # noqa: E402
from mocha_torch.runner.config import SpeedConfig, flatten  # noqa: E402
from mocha_torch.runner.migrations import current_names, saved_config  # noqa: E402
from mocha_torch.runner.options import build_config  # noqa: E402
from tiny_run import D6, TINY_OPTIONS, TINY_STEPS, W3, one_entry_front, snapshot, tiny_config  # noqa: E402
from toy_env import SMALL_RECIPE, ToyEnv  # noqa: E402

DOC = Path(__file__).parent.parent / "docs" / "reliability.md"
NO_GPU = not torch.cuda.is_available()

# --- the bad-input table -------------------------------------------------------------------

@dataclass(frozen=True)
class Case:
    """One bad input: where it enters, what the user did, and what they must be told."""

    boundary: str
    """Section of the table: CLI train, config file, run directory, ..."""
    input: str
    """What the user did, as the table shows it (RUN_DIR: a trained run, TMP: a scratch folder)."""
    error: str
    """`exit 2` (argparse usage error), `exit 1` (`error: ...` on stderr) or an exception class name."""
    problem: str
    """Text the message must contain that names the problem."""
    fix: str
    """Text the message must contain that says what to do."""
    call: Any
    """CLI: the argv (with {run} and {tmp}); Python: a function of the fixtures namespace."""
    files: dict[str, Any] = field(default_factory=dict)
    """Files to create under TMP first: text, bytes, or a function of the fixtures giving bytes."""
    gpu_less: bool = False
    """Only meaningful where torch sees no GPU (skipped elsewhere)."""
    gap: str | None = None
    """Not fixed yet: where the fix belongs. The test is a strict xfail until then."""
    fuzzed: bool = False
    """Found by the fuzzing tests (tests/test_fuzz_*.py) before it was fixed."""
    without: tuple[str, ...] = ()
    """Modules the case runs without, as if not installed (an optional extra's)."""


def cli(boundary: str, command: str, error: str, problem: str, fix: str, **kw) -> Case:
    shown = "mocha-torch " + command.replace("{run}", "RUN_DIR").replace("{tmp}", "TMP")
    shown = shown.encode("utf-8", "backslashreplace").decode()  # a byte that is not UTF-8 as \udcff
    return Case(boundary, shown, error, problem, fix, shlex.split(command), **kw)


def api(boundary: str, shown: str, error: str, problem: str, fix: str, call: Callable, **kw) -> Case:
    return Case(boundary, shown, error, problem, fix, call, **kw)


def _run_config(fx) -> bytes:
    """RUN_DIR/config.json"""
    return (fx.run_dir / "config.json").read_bytes()


def _checkpoint_bytes(fx) -> bytes:
    return (fx.run_dir / "checkpoint.pt").read_bytes()


def _torch_bytes(obj) -> Callable:
    def make(fx) -> bytes:
        path = fx.tmp / "_scratch.pt"
        torch.save(obj(fx) if callable(obj) else obj, path)
        return path.read_bytes()
    return make


def _edited_checkpoint(edit: Callable[[dict], None]) -> Callable:
    def payload(fx) -> dict:
        state = torch.load(fx.run_dir / "checkpoint.pt", weights_only=True)
        edit(state)
        return state
    return _torch_bytes(payload)


CORRUPT: dict[str, tuple[str, Any, str, str]] = {
    # name: (what it is, its bytes, problem named, fix given)
    "truncated": ("a real checkpoint cut in half", lambda fx: _checkpoint_bytes(fx)[: len(_checkpoint_bytes(fx)) // 2],
                  "is truncated or is not a torch checkpoint", "resume from an earlier checkpoint_<iteration>.pt"),
    "empty": ("an empty file", b"", "is truncated or is not a torch checkpoint", "or start a new run"),
    "random": ("4 KiB of random bytes", random.Random(0).randbytes(4096), "is truncated or is not a torch checkpoint",
               "or start a new run"),
    "foreign": ("torch.save of a plain dict", _torch_bytes({"weights": torch.zeros(3)}),
                "is a torch file but not a mocha-torch checkpoint", "pass the checkpoint.pt of a mocha-torch run"),
    "tensor": ("torch.save of a tensor", _torch_bytes(torch.zeros(3)),
               "is a torch file but not a mocha-torch checkpoint", "pass the checkpoint.pt of a mocha-torch run"),
    "future": ("format_version 3 (a newer mocha-torch)", _edited_checkpoint(lambda s: s.update(format_version=3)),
               "has checkpoint format version 3, this mocha-torch reads versions 1 to 2",
               "use the mocha-torch version that wrote it"),
    "no-config": ("a checkpoint without its config", _edited_checkpoint(lambda s: s.pop("config")),
                  "without its training config", "resume from an earlier checkpoint_<iteration>.pt"),
    "no-dims": ("a checkpoint without its dims", _edited_checkpoint(lambda s: s.pop("dims")),
                "is damaged: its 'dims' is NoneType, not dict", "resume from an earlier checkpoint_<iteration>.pt"),
    "nan-weight": ("NaN in an actor weight", _edited_checkpoint(lambda s: s["ppo"]["actor"]["encoder.0.weight"].fill_(
        float("nan"))), "is damaged: ppo.actor.encoder.0.weight holds NaN or inf", "or start a new run"),
    "bad-config": ("a config with speed.tf32 = 'x'",
                   _edited_checkpoint(lambda s: s["config"]["speed"].update(tf32="x")),
                   "holds a training config that is not valid (config field 'speed.tf32': 'x' is not true or false",
                   "resume from an earlier checkpoint_<iteration>.pt"),
}
"""Checkpoints that `load_checkpoint` refuses."""
DAMAGED_ENTRIES: dict[str, tuple[str, Any, str, str]] = {
    "weight-shape": ("an actor weight of another shape", _edited_checkpoint(
        lambda s: s["ppo"]["actor"].update({"encoder.0.weight": torch.zeros(3)})),
        "is damaged (RuntimeError: Error(s) in loading state_dict for", "resume from an earlier checkpoint"),
    "no-moment": ("an Adam moment removed", _edited_checkpoint(
        lambda s: s["ppo"]["optimizer"]["state"][0].pop("exp_avg_sq")),
        "is damaged (KeyError: 'exp_avg_sq')", "resume from an earlier checkpoint"),
    "wall-clock": ("the logger's wall-clock a dict (found by fuzzing)", _edited_checkpoint(
        lambda s: s["logger"].update(wall_s={"iteration": 1})),
        "is damaged (ValueError: logger.wall_s is dict {'iteration': 1}, not a number of seconds)",
        "resume from an earlier checkpoint"),
    "world-size": ("the writer's process count a dict (found by fuzzing)", _edited_checkpoint(
        lambda s: s.update(world_size={})),
        "is damaged (ValueError: world_size is dict {}, not a number of processes)", "resume from an earlier checkpoint"),
}
"""Checkpoints whose entries do not fit what their config builds: refused when loaded into it."""

T, E, V, X, G = "CLI train", "CLI evaluate", "CLI render, gallery", "CLI export", "Gymnasium API"


CASES: list[Case] = [
    # --- mocha-torch train -------------------------------------------------------------------
    cli(T, "train spider", "exit 2", "unknown robot 'spider'",
        "choose one of: ant, cheetah, hopper, walker, or load your own robot file as path/to/robot.py:NAME"),
    cli(T, "train {tmp}/hopper.py", "exit 2", "names a file but not the robot in it",
        "write path/to/robot.py:NAME, NAME being the ParametricRobot it defines"),
    cli(T, "train {tmp}/hopper.py:HOPPER", "exit 2", "start site 'heel' does not exist",
        "the model's sites are: torso, sole", files={"hopper.py": "import dataclasses, envs.hopper; HOPPER = dataclasses.replace(envs.hopper.HOPPER, "
                           "start_sites=('heel',))"}),
    cli(T, "train cheetah --preset xl", "exit 2", "invalid choice: 'xl'", "choose from 'paper', 'paper-fast', 'cpu'"),
    cli(T, "train cheetah --desings 8", "exit 2", "Unrecognized options: --desings, 8",
        "Perhaps you meant: --designs INT"),
    cli(T, "train cheetah --designs abc", "exit 2", "Error parsing --designs: 'abc' is not a whole number",
        "(like 8 or 3e8)"),
    cli(T, "train cheetah --steps 1.5", "exit 2", "Error parsing --steps: '1.5' is not a whole number",
        "(like 8 or 3e8)"),
    cli(T, "train cheetah --designs 0", "exit 1",
        "designs must be a positive integer, got 0", "must be a positive integer"),
    cli(T, "train cheetah --arch transformer", "exit 2", "invalid choice 'transformer' for argument '--arch'",
        "Expected one of ('mdh', 'mlp')"),
    cli(T, "train cheetah --device tpu", "exit 1", "unknown device 'tpu'", "use cpu or cuda"),
    cli(T, "train cheetah --progress maybe", "exit 2", "Error parsing --progress: 'maybe' is not true or false",
        "--progress {true,false}"),
    cli(T, "train cheetah --network.base-hidden 64 x", "exit 2",
        "Error parsing --network.base-hidden: Could not find valid parse for arguments: ['64', 'x']",
        "--network.base-hidden [INT [INT ...]]"),
    cli(T, "train cheetah --network.base-hidden 64 0", "exit 1",
        "network.base_hidden widths must be positive integers, got (64, 0)",
        "must be positive integers"),
    cli(T, "train cheetah --ppo.minibatches 0", "exit 1", "ppo.minibatches must be a positive integer, got 0",
        "must be a positive integer"),
    cli(T, "train cheetah --ppo.minibatches 3", "exit 1", "ppo.minibatches=3 must divide designs * tradeoffs = 16",
        "minibatches are whole contexts"),
    cli(T, "train cheetah --ppo.epochs 0", "exit 1",
        "ppo.epochs must be a positive integer, got 0", "must be a positive integer"),
    cli(T, "train cheetah --ppo.learning-rate -1", "exit 1", "ppo.learning_rate must be > 0, got -1.0", "must be > 0"),
    cli(T, "train cheetah --ppo.gamma 1.5", "exit 1", "ppo.gamma must be in (0, 1], got 1.5", "must be in (0, 1]"),
    cli(T, "train cheetah --ppo.advantage-norm global", "exit 2",
        "invalid choice 'global' for argument '--ppo.advantage-norm'", "Expected one of ('per_design', 'batch')"),
    cli(T, "train cheetah --ppo.recompute sometimes", "exit 2",
        "invalid choice 'sometimes' for argument '--ppo.recompute'", "Expected one of ('minibatch', 'update')"),
    cli(T, "train cheetah --normalizer.clip -1", "exit 1", "normalizer.clip must be >= 0 (0: no clip), got -1.0",
        "must be >= 0"),
    cli(T, "train cheetah --tradeoffs 2", "exit 1", "tradeoffs (K=2) must be at least the 3 objectives of cheetah",
        "the simplex corners are always among the sampled trade-offs"),
    cli(T, "train cheetah --checkpoint-every 0", "exit 1", "checkpoint_every must be a positive integer, got 0",
        "must be a positive integer"),
    cli(T, "train cheetah --eval-every -1", "exit 1", "eval_every must be >= 0 (0 switches it off), got -1",
        "must be >= 0 (0 switches it off)"),
    cli(T, "train cheetah --epoch-iterations -1", "exit 1",
        "epoch_iterations must be >= 0 (0: one full episode per epoch), got -1",
        "must be >= 0 (0: one full episode per epoch)"),
    cli(T, "train cheetah --seed 18446744073709551616", "exit 1",
        "seed 18446744073709551616 is out of range: at most 2147483647", "sizes and seeds are 32-bit", fuzzed=True),
    cli(T, "train cheetah --cpu-threads 1099511627776", "exit 1", "cpu_threads 1099511627776 is out of range",
        "at most 2147483647", fuzzed=True),
    cli(T, "train cheetah --designs 100000 --tradeoffs 100000", "exit 1",
        "designs * tradeoffs * trials = 40000000000 worlds is too many", "MuJoCo Warp counts worlds in 32 bits",
        fuzzed=True),
    cli(T, "train cheetah --ppo.entropy-coef nan", "exit 1", "ppo.entropy_coef must be a finite number",
        "the networks compute in float32), got nan", fuzzed=True),
    cli(T, "train cheetah --ppo.clip 3.4028234663852886e+38", "exit 1",
        "ppo.clip must be in (0, 1], got 3.4028234663852886e+38", "must be in (0, 1]", fuzzed=True),
    cli(T, "train cheetah --ppo.adam-eps -1", "exit 1", "ppo.adam_eps must be >= 0, got -1.0", "must be >= 0",
        fuzzed=True),
    # --- train --config FILE -----------------------------------------------------------------
    cli("config file", "train cheetah --config {tmp}/missing.json", "exit 1", "does not exist",
        "check the path given to --config"),
    cli("config file", "train cheetah --config {tmp}", "exit 1", "is a directory", "pass a JSON file"),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1", "is not valid JSON: Expecting", "fix the file",
        files={"c.json": '{"designs": 4,}'}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1", "is not valid JSON (not UTF-8 text)",
        'pass a JSON object of config fields, e.g. {"designs": 16}', files={"c.json": b"\x89PNG\r\n\x1a\n\xff\x00"}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1", "got a JSON array",
        "must hold a JSON object of config fields", files={"c.json": "[4, 4]"}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1", "unknown config field(s) designz",
        "did you mean designs?", files={"c.json": '{"designz": 4}'}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1", "unknown config field(s) ppo.clipp",
        "did you mean ppo.clip?", files={"c.json": '{"ppo": {"clipp": 0.2}}'}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1", "'ppo' is a group of fields, not a value",
        '{"ppo": {"gamma": ...}} or "ppo.gamma"', files={"c.json": '{"ppo": 0.2}'}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1",
        "config field 'designs': 'many' is not a whole number",
        "(like 8 or 3e8)", files={"c.json": '{"designs": "many"}'}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1",
        "config field 'designs': '2.5' is not a whole number",
        "(like 8 or 3e8)", files={"c.json": '{"designs": 2.5}'}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1",
        "config field 'progress': '5' is not true or false",
        "is not true or false", files={"c.json": '{"progress": 5}'}),
    cli("config file", "train cheetah --config {tmp}/c.json", "exit 1",
        "the config file is for robot 'walker' but the command line asks for 'cheetah'",
        'drop "robot" from the file or train walker', files={"c.json": '{"robot": "walker"}'}),
    cli("config file", "train cheetah --config /dev/zero", "exit 1", "/dev/zero holds more than 64 MiB",
        "check the path", fuzzed=True),
    # --- run directories ---------------------------------------------------------------------
    cli("run directory", "train cheetah --run-dir {run}", "exit 1", "already holds a run",
        "continue it with --resume"),
    cli("run directory", "train cheetah --run-dir {tmp}/a-file/run", "exit 1",
        "cannot write to --run-dir", "choose a writable directory", files={"a-file": "not a folder"}),
    cli("run directory", "train cheetah --resume {tmp}/missing", "exit 1", "no checkpoint at",
        "train first (mocha-torch train ROBOT --run-dir ...)"),
    cli("run directory", "train cheetah --resume {tmp}", "exit 1", "no checkpoint at",
        "point at a run directory that has checkpoint.pt"),
    cli("run directory", "train walker --resume {run}", "exit 1", "is a cheetah run, not walker",
        "resume it with mocha-torch train cheetah --resume"),
    cli("run directory", "train cheetah --resume {run} --designs 8", "exit 1",
        "only --steps, --progress may change, not --designs 8 (the run has 2)", "give the run's own values"),
    cli("run directory", "train cheetah --resume {run} --preset cpu", "exit 1",
        "--preset cannot be given with it", "start a new run with --run-dir instead"),
    cli("run directory", "train cheetah --resume {tmp}/run", "exit 1", "is truncated or is not a torch checkpoint",
        "resume from an earlier checkpoint_<iteration>.pt", files={"run/checkpoint.pt": CORRUPT["truncated"][1]}),
    cli("run directory", "pareto {tmp}/missing", "exit 1", "no checkpoint at", "train first"),
    cli("run directory", f"evaluate {{tmp}} --design {D6} --tradeoff {W3}", "exit 1", "no checkpoint at",
        "train first"),
    cli(T, "train cheetah --device cpu --speed.update-cuda-graph true --run-dir {tmp}/r", "exit 1",
        "speed.update_cuda_graph needs a GPU", "leave it off on the CPU"),
    cli(T, "train cheetah --device cpu --speed.collect-cuda-graph true --run-dir {tmp}/r", "exit 1",
        "speed.collect_cuda_graph needs a GPU", "leave it off on the CPU"),
    cli(T, "train cheetah --ppo.cuda-graph true", "exit 1", "--ppo.cuda-graph is now --speed.update-cuda-graph",
        "the speed switches are one group"),
    cli("run directory", "train cheetah --resume {run} --tf32=false", "exit 1", "--tf32 is now --speed.tf32",
        "the speed switches are one group"),
    cli("run directory", "train cheetah --resume {run} --epoch-iterations '\n'", "exit 2",
        "Error parsing --epoch-iterations: '\\n' is not a whole number", "(like 8 or 3e8)", fuzzed=True),
    *(cli("run directory", "train cheetah --resume {tmp}/run", "exit 1", problem, fix,
          files={"run/checkpoint.pt": make}, fuzzed=True) for what, make, problem, fix in DAMAGED_ENTRIES.values()),
    # --- mocha-torch pareto / generalist -----------------------------------------------------
    cli("CLI pareto, generalist", "pareto {run} --pop-size 0", "exit 1", "pop_size must be a positive integer, got 0",
        "must be a positive integer"),
    cli("CLI pareto, generalist", "pareto {run} --pop-size x", "exit 2",
        "Error parsing --pop-size: 'x' is not a whole number", "(like 8 or 3e8)"),
    cli("CLI pareto, generalist", "pareto {run} --seeds", "exit 1", "seeds needs at least one value",
        "at least one value"),
    cli("CLI pareto, generalist", "generalist {run} --budget 0", "exit 1", "budget must be a positive integer, got 0",
        "must be a positive integer"),
    cli("CLI pareto, generalist", "pareto {run} --pop-size 2", "exit 1",
        "--pop-size must be at least the 3 objectives of cheetah", "use --pop-size 3 or more"),
    cli("CLI pareto, generalist", "generalist {run} --tradeoffs 2", "exit 1",
        "--tradeoffs must be at least the 3 objectives of cheetah", "use --tradeoffs 3 or more"),
    cli("CLI pareto, generalist", "pareto {run} --device tpu", "exit 1", "--device tpu is not supported",
        "use --device cpu or --device cuda"),
    cli("CLI pareto, generalist", "pareto {run} --constraint 'bthihg + bshin <= 2.5'", "exit 1",
        "unknown quantity 'bthihg' in constraint", "(did you mean bthigh?); cheetah has: fthigh, fshin"),
    cli("CLI pareto, generalist", "generalist {run} --constraint 'mass = 30'", "exit 1",
        "cannot read constraint 'mass = 30': invalid syntax", "write one inequality such as 'bthigh + bshin <= 2.5'"),
    cli("CLI pareto, generalist", "pareto {run} --constraint 'bthigh + 1'", "exit 1", "it is not an inequality",
        "write one inequality such as"),
    cli("CLI pareto, generalist", "pareto {run} --constraint \"__import__('os').system('ls') <= 1\"", "exit 1",
        "__import__('os').system(...) is not allowed, only min, max and abs", "write one inequality such as"),
    cli("CLI pareto, generalist", "pareto {run} --constraint '1 < bthigh < 2'", "exit 1", "it chains comparisons",
        "give each as its own --constraint"),
    cli("CLI pareto, generalist", "pareto {run} --constraint 'bthigh >= 1.5' --constraint 'bthigh + bshin <= 2'",
        "exit 1", "no design satisfies every constraint (none of 16384 Sobol designs does): 'bthigh + bshin <= 2' "
        "fails most", "loosen or drop it"),
    cli("CLI pareto, generalist", "generalist {run} --constraint 'mass >= 100'", "exit 1",
        "no design satisfies every constraint", "'mass >= 100' fails most (100.0% of them"),
    cli("CLI pareto, generalist", "pareto {run} --pop-size 9223372036854775808", "exit 1",
        "pop_size 9223372036854775808 is too large: at most 2147483647", "at most 2147483647", fuzzed=True),
    cli("CLI pareto, generalist", "pareto {run} --seeds 0 -1", "exit 1",
        "seeds must be a non-negative integer, got -1", "must be a non-negative integer", fuzzed=True),
    cli("CLI pareto, generalist", f"pareto {{run}} --constraint 'bthigh <= 1{'0' * 309}'", "exit 1",
        "the number 10000000000000000000... is too large", "write one inequality such as", fuzzed=True),
    cli("CLI pareto, generalist", "generalist {run} --constraint '\udcff <= 1'", "exit 1",
        "it holds a NUL byte or characters that are not UTF-8", "write one inequality such as", fuzzed=True),
    # --- mocha-torch render / gallery --------------------------------------------------------
    cli(V, f"render {{run}} --design {D6} --tradeoff 1,1,0 -o {{tmp}}/x.mp4", "exit 1",
        "trade-offs are off the simplex: rows must sum to 1", "renormalise"),
    cli(V, "render {run} --from-set {tmp}/front.json --index 5 -o {tmp}/x.mp4", "exit 1",
        "--index 5 is out of range: ", "choose 0..0", files={"front.json": one_entry_front()}),
    cli(V, f"render {{run}} --design {D6} --tradeoff {W3} -o {{tmp}}/x.avi", "exit 1", "cannot write a video to",
        "name it .mp4 or .gif"),
    cli(V, "render --trajectory {tmp}/t.npz -o {tmp}/x.mp4", "exit 1", "is not a trajectory of mocha-torch render",
        "save one with --save-trajectory FILE", files={"t.npz": b"not a trajectory"}),
    cli(V, "gallery {tmp}/summary.json -o {tmp}/g.png", "exit 1", "is not a saved set of designs",
        "take RUN_DIR/pareto/front.json or RUN_DIR/generalist/generalist.json", files={"summary.json": '{"a": 1}'}),
    cli(V, "gallery {tmp}/front.json -o {tmp}/g.jpg", "exit 1", "the gallery is a picture", "name it .png",
        files={"front.json": one_entry_front()}),
    cli(V, f"render {{run}} --design '' --tradeoff {W3} -o {{tmp}}/x.gif", "exit 1",
        "--design must be comma-separated numbers", "e.g. 0.1,0.2,0.3,0.4,0.5,0.6", fuzzed=True),
    cli(V, f"render {{run}} --design {D6} --tradeoff {W3} -o {{tmp}}/x.gif --width 100000", "exit 1",
        "--width and --height must be 1 to 16384 pixels; got 100000x480", "1 to 16384 pixels", fuzzed=True),
    cli(V, f"render {{run}} --design {D6} --tradeoff {W3} -o {{tmp}}/x.gif --fps inf", "exit 1",
        "--fps must be 0.01 to 1000 frames per second; got inf", "0.01 to 1000", fuzzed=True),
    cli(V, f"render {{run}} --design {D6} --tradeoff {W3} --steps 1 -o {{tmp}}/x.gif --width 16 --height 16 "
        f"--camera '\udcff'", "exit 1", "the cheetah model has no camera", "use side, or none for the tracking camera",
        fuzzed=True),
    cli(V, f"render {{run}} --design {D6} --tradeoff {W3} --no-video --save-trajectory {{tmp}}", "exit 1",
        "is a folder", "name a file (in it or elsewhere)", fuzzed=True),
    cli(V, "render {run} --from-set {tmp}/front.json --index 0 -o {tmp}/x.gif", "exit 1",
        "is damaged or not what mocha-torch writes there (KeyError: 'd_fshin')",
        "take RUN_DIR/pareto/front.json or RUN_DIR/generalist/generalist.json",
        files={"front.json": '{"robot": "cheetah", "front": [{"d_fthigh": 0.5}]}'}, fuzzed=True),
    cli(V, "gallery {tmp}/front.json -o {tmp}/g.png", "exit 1", "lies outside [0, 1]",
        "take RUN_DIR/pareto/front.json", files={"front.json": one_entry_front().replace('"d_fthigh": 0.5',
                                                                                        '"d_fthigh": NaN')},
        fuzzed=True),
    cli(V, "gallery /dev/full -o {tmp}/g.png", "exit 1", "/dev/full holds more than 64 MiB", "check the path",
        fuzzed=True),
    cli(V, "gallery '' -o {tmp}/g.png", "exit 1", "cannot read the set '' (No such file or directory)",
        "take RUN_DIR/pareto/front.json", fuzzed=True),
    cli(V, "gallery {tmp}/front.json -o ''", "exit 1", "the gallery is a picture", "name it .png, not -o ''",
        files={"front.json": one_entry_front()}, fuzzed=True),
    cli(V, "gallery {tmp}/front.json -o {tmp}/g.png --columns 0", "exit 1",
        "--columns must be a positive integer, got 0", "must be a positive integer",
        files={"front.json": one_entry_front()}, fuzzed=True),
    # --- mocha-torch evaluate ----------------------------------------------------------------
    cli(E, f"evaluate {{run}} --design 0.5,0.5 --tradeoff {W3}", "exit 1",
        "designs have wrong width: expected shape [..., 6], got (1, 2)", "one coordinate per design dimension"),
    cli(E, f"evaluate {{run}} --design 1.5,0.5,0.5,0.5,0.5,0.5 --tradeoff {W3}", "exit 1",
        "designs lie outside [0, 1]", "rescale them to the unit box or d.clamp(0, 1)"),
    cli(E, f"evaluate {{run}} --design nan,0.5,0.5,0.5,0.5,0.5 --tradeoff {W3}", "exit 1",
        "designs contain NaN or inf", "pass finite designs in [0, 1]"),
    cli(E, f"evaluate {{run}} --design a,b --tradeoff {W3}", "exit 1", "--design must be comma-separated numbers",
        "e.g. 0.1,0.2,0.3,0.4,0.5,0.6"),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff 1,1,0", "exit 1",
        "trade-offs are off the simplex: rows must sum to 1", "renormalise: w = w / w.sum(-1, keepdim=True)"),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff -0.5,1.5,0", "exit 1",
        "trade-offs are off the simplex: negative entries (min -0.5)", "clip at 0 and renormalise"),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff 1,0", "exit 1",
        "trade-offs have wrong width: expected shape [..., 3], got (1, 2)", "pass one weight per objective"),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff nan,0,1", "exit 1", "trade-offs contain NaN or inf",
        "pass finite weights on the simplex"),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff {W3} --trials 0", "exit 1",
        "--trials must be a positive integer, got 0", "must be a positive integer"),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff {W3} --steps 0", "exit 1",
        "--steps must be a positive integer, got 0", "must be a positive integer"),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff {W3} --trials 2147483648", "exit 1",
        "--trials 2147483648 is too large: at most 2147483647", "at most 2147483647", fuzzed=True),
    cli(E, f"evaluate {{run}} --design {D6} --tradeoff {W3} --seed 18446744073709551616", "exit 1",
        "--seed 18446744073709551616 is too large", "at most 2147483647", fuzzed=True),
    # --- mocha-torch export-design -----------------------------------------------------------
    cli("CLI export-design", "export-design spider --design 0.5", "exit 2", "unknown robot 'spider'",
        "choose one of: ant, cheetah, hopper, walker, or load your own robot file as path/to/robot.py:NAME"),
    cli("CLI export-design", "export-design cheetah --design 0.5,0.5", "exit 1", "got shape (2,)",
        "cheetah designs have 6 entries (fthigh, fshin, ffoot, bthigh, bshin, bfoot)"),
    cli("CLI export-design", "export-design cheetah --design 1.5,0,0,0,0,0", "exit 1", "is outside [0, 1]",
        "clip it to [0, 1] (d = 1/3 is the original robot)"),
    cli("CLI export-design", f"export-design cheetah --design {D6} -o {{tmp}}/missing/x.xml", "exit 1",
        "cannot write -o", "check that its folder exists and is writable"),
    # --- mocha-torch export ------------------------------------------------------------------
    cli(X, f"export {{run}} --design 1.5,0.5,0.5,0.5,0.5,0.5 --tradeoff {W3} -o {{tmp}}/b", "exit 1",
        "designs lie outside [0, 1]", "rescale them to the unit box or d.clamp(0, 1)"),
    cli(X, f"export {{run}} --design {D6} --tradeoff 1,1,0 -o {{tmp}}/b", "exit 1",
        "trade-offs are off the simplex: rows must sum to 1", "renormalise"),
    cli(X, f"export {{run}} --design {D6} -o {{tmp}}/b", "exit 1", "give --design and --tradeoff",
        "or --from-set FILE --index I"),
    cli(X, "export {run} --from-set {tmp}/front.json --index 5 -o {tmp}/b", "exit 1",
        "--index 5 is out of range: ", "choose 0..0", files={"front.json": one_entry_front()}),
    cli(X, f"export {{run}} --design {D6} --tradeoff {W3} -o {{tmp}}/b", "exit 1",
        "already holds a bundle (bundle.json)", "choose another -o folder or move those files away (nothing was "
        "overwritten)", files={"b/bundle.json": "{}"}),
    cli(X, f"export {{run}} --design {D6} --tradeoff {W3} -o {{tmp}}/b", "exit 1",
        "is a file; name a folder", "name a folder for the bundle", files={"b": "not a folder"}),
    cli(X, f"export {{tmp}}/run --design {D6} --tradeoff {W3} -o {{tmp}}/b", "exit 1",
        "is truncated or is not a torch checkpoint", "or start a new run",
        files={"run/checkpoint.pt": CORRUPT["random"][1]}),
    cli(X, f"export {{run}} --design {D6} --tradeoff {W3} -o {{tmp}}/b --trials 0", "exit 1",
        "--trials must be a positive integer, got 0", "must be a positive integer"),
    cli(X, f"export {{run}} --design {D6} --tradeoff {W3} -o {{tmp}}/b", "exit 1",
        "mocha-torch export needs onnxscript (not installed here)", "pip install 'mocha-torch[export]'",
        without=("onnxscript",)),
    api(X, "import mocha_torch.export", "MissingExtraError", "mocha_torch.export needs onnxruntime (not installed "
        "here)", "pip install 'mocha-torch[export]'", lambda fx: importlib.import_module("mocha_torch.export"),
        without=("onnxruntime",)),
    # --- Gymnasium API (mocha_torch.gym) ------------------------------------------------------
    api(G, 'mocha_torch.gym.make("spider")', "ValueError", "unknown robot 'spider'", "choose one of: ant, cheetah, hopper, walker",
        lambda fx: mg.make("spider")),
    api(G, 'mocha_torch.gym.make("cheetah", design=[1.5] * 6)', "ValueError", "is outside [0, 1]",
        "clip it to [0, 1] (d = 1/3 is the original robot)", lambda fx: mg.make("cheetah", design=[1.5] * 6)),
    api(G, 'gymnasium.make("mocha/Walker-v0", design=[0.5] * 5)', "ValueError", "walker designs have 6 entries",
        "got shape (5,)", lambda fx: gymnasium.make("mocha/Walker-v0", design=[0.5] * 5)),
    api(G, 'mocha_torch.gym.make("cheetah", render_mode="human")', "ValueError",
        "render_mode 'human' is not supported", "use None or 'rgb_array'",
        lambda fx: mg.make("cheetah", render_mode="human")),
    api(G, 'mocha_torch.gym.make("cheetah").step(np.zeros(5))', "ValueError",
        "action must be 6 finite numbers (one per motor, in [-1, 1]); got shape (5,)", "one per motor",
        lambda fx: mg.make("cheetah").step(np.zeros(5))),
    api(G, 'mocha_torch.gym.make("cheetah").step(np.full(6, nan))', "ValueError", "got NaN or inf",
        "action must be 6 finite numbers", lambda fx: mg.make("cheetah").step(np.full(6, np.nan))),
    api(G, 'mocha_torch.gym.make_vec("cheetah", designs=torch.rand(4, 6), num_envs=3)', "ValueError",
        "designs must have shape [num_envs, 6] (one design per world); got (4, 6) for num_envs=3",
        "one design per world", lambda fx: mg.make_vec("cheetah", designs=torch.rand(4, 6), num_envs=3)),
    api(G, 'mocha_torch.gym.make_vec("cheetah")', "ValueError", "give num_envs", "or designs=",
        lambda fx: mg.make_vec("cheetah")),
    api(G, 'mocha_torch.gym.make_vec("cheetah", num_envs=2).reset(seed=[1, 2])', "TypeError",
        "seed must be one int", "every world draws from one generator",
        lambda fx: mg.make_vec("cheetah", num_envs=2).reset(seed=[1, 2])),
    api(G, 'mocha_torch.gym.make_vec("cheetah", num_envs=2, render_world=2)', "ValueError",
        "render_world 2 is not a world of these 2", "choose 0 to 1",
        lambda fx: mg.make_vec("cheetah", num_envs=2, render_world=2)),
    api(G, 'mocha_torch.gym.make("cheetah")', "MissingExtraError", "mocha_torch.gym needs gymnasium (not installed here)",
        "pip install 'mocha-torch[gym]'", lambda fx: mg.make("cheetah"), without=("gymnasium",)),
    # --- mocha-torch explore ----------------------------------------------------------------
    cli("CLI explore", "explore {tmp}/run -o {tmp}/e.html --no-pictures", "exit 1",
        "config.json is damaged or not what mocha-torch writes there (TypeError: list indices",
        "writes it again from checkpoint.pt", files={"run/config.json": "[]"}, fuzzed=True),
    cli("CLI explore", "explore {tmp}/run -o {tmp}/e.html --no-pictures", "exit 1",
        "front.csv is damaged or not what mocha-torch writes there (KeyError: 'return_run')",
        "search the run again with `mocha-torch pareto RUN_DIR`",
        files={"run/config.json": _run_config,
               "run/pareto/front.csv": "w_tilde_run\n0.5\n"}, fuzzed=True),
    cli("CLI explore", "explore {run} --no-pictures -o /dev/full", "exit 1", "No space left on device: /dev/full",
        "the free disk space", fuzzed=True),
    # --- writing files -----------------------------------------------------------------------
    cli("writing files", f"render {{run}} --design {D6} --tradeoff {W3} --steps 2 --save-trajectory /dev/full "
        "--no-video", "exit 1", "No space left on device: /dev/full", "the free disk space"),
    cli("writing files", f"export {{run}} --design {D6} --tradeoff {W3} -o /proc/mocha-torch/x", "exit 1",
        "cannot write to -o /proc/mocha-torch/x", "choose a writable directory", fuzzed=True),
    # --- devices -----------------------------------------------------------------------------
    cli("device", "train cheetah --device cuda", "exit 1", "--device cuda was asked for but torch sees no GPU",
        "use --device cpu", gpu_less=True),
    cli("device", "train cheetah --preset paper-fast", "exit 1", "torch sees no GPU", "--preset paper-fast is for a GPU: "
        "use --preset cpu", gpu_less=True),
    cli("device", "pareto {run} --device cuda", "exit 1", "torch sees no GPU", "use --device cpu", gpu_less=True),
    cli("device", "generalist {run} --device cuda", "exit 1", "torch sees no GPU", "use --device cpu", gpu_less=True),
    cli("device", f"evaluate {{run}} --design {D6} --tradeoff {W3} --device cuda", "exit 1", "torch sees no GPU",
        "use --device cpu", gpu_less=True),
    api("device", 'mt.make_env("cheetah", 2, device="cuda")', "ValueError",
        "device 'cuda' was asked for but torch sees no GPU", "use device='cpu'",
        lambda fx: mt.make_env("cheetah", 2, device="cuda"), gpu_less=True),
    api("device", 'mt.make_env("cheetah", 2, device="tpu")', "ValueError", "device 'tpu' is not supported",
        "use 'cpu' or 'cuda'", lambda fx: mt.make_env("cheetah", 2, device="tpu")),
    api("device", 'mt.load_run(RUN_DIR, device="cuda")', "ValueError", "torch sees no GPU", "use device='cpu'",
        lambda fx: mt.load_run(fx.run_dir, device="cuda"), gpu_less=True),
    # --- Python API --------------------------------------------------------------------------
    api("Python API", 'mt.make_env("spider", 2)', "ValueError", "unknown robot 'spider'",
        "choose one of: ant, cheetah, hopper, walker, or load your own robot file as path/to/robot.py:NAME",
        lambda fx: mt.make_env("spider", 2)),
    api("Python API", 'mt.make_env("cheetah", 0)', "ValueError", "num_worlds must be a positive integer, got 0",
        "must be a positive integer",
        lambda fx: mt.make_env("cheetah", 0)),
    api("Python API", 'mt.make_env("cheetah", 2.5)', "ValueError", "num_worlds must be a positive integer, got 2.5",
        "must be a positive integer",
        lambda fx: mt.make_env("cheetah", 2.5)),
    api("Python API", "env.set_designs(torch.full((2, 6), 1.5))", "ValueError", "designs must lie in [0, 1]",
        "clip them with designs.clamp(0, 1)", lambda fx: fx.env.set_designs(torch.full((2, 6), 1.5))),
    api("Python API", "env.set_designs(torch.full((2, 6), nan))", "ValueError", "designs must lie in [0, 1] (finite)",
        "clip them with designs.clamp(0, 1)", lambda fx: fx.env.set_designs(torch.full((2, 6), float("nan")))),
    api("Python API", "env.set_designs(torch.full((2, 5), 0.5))", "ValueError",
        "designs must have shape (2, 6) (num_worlds, design_dim); got (2, 5)", "must have shape (2, 6)",
        lambda fx: fx.env.set_designs(torch.full((2, 5), 0.5))),
    api("Python API", "env.step(torch.zeros(2, 5))", "ValueError",
        "actions must have shape (2, 6) (num_worlds, action_dim); got (2, 5)",
        "must have shape (2, 6)", lambda fx: fx.env.step(torch.zeros(2, 5))),
    api("Python API", "env.step(torch.full((2, 6), nan))", "ValueError", "actions contain NaN or inf",
        "check the policy's outputs", lambda fx: fx.env.step(torch.full((2, 6), float("nan")))),
    api("Python API", "env.step(np.zeros((2, 6)))", "TypeError", "got ndarray",
        "actions must be a torch.Tensor of shape (2, 6)", lambda fx: fx.env.step(np.zeros((2, 6)))),
    api("Python API", 'env.step(torch.zeros(2, 6, device="meta"))', "ValueError", "actions are on meta",
        "move them with .to('cpu')", lambda fx: fx.env.step(torch.zeros(2, 6, device="meta"))),
    api("Python API", "mt.load_run(RUN_DIR).policy([1, 1, 0], d)", "ValueError",
        "trade-offs are off the simplex: rows must sum to 1", "renormalise",
        lambda fx: fx.run.policy([1, 1, 0], [0.5] * 6)),
    api("Python API", "mt.load_run(RUN_DIR).policy([-0.5, 1.5, 0], d)", "ValueError",
        "off the simplex: negative entries", "clip at 0 and renormalise",
        lambda fx: fx.run.policy([-0.5, 1.5, 0], [0.5] * 6)),
    api("Python API", "mt.load_run(RUN_DIR).policy([0.5, 0.5], d)", "ValueError",
        "trade-offs have wrong width: expected shape [..., 3]", "pass one weight per objective",
        lambda fx: fx.run.policy([0.5, 0.5], [0.5] * 6)),
    api("Python API", "mt.load_run(RUN_DIR).policy([nan, 0, 1], d)", "ValueError", "trade-offs contain NaN or inf",
        "pass finite weights on the simplex", lambda fx: fx.run.policy([float("nan"), 0, 1], [0.5] * 6)),
    api("Python API", "mt.load_run(RUN_DIR).policy(w, [1.5, 0.5, 0.5, 0.5, 0.5, 0.5])", "ValueError",
        "designs lie outside [0, 1]", "rescale them to the unit box or d.clamp(0, 1)",
        lambda fx: fx.run.policy([0.2, 0.3, 0.5], [1.5] + [0.5] * 5)),
    api("Python API", "mt.load_run(RUN_DIR).policy(w, [0.5] * 5)", "ValueError",
        "designs have wrong width: expected shape [..., 6]", "one coordinate per design dimension",
        lambda fx: fx.run.policy([0.2, 0.3, 0.5], [0.5] * 5)),
    api("Python API", "mt.load_run(RUN_DIR).policy(w, d)(torch.zeros(3, 5))", "ValueError",
        "got (3, 5)", "obs must have shape [B, 17] (batch, obs_dim)",
        lambda fx: fx.run.policy([0.2, 0.3, 0.5], [0.5] * 6)(torch.zeros(3, 5))),
    api("Python API", 'mt.load_run("TMP/missing")', "CheckpointError", "no checkpoint at", "train first",
        lambda fx: mt.load_run(fx.tmp / "missing")),
    api("Python API", 'mt.make_env("cheetah", 2, seed=2**64)', "ValueError",
        "seed must be an integer in [-2**63, 2**64)", "a torch generator's seed",
        lambda fx: mt.make_env("cheetah", 2, seed=2**64), fuzzed=True),
    api("Python API", 'mt.make_env("cheetah", 2**31)', "ValueError", "num_worlds=2147483648 worlds of",
        "use fewer worlds", lambda fx: mt.make_env("cheetah", 2**31), fuzzed=True),
    api("Python API", 'mt.make_env(None, 2)', "TypeError", "robot must be a str", "got NoneType",
        lambda fx: mt.make_env(None, 2), fuzzed=True),
    api("Python API", 'mt.make_env("cheetah", 2, sim="x")', "TypeError", "sim must be a SimConfig or None, got str",
        "a SimConfig", lambda fx: mt.make_env("cheetah", 2, sim="x"), fuzzed=True),
    api("Python API", 'mt.make_env("cheetah", 2, sim=SimConfig(nconmax=2.5))', "ValueError",
        "SimConfig.nconmax must be None or a positive integer, got 2.5", "a positive integer",
        lambda fx: mt.make_env("cheetah", 2, sim=SimConfig(nconmax=2.5)), fuzzed=True),
    api("Python API", 'env.set_designs(torch.zeros(2, 6, device="meta"))', "TypeError",
        "designs must be numbers (a tensor, array or list of one shape); got Tensor", "Cannot copy out of meta tensor",
        lambda fx: fx.env.set_designs(torch.zeros(2, 6, device="meta")), fuzzed=True),
    api("Python API", "env.set_designs([[0.5] * 6, [None] * 6])", "TypeError", "designs must be numbers",
        "got list", lambda fx: fx.env.set_designs([[0.5] * 6, [None] * 6]), fuzzed=True),
    api("Python API", "env.set_designs(torch.full((2, 6), 0.5 + 0j))", "TypeError",
        "designs must be real numbers; got torch.complex64", "real numbers",
        lambda fx: fx.env.set_designs(torch.full((2, 6), 0.5 + 0j)), fuzzed=True),
    api("Python API", "env.step(torch.zeros(2, 6), reset_noise=torch.zeros(3))", "ValueError",
        "reset_noise must have shape (2, 6) (num_worlds, nq - 3); got (3,)", "must have shape (2, 6)",
        lambda fx: fx.env.step(torch.zeros(2, 6), reset_noise=torch.zeros(3)), fuzzed=True),
    api("Python API", "env.step(torch.zeros(2, 6, dtype=torch.complex64))", "TypeError",
        "actions must be real numbers; got torch.complex64", "real numbers",
        lambda fx: fx.env.step(torch.zeros(2, 6, dtype=torch.complex64)), fuzzed=True),
    api("Python API", "mt.load_run(RUN_DIR).policy(w, [None] * 6)", "TypeError", "design must be numbers",
        "a tensor, array or list of one shape", lambda fx: fx.run.policy([0.2, 0.3, 0.5], [None] * 6), fuzzed=True),
    api("Python API", 'mt.load_run(RUN_DIR).policy(w, d)(torch.zeros(3, 17, device="meta"))', "TypeError",
        "obs must be numbers", "Cannot copy out of meta tensor",
        lambda fx: fx.run.policy([0.2, 0.3, 0.5], [0.5] * 6)(torch.zeros(3, 17, device="meta")), fuzzed=True),
    # --- checkpoint files --------------------------------------------------------------------
    *(api("checkpoint file", f"load_checkpoint(FILE): {what}", "CheckpointError", problem, fix,
          lambda fx: load_checkpoint(fx.tmp / "checkpoint.pt"), files={"checkpoint.pt": make},
          fuzzed=kind in ("no-dims", "nan-weight", "bad-config"))
      for kind, (what, make, problem, fix) in CORRUPT.items()),
    api("checkpoint file", 'load_checkpoint(RUN_DIR/checkpoint.pt, robot="walker") of a cheetah run',
        "CheckpointError", "was trained with robot='cheetah', not 'walker'",
        "use a checkpoint trained with robot='walker', or load this one with robot='cheetah'",
        lambda fx: load_checkpoint(fx.run_dir / "checkpoint.pt", robot="walker")),
    api("checkpoint file", 'load_checkpoint(RUN_DIR/checkpoint.pt, arch="mlp") of an mdh run', "CheckpointError",
        "was trained with arch='mdh', not 'mlp'", "use a checkpoint trained with arch='mlp'",
        lambda fx: load_checkpoint(fx.run_dir / "checkpoint.pt", arch="mlp")),
    api("checkpoint file", f"mt.load_run(TMP): {DAMAGED_ENTRIES['weight-shape'][0]}", "CheckpointError",
        *DAMAGED_ENTRIES["weight-shape"][2:], lambda fx: mt.load_run(fx.tmp),
        files={"checkpoint.pt": DAMAGED_ENTRIES["weight-shape"][1]}, fuzzed=True),
]


def case_id(case: Case) -> str:
    return re.sub(r"[^A-Za-z0-9.,=_-]+", "_", f"{case.boundary}:{case.input}")[:120]


def case_marks(case: Case) -> list:
    marks = []
    if case.gpu_less:
        marks.append(pytest.mark.skipif(not NO_GPU, reason="needs a machine where torch sees no GPU"))
    if case.gap:
        marks.append(pytest.mark.xfail(strict=True, reason=f"open: {case.gap}"))
    return marks


# --- fixtures ------------------------------------------------------------------------------

@pytest.fixture(autouse=True)
def one_thread():
    threads = torch.get_num_threads()
    yield
    torch.set_num_threads(threads)  # the Trainer sets cpu_threads


@pytest.fixture(scope="module")
def run_dir(tiny_searched_run_dir) -> Path:
    """A trained run with a Design Pareto front, as `explore` needs."""
    return tiny_searched_run_dir


@pytest.fixture(scope="module")
def env():
    return mt.make_env("cheetah", num_worlds=2)


@pytest.fixture
def fx(request, tmp_path):
    """The fixtures namespace a case sees; built lazily so CLI-only cases need no simulation."""
    ns = SimpleNamespace(tmp=tmp_path)
    for name in ("run_dir", "env"):
        setattr(ns, name, request.getfixturevalue(name))
    ns.run = mt.load_run(ns.run_dir)
    return ns


def _make_files(case: Case, fx) -> None:
    for name, content in case.files.items():
        path = fx.tmp / name
        path.parent.mkdir(parents=True, exist_ok=True)
        content = content(fx) if callable(content) else content
        (path.write_bytes if isinstance(content, bytes) else path.write_text)(content)


def unboxed(text: str) -> str:
    """An error as its text alone: tyro's box (a config option's error) as its rows, one space apart."""
    rows = (line.strip().strip("│╭╮╰╯").strip() for line in text.splitlines())
    return " ".join(row for row in rows if row.strip("─"))


def run_case(case: Case, fx, capsys) -> str:
    """Run a case; return its message, asserting the error type."""
    _make_files(case, fx)
    if isinstance(case.call, list):
        argv = [a.replace("{run}", str(fx.run_dir)).replace("{tmp}", str(fx.tmp)) for a in case.call]
        with pytest.raises(SystemExit) as info:
            main(argv)
        err = capsys.readouterr().err
        if case.error == "exit 2":
            assert info.value.code == 2, info.value.code
            return unboxed(err)
        assert case.error == "exit 1"
        assert isinstance(info.value.code, str) and info.value.code.startswith("error: "), info.value.code
        return info.value.code
    expected = {"ValueError": ValueError, "TypeError": TypeError, "CheckpointError": CheckpointError,
                "MissingExtraError": MissingExtraError}[case.error]
    with pytest.raises(Exception) as info:
        case.call(fx)
    assert type(info.value) is expected, f"{type(info.value).__name__}: {info.value}"
    return str(info.value)


@pytest.mark.parametrize("case", [pytest.param(c, id=case_id(c), marks=case_marks(c)) for c in CASES])
def test_bad_input_gets_a_clear_error(case, fx, capsys, monkeypatch):
    monkeypatch.chdir(fx.tmp)  # a case that wrongly got through would write its runs/ here
    for module in case.without:  # not installed: an import fails, importlib.util.find_spec finds nothing
        monkeypatch.setitem(sys.modules, module, None)
    for module in [m for m in sys.modules if case.without and m.startswith(("mocha_torch.export", "mocha_torch.gym."))]:
        monkeypatch.delitem(sys.modules, module)  # imported afresh, so that they check their extra again
    message = run_case(case, fx, capsys)
    assert case.problem in message, message
    assert case.fix in message, message
    assert "Traceback" not in message


@pytest.mark.parametrize("kind", [*CORRUPT, *DAMAGED_ENTRIES, "other-robot"])
def test_resume_refuses_a_bad_checkpoint_and_changes_nothing(kind, fx):
    """`train --resume` on a run whose checkpoint is refused exits cleanly; every file is untouched."""
    run = fx.tmp / "run"
    shutil.copytree(fx.run_dir, run)
    robot = "cheetah"
    if kind == "other-robot":
        robot, problem = "walker", "is a cheetah run, not walker"
    else:
        what, make, problem, _ = {**CORRUPT, **DAMAGED_ENTRIES}[kind]
        (run / "checkpoint.pt").write_bytes(make(fx) if callable(make) else make)
    before = snapshot(run)
    with pytest.raises(SystemExit) as info:
        main(["train", robot, "--resume", str(run), "--steps", str(10 * TINY_STEPS)])
    assert isinstance(info.value.code, str) and info.value.code.startswith("error: ") and problem in info.value.code
    assert snapshot(run) == before


def test_resume_accepts_options_that_repeat_the_runs_own_values(fx):
    """`train --resume` with options equal to what the run already has (a CPU run resumed with
    --device cpu, its own --designs) continues it; only a different value is refused."""
    run = fx.tmp / "same"
    shutil.copytree(fx.run_dir, run)
    iteration = load_checkpoint(run / "checkpoint.pt")["iteration"]
    main(["train", "cheetah", "--resume", str(run), "--device", "cpu", "--designs", "2", "--ppo.clip", "0.1",
          "--steps", str((iteration + 1) * TINY_STEPS), "--progress", "false"])
    assert load_checkpoint(run / "checkpoint.pt")["iteration"] == iteration + 1


def test_a_run_another_process_trains_is_refused_and_left_alone(fx):
    """While another process holds the run directory (its `flock`), `train --resume` of it exits
    with a clear error and changes no file; once that process lets go, the resume trains."""
    run = fx.tmp / "busy"
    shutil.copytree(fx.run_dir, run)
    holder = subprocess.Popen([sys.executable, "-c", "import fcntl, os, sys, time; fd = os.open(sys.argv[1], "
                               "os.O_RDONLY); fcntl.flock(fd, fcntl.LOCK_EX); print('held', flush=True); "
                               "time.sleep(60)", str(run)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        iteration = load_checkpoint(run / "checkpoint.pt")["iteration"]
        resume = ["train", "cheetah", "--resume", str(run), "--steps", str((iteration + 1) * TINY_STEPS),
                  "--progress", "false"]
        before = snapshot(run)
        with pytest.raises(SystemExit, match="another process is training in .*busy; let it finish or stop it"):
            main(resume)
        assert snapshot(run) == before
    finally:
        holder.kill()
        holder.wait()
    main(resume)  # the kernel freed the killed holder's lock
    assert load_checkpoint(run / "checkpoint.pt")["iteration"] == iteration + 1


def test_a_run_saved_with_the_old_speed_field_names_resumes(fx):
    """A checkpoint and config.json written before the speed switches moved to `speed` (`tf32`,
    `ppo.fused_adam` and the rest where they were) resume as the same config; giving a field under
    both names is refused."""
    run = fx.tmp / "old"
    shutil.copytree(fx.run_dir, run)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    new = build_config(flatten(state["config"]))
    old = {k: v for k, v in state["config"].items() if k != "speed"}
    old |= {"tf32": False, "bf16": False, "collect_cuda_graph": False, "collect_compile": False}
    old["ppo"] = {**old["ppo"], "cuda_graph": False, "compile": False, "fused_adam": True}
    state["config"], state["format_version"] = old, 1  # the names of format version 1
    torch.save(state, run / "checkpoint.pt")
    (run / "config.json").write_text(json.dumps(old))
    assert saved_config(old, version=1) == dataclasses.replace(new, speed=SpeedConfig(fused_adam=True))
    iteration = state["iteration"]
    main(["train", "cheetah", "--resume", str(run), "--speed.fused-adam", "true",
          "--steps", str((iteration + 1) * TINY_STEPS), "--progress", "false"])
    assert load_checkpoint(run / "checkpoint.pt")["iteration"] == iteration + 1
    assert load_checkpoint(run / "checkpoint.pt")["config"]["speed"]["fused_adam"]
    for read in (lambda fields: saved_config(fields, version=1), current_names):  # a checkpoint's, a config file's
        with pytest.raises(ValueError, match="'ppo.fused_adam' is the old name of 'speed.fused_adam'"):
            read({**flatten(old), "speed.fused_adam": True})


def test_resume_of_a_run_with_a_damaged_history_trains_and_warns(fx, capsys):
    """A damaged history.jsonl costs the run its curves.png, not its training: the resumed run
    trains, writes its checkpoint and says why there are no curves."""
    run = fx.tmp / "run"
    shutil.copytree(fx.run_dir, run)
    (run / "history.jsonl").write_text('{"env_steps": "many", "charts/env_steps_per_s": 1}\n')
    main(["train", "cheetah", "--resume", str(run), "--steps", str(2 * TINY_STEPS), "--progress", "false"])
    assert load_checkpoint(run / "checkpoint.pt")["iteration"] == 2
    assert "warning: curves.png not drawn: " in capsys.readouterr().out


def test_out_of_memory_is_one_clear_line(monkeypatch):
    def allocate(args):
        raise MemoryError("Unable to allocate 48.0 GiB for an array with shape (2147483644, 3)")

    monkeypatch.setattr("mocha_torch.cli.cmd_export_design", allocate)
    with pytest.raises(SystemExit) as info:
        main(["export-design", "cheetah", "--design", D6])
    assert info.value.code == ("error: out of memory (Unable to allocate 48.0 GiB for an array with shape "
                               "(2147483644, 3)); ask for less: fewer worlds, designs, trade-offs, steps or frames")


def test_a_file_name_that_is_not_utf8_is_printed_escaped(tmp_path, capsys):
    """A name of bytes that are not UTF-8 (argv holds them as surrogates) is written and printed as
    \\udcff, where a strict UTF-8 stdout would have failed after writing the file."""
    out = tmp_path / "\udcff.xml"
    main(["export-design", "cheetah", "--design", D6, "-o", str(out)])
    assert out.is_file() and "wrote " in capsys.readouterr().out
    assert sys.stdout.errors == "backslashreplace"


def test_readme_python_api_load_run_exists():
    assert "load_run" in mt.__all__ and callable(mt.load_run)  # README.md's `run = mt.load_run(...)`


def test_a_full_stdout_is_named(monkeypatch):
    """`export-design` (no -o) redirected to a full disk: the error names where it wrote."""
    with io.TextIOWrapper(open("/dev/full", "wb", buffering=0), write_through=True) as full:  # nothing left to flush
        monkeypatch.setattr(sys, "stdout", full)
        with pytest.raises(SystemExit, match="error: No space left on device: /dev/full; check the path"):
            main(["export-design", "cheetah", "--design", D6])


def test_policy_accepts_numpy_and_float64_observations(fx):
    policy = fx.run.policy([0.2, 0.3, 0.5], [0.5] * 6)
    reference = policy(torch.zeros(3, 17))
    for obs in (np.zeros((3, 17)), torch.zeros(3, 17, dtype=torch.float64), [[0.0] * 17] * 3):
        torch.testing.assert_close(policy(obs), reference)


# --- kill -9 and SIGTERM -------------------------------------------------------------------

def _train_command(run: Path, *extra: str) -> list[str]:
    return [sys.executable, "-m", "mocha_torch", "train", "cheetah", *extra, "--run-dir", str(run)]


def _wait_for_iteration(process: subprocess.Popen, checkpoint: Path, at_least: int, timeout: float = 60) -> int:
    """Poll the checkpoint until its iteration reaches `at_least`; the process must keep running."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"training exited early with {process.returncode}:\n{process.stdout.read()}")
        try:
            iteration = load_checkpoint(checkpoint)["iteration"]
            if iteration >= at_least:
                return iteration
        except CheckpointError:
            pass  # not written yet
        time.sleep(0.05)
    process.kill()
    pytest.fail(f"no checkpoint of iteration >= {at_least} within {timeout} s")


def test_kill_9_then_resume_continues_from_the_last_checkpoint(tmp_path, capsys):
    run = tmp_path / "run"
    process = subprocess.Popen(_train_command(run, *TINY_OPTIONS, "--steps", str(1000 * TINY_STEPS)),
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    _wait_for_iteration(process, run / "checkpoint.pt", at_least=2)
    process.send_signal(signal.SIGKILL)
    assert process.wait(timeout=30) == -signal.SIGKILL
    process.stdout.close()
    killed_at = load_checkpoint(run / "checkpoint.pt")["iteration"]  # the last one written before the kill
    assert killed_at >= 2
    target = killed_at + 2
    capsys.readouterr()
    main(["train", "cheetah", "--resume", str(run), "--steps", str(target * TINY_STEPS), "--progress", "false"])
    assert f"resuming {run} at iteration {killed_at} ({killed_at * TINY_STEPS:,} env steps)" in capsys.readouterr().out
    state = load_checkpoint(run / "checkpoint.pt")
    assert state["iteration"] == target and state["env_steps"] == target * TINY_STEPS
    # The resumed process logged exactly the iterations after the checkpoint. The killed process's
    # rows come first (each is appended at once), and may run past its last checkpoint.
    rows = [json.loads(line) for line in (run / "history.jsonl").read_text().splitlines()]
    assert [r["iteration"] for r in rows][-(target - killed_at):] == list(range(killed_at + 1, target + 1))


def test_sigterm_writes_a_checkpoint_and_exits_cleanly(tmp_path):
    run = tmp_path / "run"
    target = 1000
    process = subprocess.Popen(_train_command(run, *TINY_OPTIONS, "--steps", str(target * TINY_STEPS)),
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen = _wait_for_iteration(process, run / "checkpoint.pt", at_least=1)
    process.send_signal(signal.SIGTERM)
    output, _ = process.communicate(timeout=30)
    assert process.returncode == 0, output
    assert "received SIGTERM: writing a checkpoint after this iteration" in output
    assert "interrupted; resume with --resume" in output
    iteration = load_checkpoint(run / "checkpoint.pt")["iteration"]
    assert seen <= iteration < target
    assert not (run / "checkpoint.pt.tmp").exists()


def test_sigterm_still_checkpoints_after_a_library_replaced_the_handler(tmp_path, monkeypatch):
    """A library imported mid-run may install its own SIGTERM handler (Triton does, on the first
    compiled update, and it ends the process): the trainer installs its handlers again after
    every iteration, so a later SIGTERM still writes the checkpoint."""
    stolen = []
    previous = signal.getsignal(signal.SIGTERM)
    trainer = Trainer(tiny_config(steps=1000 * TINY_STEPS, checkpoint_every=1000), tmp_path / "run")
    plain_learn = trainer.learn

    def learn():  # once per iteration, before `trainer.iteration` counts it
        if trainer.iteration == 1:
            signal.signal(signal.SIGTERM, lambda *_: stolen.append(True))  # the library's import
        if trainer.iteration == 2:
            os.kill(os.getpid(), signal.SIGTERM)
        return plain_learn()

    monkeypatch.setattr(trainer, "learn", learn)
    try:
        trainer.run()
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert not stolen
    assert load_checkpoint(tmp_path / "run" / "checkpoint.pt")["iteration"] == 3  # the signal's iteration, then stop


def test_a_signal_during_the_final_checkpoint_lets_it_finish(tmp_path, monkeypatch):
    reached_outside = []
    previous = signal.signal(signal.SIGTERM, lambda *_: reached_outside.append(True))  # not the default: a kill
    trainer = Trainer(tiny_config(steps=2 * TINY_STEPS, checkpoint_every=1000), tmp_path / "run")
    saves = []

    def save(path=None):  # the only save is the final one (checkpoint_every > iterations)
        saves.append(trainer.iteration)
        os.kill(os.getpid(), signal.SIGTERM)  # as `timeout -s TERM` would, just as the run ends
        return Trainer.save(trainer, path)

    monkeypatch.setattr(trainer, "save", save)
    try:
        trainer.run()
    finally:
        signal.signal(signal.SIGTERM, previous)
    assert saves == [2] and not reached_outside  # the trainer's handler took it, not the default one
    assert load_checkpoint(tmp_path / "run" / "checkpoint.pt")["iteration"] == 2
    assert (tmp_path / "run" / "curves.png").is_file()


# --- forced blow-ups -----------------------------------------------------------------------

class DivergingToyEnv(ToyEnv):
    """The toy env with simulated blow-ups: every `every` steps two worlds 'diverge'.

    A diverged world reports `info["diverged"]`, terminates and restarts, as MochaEnv's does.
    `fill="nan"` leaves NaN in its rewards and final observation (what the simulation produced);
    `fill="zero"` zeroes them, as MochaEnv does. Either way the trainer must mask them out.
    """

    def __init__(self, num_worlds: int, fill: str, every: int = 3, seed: int = 0):
        super().__init__(num_worlds, seed=seed)
        self.fill, self.every, self.steps = float("nan") if fill == "nan" else 0.0, every, 0
        self.diverged_per_step: list[int] = []

    def step(self, actions, reset_noise=None):
        obs, rewards, terminated, truncated, info = super().step(actions, reset_noise)
        self.steps += 1
        diverged = torch.zeros(self.num_worlds, dtype=torch.bool)
        if self.steps % self.every == 0:
            diverged[[(self.steps // self.every) % self.num_worlds, 5]] = True
        rewards = torch.where(diverged[:, None], self.fill, rewards)
        final_obs = torch.where(diverged[:, None], self.fill, info["final_obs"])
        self._reset(diverged)
        self.diverged_per_step.append(int(diverged.sum()))
        return self.observe(), rewards, terminated | diverged, truncated & ~diverged, \
            {"final_obs": final_obs, "diverged": diverged}


def toy_config(**overrides):
    return build_config({**SMALL_RECIPE, "robot": "walker", "device": "cpu", "designs": 2, "tradeoffs": 2, "trials": 4, "unroll": 10,
                         "epoch_iterations": 2, "steps": 16 * 10 * 5, "eval_every": 0, "progress": False,
                         "checkpoint_every": 1000, "network.encoder_hidden": (16, 16), "network.embedding_dim": 8,
                         "network.base_hidden": (16, 16), "ppo.minibatches": 2, **overrides})


def assert_trainer_finite(trainer: Trainer) -> None:
    for p in trainer.ppo.params:
        assert torch.isfinite(p).all()
    for state in trainer.ppo.optimizer.state_dict()["state"].values():
        for value in state.values():
            assert torch.isfinite(torch.as_tensor(value)).all()
    for buffer in (trainer.policy.normalizer.mean, trainer.policy.normalizer.var, trainer.policy.normalizer.count):
        assert torch.isfinite(buffer).all()


@pytest.mark.parametrize("fill", ["nan", "zero"])
def test_diverged_worlds_never_reach_the_weights(tmp_path, fill):
    cfg = toy_config()
    env = DivergingToyEnv(cfg.num_worlds, fill)
    trainer = Trainer(cfg, tmp_path / "run", env=env)
    initial = [p.clone() for p in trainer.ppo.params]
    trainer.run()
    assert trainer.iteration == cfg.iterations == 5  # training went on to the end
    assert_trainer_finite(trainer)
    assert any((a != b).any() for a, b in zip(initial, trainer.ppo.params))
    per_iteration = np.add.reduceat(env.diverged_per_step, np.arange(0, len(env.diverged_per_step), cfg.unroll))
    assert per_iteration.sum() > 0
    # the normaliser saw every valid transition and no diverged one
    assert trainer.policy.normalizer.count.item() == cfg.unroll * cfg.num_worlds * cfg.iterations - per_iteration.sum()
    rows = [json.loads(line) for line in (tmp_path / "run" / "history.jsonl").read_text().splitlines()]
    assert [r["health/diverged_worlds"] for r in rows] == per_iteration.tolist()


def test_an_unflagged_nan_observation_fails_loudly(tmp_path):
    """An env that returns NaN without reporting divergence stops training with a clear error."""
    class LeakyToyEnv(ToyEnv):
        def step(self, actions, reset_noise=None):
            obs, *rest = super().step(actions, reset_noise)
            obs[3] = float("nan")
            return (obs, *rest)

    cfg = toy_config()
    trainer = Trainer(cfg, tmp_path / "run", env=LeakyToyEnv(cfg.num_worlds))
    initial = [p.clone() for p in trainer.ppo.params]
    with pytest.raises(ValueError, match=r"unmasked rows hold NaN or inf .*mask them out or fix the source"):
        trainer.train_iteration()
    assert all((a == b).all() for a, b in zip(initial, trainer.ppo.params))  # no update on NaN


def test_nan_in_the_real_simulation_is_masked_out_of_the_update(tmp_path):
    trainer = Trainer(tiny_config(steps=100 * TINY_STEPS), tmp_path / "run")
    trainer.train_iteration()
    env, step = trainer.env, trainer.env.step
    seen = []

    def step_with_blow_up(actions, reset_noise=None):
        if len(seen) == 3:  # mid-rollout, world 5's velocities become NaN
            qvel = env.qvel.clone()
            qvel[5, 2] = float("nan")
            env.qvel.copy_(qvel)
        out = step(actions, reset_noise)
        seen.append(out[4]["diverged"].clone())
        return out

    env.step = step_with_blow_up
    initial = [p.clone() for p in trainer.ppo.params]
    out = trainer.train_iteration()
    assert seen[3].nonzero().flatten().tolist() == [5] and sum(int(d.sum()) for d in seen) == 1
    assert out["diverged"].item() == 1
    valid = trainer.collector.storage.valid
    assert not valid[3, 5] and valid.sum() == valid.numel() - 1
    assert_trainer_finite(trainer)
    assert any((a != b).any() for a, b in zip(initial, trainer.ppo.params))
    assert torch.isfinite(env.qpos).all() and torch.isfinite(env.qvel).all()
    env.step = step
    trainer.train_iteration()  # and training goes on
    assert_trainer_finite(trainer)



def test_compiled_collection_of_a_real_env_matches_plain(tmp_path):
    """`speed.collect_compile` reaches the trainer's own MuJoCo Warp env (`SimConfig.compile_step`),
    and a rollout of it gives the plain rollout's storage."""
    trainers = [Trainer(tiny_config(**{"speed.collect_compile": c}), tmp_path / str(c)) for c in (False, True)]
    assert [t.env.cfg.compile_step for t in trainers] == [False, True]
    for trainer in trainers:
        trainer.train_iteration()
    plain, compiled = (t.collector.storage for t in trainers)
    for name in ("obs", "u", "log_prob", "values", "rewards"):
        torch.testing.assert_close(getattr(plain, name), getattr(compiled, name), rtol=1e-4, atol=1e-4)
    assert torch.equal(plain.terminated, compiled.terminated) and torch.equal(plain.valid, compiled.valid)


# --- docs/reliability.md -------------------------------------------------------------------

START, END = "<!-- cases:start (generated by tests/test_reliability.py) -->", "<!-- cases:end -->"


def _cell(text: str) -> str:
    return "`" + text.replace("|", "\\|").replace("`", "'").replace("\n", "\\n") + "`"


def _describe(content: Any) -> str:
    """A file of a case, as the table shows it."""
    if isinstance(content, str):
        return _cell(content)
    named = [what for what, make, *_ in (*CORRUPT.values(), *DAMAGED_ENTRIES.values()) if make is content]
    return named[0] if named else content.__doc__ if callable(content) and content.__doc__ else "binary bytes"


def markdown_tables() -> str:
    """The bad-input cases as one markdown table per boundary."""
    out = []
    for boundary in dict.fromkeys(c.boundary for c in CASES):
        out += [f"### {boundary}", "", "| input | error | names the problem | says what to do | status |",
                "|---|---|---|---|---|"]
        for c in (c for c in CASES if c.boundary == boundary):
            shown = c.files if isinstance(c.call, list) else {}  # an API row's input already says it
            files = "".join(f"<br>TMP/{n} = {_describe(v)}" for n, v in shown.items())
            files += f"<br>without {', '.join(c.without)} installed" if c.without else ""
            status = ("open: " + c.gap.split(":")[0] if c.gap else "no-GPU machines" if c.gpu_less
                      else "tested, found by fuzzing" if c.fuzzed else "tested")
            out.append(f"| {_cell(c.input)}{files} | {c.error} | {_cell(c.problem)} | {_cell(c.fix)} | {status} |")
        out.append("")
    return "\n".join(out).rstrip() + "\n"


def test_docs_table_is_current():
    text = DOC.read_text()
    assert START in text and END in text, f"{DOC} lost its generated-table markers"
    current = text.split(START, 1)[1].split(END, 1)[0].strip()
    assert current == markdown_tables().strip(), "regenerate it: python tests/test_reliability.py --write"


if __name__ == "__main__":
    if "--write" in sys.argv:
        head, rest = DOC.read_text().split(START, 1)
        DOC.write_text(f"{head}{START}\n\n{markdown_tables()}\n{END}{rest.split(END, 1)[1]}")
        print(f"wrote {DOC}")
    elif "--table" in sys.argv:
        sys.stdout.write(markdown_tables())
    else:
        sys.exit("usage: python tests/test_reliability.py --table | --write")
