"""A trial's failure reason -> the paper's failure cause (Table 4).

Table 4 names three causes: an uninformative point cloud (a wrong localization), a slippery
object surface (the object slips out of a grasp) and fingers overlapping (the second hand
blocked by the first hand's fingers, the little cup's). A simulation adds its own (the
solver failed) and anything else is "other". The reasons are those of the supervisor
(handover.supervisor), of perception and localization (the failed acquisition, filter,
localizer or likelihood gate, handover.system) and of the pipeline (handover.pipeline).

A grasp failure after a localization worse than LOCALIZATION_TOLERANCE is blamed on the
localization: the second hand went where the object was not.
"""

LOCALIZATION = "uninformative point cloud"
SLIPPERY = "slippery surface"
OVERLAP = "fingers overlapping"
SIMULATION = "simulation failure"
OTHER = "other"
NONE = "none"
CAUSES = (LOCALIZATION, SLIPPERY, OVERLAP, SIMULATION, OTHER)
"""Table 4's failure causes, then ours; NONE is a success."""

LOCALIZATION_TOLERANCE = 0.01
"""ADD-S (m) above which a localization counts as wrong: about a fingertip's width, and 10 %
of the smallest object's diameter (docs/references.md#a-right-pose)."""

PERCEPTION_REASONS = (
    "acquisition failed", "nearest blob", "min_blob_points", "fewer than", "finite cloud points",
    "low localization likelihood", "point_cloud lacks", "kinematic filter needs",
    "camera frame black", "estimate does not fit the cloud",
)
"""Substrings of the reasons a perception attempt fails with (the cloud, filter, localizer
and likelihood gate)."""
GRASP_REASONS = (
    "first grasp not stable", "object lost from the first hand", "dropped at release",
    "object fell from the second hand", "object not in the second hand",
)
"""Reasons of an object slipping out of the first or the second hand."""


def classify(reason: str, localization_error: float | None = None) -> str:
    """The cause (one of CAUSES, or NONE for an empty reason) of a failure reason, given the
    ADD-S (m) of the localization the handover used, if any."""
    if not reason:
        return NONE
    if reason.startswith("simulation failed"):
        return SIMULATION
    if any(text in reason for text in PERCEPTION_REASONS):
        return LOCALIZATION
    mislocated = localization_error is not None and localization_error > LOCALIZATION_TOLERANCE
    if reason == "no feasible candidate":
        return OVERLAP
    if reason.startswith("second grasp not stable"):
        return LOCALIZATION if mislocated else OVERLAP
    if reason.startswith(GRASP_REASONS):
        return LOCALIZATION if mislocated else SLIPPERY
    return OTHER


RECOVERED = "recovered"
ABORTED_HOLDING = "aborted_holding"
FELL = "fell"
DROPPED_BY_RELEASE = "dropped_by_release"
OUTCOMES = (RECOVERED, ABORTED_HOLDING, FELL, DROPPED_BY_RELEASE)
"""What became of the object in a fault trial (issue 23): handed over despite the fault, still
held by a hand when the run stopped, fallen for a physical reason (out of a closed hand, or
from the second hand after it had held), or dropped because the first hand opened while the
second did not hold it."""


def outcome(success: bool, held_by: str, stages: list[str]) -> str:
    """The OUTCOMES value of a trial from its success, the hand holding the object at the end
    by the simulator ("first", "second" or ""), and the supervisor's stages in order.

    A lost object counts as dropped by the release when the first hand had opened (RELEASE
    reached) and the run ended in RELEASE itself (or aborted from it): the second hand did not
    hold when the first let go. Lost later (RETRACT, CHECK) the second hand had held it."""
    if success:
        return RECOVERED
    if held_by:
        return ABORTED_HOLDING
    ended = [stage for stage in stages if stage != "ABORTED"]
    if "RELEASE" in stages and ended and ended[-1] == "RELEASE":
        return DROPPED_BY_RELEASE
    return FELL
