"""Smooth joint motions: minimum-jerk segments between joint configurations.

The iCub's Cartesian and joint controllers move along minimum-jerk profiles
(Pattacini et al. 2010, the paper's [21]); each segment here goes from rest
to rest between two configurations.
"""

import dataclasses
from functools import cached_property

import numpy as np


@dataclasses.dataclass(frozen=True)
class Segment:
    """A rest-to-rest minimum-jerk motion from q_start at t_start to q_end at t_end.

    With `via` configurations the motion runs along the polyline q_start, via..., q_end,
    the minimum-jerk profile timing the distance along it (joint space): the approach
    follows the straight Cartesian line its via points were solved on, without stopping.
    """

    t_start: float
    t_end: float
    q_start: np.ndarray
    q_end: np.ndarray
    via: tuple[np.ndarray, ...] = ()

    def __post_init__(self) -> None:
        if not self.t_end > self.t_start:
            raise ValueError(f"segment must last: t_start {self.t_start}, t_end {self.t_end}")
        if any(np.shape(q) != np.shape(self.q_start) for q in (self.q_end, *self.via)):
            raise ValueError("q_start, q_end and the via points must have the same shape")

    @cached_property
    def _path(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, float, np.ndarray]:
        """The polyline's points, pieces, piece lengths, total length and the fraction of
        the path at each piece's end, computed once: evaluate runs at every plant step."""
        points = np.array([self.q_start, *self.via, self.q_end], dtype=float)
        deltas = np.diff(points, axis=0)
        lengths = np.linalg.norm(deltas, axis=1)
        total = float(lengths.sum())
        ends = np.cumsum(lengths) / total if total > 0.0 else np.ones(len(lengths))
        return points, deltas, lengths, total, ends

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at time t; clamped to the end points outside the segment."""
        duration = self.t_end - self.t_start
        s = min(max((t - self.t_start) / duration, 0.0), 1.0)
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
        points, deltas, lengths, total, ends = self._path
        if len(points) == 2 or total == 0.0:
            return points[0] + shape * deltas[0], rate * deltas[0]
        k = min(int(np.searchsorted(ends, shape)), len(deltas) - 1)
        while lengths[k] == 0.0:  # a repeated point: the next piece that moves
            k += 1
        begin = ends[k - 1] if k > 0 else 0.0
        direction = deltas[k] / lengths[k]
        return (points[k] + (shape - begin) * total * direction, rate * total * direction)


def evaluate(
    segments: tuple[Segment, ...], q_rest: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) of a sequence of segments at time t: the last segment started, else q_rest."""
    started = [segment for segment in segments if segment.t_start <= t]
    if not started:
        return np.asarray(q_rest, dtype=float), np.zeros(len(q_rest))
    return started[-1].evaluate(t)
