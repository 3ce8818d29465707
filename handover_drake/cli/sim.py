"""`handover sim`: simulate the station with the object closed into the first hand."""

import argparse

from handover_drake.cli._common import (
    add_json_option,
    add_meshcat_options,
    add_scenario_options,
    finish_meshcat,
    meshcat_from,
    print_json,
    scenario_from,
)
from handover_drake.errors import UserInputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sim", help="simulate the station with the object held by a simple finger closing"
    )
    add_scenario_options(parser)
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds")
    add_meshcat_options(parser)
    add_json_option(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.duration > 0:
        raise UserInputError(f"--duration must be positive, got {args.duration}")
    scenario = scenario_from(args)
    meshcat = meshcat_from(args)
    from handover_drake.station.sim import simulate_station

    result = simulate_station(scenario, args.duration, meshcat=meshcat, record=args.record)
    if args.json:
        print_json(result.as_dict())
    else:
        state = "FELL" if result.fell else "held"
        forces = ", ".join(f"{k} {v:.1f}" for k, v in result.fingertip_forces.items())
        print(
            f"{result.object} in the {result.first_hand} hand: {state}, moved "
            f"{result.displacement_mm:.1f} mm / {result.rotation_deg:.1f} deg in the hand, "
            f"fingertip forces {forces} N; {result.duration:.1f} s simulated in "
            f"{result.wall_seconds:.1f} s (real-time factor {result.real_time_factor:.2f})"
        )
    finish_meshcat(args, result.record)
    return 1 if result.fell else 0
