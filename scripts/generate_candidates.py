"""Write models/candidates/<object>.<hand>.yaml: the second-hand pose candidates.

Positions per object (Sec. 4). The first hand holds the object by its
middle (z_O = 0), pinched along x_O, so the second hand goes elsewhere:
- sugar box (4-element box group): the -y_O side, shifted along the long
  axis z_O and pinched across x_O, one orientation (the group adds the
  other at the mirrored position), and the top face pinched across x_O with
  both orientations: 4 + 4 = 8 candidates;
- chocolate pudding box (35 x 110 x 89 mm, only x_O is pinchable): a
  fingertip grasp (depth 10 mm, no wrist turn) of the y_O ends, shifted by
  20 mm and by 0 along z_O: 4 + 4 = 8. In the lateral first grasp y_O runs
  along the first hand's n, so the +-y_O end is the part protruding beyond
  the first hand's fingertips; in the top grasp it is the side along t;
- mustard bottle (half turn about z only): the side shifted by 50 mm and
  by 20 mm ("near" the centre of mass) with two orientations (4 + 4) and
  the bottom (the half turn maps bottom +f onto bottom -f; 2): 10, with no
  back-off (offset_z 0, the palm PALM_GAP off the bottle): the 0.6 kg
  bottle needs the palm, and 15 mm off it the bottle turned out of the
  fingertips at release in 6 of 10 lateral realistic-noise trials (without
  the back-off all ten succeed). Held from below by the first hand, the
  50 mm side asks 0.23-0.38 N m of the pinch and the 20 mm side 0.07-0.20
  N m (realistic noise): max_weight_moment 0.22 leaves the 20 mm side (at
  0.27 the 50 mm side was chosen at 0.25-0.26 N m and turned out of the
  hand at release in 4 of 5 trials; at 0.24, once at 0.232 N m, dropped at
  release). Not the top: the palm finds no face on the narrow cap, and the
  bottle, its centre of mass about 7 cm from the pinch, turned out of the
  second hand at release in each of the three realistic-noise trials that
  chose the cap;
- little cup (8 samples about z): the side, pinched across the height z_O
  (62 mm), two orientations, as a fingertip grasp (no wrist turn): 16; in
  the lateral first grasp the radial position at the far end (n of the
  first hand) puts the second hand's fingertips on the cup's flat ends
  beside the first hand's fingertips. The first hand's stabilization draws
  the cup about 6 mm deeper into the hand than it is placed: 15 mm deep,
  every candidate's closed fingers then met the first hand's. The cup is a
  frustum, 45 mm across at the bottom and 57 mm at the top: with the palm
  parallel to the axis and 10 mm deep the fingertips overlapped the bottom
  by 4 mm only, and in the realistic-noise trials the thumb closed on the
  bottom's rim edge, slid up the side or let the cup roll out of the pinch
  as the arm moved. The palm normal is therefore tilted by half the side
  wall's taper (2.8 deg, toward the wide top) and the grasp is 11.5 mm
  deep: the fingertips overlap the top by 11.5 mm and the bottom by 8.5 mm.
  In 3 of 30 realistic-noise trials the first grasp left the cup turned
  by 16-22 deg about the first palm's normal, and every candidate's hands
  collided; the same position with the pinch axis turned by +-10 deg
  about the palm normal (side+10, side-10) triples the set: 48.
  Turned by +-15 deg, the cup slid out of the second hand's pinch after the
  release in both trials tried. The turned positions are fallbacks, taken
  only when no along-axis candidate is feasible: chosen first on a cup
  turned 7.5 deg, a +10 deg pinch put the thumb on the side wall by the
  narrow bottom, 17 mm off the pinch's midline, and it closed past the cup;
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
CONFIGS = {"mustard_bottle": CandidateConfig(offset_z=0.0, max_weight_moment=0.22)}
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
