"""What the comparison scripts of benchmarks/ share: reading a `LABEL=RUN_DIR` argument and the
figures of a Design Pareto search's summary (`mocha-torch pareto`'s summary.json)."""

from __future__ import annotations

import argparse
import json
from typing import Callable

from mocha_torch.run_dir import RunDir
from mocha_torch.search.results import ParetoFile, ParetoSummary


def labelled_run(text: str, needed: tuple[Callable[[RunDir], object], ...], fix: str,
                 form: str = "LABEL=RUN_DIR") -> tuple[str, RunDir]:
    """`LABEL=RUN_DIR` as (label, run directory), refused unless each file `needed` names in it
    (`lambda run: run.history_file`, ...) exists; `fix` says what makes them."""
    label, sep, where = text.partition("=")
    if not sep or not label or not where:
        raise argparse.ArgumentTypeError(f"expected {form}, got {text!r}")
    run = RunDir(where)
    for file in (name(run) for name in needed):
        if not file.is_file():
            raise argparse.ArgumentTypeError(f"{file} does not exist: {fix}")
    return label, run


def pareto_file(run: RunDir) -> ParetoFile:
    """The run's pareto/summary.json."""
    return ParetoFile.from_json(json.loads(run.pareto.summary.read_text()))


def front_figures(summary: ParetoSummary) -> dict[str, float]:
    """The NSGA-III front's hypervolume and spacing and the random search's hypervolume (means
    over the search seeds) of a search summary."""
    sets = summary.design_pareto_set
    return {"hypervolume": sets.nsga3.hypervolume.mean, "spacing": sets.nsga3.spacing.mean,
            "random_hypervolume": sets.random.hypervolume.mean}
