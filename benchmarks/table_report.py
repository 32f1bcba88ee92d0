"""`paper_table.py report`: the paper's table and figure rebuilt from the rows saved under docs/results/.

Every number is computed from the saved files: each seed's `summary.json` (its final MOCHA
front's hypervolume and spacing, env steps, wall-clock), `front.json` (the front itself: the
report recomputes the hypervolume and spacing from it and refuses a row whose summary disagrees),
`history.jsonl` (the evaluations over training) and, where searched, `pareto_summary.json`.
Intervals are percentile-bootstrap 95% intervals over seeds (`scipy.stats.bootstrap`, 10,000
resamples, a fixed generator): with 2 or 3 seeds they span little more than the seeds' range, so
read them as that. The section between `BEGIN` and `END` of docs/results.md is replaced.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

from mocha_torch.metrics import hypervolume, spacing
from mocha_torch.run_dir import History
from paper_table import SeedResults, steps_label  # benchmarks/, the script's own directory

BEGIN, END = "<!-- paper_table report: begin -->", "<!-- paper_table report: end -->"
PAPER_STEPS = 3_000_000_000
PAPER = {  # the paper's table: (hypervolume, spacing, train seconds), 3e9 env steps, one RTX Pro 6000 Blackwell
    ("cheetah", "mdh"): (6.838e9, 5.195e-2, 2 * 3600 + 6 * 60),
    ("cheetah", "mlp"): (5.353e9, 0.1224, 6 * 3600 + 20 * 60),
    ("walker", "mdh"): (2.715e6, 5.656e-2, 3600 + 48 * 60),
    ("walker", "mlp"): (2.576e6, 9.566e-2, 5 * 3600 + 55 * 60),
}
NETWORK = {"mdh": "MDH", "mlp": "MDMLP"}
RESAMPLES = 10_000


@dataclass
class Seed:
    summary: dict
    evaluations: list[dict]  # eval_mocha rows, then the final evaluation: env_steps, wall_s, seed_s, hypervolume, spacing

    @property
    def together(self) -> int:
        """How many seeds trained in its process, sharing its wall-clock (1 in rows saved before stacking)."""
        return len(self.summary.get("trained_together", [self.summary["seed"]]))

    def at(self, key: str, x: float) -> float:
        """The hypervolume of the latest evaluation with `key` (env_steps, wall_s, or seed_s: the wall-clock
        divided among the seeds trained together) at or before `x`."""
        before = [r["hypervolume"] for r in self.evaluations if r[key] <= x * (1 + 1e-9)]
        return before[-1] if before else float("nan")


@dataclass
class Row:
    robot: str
    arch: str
    budget: int
    seeds: list[Seed]

    def values(self, key: str) -> np.ndarray:
        return np.array([s.summary[key] for s in self.seeds], dtype=np.float64)

    @property
    def complete(self) -> bool:
        return all(s.summary["budget_reached"] for s in self.seeds)

    @property
    def seconds_per_step(self) -> float:
        """Training wall-clock per env step of one seed, stacked seeds sharing theirs."""
        return float(np.mean([s.summary["wall_s"] / s.summary["env_steps"] / s.together for s in self.seeds]))

    @property
    def seed_count(self) -> str:
        most = max(s.together for s in self.seeds)
        return f"{len(self.seeds)}" + (f" (up to {most} stacked)" if most > 1 else "")


def read_seed(path: Path) -> Seed:
    files = SeedResults(path)
    summary = json.loads(files.summary.read_text())
    front = json.loads(files.front.read_text())
    points = np.array([[p[f"return_{n}"] for n in front["objectives"]] for p in front["front"]], dtype=np.float64)
    for metric, value in (("hypervolume", hypervolume(points)), ("spacing", spacing(points))):
        if not math.isclose(value, summary[metric], rel_tol=1e-9, abs_tol=1e-12):
            raise ValueError(f"{path}: summary.json's {metric} {summary[metric]:.6g} is not its front.json's "
                             f"{value:.6g}; run the row again (paper_table.py run --force)")
    evaluations = [{"env_steps": r["env_steps"], "wall_s": r["charts/wall_s"], "hypervolume": r["eval_mocha/hypervolume"],
                    "spacing": r["eval_mocha/spacing"]} for r in History.read(files.history).evaluations("eval_mocha")]
    evaluations.append({"env_steps": summary["env_steps"], "wall_s": summary["wall_s"],
                        "hypervolume": summary["hypervolume"], "spacing": summary["spacing"]})
    seed = Seed(summary, evaluations)
    for evaluation in evaluations:
        evaluation["seed_s"] = evaluation["wall_s"] / seed.together
    return seed


def read_rows(results: Path) -> list[Row]:
    """Every saved row, `RESULTS/<robot>_<arch>_<steps>/seedN/summary.json`, in a fixed order."""
    groups: dict[tuple[str, str, int], list[Seed]] = {}
    for path in sorted(results.glob(f"*_*_*/seed*/{SeedResults.FILES['summary']}"), key=lambda p: (str(p.parent.parent), len(str(p)), str(p))):
        seed = read_seed(path.parent)
        s = seed.summary
        groups.setdefault((s["robot"], s["arch"], s["steps_budget"]), []).append(seed)
    return [Row(*key, seeds) for key, seeds in sorted(groups.items())]


def interval(values: np.ndarray) -> tuple[float, float]:
    """The percentile-bootstrap 95% interval of the mean over axis 0 (nan for one seed)."""
    values = np.asarray(values, dtype=np.float64)
    values = values[np.isfinite(values)]
    if len(values) < 2:
        return float("nan"), float("nan")
    if np.all(values == values[0]):
        return float(values[0]), float(values[0])
    ci = stats.bootstrap((values,), np.mean, confidence_level=0.95, n_resamples=RESAMPLES, method="percentile",
                         rng=np.random.default_rng(0)).confidence_interval
    return float(ci.low), float(ci.high)


def difference_interval(a: np.ndarray, b: np.ndarray) -> tuple[float, float]:
    """The percentile-bootstrap 95% interval of mean(a) - mean(b), seeds resampled within each."""
    if len(a) < 2 or len(b) < 2:
        return float("nan"), float("nan")
    ci = stats.bootstrap((a, b), lambda x, y, axis=-1: x.mean(axis) - y.mean(axis), confidence_level=0.95,
                         n_resamples=RESAMPLES, method="percentile", rng=np.random.default_rng(0)).confidence_interval
    return float(ci.low), float(ci.high)


def fmt(x: float, digits: int = 4) -> str:
    return "n/a" if x != x else f"{x:.{digits}g}"


def with_ci(values: np.ndarray, digits: int = 4) -> str:
    low, high = interval(values)
    ci = "" if low != low else f" [{fmt(low, digits)}, {fmt(high, digits)}]"
    return f"{fmt(float(np.mean(values)), digits)}{ci}"


def hours(seconds: float) -> str:
    return "n/a" if seconds != seconds else f"{int(seconds // 3600)}h {int(seconds % 3600 // 60)}m" \
        if seconds >= 3600 else f"{seconds / 60:.1f} min"


def budget(row: Row) -> str:
    return f"{steps_label(row.budget)}" + ("" if row.complete else " (not all reached)")


def markdown(header: list[str], rows: list[list[str]]) -> list[str]:
    """A Markdown table's lines."""
    return ["| " + " | ".join(header) + " |", "|---" * len(header) + "|", *("| " + " | ".join(r) + " |" for r in rows)]


def table(rows: list[Row]) -> list[str]:
    def cells(row: Row) -> list[str]:
        hv, sp, secs = PAPER[row.robot, row.arch]
        return [row.robot, NETWORK[row.arch], budget(row), row.seed_count, with_ci(row.values("hypervolume")),
                f"{hv:.4g}", with_ci(row.values("spacing"), 3), f"{sp:.4g}", hours(float(np.mean(row.values("wall_s")))),
                hours(secs), ", ".join(sorted({s.summary["card"] for s in row.seeds}))]

    return markdown(["robot", "network", "budget (env steps)", "seeds", "hypervolume, mean [95% CI]", "paper",
                     "spacing, mean [95% CI]", "paper", "train wall-clock (mean)", "paper", "card"],
                    [cells(row) for row in rows])


def pairs(rows: list[Row]) -> list[tuple[Row, Row]]:
    """(MDH row, MDMLP row) of one robot: each MDMLP row with the MDH row of the same budget, else the
    MDH row of the smallest larger budget (compared at the MDMLP's budget from its history)."""
    out = []
    for mlp in (r for r in rows if r.arch == "mlp"):
        mdh = [r for r in rows if r.arch == "mdh" and r.robot == mlp.robot and r.budget >= mlp.budget]
        if mdh:
            out.append((min(mdh, key=lambda r: r.budget), mlp))
    return out


def comparison(mdh: Row, mlp: Row) -> dict:
    steps = mlp.budget
    a = np.array([s.at("env_steps", steps) for s in mdh.seeds])
    b = mlp.values("hypervolume")
    wall = min(float(np.mean([s.evaluations[-1]["seed_s"] for s in row.seeds])) for row in (mdh, mlp))
    a_wall = np.array([s.at("seed_s", wall) for s in mdh.seeds])
    b_wall = np.array([s.at("seed_s", wall) for s in mlp.seeds])
    return {"steps": steps, "mdh": a, "mlp": b, "difference": difference_interval(a, b), "wall": wall,
            "mdh_wall": a_wall, "mlp_wall": b_wall, "time_ratio": mlp.seconds_per_step / mdh.seconds_per_step}


def comparison_table(compared: list[tuple[Row, Row, dict]]) -> list[str]:
    def cells(mdh: Row, c: dict) -> list[str]:
        paper_hv = PAPER[mdh.robot, "mdh"][0] / PAPER[mdh.robot, "mlp"][0]
        paper_time = PAPER[mdh.robot, "mlp"][2] / PAPER[mdh.robot, "mdh"][2]
        low, high = c["difference"]
        return [mdh.robot, steps_label(c["steps"]), with_ci(c["mdh"]), with_ci(c["mlp"]),
                f"{np.mean(c['mdh']) / np.mean(c['mlp']):.3f} ({paper_hv:.3f})",
                "n/a" if low != low else f"[{low:.4g}, {high:.4g}]",
                f"{fmt(float(np.mean(c['mdh_wall'])))} / {fmt(float(np.mean(c['mlp_wall'])))} at {hours(c['wall'])}",
                f"{c['time_ratio']:.2f} ({paper_time:.2f})"]

    return markdown(["robot", "env steps", "MDH hypervolume", "MDMLP hypervolume", "MDH / MDMLP (paper)",
                     "MDH - MDMLP, 95% CI", "at equal wall-clock per seed: MDH / MDMLP",
                     "MDMLP / MDH wall-clock per env step (paper)"], [cells(mdh, c) for mdh, _, c in compared])


def reaching(rows: list[Row]) -> list[str]:
    def cells(row: Row) -> list[str]:
        target = PAPER[row.robot, row.arch][0]
        first = [next((e for e in s.evaluations if e["hypervolume"] >= target), None) for s in row.seeds]
        hit = [e for e in first if e is not None]
        return [row.robot, NETWORK[row.arch], steps_label(row.budget), f"{len(hit)} of {len(first)}",
                fmt(float(np.mean([e["env_steps"] for e in hit])), 3) if hit else "-",
                hours(float(np.mean([e["wall_s"] for e in hit]))) if hit else "-"]

    return markdown(["robot", "network", "budget", "seeds reaching the paper's hypervolume", "env steps (mean)",
                     "wall-clock (mean)"], [cells(row) for row in rows])


def searched(rows: list[Row]) -> list[tuple[Row, Seed]]:
    return [(row, s) for row in rows for s in row.seeds if "search" in s.summary]


def search_table(found: list[tuple[Row, Seed]]) -> list[str]:
    def cells(row: Row, s: Seed) -> list[str]:
        a, d = s.summary["search"]["archive_front"], s.summary["search"]["design_pareto_set"]
        return [row.robot, NETWORK[row.arch], steps_label(row.budget), str(s.summary["seed"]),
                f"{a['nsga3']['hypervolume']:.4g} / {a['random']['hypervolume']:.4g}",
                f"{a['nsga3']['spacing']:.3g} / {a['random']['spacing']:.3g}",
                f"{a['nsga3']['size']:.0f} / {a['random']['size']:.0f}",
                f"{d['nsga3']['hypervolume']:.4g} / {d['random']['hypervolume']:.4g}",
                fmt(s.summary.get("generalist_hypervolume", math.nan)), f"{s.summary['search_s']['pareto']:.0f}",
                fmt(s.summary["search_s"].get("generalist", math.nan), 3)]

    return markdown(["robot", "network", "budget", "seed", "archive front HV: NSGA-III / random",
                     "spacing: NSGA-III / random", "points: NSGA-III / random", "Design Pareto set HV: NSGA-III / random",
                     "generalist HV", "pareto s", "generalist s"], [cells(row, s) for row, s in found])


def hypervolume_claims(rows: list[Row]) -> list[str]:
    """The paper's hypervolume of each (robot, network): reached, missed or still open at 3e9 env steps."""
    out = []
    for (robot, arch), (target, _, _) in PAPER.items():
        mine = [r for r in rows if (r.robot, r.arch) == (robot, arch)]
        full = [r for r in mine if r.budget >= PAPER_STEPS and r.complete and len(r.seeds) >= 2]
        name = f"{robot} {NETWORK[arch]} hypervolume {target:.4g}"
        if full:
            row = max(full, key=lambda r: r.budget)
            low, high = interval(row.values("hypervolume"))
            verdict = ("holds: ours is higher" if low > target else "refuted: ours is lower" if high < target
                       else "holds: the paper's value is inside our interval")
            out.append(f"- The {name}: {verdict} ({with_ci(row.values('hypervolume'))} at {steps_label(row.budget)} env "
                       f"steps, {len(row.seeds)} seeds).")
        elif mine:
            row = max(mine, key=lambda r: (r.budget, len(r.seeds)))
            mean = float(np.mean(row.values("hypervolume")))
            out.append(f"- The {name}: open. Our largest budget so far is {steps_label(row.budget)} env steps "
                       f"({len(row.seeds)} seed{'s' * (len(row.seeds) > 1)}): {mean:.4g}, {mean / target:.0%} of "
                       f"the paper's at {row.budget / PAPER_STEPS:.0%} of its budget.")
        else:
            out.append(f"- The {name}: open, not run yet.")
    return out


def ordering_claims(compared: list[tuple[Row, Row, dict]]) -> list[str]:
    out = []
    for mdh, mlp, c in compared:
        paper = PAPER[mdh.robot, "mdh"][0] / PAPER[mdh.robot, "mlp"][0] - 1
        low, high = c["difference"]
        ratio = np.mean(c["mdh"]) / np.mean(c["mlp"]) - 1
        verdict = ("open: fewer than 2 seeds of each" if low != low else "holds" if low > 0 else
                   "refuted: the MDMLP is higher" if high < 0 else "open: the interval of the difference holds 0")
        out.append(f"- MDH above MDMLP on the {mdh.robot} (the paper: {paper:+.0%}) at {steps_label(c['steps'])} env steps: "
                   f"{verdict} (ours {ratio:+.0%}).")
    return out


def speed_claims(compared: list[tuple[Row, Row, dict]]) -> list[str]:
    """The paper's MDH trains about 3x faster than its MDMLP (6h 20m against 2h 6m on the cheetah)."""
    out = []
    for mdh, mlp, c in compared:
        r = c["time_ratio"]
        verdict = ("refuted: the MDH is not faster" if r <= 1 else "partly: the MDH is faster, by less"
                   if r < 2 else "holds" if r <= 4.5 else "holds, and the gap is larger here")
        out.append(f"- The MDH trains about 3x faster than the MDMLP ({mdh.robot}): {verdict} "
                   f"({r:.1f}x per env step, cards: {', '.join(sorted({s.summary['card'] for s in mdh.seeds}))}).")
    return out


def search_claims(found: list[tuple[Row, Seed]]) -> list[str]:
    """NSGA-III over the MDH gives a denser (more points) and better (higher hypervolume) front than random
    sampling at the same number of evaluations."""
    if not found:
        return ["- NSGA-III denser and better than random sampling: open, no row searched yet."]
    better = [s.summary["search"]["archive_front"]["nsga3"]["hypervolume"] >
              s.summary["search"]["archive_front"]["random"]["hypervolume"] for _, s in found]
    denser = [s.summary["search"]["archive_front"]["nsga3"]["size"] >
              s.summary["search"]["archive_front"]["random"]["size"] for _, s in found]
    n = len(found)
    verdict = ("holds" if all(better) and all(denser) else "refuted" if not any(better) and not any(denser)
               else "mixed")
    return [f"- NSGA-III denser and better than random sampling at the same budget: {verdict} (archive fronts: "
            f"higher hypervolume in {sum(better)} of {n} searched seeds, more points in {sum(denser)} of {n})."]


def plot(rows: list[Row], results: Path) -> list[Path]:
    """Per robot: MOCHA's hypervolume against env steps and against wall-clock, a line per row (the mean
    over seeds) with its bootstrap band, the paper's values dashed."""
    from mocha_torch.plots import pyplot

    plt = pyplot()
    paths = []
    for robot in sorted({r.robot for r in rows}):
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for row in (r for r in rows if r.robot == robot):
            label = f"{NETWORK[row.arch]}, {steps_label(row.budget)} steps, {len(row.seeds)} seed{'s' * (len(row.seeds) > 1)}"
            for ax, key, scale in ((axes[0], "env_steps", 1.0), (axes[1], "seed_s", 1 / 3600)):
                end = min(s.evaluations[-1][key] for s in row.seeds)
                x = np.linspace(min(s.evaluations[0][key] for s in row.seeds), end, 100)
                y = np.array([[s.at(key, v) for v in x] for s in row.seeds])  # [seeds, points]
                line, = ax.plot(x * scale, np.nanmean(y, 0), label=label)
                if len(row.seeds) > 1:
                    band = np.array([interval(y[:, i]) for i in range(len(x))])
                    ax.fill_between(x * scale, band[:, 0], band[:, 1], color=line.get_color(), alpha=0.2)
        for arch in ("mdh", "mlp"):
            for ax in axes:
                ax.axhline(PAPER[robot, arch][0], ls="--", lw=0.8, color="k" if arch == "mdh" else "gray",
                           label=f"paper {NETWORK[arch]} at 3e9" if ax is axes[0] else None)
        axes[0].set(xlabel="env steps", ylabel="MOCHA evaluation hypervolume", title=f"{robot}")
        axes[1].set(xlabel="training wall-clock per seed (h; stacked seeds share theirs)", title=f"{robot}")
        axes[0].legend(fontsize=7)
        fig.tight_layout()
        path = results / f"paper_table_{robot}.png"
        fig.savefig(path, dpi=110)
        plt.close(fig)
        paths.append(path)
    return paths


def report(rows: list[Row], figures: list[Path], doc: Path) -> str:
    compared = [(mdh, mlp, comparison(mdh, mlp)) for mdh, mlp in pairs(rows)]
    found = searched(rows)
    parts = [BEGIN, "", "Built by `python benchmarks/paper_table.py report` from the rows under `docs/results/` "
             "(`<robot>_<arch>_<steps>/seedN/`); every number recomputes from those files. Intervals: "
             "percentile bootstrap over seeds, 95%. The hypervolume is MOCHA's evaluation front of the final "
             "policy (16 Sobol designs x 16 trade-offs x 4 rollouts, reference point 0), as in the paper's table.",
             "", "### The table", "", *table(rows), "",
             "### MDH against MDMLP", "", *(comparison_table(compared) if compared else ["No MDMLP row yet."]), "",
             "### Reaching the paper's hypervolume", "", *reaching(rows), "",
             "### NSGA-III against random search", "",
             *(search_table(found) if found else ["No row searched yet."]), "",
             "### The paper's claims", "", *hypervolume_claims(rows), *ordering_claims(compared),
             *(speed_claims(compared) or ["- The MDH trains about 3x faster than the MDMLP: open, no MDMLP row yet."]),
             *(["- MDH above MDMLP: open, no MDMLP row yet."] if not compared else []),
             *search_claims(found), "",
             *[f"![{p.stem}]({p.relative_to(doc.parent).as_posix() if p.is_relative_to(doc.parent) else p})"
               for p in figures], "", END]
    return "\n".join(parts)


def write_report(results: Path, doc: Path) -> None:
    rows = read_rows(results)
    if not rows:
        raise SystemExit(f"error: no rows under {results} (RESULTS/<robot>_<arch>_<steps>/seedN/summary.json); "
                         f"make one with paper_table.py run")
    figures = plot(rows, results)
    section = report(rows, figures, doc)
    text = doc.read_text() if doc.exists() else ""
    if BEGIN in text and END in text:
        text = text[:text.index(BEGIN)] + section + text[text.index(END) + len(END):]
    else:
        text = text.rstrip() + ("\n\n" if text else "") + "## The paper's table\n\n" + section + "\n"
    doc.write_text(text)
    print(f"{doc}: {len(rows)} row(s), {sum(len(r.seeds) for r in rows)} seed(s); figures "
          f"{', '.join(map(str, figures))}")
