"""Write models/candidates/<object>.<hand>.yaml: the second-hand pose candidates.

Positions per object (Sec. 4). The first hand holds the object by its
middle (z_O = 0), pinched along x_O, so the second hand goes elsewhere:
- sugar box (4-element box group): the -y_O side, shifted along the long
  axis z_O and pinched across x_O, one orientation (the group adds the
  other at the mirrored position), and the top face pinched across x_O with
  both orientations: 4 + 4 = 8 candidates;
- chocolate pudding box (35 x 110 x 89 mm, only x_O is pinchable): a
  fingertip grasp (depth 10 mm, no wrist turn) of the y_O ends, shifted by
  20 mm and by 0 along z_O: 4 + 4 = 8; the +-y_O end is the part beyond the
  first hand's fingertips in the lateral grasp, the side along t in the top
  grasp;
- mustard bottle (half turn about z only): the side shifted by 50 mm and by
  20 mm (nearer the centre of mass), two orientations (4 + 4), and the bottom
  (2): 10, with no back-off (offset_z 0), because the 0.6 kg bottle needs
  the palm behind it, and no cap candidate, where the palm finds no face
  (docs/decisions.md, "The weight-moment limit and the mustard bottle's
  candidates"); held from below, the pose selection's weight-moment limit
  (pose_selection.holding) leaves it the 20 mm side, whose face spans the
  palm;
- little cup (8 samples about z): a fingertip grasp of the side, pinched
  across the height z_O (62 mm), two orientations, at the far end along the
  first hand's n so the fingertips land on the flat ends beside the first
  hand's; the palm normal tilted by half the frustum's wall taper (2.8 deg,
  toward the wide top) and 11.5 mm deep, so the fingertips overlap both ends
  by at least 8.5 mm (docs/decisions.md, "The little cup's pinch tilted and
  11.5 mm deep"): 16; the same pinch turned by +-10 deg about the palm
  normal adds 32 fallbacks, ranked only when no along-axis candidate is
  feasible, for a cup turned in the first hand (docs/decisions.md, "The
  little cup's turned pinches, as fallbacks"): 48;
- chips can (12 samples about z with flip): the side shifted along z_O,
  pinched across the diameter (75 mm), one orientation (the flip adds the
  other): 24.

Usage: .venv/bin/python scripts/generate_candidates.py [OBJECT ...]
"""

import sys

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RotationMatrix

from handover_drake.objects import load_object
from handover_drake.pose_selection.candidates import (
    CandidateConfig,
    Position,
    candidate_path,
    load_candidates,
    make_candidates,
    save_candidates,
)
from handover_drake.station.icub import SIDES

TOP = Position("top", n_O=[0.0, 0.0, -1.0], f_O=[1.0, 0.0, 0.0])
BOTTOM = Position("bottom", n_O=[0.0, 0.0, 1.0], f_O=[1.0, 0.0, 0.0])


def side(
    shift_z: float, orientations: int, f_O: tuple = (1.0, 0.0, 0.0), depth: float = 0.0,
    name: str = "side", n_O: tuple = (0.0, 1.0, 0.0), fallback: bool = False,
) -> Position:
    return Position(
        name, list(n_O), list(f_O), [0.0, 0.0, shift_z], orientations, depth,
        wrist_turn=depth == 0.0, fallback=fallback,
    )


def frustum_side(name: str, depth: float, taper_fraction: float,
                 turns: tuple = (0.0,)) -> list[Position]:
    """The -y_O side of a frustum about z_O pinched across its height as a fingertip grasp,
    the palm normal tilted toward the wider end by `taper_fraction` of the side wall's
    taper (measured on the mesh's end rims); `depth` from the wide end's rim. One position
    per angle in `turns` (deg): the pinch axis turned by it about the palm normal, named
    side+10, side-10 and so on (0: side); the turned ones are fallbacks."""
    vertices = load_object(name).mesh.vertices
    radius = np.hypot(vertices[:, 0], vertices[:, 1])
    z = vertices[:, 2]
    bottom, top = (radius[np.isclose(z, end)].max() for end in (z.min(), z.max()))
    tilt = np.arctan(taper_fraction * (top - bottom) / np.ptp(z))
    n_O = np.array([0.0, np.cos(tilt), np.sin(tilt)])
    z_O = np.array([0.0, 0.0, 1.0])
    positions = []
    for turn in np.radians(turns):
        f_O = RotationMatrix(AngleAxis(turn, n_O)) @ z_O
        positions.append(side(0.0, 2, f_O=tuple(f_O.tolist()), depth=depth,
                              n_O=tuple(n_O.tolist()), fallback=bool(turn),
                              name=f"side{np.degrees(turn):+.0f}" if turn else "side"))
    return positions


POSITIONS = {
    "sugar_box": [side(0.05, 1), TOP],
    "chocolate_pudding_box": [side(0.02, 1, depth=0.01), side(0.0, 1, depth=0.01, name="mid")],
    "mustard_bottle": [side(0.05, 2), side(0.02, 2, name="near"), BOTTOM],
    "little_cup": frustum_side("little_cup", depth=0.0115, taper_fraction=0.5,
                               turns=(0.0, 10.0, -10.0)),
    "chips_can": [side(0.07, 1)],
}
CONFIGS = {"mustard_bottle": CandidateConfig(offset_z=0.0)}
"""Objects whose candidates differ from the default CandidateConfig."""
EXPECTED = {
    "sugar_box": 8,
    "chocolate_pudding_box": 8,
    "mustard_bottle": 10,
    "little_cup": 48,
    "chips_can": 24,
}


def main(names: list[str]) -> int:
    for name in names or list(POSITIONS):
        model = load_object(name)
        for side in SIDES:
            candidates = make_candidates(model, side, POSITIONS[name], config=CONFIGS.get(name))
            count = len(candidates.candidates)
            if count != EXPECTED[name]:
                raise SystemExit(f"{name}: {count} candidates, expected {EXPECTED[name]}")
            path = candidate_path(name, side)
            save_candidates(candidates, path)
            load_candidates(model, side, path)
            print(f"{path}: {count} candidates")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
