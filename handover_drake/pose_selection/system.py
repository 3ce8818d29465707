"""The pose selection as a Drake LeafSystem around :class:`.engine.PoseSelectionEngine`.

:class:`PoseSelector` has ports
- input  ``X_H1O``     (AbstractValue RigidTransform): object pose in the first hand;
- input  ``q_arms``    (vector 14): first arm then second arm, each shoulder to wrist;
- output ``selected``  (vector 1): index j* (-1 when none is feasible);
- output ``q_first``   (vector 7), ``q_second`` (vector 7): q_j* per arm, shoulder
  to wrist (the current arms when none is feasible);
- output ``X_H1H2``    (AbstractValue RigidTransform): the selected final pose of H2 in H1;
- output ``X_H1H2_approach`` (AbstractValue RigidTransform): its approach waypoint;
- output ``q_first_waypoint`` (vector 7), ``q_second_waypoint`` (vector 7): the
  joints at the waypoint (q_first_waypoint equals q_first);
- output ``q_first_retreat`` (vector 7): the first arm backed off the object
  after the release (q_first when no retreat was found);
- output ``selection`` (AbstractValue PoseSelection): the full ranking.
The selection is cached on the two inputs, so it is computed once per estimate.
"""

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.math import RigidTransform
from pydrake.systems.framework import BasicVector, Context, LeafSystem, ValueProducer

from handover_drake.pose_selection.engine import PoseSelectionEngine
from handover_drake.pose_selection.results import PoseSelection


class PoseSelector(LeafSystem):
    """LeafSystem around :class:`PoseSelectionEngine` (ports in the module docstring)."""

    def __init__(self, engine: PoseSelectionEngine):
        super().__init__()
        self._engine = engine
        self._X_H1O = self.DeclareAbstractInputPort("X_H1O", AbstractValue.Make(RigidTransform()))
        self._q_arms = self.DeclareVectorInputPort("q_arms", 14)
        empty = PoseSelection(-1, [], 0.0, [], np.zeros(7), np.zeros(7))
        self._cache = self.DeclareCacheEntry(
            description="selection",
            value_producer=ValueProducer(
                allocate=AbstractValue.Make(empty).Clone, calc=self._calc_selection
            ),
            prerequisites_of_calc={
                self.input_port_ticket(self._X_H1O.get_index()),
                self.input_port_ticket(self._q_arms.get_index()),
            },
        )
        self.DeclareVectorOutputPort("selected", 1, self._calc_selected)
        self.DeclareVectorOutputPort("q_first", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_first))
        self.DeclareVectorOutputPort("q_second", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_second))
        self.DeclareVectorOutputPort("q_first_waypoint", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_first_waypoint))
        self.DeclareVectorOutputPort("q_second_waypoint", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_second_waypoint))
        self.DeclareVectorOutputPort("q_first_retreat", 7, lambda c, o: o.SetFromVector(
            self._selection(c).q_first_retreat))
        self.DeclareAbstractOutputPort(
            "X_H1H2", lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._selected_pose(c, approach=False)),
        )
        self.DeclareAbstractOutputPort(
            "X_H1H2_approach", lambda: AbstractValue.Make(RigidTransform()),
            lambda c, o: o.set_value(self._selected_pose(c, approach=True)),
        )
        self.DeclareAbstractOutputPort(
            "selection", lambda: AbstractValue.Make(empty),
            lambda c, o: o.set_value(self._selection(c)),
        )

    def _calc_selection(self, context: Context, value: AbstractValue) -> None:
        q = self._q_arms.Eval(context)
        value.set_value(self._engine.select(self._X_H1O.Eval(context), q[:7], q[7:]))

    def _selection(self, context: Context) -> PoseSelection:
        return self._cache.Eval(context)

    def _calc_selected(self, context: Context, output: BasicVector) -> None:
        output.SetAtIndex(0, self._selection(context).selected)

    def _selected_pose(self, context: Context, approach: bool) -> RigidTransform:
        selection = self._selection(context)
        if selection.selected < 0:
            return RigidTransform()
        best = selection.candidates[selection.selected]
        return best.X_H1Oj_approach if approach else best.X_H1Oj
