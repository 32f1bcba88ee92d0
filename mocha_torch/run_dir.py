"""A run directory: the name of every file that training, the searches and the views write there,
the robot the run trained, and the kinds of rows of its history.

    RUN_DIR/config.json           the training config (as the checkpoint holds it)
            checkpoint.pt         the training state, rewritten as training goes
            checkpoint_<it>.pt    copies kept every keep_checkpoints iterations
            history.jsonl         one row per iteration, one per evaluation front (`History`)
            system.jsonl          one row per start of training: the machine and the stack's versions
            tensorboard/          TensorBoard's event files (training and the searches' final metrics)
            curves.png            the training curves, drawn when training stops
            seed<N>/              with `train --seeds`: one whole run directory per seed
            pareto/               `mocha-torch pareto`'s files (`ParetoFiles`)
            generalist/           `mocha-torch generalist`'s files (`GeneralistFiles`)
            explorer.html         `mocha-torch explore`'s page
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

from envs import get_robot
from envs.parametric import ParametricRobot
from mocha_torch.files import append_line, read_text, reading, write_text

CHECKPOINT = "checkpoint.pt"
ITERATION_KEY = "charts/env_steps_per_s"
"""A key of every iteration row of history.jsonl and of no evaluation row."""
EVAL_KINDS = {"eval": ("our evaluation front", "--eval-every"),
              "eval_mocha": ("MOCHA's evaluation front", "--mocha-eval-every")}
"""History tag groups of the evaluation fronts: what each is, and the option that logs it."""
SEED_DIR = re.compile(r"seed(\d+)")


def read_jsonl(path: str | Path) -> list[dict]:
    """The rows of a JSON-lines file (a run's history.jsonl or system.jsonl; a long run's history
    may pass `files.MAX_TEXT_BYTES`)."""
    return [json.loads(line) for line in Path(path).read_text().splitlines() if line.strip()]


def append_jsonl(path: Path, row: dict[str, Any]) -> None:
    """Append one row at once, so that a killed process loses none."""
    append_line(path, json.dumps(row))


@dataclass(frozen=True)
class History:
    """A run's history.jsonl: iteration rows (the `charts/`, `losses/` and `health/` scalars) and
    evaluation rows (`eval/` or `eval_mocha/` hypervolume and spacing), in the order written."""

    rows: list[dict]

    @classmethod
    def read(cls, path: str | Path) -> History:
        return cls(read_jsonl(path))

    @property
    def iterations(self) -> list[dict]:
        return [r for r in self.rows if ITERATION_KEY in r]

    def evaluations(self, kind: str = "eval") -> list[dict]:
        """The rows of evaluation front `kind` (one of `EVAL_KINDS`)."""
        return [r for r in self.rows if f"{kind}/hypervolume" in r]


class Folder:
    """A folder of a run: `folder.<name>` is the path of each of its `FILES` (name -> file name)."""

    FILES: dict[str, str] = {}

    def __init__(self, path: str | Path):
        self.path = Path(path)

    def __getattr__(self, name: str) -> Path:
        files = type(self).FILES
        if name not in files:
            raise AttributeError(f"{type(self).__name__} has no attribute {name!r}")
        return self.path / files[name]


class ParetoFiles(Folder):
    """RUN_DIR/pareto/ (docs/search.md)."""

    FILES = {"summary": "summary.json", "front_json": "front.json", "front_csv": "front.csv",
             "archive_csv": "archive_front.csv", "random_csv": "random_front.csv", "front_png": "front.png",
             "link_scales_png": "link_scales.png", "designs": "designs"}

    def design_file(self, index: int) -> Path:
        return self.designs / f"design_{index:03d}.xml"

    def design_files(self) -> list[Path]:
        return sorted(self.designs.glob("design_*.xml"))


class GeneralistFiles(Folder):
    """RUN_DIR/generalist/ (docs/search.md)."""

    FILES = {"summary": "generalist.json", "designs_csv": "designs.csv", "fronts_png": "fronts.png"}

    def design_file(self, label: str) -> Path:
        return self.path / f"{label.replace(' ', '_')}.xml"

    def figures(self) -> list[Path]:
        """fronts.png, then its slices."""
        return sorted(self.path.glob("fronts*.png"), key=lambda p: (p.name != "fronts.png", p.name))


class RunDir(Folder):
    """One run's directory. `robot`: the run's robot where the caller has it (a loaded checkpoint's
    config names it), else read once from config.json."""

    FILES = {"config_file": "config.json", "history_file": "history.jsonl", "system_file": "system.jsonl",
             "tensorboard": "tensorboard", "checkpoint": CHECKPOINT, "curves": "curves.png",
             "explorer_page": "explorer.html"}

    def __init__(self, path: str | Path, robot: ParametricRobot | None = None):
        super().__init__(path)
        if robot is not None:
            self.__dict__["robot"] = robot

    def __str__(self) -> str:
        return str(self.path)

    def __fspath__(self) -> str:
        return str(self.path)

    @property
    def pareto(self) -> ParetoFiles:
        return ParetoFiles(self.path / "pareto")

    @property
    def generalist(self) -> GeneralistFiles:
        return GeneralistFiles(self.path / "generalist")

    def kept_checkpoint(self, iteration: int) -> Path:
        return self.path / f"checkpoint_{iteration:06d}.pt"

    def checkpoints(self) -> list[Path]:
        """The kept checkpoints in training order, then checkpoint.pt."""
        return sorted(self.path.glob("checkpoint_*.pt")) + [p for p in [self.checkpoint] if p.is_file()]

    def seed_dir(self, seed: int) -> RunDir:
        """The run directory of seed `seed` of a `train --seeds` run (the same robot)."""
        return RunDir(self.path / f"seed{seed}", self.__dict__.get("robot"))

    def runs(self) -> list[RunDir]:
        """The runs this directory holds: itself where it holds a checkpoint, else its seed runs (none
        where it holds neither)."""
        return [self] if self.checkpoint.exists() else self.seed_runs()

    def seed_runs(self, holding: str = CHECKPOINT) -> list[RunDir]:
        """The seed runs (`train --seeds`) that hold the file `holding` (a checkpoint; a history for
        saved results), in seed order; none where this is not a multi-seed run directory."""
        found = [(int(m.group(1)), d) for d in self.path.glob("seed*")
                 if (m := SEED_DIR.fullmatch(d.name)) and (d / holding).is_file()]
        return [RunDir(d) for _, d in sorted(found)]

    @property
    def seed(self) -> int | None:
        """The seed of a seed run's directory (`seedN`), else None."""
        found = SEED_DIR.fullmatch(self.path.name)
        return int(found.group(1)) if found else None

    # --- what they hold ----------------------------------------------------------------------
    def config(self) -> dict:
        """config.json as written (nested groups); a ValueError naming the file where it is damaged."""
        with reading(self.config_file, f"`mocha-torch train ROBOT --resume {self.path}` writes it again from "
                                       f"{CHECKPOINT}"):
            config = json.loads(read_text(self.config_file))
            config["robot"]  # noqa: B018: a config without its robot is damaged
            return config

    @cached_property
    def robot(self) -> ParametricRobot:
        with reading(self.config_file, f"`mocha-torch train ROBOT --resume {self.path}` writes it again from "
                                       f"{CHECKPOINT}"):
            return get_robot(self.config()["robot"])

    def history(self) -> History:
        return History.read(self.history_file)

    def system_rows(self) -> list[dict]:
        return read_jsonl(self.system_file) if self.system_file.is_file() else []

    def write_config(self, config: dict) -> None:
        self.path.mkdir(parents=True, exist_ok=True)
        write_text(self.config_file, json.dumps(config, indent=2))

    def append_history(self, row: dict[str, Any]) -> None:
        append_jsonl(self.history_file, row)

    def append_system(self, row: dict[str, Any]) -> None:
        append_jsonl(self.system_file, row)
