"""Several runs' evaluation-front hypervolume and spacing against env steps and wall-clock, one figure.

  python benchmarks/compare_runs.py LABEL=RUN_DIR [LABEL=RUN_DIR ...] -o comparison.png [--kind eval|eval_mocha]

RUN_DIR is a run directory (or a history.jsonl) written by `mocha-torch train`: MDH against
MDMLP, fp32 against TF32, an ablation against its baseline. `--kind eval` (default) draws our
evaluation front, `eval_mocha` MOCHA's (the authors' training metric).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mocha_torch.plots import plot_run_comparison
from mocha_torch.run_dir import EVAL_KINDS, RunDir


def history_file(text: str) -> tuple[str, Path]:
    label, sep, where = text.partition("=")
    if not sep or not label or not where:
        raise argparse.ArgumentTypeError(f"expected LABEL=RUN_DIR, got {text!r}")
    path = Path(where)
    path = RunDir(path).history_file if path.is_dir() else path
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"{path} does not exist: give a run directory that holds history.jsonl")
    return label, path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("runs", nargs="+", type=history_file, metavar="LABEL=RUN_DIR")
    parser.add_argument("-o", "--output", required=True, help="the figure (.png)")
    parser.add_argument("--kind", default="eval", choices=list(EVAL_KINDS), help="which evaluation front")
    args = parser.parse_args()
    print(f"wrote {plot_run_comparison(dict(args.runs), args.output, args.kind)}")


if __name__ == "__main__":
    main()
