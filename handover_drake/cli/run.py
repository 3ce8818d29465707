"""`handover run`: the whole handover in simulation (paper Fig. 1, Sec. 3.5)."""

import argparse

from handover_drake.cli._common import (
    add_candidates_option,
    add_grasp_options,
    add_json_option,
    add_meshcat_options,
    add_scenario_options,
    finish_meshcat,
    grasp_from,
    meshcat_from,
    print_json,
    scenario_from,
)
from handover_drake.errors import UserInputError

INITIAL_POSES = ("a", "b", "c", "d", "e", "f")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "run", help="hand the object over from the first hand to the second"
    )
    add_scenario_options(parser)
    add_grasp_options(parser)
    add_candidates_option(parser)
    parser.add_argument("--initial-pose", choices=INITIAL_POSES,
                        help="initial in-hand pose of Table 5 (default: the scenario's, a)")
    parser.add_argument("--max-time", type=float,
                        help="simulated seconds at most (default: the supervisor's longest run, "
                             "all retries included)")
    add_meshcat_options(parser)
    add_json_option(parser)
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.max_time is not None and not args.max_time > 0:
        raise UserInputError(f"--max-time must be positive, got {args.max_time}")
    scenario = scenario_from(args)
    if args.initial_pose is not None:
        scenario.initial_pose = args.initial_pose
    gmm = grasp_from(args, scenario)
    meshcat = meshcat_from(args)
    from handover_drake.handover.pipeline import run_handover

    result = run_handover(scenario, meshcat, args.record, gmm, args.max_time)
    if args.json:
        print_json(result.as_dict())
    else:
        outcome = "SUCCESS" if result.success else f"FAILED: {result.failure_reason}"
        error = result.localization_error
        located = f"{1000 * error:.1f} mm" if error is not None else "n/a"
        print(
            f"{result.object}, {result.first_hand} to the other hand: {outcome}; "
            f"localization error (ADD-S) {located}, candidate {result.selected_candidate}; "
            f"{result.simulated_seconds:.1f} s simulated in {result.wall_seconds:.1f} s "
            f"(real-time factor {result.real_time_factor:.2f})"
        )
    finish_meshcat(args, result.record)
    return 0 if result.success else 1
