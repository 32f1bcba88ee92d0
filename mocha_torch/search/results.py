"""What the searches find, as dataclasses, and the JSON files they are written to.

`mocha-torch pareto` gives a `ParetoResult`: per seed a `SeedSearch` (the archives, the archive
fronts' `FrontMetrics`, the re-evaluated `DesignParetoSet`s) and their `ParetoSummary` over the
seeds (a `Spread` per metric). `ParetoFile` is RUN_DIR/pareto/summary.json; `SetFile` is
front.json, and generalist.json (`GeneralistFile`) lists the generalist's and specialists' rows.
`mocha-torch generalist` gives a `GeneralistResult`.

`to_json` writes each file as earlier versions did, key for key; `from_json` reads them, older
files too (a part they lack reads as None: a front, a method, a figure).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Generic, TypeVar

import numpy as np
from torch.utils._pytree import tree_map

from mocha_torch.metrics import front_metrics
from mocha_torch.search.pareto import SearchResult

T = TypeVar("T")


def jsonable(x):
    """`x` with its dataclasses as dicts, NumPy arrays and scalars as Python lists and numbers."""
    if dataclasses.is_dataclass(x) and not isinstance(x, type):
        x = x.to_json() if hasattr(x, "to_json") else dataclasses.asdict(x)
    return tree_map(lambda v: v.tolist() if isinstance(v, (np.ndarray, np.generic)) else v, x)


@dataclass(frozen=True)
class FrontMetrics:
    """The non-dominated set of some returns: its hypervolume (reference 0), spacing and size."""

    hypervolume: float
    spacing: float
    size: int

    @classmethod
    def of(cls, returns: np.ndarray) -> FrontMetrics:
        return cls(**front_metrics(returns))


@dataclass(frozen=True)
class Spread:
    """One metric over the search seeds."""

    mean: float
    std: float
    values: list[float]

    @classmethod
    def of(cls, values) -> Spread:
        values = np.asarray(values, dtype=np.float64)
        return cls(float(values.mean()), float(values.std(ddof=1)) if len(values) > 1 else 0.0, values.tolist())


@dataclass(frozen=True)
class MetricSpreads:
    """A method's `FrontMetrics` over the search seeds."""

    hypervolume: Spread | None
    spacing: Spread | None
    size: Spread | None

    @classmethod
    def of(cls, metrics: list[FrontMetrics]) -> MetricSpreads:
        return cls(*(Spread.of([getattr(m, f.name) for m in metrics]) for f in dataclasses.fields(FrontMetrics)))

    @classmethod
    def from_json(cls, data: dict) -> MetricSpreads:
        return cls(**{f.name: Spread(**data[f.name]) if f.name in data else None for f in dataclasses.fields(cls)})


@dataclass(frozen=True)
class ArchiveFronts(Generic[T]):
    """Of the archive front (every return a search evaluated): NSGA-III's, random search's."""

    nsga3: T
    random: T


@dataclass(frozen=True)
class ParetoSets(Generic[T]):
    """Of the Design Pareto set: NSGA-III's, random search's, and NSGA-III's designs conditioned on
    `w*` itself (tied)."""

    nsga3: T
    random: T
    tied: T


def by_method(kind: type, value: Callable[[str], Any]):
    """`kind` (`ArchiveFronts` or `ParetoSets`) with each method's field set to `value(method name)`."""
    return kind(*(value(f.name) for f in dataclasses.fields(kind)))


@dataclass(frozen=True)
class DesignParetoSet:
    """A search's Design Pareto set: the archive's `argmax w* . R` for each evaluation trade-off
    `w*`, re-evaluated on fresh rollouts (and, tied, conditioned on `w*` itself)."""

    index: np.ndarray  # [E] into the archive
    w_star: np.ndarray  # [E, n_obj]
    w_tilde: np.ndarray  # [E, n_obj]
    designs: np.ndarray  # [E, design_dim]
    returns: np.ndarray  # [E, n_obj], re-evaluated
    g: np.ndarray | None  # [E, C] constraint values, None unconstrained
    search_returns: np.ndarray  # [E, n_obj], as the search saw them
    metrics: FrontMetrics
    w_distance: np.ndarray  # [E] total-variation distance of w~ to w*, in [0, 1]
    tied_returns: np.ndarray | None = None
    tied_metrics: FrontMetrics | None = None


@dataclass(frozen=True)
class SeedFigures:
    """One seed's search in numbers, as summary.json's `per_seed` lists it."""

    seed: int
    search_s: float
    evaluations: int
    feasible_evaluations: int
    archive_front: ArchiveFronts[FrontMetrics]
    design_pareto_set: ParetoSets[FrontMetrics]

    @classmethod
    def from_json(cls, data: dict) -> SeedFigures:
        fronts, sets = data["archive_front"], data["design_pareto_set"]
        return cls(data["seed"], data["search_s"], data["evaluations"], data["feasible_evaluations"],
                   by_method(ArchiveFronts, lambda m: FrontMetrics(**fronts[m])),
                   by_method(ParetoSets, lambda m: FrontMetrics(**sets[m])))


@dataclass(frozen=True)
class SeedSearch:
    """One seed's NSGA-III search and random search with as many evaluations, scored both ways."""

    seed: int
    search_s: float
    evaluations: int
    feasible_evaluations: int
    archive: SearchResult
    random_archive: SearchResult
    archive_front: ArchiveFronts[FrontMetrics]  # over feasible candidates
    design_pareto_set: ArchiveFronts[DesignParetoSet]  # nsga3 (with its tied returns), random
    total_s: float

    def figures(self) -> SeedFigures:
        sets = self.design_pareto_set
        return SeedFigures(self.seed, self.search_s, self.evaluations, self.feasible_evaluations, self.archive_front,
                           ParetoSets(sets.nsga3.metrics, sets.random.metrics, sets.nsga3.tied_metrics))


@dataclass(frozen=True)
class Distances:
    """The Design Pareto set's distances of w~ to w* (total variation) over every seed."""

    mean: float
    median: float
    max: float


@dataclass(frozen=True)
class ParetoSummary:
    """Every metric of every front and method over the search seeds (mean, std, per-seed values)."""

    archive_front: ArchiveFronts[MetricSpreads] | None
    design_pareto_set: ParetoSets[MetricSpreads] | None
    w_distance: Distances | None
    search_seconds: list[float] | None

    @classmethod
    def of(cls, seeds: list[SeedSearch]) -> ParetoSummary:
        figures = [s.figures() for s in seeds]
        distances = np.concatenate([s.design_pareto_set.nsga3.w_distance for s in seeds])

        def spread(front: str) -> Callable[[str], MetricSpreads]:
            return lambda m: MetricSpreads.of([getattr(getattr(f, front), m) for f in figures])

        return cls(by_method(ArchiveFronts, spread("archive_front")),
                   by_method(ParetoSets, spread("design_pareto_set")),
                   Distances(float(distances.mean()), float(np.median(distances)), float(distances.max())),
                   [s.search_s for s in seeds])

    def to_json(self) -> dict:
        sets = {f.name: jsonable(getattr(self.design_pareto_set, f.name)) for f in dataclasses.fields(ParetoSets)}
        return {"archive_front": jsonable(self.archive_front),
                "design_pareto_set": {**sets, "w_distance": jsonable(self.w_distance)},
                # the Design Pareto set's metrics at the top level too, where benchmarks/run_files.py reads them
                **sets, "search_seconds": self.search_seconds}

    @classmethod
    def from_json(cls, data: dict) -> ParetoSummary:
        def methods(front: dict | None, kind):
            if not isinstance(front, dict):
                return None
            return by_method(kind, lambda m: MetricSpreads.from_json(front[m]) if isinstance(front.get(m), dict)
                             else None)

        sets = data.get("design_pareto_set", data)  # files older than the archive front: at the top level alone
        return cls(methods(data.get("archive_front"), ArchiveFronts), methods(sets, ParetoSets),
                   Distances(**sets["w_distance"]) if "w_distance" in sets else None, data.get("search_seconds"))


@dataclass(frozen=True)
class ParetoResult:
    """`mocha-torch pareto`'s searches, one per seed, and their summary."""

    config: Any  # the ParetoConfig searched with
    seeds: list[SeedSearch]
    constraints: tuple[str, ...]

    @property
    def summary(self) -> ParetoSummary:
        return ParetoSummary.of(self.seeds)

    @property
    def best(self) -> SeedSearch:
        """The seed whose Design Pareto set has the largest hypervolume."""
        return max(self.seeds, key=lambda s: s.design_pareto_set.nsga3.metrics.hypervolume)


@dataclass(frozen=True)
class ParetoFile:
    """RUN_DIR/pareto/summary.json."""

    robot: str
    arch: str
    env_steps: int
    summary: ParetoSummary
    config: dict
    constraints: list[str]
    best_seed: int | None
    per_seed: list[SeedFigures] | None
    leg_symmetry: dict | None

    def to_json(self) -> dict:
        return jsonable({"robot": self.robot, "arch": self.arch, "env_steps": self.env_steps, **self.summary.to_json(),
                         "config": self.config, "constraints": self.constraints, "best_seed": self.best_seed,
                         "per_seed": [dataclasses.asdict(s) for s in self.per_seed], "leg_symmetry": self.leg_symmetry})

    @classmethod
    def from_json(cls, data: dict) -> ParetoFile:
        per_seed = data.get("per_seed")
        return cls(data.get("robot"), data.get("arch"), data.get("env_steps"), ParetoSummary.from_json(data),
                   data.get("config", {}), data.get("constraints", []), data.get("best_seed"),
                   None if per_seed is None else [SeedFigures.from_json(s) for s in per_seed], data.get("leg_symmetry"))


@dataclass(frozen=True)
class SetFile:
    """A saved set of designs, one row each (`render --from-set`, `gallery`): RUN_DIR/pareto/front.json
    (one row per w*: w*, w~, the design's columns, its returns)."""

    robot: str | None
    objectives: list[str] | None
    constraints: list[str] | None
    front: list[dict]

    def to_json(self) -> dict:
        return jsonable(dataclasses.asdict(self))


@dataclass(frozen=True)
class GeneralistResult:
    """`mocha-torch generalist`'s TuRBO (SCBO under constraints) search and the chosen designs'
    re-evaluated fronts."""

    config: Any  # the GeneralistConfig searched with
    constraints: tuple[str, ...]
    constraint_values: dict[str, np.ndarray] | None  # label -> [C], None unconstrained
    search_s: float
    best_hypervolume_search: float
    feasible_evaluated: int
    stopped: str
    final_length: float
    tradeoffs: np.ndarray  # [B, n_obj], the search's
    front_tradeoffs: np.ndarray  # [B', n_obj], the re-evaluated fronts'
    designs: np.ndarray  # [n, design_dim], every evaluated design
    returns: np.ndarray  # [n, B, n_obj]
    hypervolumes: np.ndarray  # [n]
    chosen: dict[str, np.ndarray]  # label (generalist, original, <objective> specialist) -> design
    fronts: dict[str, np.ndarray]  # label -> [B', n_obj]
    front_hypervolumes: dict[str, float]


@dataclass(frozen=True)
class GeneralistFile:
    """RUN_DIR/generalist/generalist.json: the search in numbers and a row per chosen design."""

    robot: str | None
    arch: str | None
    env_steps: int | None
    search_s: float | None
    config: dict
    constraints: list[str]
    best_hypervolume_search: float | None
    stopped: str | None
    final_length: float | None
    evaluated: int | None
    feasible_evaluated: int | None
    tradeoffs: list | None
    designs: list[dict]  # label, hypervolume, the design's columns, its constraint values

    def to_json(self) -> dict:
        return jsonable(dataclasses.asdict(self))

    @classmethod
    def from_json(cls, data: dict) -> GeneralistFile:
        fields = {f.name: data.get(f.name) for f in dataclasses.fields(cls)}
        return cls(**fields | {"config": data.get("config", {}), "constraints": data.get("constraints", []),
                               "designs": data["designs"]})
