"""Options and helpers shared by several subcommands (not a subcommand: leading _)."""

import argparse
import json
import sys
from pathlib import Path

from handover_drake.errors import UserInputError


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


def add_grasp_options(parser: argparse.ArgumentParser) -> None:
    """--no-stabilization and --grasp-model: the grasp controller of Sec. 3.1."""
    parser.add_argument("--no-stabilization", action="store_true",
                        help="the paper's baseline: close each finger as the original "
                             "does (until contact or stall), then hold the reached angles")
    parser.add_argument("--grasp-model", type=Path,
                        help="GMM of stable grasps (YAML); default models/grasp/grasp_gmm.yaml "
                             "if present, else alpha_o is held at its first value")


def grasp_from(args: argparse.Namespace, scenario):
    """Apply --no-stabilization to the scenario; the GMM named by --grasp-model (or default)."""
    from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM

    if args.no_stabilization:
        scenario.stabilization = False
    path = args.grasp_model
    if path is None and DEFAULT_GMM.is_file():
        path = DEFAULT_GMM
    return GraspGMM.load(path) if path is not None else None


def add_meshcat_options(parser: argparse.ArgumentParser) -> None:
    """--meshcat (serve the live view) and --record FILE.html (a self-contained replay)."""
    parser.add_argument("--meshcat", action="store_true", help="serve the live Meshcat view")
    parser.add_argument("--record", type=Path, help="write a self-contained HTML replay here")


def meshcat_from(args: argparse.Namespace):
    """A Meshcat when --meshcat or --record asks for one (its URL printed with --meshcat)."""
    if args.record is not None and args.record.suffix != ".html":
        raise UserInputError(f"--record {args.record}: the replay is HTML; give a .html path")
    if not (args.meshcat or args.record):
        return None
    from pydrake.geometry import Meshcat

    meshcat = Meshcat()
    if args.meshcat:
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
    return meshcat


def finish_meshcat(args: argparse.Namespace, record: str | None) -> None:
    """Say where the replay is (on stderr with --json, so stdout stays one JSON object);
    with --meshcat at a terminal, keep serving until Enter."""
    if record:
        print(f"replay: {Path(record).resolve()}", file=sys.stderr if args.json else sys.stdout)
    if args.meshcat and sys.stdin.isatty():
        input("Meshcat is serving the replay; press Enter to exit. ")


def print_json(payload: dict) -> None:
    json.dump(payload, sys.stdout, indent=2)
    sys.stdout.write("\n")
