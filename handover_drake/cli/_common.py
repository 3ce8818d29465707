"""Options and helpers shared by several subcommands (not a subcommand: leading _)."""

import argparse
import json
import sys


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    """--scenario, --object, --first-hand, --grasp, --seed: the scenario overrides."""
    parser.add_argument("--scenario", help="scenario YAML (default: models/scenarios/default)")
    parser.add_argument("--object", help="registered object name or object YAML file")
    parser.add_argument("--first-hand", choices=["left", "right"], help="hand holding the object")
    parser.add_argument("--grasp", choices=["lateral", "top", "bottom"], help="in-hand grasp")
    parser.add_argument("--seed", type=int, help="random seed")


def scenario_from(args: argparse.Namespace):
    """The scenario named by the common options."""
    from handover_drake.scenario import load_scenario

    return load_scenario(
        args.scenario,
        object=args.object,
        first_hand=args.first_hand,
        grasp=args.grasp,
        seed=args.seed,
    )


def print_json(payload: dict) -> None:
    json.dump(payload, sys.stdout, indent=2)
    sys.stdout.write("\n")
