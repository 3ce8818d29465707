"""A LeafSystem that outputs the world pose of one frame of a MultibodyPlant."""

from pydrake.common.value import Value
from pydrake.math import RigidTransform
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import Frame
from pydrake.systems.framework import Context, LeafSystem


class FramePose(LeafSystem):
    """X_WF of a plant frame F (times an optional fixed X_FG), from the plant's body poses.

    Input port "body_poses" (the plant's body_poses output); output port
    "X_WF" (RigidTransform).
    """

    def __init__(self, plant: MultibodyPlant, frame: Frame, X_FG: RigidTransform | None = None):
        super().__init__()
        self._body_index = frame.body().index()
        self._X_BG = frame.GetFixedPoseInBodyFrame() @ (X_FG or RigidTransform())
        self.DeclareAbstractInputPort("body_poses", Value([RigidTransform()]))
        self.DeclareAbstractOutputPort("X_WF", lambda: Value(RigidTransform()), self._calc)

    def _calc(self, context: Context, output: Value) -> None:
        poses = self.get_input_port(0).Eval(context)
        output.set_value(poses[int(self._body_index)] @ self._X_BG)
