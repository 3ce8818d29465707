"""`handover sim`: simulate the station with the object closed into the first hand."""

import argparse
import sys
from pathlib import Path

from handover_drake.cli._common import add_scenario_options, print_json, scenario_from
from handover_drake.errors import UserInputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "sim", help="simulate the station with the object held by a simple finger closing"
    )
    add_scenario_options(parser)
    parser.add_argument("--duration", type=float, default=3.0, help="simulated seconds")
    parser.add_argument("--meshcat", action="store_true", help="serve the live Meshcat view")
    parser.add_argument("--record", type=Path, help="write a self-contained HTML replay here")
    parser.add_argument("--json", action="store_true", help="print the result as JSON")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if not args.duration > 0:
        raise UserInputError(f"--duration must be positive, got {args.duration}")
    if args.record is not None and args.record.suffix != ".html":
        raise UserInputError(f"--record {args.record}: the replay is HTML; give a .html path")
    scenario = scenario_from(args)
    from pydrake.geometry import Meshcat

    from handover_drake.station.sim import simulate_station

    meshcat = Meshcat() if args.meshcat or args.record else None
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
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
        if result.record:
            print(f"replay: {Path(result.record).resolve()}")
    if args.meshcat and sys.stdin.isatty():
        input("Meshcat is serving the replay; press Enter to exit. ")
    return 1 if result.fell else 0
