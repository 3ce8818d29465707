"""`handover hold`: grasp the object with tactile stabilization and move the arm (Sec. 3.1)."""

import argparse
from pathlib import Path

from handover_drake.cli._common import (
    add_grasp_options,
    add_json_option,
    add_scenario_options,
    grasp_from,
    print_json,
    scenario_from,
)
from handover_drake.errors import UserInputError

MOTIONS = ("handover", "shake")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "hold", help="grasp the object with the first hand, move the arm, report the slip"
    )
    add_scenario_options(parser)
    parser.add_argument("--motion", choices=MOTIONS, default="handover",
                        help="standard arm motion (default: handover)")
    add_grasp_options(parser)
    parser.add_argument("--plot", type=Path, default=Path("out/hold.png"),
                        help="PNG of forces, grip strength and alpha_o (default: out/hold.png)")
    add_json_option(parser)
    parser.add_argument("--series", action="store_true",
                        help="with --json, add the time series sampled every 10 ms")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.plot.suffix != ".png":
        raise UserInputError(f"--plot {args.plot}: the plot is a PNG; give a .png path")
    scenario = scenario_from(args)
    gmm = grasp_from(args, scenario)
    from handover_drake.apps.hold import hold_object

    result = hold_object(scenario, args.motion, gmm=gmm, plot=args.plot)
    if args.json:
        print_json(result.as_dict(series=args.series))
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
