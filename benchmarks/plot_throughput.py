"""Plot throughput against world count from `benchmarks/throughput.py --json` files.

  python benchmarks/plot_throughput.py throughput.json -o throughput_vs_worlds.png

Each stage is drawn once per variant in the files (`--variants` of throughput.py).
"""

import argparse
import json
from pathlib import Path

from mocha_torch.plots import pyplot

STAGES = {"physics_steps_per_s": "(a) physics", "env_steps_per_s": "(b) env",
          "rollout_steps_per_s": "(c) rollout, MDH", "train_mdh_steps_per_s": "(d) training, MDH",
          "train_mlp_steps_per_s": "(d) training, MDMLP"}


def series(result: dict) -> list[tuple[str, list[tuple[int, float]]]]:
    """Each (robot, stage, variant) of one throughput.py result: its label and (worlds, steps/s) points."""
    card = result["system"].get("card", result["system"]["device"])
    out = []
    for robot in sorted({r["robot"] for r in result["rows"]}):
        rows = sorted((r for r in result["rows"] if r["robot"] == robot), key=lambda r: r["worlds"])
        for stage, label in STAGES.items():
            # a variant's keys end in _VARIANT (throughput.py --variants); fp32's have no suffix
            for key in sorted({k for r in rows for k in r if k == stage or k.startswith(stage + "_")}):
                variant = key[len(stage) + 1:]
                out.append((f"{robot} {label}{', ' + variant if variant else ''} ({card})",
                            [(r["worlds"], r[key]) for r in rows if key in r]))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("results", nargs="+")
    parser.add_argument("-o", "--output", required=True)
    args = parser.parse_args()
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5))
    ax.set_prop_cycle(color=plt.get_cmap("tab20").colors)  # more lines than the default cycle's 10 colours
    for path in args.results:
        for label, points in series(json.loads(Path(path).read_text())):
            ax.plot(*zip(*points), marker="o", label=label)
            print(f"{label}: " + ", ".join(f"{worlds} worlds {rate:.4g}" for worlds, rate in points))
    ax.set_xscale("log", base=2), ax.set_yscale("log")
    ax.set_xlabel("worlds"), ax.set_ylabel("control steps per second")
    ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5)), fig.tight_layout(), fig.savefig(args.output)
    print(f"wrote {args.output}")


if __name__ == "__main__":
    main()
