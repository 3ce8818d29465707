"""`handover cloud`: acquire and filter the first hand's point cloud on the station (Sec. 3.2)."""

import argparse
import sys
from pathlib import Path

from handover_drake.cli._common import (
    add_json_option,
    add_scenario_options,
    print_json,
    scenario_from,
)
from handover_drake.errors import UserInputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "cloud",
        help="acquire and filter the cloud of the held object; score it with the label image",
        description=(
            "Acquire the nearest blob seen by the head camera at the home posture, apply "
            "the coarse box and the hand filter, and report point counts and the "
            "precision/recall of object points (reference: object points inside the "
            "coarse box, from the simulator's label image). Clouds are in the first "
            "hand's frame H1."
        ),
    )
    add_scenario_options(parser)
    parser.add_argument(
        "--filter",
        choices=["color", "kinematic"],
        help="hand filter (default: the scenario's perception.cloud_filter.method)",
    )
    parser.add_argument(
        "--out",
        type=Path,
        help="write the filtered cloud to FILE.ply and the raw (acquired) one to FILE.raw.ply",
    )
    parser.add_argument(
        "--meshcat",
        action="store_true",
        help="serve Meshcat: the robot, the raw points in their colours, the kept points in blue",
    )
    add_json_option(parser)
    parser.set_defaults(func=run)


def raw_path(out: Path) -> Path:
    """FILE.raw.ply next to FILE.ply."""
    return out.with_suffix(".raw.ply")


def write_ply(path: Path, cloud) -> None:
    """A CloudResult as a coloured PLY (open3d)."""
    import numpy as np
    import open3d as o3d

    ply = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(np.asarray(cloud.points)))
    ply.colors = o3d.utility.Vector3dVector(np.asarray(cloud.colors, dtype=float) / 255.0)
    if not o3d.io.write_point_cloud(str(path), ply):
        raise UserInputError(f"--out {path}: cannot write the file; check the directory")


def run(args: argparse.Namespace) -> int:
    if args.out is not None and args.out.suffix != ".ply":
        raise UserInputError(f"--out {args.out}: the clouds are PLY; give a .ply path")
    if args.out is not None and not args.out.resolve().parent.is_dir():
        raise UserInputError(f"--out {args.out}: directory {args.out.parent} does not exist")
    scenario = scenario_from(args)
    if args.filter is not None:
        scenario.perception.cloud_filter.method = args.filter
    from pydrake.geometry import Meshcat

    from handover_drake.apps.cloud import run_cloud

    meshcat = Meshcat() if args.meshcat else None
    if meshcat is not None:
        print(f"Meshcat: {meshcat.web_url()}", file=sys.stderr)
    result = run_cloud(scenario, meshcat=meshcat)
    payload = result.as_dict()
    if args.out is not None:
        write_ply(args.out, result.filtered)
        write_ply(raw_path(args.out), result.raw)
        payload["files"] = {"filtered": str(args.out), "raw": str(raw_path(args.out))}
    if args.json:
        print_json(payload)
    else:
        s = result.scores
        print(
            f"{result.object} in the {result.first_hand} hand, {result.method} filter: "
            f"{len(result.raw)} raw, {result.coarse} after the coarse box, "
            f"{len(result.filtered)} kept; object precision {s.precision:.4f}, recall "
            f"{s.recall:.4f} ({s.object_kept} of {s.object_reference} object points); "
            f"acquisition {result.seconds['acquisition']:.3f} s, filter "
            f"{result.seconds['filter']:.3f} s"
        )
        if not result.filtered.ok:
            print(f"failed: {result.filtered.reason}")
        if args.out is not None:
            print(f"wrote {args.out} and {raw_path(args.out)}")
    if args.meshcat and sys.stdin.isatty():
        input("Meshcat is serving the clouds; press Enter to exit. ")
    return 0 if result.filtered.ok else 1
