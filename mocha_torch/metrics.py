"""Quality of a set of vector returns: non-dominated set, hypervolume, spacing, all three at once.

Every function takes returns to be *maximised*, `points: [P, n_obj]` (numpy or torch).
"""

import moocore
import numpy as np
import torch
from numpy.typing import ArrayLike
from pymoo.indicators.spacing import SpacingIndicator


def _as_points(points: ArrayLike | torch.Tensor) -> np.ndarray:
    """`points` as a float64 array `[P, n_obj]`."""
    if isinstance(points, torch.Tensor):
        points = points.detach().cpu().numpy()
    points = np.asarray(points, dtype=np.float64)
    if points.ndim != 2:
        raise ValueError(f"points must be [P, n_obj], got shape {points.shape}")
    return points


def non_dominated(points: ArrayLike | torch.Tensor) -> np.ndarray:
    """Mask `[P]`: True where no other point dominates this one (maximisation).

    Duplicates of a non-dominated point are all kept (none dominates the others).
    """
    points = _as_points(points)
    if len(points) == 0:
        return np.zeros(0, dtype=bool)
    return moocore.is_nondominated(points, maximise=True, keep_weakly=True)


def hypervolume(points: ArrayLike | torch.Tensor) -> float:
    """Hypervolume dominated by `points` (maximisation) above the reference point 0.

    Only points strictly positive in every objective count; the others dominate no
    volume above the origin and are dropped before taking the non-dominated set.
    """
    points = _as_points(points)
    points = points[np.all(points > 0.0, axis=1)]
    if len(points) == 0:
        return 0.0
    front = points[non_dominated(points)]
    return float(moocore.hypervolume(front, ref=np.zeros(points.shape[1]), maximise=True))


def spacing(points: ArrayLike | torch.Tensor) -> float:
    """Spacing of the non-dominated set of `points` (lower is more uniform).

    The front is de-duplicated and min-max normalised per objective over the front
    (an objective with zero range maps to 0), then scored with pymoo's
    `SpacingIndicator`: the standard deviation of each point's L1 distance to its
    nearest neighbour. A front with fewer than 2 distinct points has spacing 0.0.
    """
    points = _as_points(points)
    front = np.unique(points[non_dominated(points)], axis=0)
    if len(front) < 2:
        return 0.0
    # pymoo's normalisation sends a zero-range objective to `x - ideal = 0`.
    indicator = SpacingIndicator(zero_to_one=True, ideal=front.min(axis=0), nadir=front.max(axis=0))
    return float(indicator(front))


def front_metrics(points: ArrayLike | torch.Tensor) -> dict[str, float]:
    """`hypervolume`, `spacing` and `size` (how many of `points` are non-dominated) of the
    non-dominated set of `points`."""
    points = _as_points(points)
    return {"hypervolume": hypervolume(points), "spacing": spacing(points),
            "size": int(non_dominated(points).sum())}
