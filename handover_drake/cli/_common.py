"""Options and helpers shared by several subcommands (not a subcommand: leading _)."""

import argparse
import json
import math
import sys
from pathlib import Path

from handover_drake.errors import UserInputError
from handover_drake.pose_selection.grasp_choice import (
    checked_object,
    default_grasp,
    resolve_auto_grasp,
)

GRASP_CHOICES = ["lateral", "top", "bottom", "auto"]
GRASP_HELP = ("in-hand grasp: lateral, top, bottom (Table 3) or auto (synthesized from the "
              "mesh); default lateral for a registered object, auto for an object YAML file")


def add_scenario_options(parser: argparse.ArgumentParser) -> None:
    """--scenario, --object, --first-hand, --grasp, --seed: the scenario overrides."""
    parser.add_argument("--scenario", help="scenario YAML (default: models/scenarios/default)")
    parser.add_argument("--object", help="registered object name or object YAML file")
    parser.add_argument("--first-hand", choices=["left", "right"], help="hand holding the object")
    parser.add_argument("--grasp", choices=GRASP_CHOICES, help=GRASP_HELP)
    parser.add_argument("--seed", type=int, help="random seed")


def add_candidates_option(parser: argparse.ArgumentParser) -> None:
    """--candidates paper|synth: the second hand's candidate set."""
    parser.add_argument(
        "--candidates", choices=["paper", "synth"],
        help="second hand's candidates: paper (the annotated set, Table 2) or synth "
             "(synthesized from the mesh, the first hand screened where the object is seen); "
             "default "
             "the scenario's pose_selection.candidates (paper for a registered object, synth "
             "for an object YAML file)")


def scenario_from(args: argparse.Namespace):
    """The scenario named by the common options (--grasp by default auto for an object YAML
    file given by --object without --scenario; --candidates when the command has it), its
    object checked (:func:`checked_object`) and grasp auto resolved
    (:func:`resolve_auto_grasp`)."""
    from handover_drake.scenario import load_scenario

    grasp = args.grasp
    if grasp is None and args.object is not None and args.scenario is None:
        grasp = default_grasp(args.object)
    scenario = load_scenario(
        args.scenario,
        object=args.object,
        first_hand=args.first_hand,
        grasp=grasp,
        seed=args.seed,
    )
    if getattr(args, "candidates", None) is not None:
        scenario.pose_selection.candidates = args.candidates
    model = checked_object(scenario.object, scenario.hand, scenario.grasp, scenario.second_hand)
    resolve_auto_grasp(scenario, model)
    return scenario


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


JSON_HELP = "print one strict JSON object on stdout (null: a value this run does not define)"


def add_json_option(parser: argparse.ArgumentParser) -> None:
    """--json: the result as one strict JSON object (see :func:`strict_json`)."""
    parser.add_argument("--json", action="store_true", help=JSON_HELP)


def strict_json(value):
    """`value` made strict JSON (RFC 8259, no NaN or Infinity): every non-finite float becomes
    None, numpy scalars and arrays Python numbers and lists, tuples lists.

    null in a --json output means the quantity is not defined in this run: alpha_o before
    stabilization starts, a candidate's moment arm where no finger reaches, the waypoint
    errors when no candidate is feasible, a precision when no point is kept.
    """
    if isinstance(value, dict):
        return {str(k): strict_json(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [strict_json(v) for v in value]
    if hasattr(value, "tolist") and not isinstance(value, str):  # numpy arrays and scalars
        return strict_json(value.tolist())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    return value


def print_json(payload: dict) -> None:
    """The payload on stdout as strict JSON (:func:`strict_json`), one object."""
    json.dump(strict_json(payload), sys.stdout, indent=2, allow_nan=False)
    sys.stdout.write("\n")
