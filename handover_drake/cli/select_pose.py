"""`handover select-pose`: rank the second-hand candidates for an object in the first hand."""

import argparse
import json
from pathlib import Path

from handover_drake.cli._common import (
    GRASP_CHOICES,
    GRASP_HELP,
    add_candidates_option,
    add_json_option,
    checked_object,
    default_grasp,
    print_json,
)
from handover_drake.errors import UserInputError

LOCALIZATION_NOISE = (0.002, 0.035)  # m, rad: the --seed perturbation of the in-hand pose


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "select-pose", help="select the second hand's pose (Sec. 3.4, Eq. 9-11)"
    )
    parser.add_argument("--object", required=True, help="registered object name or YAML path")
    parser.add_argument("--first-hand", choices=("left", "right"), default="left")
    parser.add_argument(
        "--object-pose", type=Path,
        help='JSON {"xyz": [3 m], "rpy": [3 rad]}: X_H1O; default the --grasp in-hand grasp',
    )
    parser.add_argument("--grasp", choices=GRASP_CHOICES, help=GRASP_HELP)
    add_candidates_option(parser)
    parser.add_argument(
        "--seed", type=int,
        help="perturb X_H1O by a seeded localization error (2 mm, 2 deg standard deviation)",
    )
    add_json_option(parser)
    parser.add_argument("--png", type=Path, help="write the Fig. 16-style picture here")
    parser.set_defaults(func=run)


def _read_pose(path: Path):
    import numpy as np
    from pydrake.math import RigidTransform, RollPitchYaw

    try:
        data = json.loads(path.read_text())
        xyz, rpy = np.asarray(data["xyz"], float), np.asarray(data["rpy"], float)
        if xyz.shape != (3,) or rpy.shape != (3,) or not np.all(np.isfinite([*xyz, *rpy])):
            raise ValueError
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise UserInputError(
            f"{path}: not a pose file; write {{\"xyz\": [x, y, z], \"rpy\": [r, p, y]}} "
            f"(m, rad) ({type(error).__name__})"
        ) from error
    return RigidTransform(RollPitchYaw(rpy), xyz)


def run(args: argparse.Namespace) -> int:
    import numpy as np
    from pydrake.math import RigidTransform, RollPitchYaw

    from handover_drake.pose_selection.config import PoseSelectionConfig
    from handover_drake.pose_selection.engine import PoseSelectionEngine
    from handover_drake.pose_selection.first_grasp import first_hand_grasp
    from handover_drake.station.builder import HOME_ARM
    from handover_drake.station.hands import HandConfig
    from handover_drake.station.placement import object_pose_in_hand

    grasp = args.grasp or default_grasp(args.object)
    second = "right" if args.first_hand == "left" else "left"
    model = checked_object(args.object, grasp=grasp, side=second)
    if grasp == "auto":
        X_grasp, _ = first_hand_grasp(model, args.first_hand)
    else:
        X_grasp = object_pose_in_hand(model, HandConfig(), args.first_hand, grasp)
    X_H1O = _read_pose(args.object_pose) if args.object_pose is not None else X_grasp
    if args.seed is not None:
        rng = np.random.default_rng(args.seed)
        sigma_p, sigma_r = LOCALIZATION_NOISE
        X_H1O = RigidTransform(
            RollPitchYaw(rng.normal(0.0, sigma_r, 3)), rng.normal(0.0, sigma_p, 3)
        ) @ X_H1O
    config = PoseSelectionConfig(candidates=args.candidates or "")
    engine = PoseSelectionEngine(model, args.first_hand, config)
    selection = engine.select(X_H1O, HOME_ARM["first"], HOME_ARM["second"])
    if args.png is not None:
        from handover_drake.pose_selection.picture import save_png

        save_png(model, X_H1O, selection, args.png)
    found = 0 if selection.selected >= 0 else 1
    if args.json:
        print_json(selection.to_json_dict())
        return found
    print(f"{model.name}: {len(selection.candidates)} candidates in {selection.seconds:.3f} s, "
          f"selected {selection.selected}")
    for j in selection.order:
        c = selection.candidates[j]
        status = "ok" if c.feasible else f"infeasible: {c.reason}"
        print(f"  {j:2d} {c.name:12s} score {c.score:5.1f}  d {c.distance:.3f} m  "
              f"m {c.manipulability:.4f}  pos {c.position_error:.1e} m  "
              f"rot {c.orientation_error:.3f}  {status}")
    return found
