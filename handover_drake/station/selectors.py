"""Selection matrices that pick named joint positions out of a model instance's state."""

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex


def state_selector(
    plant: MultibodyPlant, instance: ModelInstanceIndex, joints: list[str]
) -> np.ndarray:
    """S (len(joints) x 2n) with S x = the named joints' angles, x = [q; v] of `instance`.

    An instance's positions are in the plant's tree order; the global position
    index of each joint is looked up in that order.
    """
    order = plant.GetPositionsFromArray(instance, np.arange(plant.num_positions(), dtype=float))
    n = len(order)
    S = np.zeros((len(joints), 2 * n))
    for k, name in enumerate(joints):
        start = plant.GetJointByName(name, instance).position_start()
        S[k, int(np.flatnonzero(order == start)[0])] = 1.0
    return S
