"""`handover localize`: the pose of a mesh in a point cloud with the MUPF (paper Sec. 3.3)."""

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from handover_drake.cli._common import add_json_option, print_json
from handover_drake.errors import UserInputError

CLOUD_SUFFIXES = (".npy", ".ply", ".pcd")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "localize",
        help="estimate the pose of an object mesh in a point cloud (MUPF)",
        description=(
            "Localize a mesh in a point cloud with the Memory Unscented Particle Filter. "
            "Prints the 4x4 pose of the mesh frame in the cloud frame (X_CO), the time and "
            "the likelihood. Non-finite cloud points are dropped and counted. Given the "
            "camera's position (--viewpoint), the estimate also keeps the object's surface "
            "from lying in front of what the camera saw, which tells apart poses that fit the "
            "seen points alike (a mug's handle hidden behind it or absent, a box turned over)."
        ),
    )
    parser.add_argument("--mesh", required=True, type=Path, help="mesh in metres (obj/ply/stl/off)")
    parser.add_argument(
        "--cloud", required=True, type=Path, help="points in metres: .npy (N x 3), .ply or .pcd"
    )
    parser.add_argument(
        "--contacts", type=Path, help="optional fingertip contact points, .npy (K x 3)"
    )
    parser.add_argument(
        "--held-by",
        choices=("left", "right"),
        help=(
            "the cloud is in this hand's frame H1 and the hand holds the object in front of "
            "its palm: keep the estimate out of the space behind the palm (default: no hand)"
        ),
    )
    parser.add_argument(
        "--viewpoint",
        nargs="+",
        metavar="COORD",
        help=(
            "three numbers X Y Z: the position in metres, in the cloud's frame, of the depth "
            "camera that measured the cloud (0 0 0 for a cloud in the camera's frame); turns on "
            "the line-of-sight term (default: none)"
        ),
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed (default 0)")
    parser.add_argument("--particles", type=int, help="number of particles N (default 80)")
    add_json_option(parser)
    parser.set_defaults(func=run)


def load_mesh(path: Path):
    """A trimesh.Trimesh from any file trimesh reads, or a UserInputError."""
    from handover_drake.objects import read_mesh

    if not path.is_file():
        raise UserInputError(f"mesh file {path} does not exist; give an obj/ply/stl/off file")
    return read_mesh(path)


def load_points(path: Path, what: str) -> np.ndarray:
    """An (N, 3) float array from .npy, .ply or .pcd, non-finite rows kept."""
    if not path.is_file():
        raise UserInputError(f"{what} file {path} does not exist")
    suffix = path.suffix.lower()
    if suffix not in CLOUD_SUFFIXES:
        raise UserInputError(f"{path}: unknown {what} format '{suffix}'; give .npy, .ply or .pcd")
    try:
        if suffix == ".npy":
            points = np.load(path, allow_pickle=False)
        else:
            import open3d as o3d

            cloud = o3d.io.read_point_cloud(
                str(path), remove_nan_points=False, remove_infinite_points=False
            )
            points = np.asarray(cloud.points)
    except (OSError, ValueError, EOFError) as error:
        raise UserInputError(f"{path}: cannot read {what} ({str(error)[:80]})") from None
    if points.ndim != 2 or points.shape[1] != 3 or not np.issubdtype(points.dtype, np.number):
        raise UserInputError(
            f"{path}: {what} must be an N x 3 array of numbers, got {points.shape}"
        )
    return points.astype(np.float64)


def parse_viewpoint(values: list[str]) -> np.ndarray:
    """The (3,) camera position of --viewpoint's three finite numbers, or a UserInputError."""
    text = " ".join(values)
    if len(values) != 3:
        raise UserInputError(f"--viewpoint takes three numbers X Y Z, got {len(values)}: {text}")
    try:
        viewpoint = np.array([float(value) for value in values])
    except ValueError:
        raise UserInputError(f"--viewpoint takes three numbers X Y Z, got {text}") from None
    if not np.all(np.isfinite(viewpoint)):
        raise UserInputError(f"--viewpoint must be finite, got {text}")
    return viewpoint


def run(args: argparse.Namespace) -> int:
    from handover_drake.localization.config import MupfConfig
    from handover_drake.localization.model import MeshDistanceModel
    from handover_drake.localization.mupf import (
        MIN_POINTS,
        MemoryUnscentedParticleFilter,
        split_finite,
    )

    if args.particles is not None and args.particles < 1:
        raise UserInputError(f"--particles must be at least 1, got {args.particles}")
    viewpoint = None if args.viewpoint is None else parse_viewpoint(args.viewpoint)
    mesh = load_mesh(args.mesh)
    points, dropped = split_finite(load_points(args.cloud, "cloud"))
    if len(points) < MIN_POINTS:
        raise UserInputError(
            f"{args.cloud}: {len(points)} finite points ({dropped} NaN/inf dropped); "
            f"need at least {MIN_POINTS}"
        )
    if dropped:
        print(f"handover localize: dropped {dropped} non-finite cloud points", file=sys.stderr)
    contacts = None
    if args.contacts is not None:
        contacts, dropped_contacts = split_finite(load_points(args.contacts, "contacts"))
        if dropped_contacts:
            raise UserInputError(f"{args.contacts}: {dropped_contacts} contacts are NaN/inf")
    config = MupfConfig()
    if args.particles is not None:
        config.num_particles = args.particles
    model = MeshDistanceModel(mesh)
    mupf = MemoryUnscentedParticleFilter(model, config)
    free_space = None
    if args.held_by is not None:
        from handover_drake.station.hands import HandConfig, behind_palm

        free_space = behind_palm(HandConfig(), args.held_by, model.diameter)
    start = time.perf_counter()
    try:
        estimate = mupf.localize(
            points, np.random.default_rng(args.seed), contacts, free_space, viewpoint
        )
    except ValueError as error:
        if viewpoint is None:
            raise
        raise UserInputError(f"--viewpoint {' '.join(args.viewpoint)}: {error}") from None
    seconds = time.perf_counter() - start
    result = {
        "pose": estimate.X_CO.tolist(),
        "seconds": seconds,
        "log_likelihood": estimate.log_likelihood,
        "mean_distance": estimate.mean_distance,
        "num_points": len(points),
        "dropped_points": dropped,
        "num_measurements": estimate.num_measurements,
        "particles": config.num_particles,
        "seed": args.seed,
        "held_by": args.held_by,
        "viewpoint": None if viewpoint is None else viewpoint.tolist(),
    }
    if args.json:
        print_json(result)
    else:
        with np.printoptions(precision=5, suppress=True):
            print(f"X_CO (mesh frame in cloud frame):\n{estimate.X_CO}")
        print(
            f"{seconds:.3f} s, log-likelihood {estimate.log_likelihood:.2f}, "
            f"mean distance {1000 * estimate.mean_distance:.2f} mm, "
            f"{estimate.num_measurements} measurements of {len(points)} points"
        )
    return 0
