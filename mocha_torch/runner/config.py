"""The training configuration: one dataclass with a docstring per field, presets, files.

The same fields are the command line (`mocha-torch train --help`), the JSON config file
format (`--config FILE`, with command-line options overriding it) and the `config.json`
saved in every run directory.
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from mocha_torch.algorithm.config import PPOConfig
from mocha_torch.checks import check_choices
from mocha_torch.files import read_text
from mocha_torch.networks import NetworkSizes
from mocha_torch.networks.factory import Architecture
from mocha_torch.networks.normalizer import NormalizerConfig
from mocha_torch.sim import MAX_COUNT

FLOAT32_MAX = float(torch.finfo(torch.float32).max)


@dataclass
class SpeedConfig:
    """Switches for speed on a GPU: none changes the recipe; only tf32 and bf16 lower the arithmetic's precision."""

    tf32: bool = False
    """Allow TF32 matmuls on the GPU (faster, a 10-bit mantissa in matrix products)."""
    bf16: bool = False
    """The networks' hidden layers in bfloat16 (autocast) while training; the rest float32 (docs/performance.md)."""
    collect_cuda_graph: bool = False
    """Replay each rollout's control steps from one captured CUDA graph (GPU only)."""
    collect_compile: bool = False
    """Run the rollout's per-step torch work through torch.compile (a C++ compiler on the CPU, Triton on the GPU)."""
    update_cuda_graph: bool = False
    """Replay each minibatch step (loss, backward, clip, Adam) from one captured CUDA graph (one GPU)."""
    update_compile: bool = False
    """Run each minibatch's loss, forward and backward, through torch.compile (Inductor)."""
    fused_adam: bool = False
    """Adam's fused implementation: one multi-tensor kernel per step, the same arithmetic."""


RENAMED = {**{name: f"speed.{name}" for name in ("tf32", "bf16", "collect_cuda_graph", "collect_compile")},
           "ppo.cuda_graph": "speed.update_cuda_graph", "ppo.compile": "speed.update_compile",
           "ppo.fused_adam": "speed.fused_adam"}
"""Old field names, still read from the config.json and checkpoints of earlier runs and from config files."""

EARLIER_BEHAVIOUR = {"ppo.advantage": "gae", "ppo.recompute": "update", "normalizer.clip": 10.0,
                     "normalizer.mlp_context": False, "network.init": "he", "network.mlp_widths": ()}
"""Fields added after runs were saved without them, with the values those runs trained under: a
run's saved config that lacks a field takes this value, not the field's default (``saved_config``)."""


@dataclass
class TrainConfig:
    """Everything a training run needs; sizes derived from it are computed in one place."""

    robot: str = "cheetah"
    """Robot to co-design: a built-in robot (envs.ROBOTS) or a robot file path/to/robot.py:NAME (docs/robots.md)."""
    arch: Architecture = "mdh"
    """Network: mdh (the hypernetwork) or mlp (the parameter-matched MDMLP baseline)."""
    steps: int = 3_000_000_000
    """Total environment steps (every world's control steps added up)."""
    device: str = "cuda"
    """Torch device: cuda or cpu."""
    seed: int = 0
    """Seed of every random stream (designs, trade-offs, actions, resets, initial weights)."""
    designs: int = 8
    """M: designs per epoch, a scrambled Sobol sample of [0, 1]^design_dim."""
    tradeoffs: int = 16
    """K: trade-offs per epoch; the first K - n_obj from Dirichlet(1), the last the simplex corners."""
    trials: int = 32
    """C: worlds per (design, trade-off) context; M * K * C worlds in all."""
    unroll: int = 20
    """Control steps of one unroll: a trajectory of its own for GAE (its last step bootstraps)."""
    unrolls: int = 2
    """Unrolls collected per world, one after the other, before each PPO update."""
    epoch_iterations: int = 69
    """Iterations per epoch, after which the (design, trade-off) grid is redrawn and every world reset (0: one episode)."""
    warmup_epochs: int = 28
    """Epochs at the start that keep the first epoch's designs (their trade-offs are redrawn)."""
    network: NetworkSizes = field(default_factory=NetworkSizes)
    """Network sizes (the paper's by default)."""
    ppo: PPOConfig = field(default_factory=PPOConfig)
    """MO-PPO hyperparameters."""
    normalizer: NormalizerConfig = field(default_factory=NormalizerConfig)
    """The running normalisation of the networks' inputs."""
    speed: SpeedConfig = field(default_factory=SpeedConfig)
    """Switches that speed training up on a GPU (all off: the plain float32 recipe)."""
    checkpoint_every: int = 276
    """Write checkpoint.pt every this many iterations (and at the end, and on Ctrl-C / SIGTERM)."""
    keep_checkpoints: int = 0
    """Also keep a copy checkpoint_<iteration>.pt every this many iterations (0: never)."""
    eval_every: int = 276
    """Quick evaluation front (hypervolume, spacing) every this many iterations (0: never)."""
    eval_designs: int = 8
    """Designs in the quick evaluation: the original and a fixed Sobol sample."""
    eval_partitions: int = 4
    """Trade-offs in the quick evaluation: a Das-Dennis grid with this many partitions."""
    eval_steps: int = 500
    """Episode length of the quick evaluation (the robot's own limit at most)."""
    mocha_eval_every: int = 276
    """MOCHA's evaluation front (non-dominated cell means of a fixed grid) every this many iterations (0: never)."""
    mocha_eval_designs: int = 16
    """Designs of MOCHA's evaluation grid, a fixed scrambled Sobol sample."""
    mocha_eval_tradeoffs: int = 16
    """Trade-offs of MOCHA's evaluation grid, drawn as the training trade-offs are (corners last)."""
    mocha_eval_trials: int = 4
    """Rollouts of each cell of MOCHA's evaluation grid (500 steps, deterministic policy)."""
    cpu_threads: int = 1
    """Torch CPU threads (0: torch's default); 1 suits small networks beside Warp's one-threaded CPU backend."""
    progress: bool = True
    """Show a progress bar."""

    def __post_init__(self) -> None:
        from envs import get_robot

        robot = get_robot(self.robot)
        check_choices(self)
        if self.device not in ("cpu", "cuda") and not self.device.startswith("cuda:"):
            raise ValueError(f"unknown device {self.device!r}; use cpu or cuda")
        for name in ("steps", "designs", "tradeoffs", "trials", "unroll", "unrolls", "eval_designs", "eval_partitions",
                     "eval_steps", "mocha_eval_designs", "mocha_eval_tradeoffs", "mocha_eval_trials",
                     "checkpoint_every", "ppo.epochs", "ppo.minibatches", "network.embedding_dim",
                     "network.mlp_hidden_layers"):
            if _get(self, name) < 1:
                raise ValueError(f"{name} must be a positive integer, got {_get(self, name)}")
        for name in ("keep_checkpoints", "eval_every", "mocha_eval_every", "cpu_threads", "warmup_epochs"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} must be >= 0 (0 switches it off), got {getattr(self, name)}")
        for name in ("network.encoder_hidden", "network.base_hidden", "network.mlp_widths"):
            widths = _get(self, name)
            if (not widths and name != "network.mlp_widths") or any(width < 1 for width in widths):
                raise ValueError(f"{name} widths must be positive integers, got {widths}")
        for name, value in flatten(self.to_dict()).items():
            numbers = value if isinstance(value, tuple) else (value,)
            if any(isinstance(v, float) and not abs(v) <= FLOAT32_MAX for v in numbers):  # NaN too
                raise ValueError(f"{name} must be a finite number, at most {FLOAT32_MAX:.3g} in size (the "
                                 f"networks compute in float32), got {value}")
            if name != "steps" and any(isinstance(v, int) and abs(v) > MAX_COUNT for v in numbers):
                raise ValueError(f"{name} {value} is out of range: at most {MAX_COUNT} (sizes and seeds are 32-bit)")
        if self.num_worlds > MAX_COUNT:
            raise ValueError(f"designs * tradeoffs * trials = {self.num_worlds} worlds is too many: at most {MAX_COUNT} "
                             f"(MuJoCo Warp counts worlds in 32 bits)")
        ppo = self.ppo
        for name, value, ok, allowed in (("learning_rate", ppo.learning_rate, ppo.learning_rate > 0, "> 0"),
                                         ("gamma", ppo.gamma, 0 < ppo.gamma <= 1, "in (0, 1]"),
                                         ("gae_lambda", ppo.gae_lambda, 0 <= ppo.gae_lambda <= 1, "in [0, 1]"),
                                         ("clip", ppo.clip, 0 < ppo.clip <= 1, "in (0, 1]"),
                                         ("adam_eps", ppo.adam_eps, ppo.adam_eps >= 0, ">= 0"),
                                         ("max_grad_norm", ppo.max_grad_norm, ppo.max_grad_norm > 0, "> 0")):
            if not ok:
                raise ValueError(f"ppo.{name} must be {allowed}, got {value}")
        if not self.normalizer.clip >= 0:
            raise ValueError(f"normalizer.clip must be >= 0 (0: no clip), got {self.normalizer.clip}")
        for name in ("tradeoffs", "mocha_eval_tradeoffs"):
            if getattr(self, name) < robot.n_obj:
                raise ValueError(f"{name} (K={getattr(self, name)}) must be at least the {robot.n_obj} objectives of "
                                 f"{self.robot}: the simplex corners are always among the sampled trade-offs")
        for name, on in (("speed.update_cuda_graph", self.speed.update_cuda_graph),
                         ("speed.collect_cuda_graph", self.speed.collect_cuda_graph)):
            if on and self.device == "cpu":
                raise ValueError(f"{name} needs a GPU (--device cuda); leave it off on the CPU")
        if self.ppo.minibatch_mode == "contexts" and (self.designs * self.tradeoffs) % self.ppo.minibatches:
            raise ValueError(f"ppo.minibatches={self.ppo.minibatches} must divide designs * tradeoffs = "
                             f"{self.designs * self.tradeoffs}, since minibatches are whole contexts")
        if self.ppo.minibatch_mode == "stratified" and (self.unrolls * self.trials) % self.ppo.minibatches:
            raise ValueError(f"ppo.minibatches={self.ppo.minibatches} must divide unrolls * trials = "
                             f"{self.unrolls * self.trials}, the trajectories of each context (stratified minibatches)")
        if self.epoch_iterations == 0:
            self.epoch_iterations = math.ceil(robot.episode_length / self.rollout_steps)
        if self.epoch_iterations < 0:
            raise ValueError(f"epoch_iterations must be >= 0 (0: one full episode per epoch), "
                             f"got {self.epoch_iterations}")

    # --- derived sizes ---------------------------------------------------------------------
    @property
    def num_worlds(self) -> int:
        return self.designs * self.tradeoffs * self.trials

    @property
    def rollout_steps(self) -> int:
        """Control steps per world per iteration: `unrolls` unrolls of `unroll` steps."""
        return self.unroll * self.unrolls

    @property
    def steps_per_iteration(self) -> int:
        return self.num_worlds * self.rollout_steps

    @property
    def iterations(self) -> int:
        return max(1, math.ceil(self.steps / self.steps_per_iteration))

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


def _get(cfg: TrainConfig, name: str) -> Any:
    """Field `name` or `group.name` of `cfg`."""
    group, _, leaf = name.rpartition(".")
    return getattr(getattr(cfg, group) if group else cfg, leaf)


PRESETS: dict[str, dict[str, Any]] = {
    # The defaults: MOCHA's training configs (docs/fidelity.md), with the float32 products in TF32 as JAX's
    # DEFAULT precision computes them on the authors' card (docs/fidelity.md, "matmul precision").
    "paper": {"speed.tf32": True},
    # The same recipe, with the rollout and the update captured and compiled (the same arithmetic up to
    # the order of float operations; docs/performance.md).
    "paper-fast": {"speed.tf32": True, **{f"speed.{name}": True for name in (
        "collect_cuda_graph", "collect_compile", "update_cuda_graph", "update_compile", "fused_adam")}},
    # Small enough to learn visibly on a 2-core CPU in a few minutes.
    "cpu": {
        "device": "cpu", "steps": 400_000, "designs": 4, "tradeoffs": 4, "trials": 4, "unroll": 32, "unrolls": 1,
        "epoch_iterations": 16, "warmup_epochs": 0, "checkpoint_every": 20, "eval_every": 20, "eval_designs": 2,
        "eval_partitions": 2, "eval_steps": 200, "mocha_eval_every": 0, "ppo.minibatches": 2,
        "ppo.minibatch_mode": "contexts", "ppo.learning_rate": 1e-3, "ppo.clip": 0.1, "ppo.value_coef": 0.5,
        "ppo.advantage": "gae",  # the quickstart learned best with GAE_t (docs/training.md)
        "network.encoder_hidden": (64, 64), "network.embedding_dim": 16, "network.base_hidden": (64, 64),
        "network.mlp_widths": (),
    },
}


# --- building configs from presets, files and overrides ----------------------------------

def _nested(cls) -> dict[str, type]:
    return {f.name: f.default_factory for f in dataclasses.fields(cls) if dataclasses.is_dataclass(f.default_factory)}


def flat_fields(cls=TrainConfig, prefix: str = "") -> dict[str, dataclasses.Field]:
    """Every leaf field as `name` or `group.name` (one level of nesting)."""
    out = {}
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(f.default_factory):
            out.update(flat_fields(f.default_factory, f"{f.name}."))
        else:
            out[prefix + f.name] = f
    return out


TRUE_WORDS, FALSE_WORDS = ("true", "1", "yes"), ("false", "0", "no")


def read_bool(text: str) -> bool:
    """`true` / `false` in any case, or 1, 0, yes, no; a ValueError for anything else."""
    if text.lower() not in TRUE_WORDS + FALSE_WORDS:
        raise ValueError(f"{text!r} is not true or false")
    return text.lower() in TRUE_WORDS


def read_int(text: str) -> int:
    """A whole number: `12`, `-3` or `3e8`; a ValueError for `2.5`, `1e-3`, inf or text."""
    try:
        value = float(text) if "e" in text.lower() else int(text)
        if isinstance(value, float) and not value.is_integer():  # inf and nan too
            raise ValueError
    except ValueError:
        raise ValueError(f"{text!r} is not a whole number (like 8 or 3e8)") from None
    return int(value)


def _coerce(value: Any, like: Any, name: str) -> Any:
    """Convert a JSON or command-line value to the type of the field's default."""
    try:
        if isinstance(like, bool):
            if isinstance(value, str):
                return read_bool(value)
            if value not in (True, False):  # 0 and 1 too, but not 5 or 0.5
                raise ValueError
            return bool(value)
        if isinstance(like, tuple):
            items = (value.split(",") if value else []) if isinstance(value, str) else value
            return tuple(_coerce_number(v, 0) for v in items)  # layer widths: integers
        return _coerce_number(value, like)
    except (TypeError, ValueError):
        raise ValueError(f"config field {name!r} expects {_kind(like)}, got {value!r}") from None


def _kind(like: Any) -> str:
    """What a field with default `like` takes, for error messages."""
    if isinstance(like, bool):
        return f"true or false (like {str(like).lower()})"
    if isinstance(like, tuple):
        return f"comma-separated integers (like {','.join(map(str, like)) or '64,64'})"  # layer widths
    kind = {int: "an integer", float: "a number", str: "a string"}.get(type(like), type(like).__name__)
    return f"{kind} (like {like!r})"


def _coerce_number(value: Any, like: Any) -> Any:
    """`value` as the type of `like`; an integer field takes whole numbers only (1e9, not 2.5 or true)."""
    if isinstance(like, int) and not isinstance(like, bool):
        if isinstance(value, bool):
            raise ValueError
        if isinstance(value, str):
            return read_int(value)
        if isinstance(value, float) and not value.is_integer():
            raise ValueError
        return int(value)
    return type(like)(value)


def build_config(overrides: dict[str, Any]) -> TrainConfig:
    """A TrainConfig from flat `{name or group.name: value}` overrides of the defaults (old names too)."""
    for old, new in RENAMED.items():
        if old in overrides and new in overrides:
            raise ValueError(f"config field {old!r} is the old name of {new!r}, and both are given; keep {new!r}")
    overrides = {RENAMED.get(name, name): value for name, value in overrides.items()}
    fields = flat_fields()
    unknown = sorted(set(overrides) - set(fields))
    for name in unknown:
        if name in _nested(TrainConfig):
            example = next(f for f in fields if f.startswith(name + "."))
            raise ValueError(f"config field {name!r} is a group of fields, not a value; set its fields, e.g. "
                             f"{{\"{name}\": {{\"{example.split('.', 1)[1]}\": ...}}}} or \"{example}\"")
    if unknown:
        hints = [f"{n} (did you mean {close[0]}?)" if (close := difflib.get_close_matches(n, fields, 1)) else n
                 for n in unknown]
        raise ValueError(f"unknown config field(s) {', '.join(hints)}; known: {', '.join(fields)}")
    top, groups = {}, {name: {} for name in _nested(TrainConfig)}
    defaults = {name: _default(f) for name, f in fields.items()}
    for name, value in overrides.items():
        value = _coerce(value, defaults[name], name)
        if "." in name:
            group, leaf = name.split(".", 1)
            groups[group][leaf] = value
        else:
            top[name] = value
    for group, cls in _nested(TrainConfig).items():
        top[group] = cls(**groups[group])
    return TrainConfig(**top)


def saved_config(config_dict: dict[str, Any], overrides: dict[str, Any] | None = None) -> TrainConfig:
    """The TrainConfig of a saved run (its checkpoint's or config.json's dict, nested or flat):
    fields it lacks take ``EARLIER_BEHAVIOUR``'s values, then ``overrides`` apply."""
    saved = {RENAMED.get(name, name): value for name, value in flatten(config_dict).items()}
    return build_config({**EARLIER_BEHAVIOUR, **saved, **(overrides or {})})


def _default(f: dataclasses.Field) -> Any:
    return f.default_factory() if f.default is dataclasses.MISSING else f.default


def flatten(config_dict: dict[str, Any]) -> dict[str, Any]:
    """`{"ppo": {"clip": 0.1}}` -> `{"ppo.clip": 0.1}`."""
    out = {}
    for key, value in config_dict.items():
        if isinstance(value, dict):
            out.update({f"{key}.{k}": v for k, v in value.items()})
        else:
            out[key] = value
    return out


_JSON_KINDS = {"list": "array", "str": "string", "int": "number", "float": "number", "bool": "boolean",
               "NoneType": "null"}


def load_config_file(path: str | Path) -> dict[str, Any]:
    """Flat overrides from a JSON config file (nested groups or dotted keys)."""
    path = Path(path)
    try:
        data = json.loads(read_text(path))
    except FileNotFoundError:
        raise ValueError(f"config file {path} does not exist; check the path given to --config") from None
    except IsADirectoryError:
        raise ValueError(f"config file {path} is a directory; pass a JSON file, e.g. RUN_DIR/config.json") from None
    except OSError as e:
        raise ValueError(f"config file {path} cannot be read ({e.strerror}); check its permissions") from None
    except UnicodeDecodeError:
        raise ValueError(f"config file {path} is not valid JSON (not UTF-8 text); pass a JSON object of "
                         f"config fields, e.g. {{\"designs\": 16}}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"config file {path} is not valid JSON: {e}; fix the file "
                         f"(e.g. {{\"designs\": 16}})") from None
    if not isinstance(data, dict):
        raise ValueError(f"config file {path} must hold a JSON object of config fields, e.g. {{\"designs\": 16}}; "
                         f"got a JSON {_JSON_KINDS.get(type(data).__name__, type(data).__name__)}")
    return flatten(data)


def default_preset(cuda_available: bool) -> str:
    """The preset of a run that names none: paper where torch sees a GPU, else cpu."""
    return "paper" if cuda_available else "cpu"


def resolve(robot: str, preset: str | None, file_overrides: dict[str, Any], cli_overrides: dict[str, Any],
            cuda_available: bool) -> TrainConfig:
    """Defaults (MOCHA's recipe) < preset (`default_preset` if None) < file < command line."""
    if preset is None:
        preset = default_preset(cuda_available)
    if preset not in PRESETS:
        raise ValueError(f"unknown preset {preset!r}; choose one of: {', '.join(PRESETS)}")
    if file_overrides.get("robot", robot) != robot:
        raise ValueError(f"the config file is for robot {file_overrides['robot']!r} but the command line asks for "
                         f"{robot!r}; drop \"robot\" from the file or train {file_overrides['robot']}")
    merged = {"robot": robot, **PRESETS[preset], **file_overrides, **cli_overrides}
    return build_config(merged)
