"""Bi-manual object handover for a simulated iCub in Drake.

A rebuild of Vezzani et al., "A Novel Pipeline for Bi-manual Handover Task"
(2017). One subpackage per pipeline stage of the paper's Sec. 3.
"""

from handover_drake.errors import UserInputError

__all__ = ["UserInputError"]
