"""`handover hold`: grasp the object with tactile stabilization and move the arm (Sec. 3.1)."""

import argparse
from pathlib import Path

from handover_drake.cli._common import add_scenario_options, print_json, scenario_from
from handover_drake.errors import UserInputError

MOTIONS = ("handover", "shake")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "hold", help="grasp the object with the first hand, move the arm, report the slip"
    )
    add_scenario_options(parser)
    parser.add_argument("--motion", choices=MOTIONS, default="handover",
                        help="standard arm motion (default: handover)")
    parser.add_argument("--no-stabilization", action="store_true",
                        help="only close the fingers until contact (the paper's baseline)")
    parser.add_argument("--grasp-model", type=Path,
                        help="GMM of stable grasps (YAML); default models/grasp/grasp_gmm.yaml "
                             "if present, else alpha_o is held at its first value")
    parser.add_argument("--plot", type=Path, default=Path("out/hold.png"),
                        help="PNG of forces, grip strength and alpha_o (default: hold.png)")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.plot.suffix != ".png":
        raise UserInputError(f"--plot {args.plot}: the plot is a PNG; give a .png path")
    scenario = scenario_from(args)
    if args.no_stabilization:
        scenario.stabilization = False
    from handover_drake.grasp.gmm import GraspGMM
    from handover_drake.grasp.hold import DEFAULT_GMM, hold_object

    model = args.grasp_model
    if model is None and DEFAULT_GMM.is_file():
        model = DEFAULT_GMM
    gmm = GraspGMM.load(model) if model is not None else None
    result = hold_object(scenario, args.motion, gmm=gmm, plot=args.plot)
    if args.json:
        print_json(result.as_dict())
    else:
        state = "on" if result.stabilization else "off"
        print(
            f"{result.object} in the {result.first_hand} hand, {result.motion}, stabilization "
            f"{state}: {result.status.upper()}; moved {result.displacement_mm:.1f} mm / "
            f"{result.rotation_deg:.1f} deg in the hand; grip strength "
            f"{result.final_grip_strength:.2f} N (target {result.grip_strength_target:.2f} N); "
            f"plot {result.plot}"
            + (f"; solver error: {result.error}" if result.error else "")
        )
    return 0 if result.status == "held" else 1
