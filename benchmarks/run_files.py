"""What the comparison scripts of benchmarks/ share: reading a `LABEL=RUN_DIR` argument and the
figures of a Design Pareto search's summary (`mocha-torch pareto`'s summary.json)."""

from __future__ import annotations

import argparse
from pathlib import Path


def labelled_run(text: str, needed: tuple[str, ...], fix: str, form: str = "LABEL=RUN_DIR") -> tuple[str, Path]:
    """`LABEL=RUN_DIR` as (label, path), refused unless every file of `needed` is in RUN_DIR;
    `fix` says what makes them."""
    label, sep, where = text.partition("=")
    if not sep or not label or not where:
        raise argparse.ArgumentTypeError(f"expected {form}, got {text!r}")
    path = Path(where)
    for name in needed:
        if not (path / name).is_file():
            raise argparse.ArgumentTypeError(f"{path / name} does not exist: {fix}")
    return label, path


def front_figures(summary: dict) -> dict[str, float]:
    """The NSGA-III front's hypervolume and spacing and the random search's hypervolume (means
    over the search seeds) of a search summary."""
    return {"hypervolume": summary["nsga3"]["hypervolume"]["mean"], "spacing": summary["nsga3"]["spacing"]["mean"],
            "random_hypervolume": summary["random"]["hypervolume"]["mean"]}
