"""Collect stable grasps on the station and fit the grasp GMM (Sec. 3.1, Fig. 2).

Every object, at several sizes (the mesh scaled, the mass with the volume) and
distal joint angles, is grasped by the stabilizer without a GMM (alpha_o held
at its value when the approach ends) with the arm at rest. A grasp is a
demonstration when it is stable after `--settle` seconds: the object moves
less than 1 mm/s and 1 deg/s in the hand over the last 0.2 s, all three
fingertips touch, the stabilizer is in STABILIZE, and every finger joint is
at least 0.1 rad from its limits. The row [L1, L2, L3, alpha_o, distal angles]
(triangle edges of the contact points, Fig. 2-3) is kept; the mixture
(2 components, seed 0) is fitted and saved with the rows beside it:

    .venv/bin/python scripts/collect_grasp_demonstrations.py
"""

import argparse
import dataclasses
import math
import tempfile
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from handover_drake.apps.hold import build_hold, run_trial
from handover_drake.grasp.controllers import triangle_edges
from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
from handover_drake.grasp.stabilizer import GraspMode
from handover_drake.objects import load_object, registered_objects
from handover_drake.scenario import load_scenario
from handover_drake.station.hands import joint_names

LIMIT_MARGIN = 0.1


def scaled_object(name: str, scale: float, directory: Path) -> str:
    """The path of an object YAML: `name` with its mesh scaled by `scale`, mass by scale^3."""
    model = load_object(name)
    spec = dataclasses.replace(model.spec, name=f"{name}_x{scale:g}".replace(".", "_"),
                               mesh=str(model.mesh_path), mesh_scale=model.spec.mesh_scale * scale,
                               mass=model.spec.mass * scale**3)
    path = directory / f"{spec.name}.yaml"
    path.write_text(yaml_dump_typed(spec))
    return str(path)


def demonstration(object_path: str, distal: float, settle: float) -> np.ndarray | None:
    """One grasp at rest; its row if stable, else None."""
    scenario = load_scenario(object=object_path, distal_angle=distal)
    try:
        setup = build_hold(scenario, "handover", settle=settle + 1.0)
    except ValueError:  # a finger cannot reach the object
        return None
    times, X_HOs, error = run_trial(setup, settle, settle - 0.2)
    if error is not None or len(X_HOs) < 2 or setup.mode() != GraspMode.STABILIZE:
        return None
    a, b, dt = X_HOs[0], X_HOs[-1], times[-1] - times[0]
    if (np.linalg.norm(b.translation() - a.translation()) / dt > 0.001
            or (a.inverse() @ b).rotation().ToAngleAxis().angle() / dt > math.radians(1.0)
            or not np.all(setup.in_contact())):
        return None
    plant, side = setup.station.plant, scenario.first_hand
    context = plant.GetMyContextFromRoot(setup.simulator.get_context())
    for name in joint_names(side, "proximal") + joint_names(side, "distal"):
        joint = plant.GetJointByName(name)
        q = joint.get_angle(context)
        if not (joint.position_lower_limits()[0] + LIMIT_MARGIN < q
                < joint.position_upper_limits()[0] - LIMIT_MARGIN):
            return None
    tactile = setup.tactile.GetMyContextFromRoot(setup.simulator.get_context())
    points = setup.tactile.GetOutputPort("contact_points").Eval(tactile)
    stabilizer = setup.stabilizer.GetMyContextFromRoot(setup.simulator.get_context())
    alpha = setup.stabilizer.GetOutputPort("object_position").Eval(stabilizer)[0]
    distal_q = [plant.GetJointByName(n).get_angle(context) for n in joint_names(side, "distal")]
    return np.concatenate([triangle_edges(points), [alpha], distal_q])


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scales", type=float, nargs="+", default=[0.9, 1.0, 1.1])
    parser.add_argument("--distal", type=float, nargs="+", default=[0.1, 0.3, 0.5])
    parser.add_argument("--settle", type=float, default=1.5)
    parser.add_argument("--output", type=Path, default=DEFAULT_GMM)
    args = parser.parse_args()
    rows, tried = [], 0
    with tempfile.TemporaryDirectory() as directory:
        for name in registered_objects():
            for scale in args.scales:
                path = scaled_object(name, scale, Path(directory))
                for distal in args.distal:
                    tried += 1
                    row = demonstration(path, distal, args.settle)
                    print(f"{name} x{scale:g} distal {distal:g}: "
                          f"{'stable' if row is not None else 'rejected'}", flush=True)
                    if row is not None:
                        rows.append(row)
    data = np.array(rows)
    gmm = GraspGMM.fit(data, n_components=2, seed=0)
    gmm.save(args.output)
    np.savetxt(args.output.with_suffix(".demonstrations.csv"), data, delimiter=",",
               header="L1,L2,L3,alpha_o,theta_thumb,theta_index,theta_middle [m, rad]")
    print(f"{len(rows)} stable grasps of {tried}; wrote {args.output}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
