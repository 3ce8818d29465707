"""Smooth joint motions: minimum-jerk segments between joint configurations.

The iCub's Cartesian and joint controllers move along minimum-jerk profiles
(Pattacini et al. 2010, the paper's [21]); each segment here goes from rest
to rest between two configurations.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass(frozen=True)
class Segment:
    """A rest-to-rest minimum-jerk motion from q_start at t_start to q_end at t_end."""

    t_start: float
    t_end: float
    q_start: np.ndarray
    q_end: np.ndarray

    def __post_init__(self) -> None:
        if not self.t_end > self.t_start:
            raise ValueError(f"segment must last: t_start {self.t_start}, t_end {self.t_end}")
        if np.shape(self.q_start) != np.shape(self.q_end):
            raise ValueError("q_start and q_end must have the same shape")

    def evaluate(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """(q, v) at time t; clamped to the end points outside the segment."""
        duration = self.t_end - self.t_start
        s = float(np.clip((t - self.t_start) / duration, 0.0, 1.0))
        shape = 10 * s**3 - 15 * s**4 + 6 * s**5
        rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
        delta = np.asarray(self.q_end) - np.asarray(self.q_start)
        return np.asarray(self.q_start) + shape * delta, rate * delta


def evaluate(
    segments: tuple[Segment, ...], q_rest: np.ndarray, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """(q, v) of a sequence of segments at time t: the last segment started, else q_rest."""
    started = [segment for segment in segments if segment.t_start <= t]
    if not started:
        return np.asarray(q_rest, dtype=float), np.zeros(len(q_rest))
    return started[-1].evaluate(t)
