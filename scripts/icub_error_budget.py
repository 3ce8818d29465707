"""The icub noise profile's error budget, measured: the stereo depth error against depth, the
calibration error's displacement of a point in front of the camera, and the hand position
error that the per-arm joint offsets give on the iCub arm at the station's home postures.

Usage: python scripts/icub_error_budget.py [--trials N] [--scenario PATH]
Prints markdown tables (docs/results.md, "## The icub noise profile")."""

import argparse

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from handover_drake.scenario import load_scenario
from handover_drake.station.builder import HOME_ARM
from handover_drake.station.icub import (
    IcubConfig,
    add_icub,
    arm_joints,
    controlled_joints,
    hand_frame,
)
from handover_drake.station.noise import draw_noise, noisy_depth

DEFAULT = "handover_drake/experiments/icub.scenario.yaml"


def hand_errors(scenario, trials: int) -> dict[tuple[str, str], np.ndarray]:
    """|p_WH(encoder reading) - p_WH(true angles)| (m) over `trials` seeds, per arm and role."""
    plant = MultibodyPlant(0.0)
    icub = add_icub(plant, IcubConfig())
    plant.Finalize()
    context = plant.CreateDefaultContext()
    joints = controlled_joints()
    out = {}
    for side in ("left", "right"):
        frame = plant.GetFrameByName(hand_frame(side), icub)
        index = [joints.index(name) for name in arm_joints(side)]
        for role, q_home in HOME_ARM.items():
            errors = []
            for seed in range(trials):
                offsets = draw_noise(scenario.noise, seed, joints).encoder_offsets[index]
                p = []
                for q in (np.asarray(q_home), np.asarray(q_home) - offsets):
                    for name, angle in zip(arm_joints(side), q, strict=True):
                        plant.GetJointByName(name, icub).set_angle(context, float(angle))
                    p.append(frame.CalcPoseInWorld(context).translation())
                errors.append(np.linalg.norm(p[0] - p[1]))
            out[(side, role)] = np.asarray(errors)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--trials", type=int, default=500)
    parser.add_argument("--scenario", default=DEFAULT)
    args = parser.parse_args()
    scenario = load_scenario(args.scenario)
    noise = scenario.noise
    rng = np.random.default_rng(0)

    print("| depth z (m) | predicted std c z^2 (mm) | measured std (mm) |")
    print("|---|---|---|")
    for z in (0.3, 0.35, 0.4, 0.5):
        flat = np.full((240, 320), z, dtype=np.float32)
        errors = np.concatenate([(noisy_depth(flat, noise, rng) - z).ravel() for _ in range(5)])
        predicted = np.hypot(noise.depth_std_per_z2, noise.depth_warp_per_z2) * z**2
        print(f"| {z:.2f} | {1e3 * predicted:.2f} | {1e3 * errors.std():.2f} |")

    seeds = range(args.trials)
    draws = [draw_noise(noise, seed, controlled_joints()).X_CCb for seed in seeds]
    t = np.array([np.linalg.norm(X.translation()) for X in draws])
    angle = np.degrees([X.rotation().ToAngleAxis().angle() for X in draws])
    p_C = np.array([0.0, 0.0, 0.35])
    moved = np.array([np.linalg.norm(X.multiply(p_C) - p_C) for X in draws])
    print()
    print("| calibration error | 10 % | median | 90 % |")
    print("|---|---|---|---|")
    for name, values in (("translation (mm)", 1e3 * t), ("rotation (deg)", angle),
                         ("a point 0.35 m ahead moves (mm)", 1e3 * moved)):
        q = np.percentile(values, [10, 50, 90])
        print(f"| {name} | {q[0]:.1f} | {q[1]:.1f} | {q[2]:.1f} |")

    print()
    print("| arm | home posture | RMS hand error (mm) | median (mm) | 90 % (mm) |")
    print("|---|---|---|---|---|")
    for (side, role), e in hand_errors(scenario, args.trials).items():
        print(f"| {side} | {role} hand | {1e3 * np.sqrt(np.mean(e**2)):.1f} | "
              f"{1e3 * np.median(e):.1f} | {1e3 * np.percentile(e, 90):.1f} |")


if __name__ == "__main__":
    main()
