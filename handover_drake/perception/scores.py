"""Precision and recall of a filtered cloud against the simulator's label image.

Every cloud point keeps the index of the camera pixel it came from
(:attr:`CloudResult.indices`), so the label image tells whether it lies on the
object. The reference is the object's points after the coarse filter: the
hand filter cannot recover what the blob or the coarse box already lost.
"""

import dataclasses

import numpy as np


@dataclasses.dataclass
class ObjectScores:
    """kept: points the hand filter kept; object_kept: those on the object;
    object_reference: object points after the coarse filter.
    precision = object_kept / kept, recall = object_kept / object_reference
    (NaN when the denominator is 0)."""

    kept: int
    object_kept: int
    object_reference: int
    precision: float
    recall: float


def object_scores(
    kept_indices: np.ndarray,
    reference_indices: np.ndarray,
    labels: np.ndarray,
    object_label: int,
) -> ObjectScores:
    """Scores of the pixels `kept_indices` against the object pixels of `reference_indices`;
    `labels` is the label image flattened row-major (one label per cloud row)."""
    labels = np.asarray(labels).reshape(-1)
    kept = len(kept_indices)
    object_kept = int(np.count_nonzero(labels[kept_indices] == object_label))
    object_reference = int(np.count_nonzero(labels[reference_indices] == object_label))
    return ObjectScores(
        kept=kept,
        object_kept=object_kept,
        object_reference=object_reference,
        precision=object_kept / kept if kept else float("nan"),
        recall=object_kept / object_reference if object_reference else float("nan"),
    )
