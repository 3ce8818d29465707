"""The icub profile with each closed-loop correction of the second hand on and off (issue 22).

Each trial is one `handover run` of handover_drake/experiments/icub.scenario.yaml, with
stabilization, on the campaign's trial seeds (TrialSpec.seed of object, grasp, pose a, trial
index and --base-seed), once per condition: the same seed draws the same noise in every
condition, so the conditions are paired. Conditions: "none" (the scenario's corrections as
they are: no look, the guarded approach on) and "look"
(supervisor.corrections.second_hand_look) and "look_translation" (the same with
first_registration.rotation off: translations only), "tactile"
(supervisor.corrections.tactile_second_grasp) and "look+tactile" (both); "no_guard" (the
guarded approach off) and "near_registration" (the camera's hand registration with its
defaults, as on the realistic profile: a translation within 2 cm instead of the icub
profile's rigid fit reaching 8 cm). The look's measured
offset is compared with the truth: where the encoders' kinematics put the second hand
relative to the first at the look, minus where the true joint angles (reading minus the
drawn offsets) put it, in H1, scored here only, never used by the run.

Usage: python scripts/icub_ablation.py [--objects ...] [--grasp G|paper] [--trials N]
       [--first-trial K]
       [--base-seed S] [--conditions none look ...] [--scenario YAML] [--max-time S]
       --out DIR
Runs sequentially (one simulation at a time), appends one JSON line per run to
DIR/runs.jsonl (a rerun skips what is there) and prints markdown tables with Wilson 95 %
intervals, then the looks' errors against the truth (docs/results.md, "The icub ablation,
a sample")."""

import argparse
import dataclasses
import json
from pathlib import Path

import numpy as np
from pydrake.multibody.plant import MultibodyPlant

from handover_drake.experiments.campaign import PAPER_GRASPS, TrialSpec
from handover_drake.experiments.stats import wilson_interval
from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
from handover_drake.handover.pipeline import run_handover
from handover_drake.perception.config import HandRegistrationConfig
from handover_drake.scenario import Scenario, load_scenario
from handover_drake.station.icub import IcubConfig, add_icub, controlled_joints, hand_frame
from handover_drake.station.noise import draw_noise

SCENARIO = Path(__file__).resolve().parent.parent / "handover_drake/experiments/icub.scenario.yaml"
LOOK = "supervisor.corrections.second_hand_look"
CONDITIONS = {"none": {}, "look": {LOOK: True},
              "look_translation": {
                  LOOK: True, "supervisor.corrections.first_registration.rotation": False},
              "tactile": {"supervisor.corrections.tactile_second_grasp": True},
              "look+tactile": {LOOK: True, "supervisor.corrections.tactile_second_grasp": True},
              "no_guard": {"supervisor.corrections.guarded_approach": False},
              "near_registration": {"perception.registration": HandRegistrationConfig()}}
"""Each condition's changes to the scenario (field paths, a dot into a nested field)."""


def replaced(config: object, overrides: dict) -> object:
    """The dataclass `config` with the `overrides` (field name: value; "a.b" for the field b
    of the field a)."""
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        value = replaced(getattr(config, head), {rest: value}) if rest else value
        config = dataclasses.replace(config, **{head: value})
    return config


def scenario_for(spec: TrialSpec, condition: str, path: Path) -> Scenario:
    scenario = load_scenario(path, object=spec.object, grasp=spec.grasp,
                             initial_pose=spec.initial_pose, stabilization=True,
                             seed=spec.seed)
    return replaced(scenario, CONDITIONS[condition])


def true_offset(scenario: Scenario, q_look: np.ndarray) -> np.ndarray:
    """p_H1H2 by the encoders' model minus p_H1H2 at the true angles (m, in H1), at q_look."""
    plant = MultibodyPlant(0.0)
    icub = add_icub(plant, IcubConfig())
    plant.Finalize()
    context = plant.CreateDefaultContext()
    joints = controlled_joints()
    offsets = draw_noise(scenario.noise, scenario.seed, joints).encoder_offsets
    frames = [plant.GetFrameByName(hand_frame(side), icub)
              for side in (scenario.first_hand, scenario.second_hand)]
    p = []
    for q in (q_look, q_look - offsets):
        for name, angle in zip(joints, q, strict=True):
            plant.GetJointByName(name, icub).set_angle(context, float(angle))
        p.append(frames[1].CalcPose(context, frames[0]).translation())
    return p[0] - p[1]


def grasp_row(closing: dict) -> dict:
    """One second grasp as it started to close (HandoverResult.second_grasps), in mm."""
    row = {"error_mm": round(1000 * closing["error"], 2),
           "offset_mm": [round(1000 * (a - b), 2)
                         for a, b in zip(closing["true"], closing["planned"], strict=True)]}
    touch = closing["tactile_second_grasp"]
    if touch is not None:
        row |= {"contact": touch["contact"],
                "touch_offset_mm": [round(1000 * x, 2) for x in touch.get("offset", ())],
                "outside_mm": touch.get("outside_mm"), "touched": touch.get("touched")}
    return row


def run(spec: TrialSpec, condition: str, gmm: GraspGMM | None, path: Path,
        max_time: float | None) -> dict:
    scenario = scenario_for(spec, condition, path)
    result = run_handover(scenario, gmm=gmm, max_time=max_time)
    row = {"object": spec.object, "grasp": spec.grasp, "trial": spec.trial,
           "seed": spec.seed, "condition": condition, "success": result.success,
           "failure_reason": result.failure_reason,
           "localization_error": result.localization_error,
           "retries": len(result.retries), "retry_reasons": [r for _, r in result.retries],
           "wall_seconds": result.wall_seconds}
    row["second_grasps"] = [grasp_row(closing) for closing in result.second_grasps]
    look = result.second_hand_look
    if look is not None:
        truth = true_offset(scenario, np.asarray(look["q_look"]))
        row |= {"look_ok": look["ok"], "look_reason": look["reason"],
                "look_offset_mm": [round(1000 * x, 2) for x in look["offset"]],
                "true_offset_mm": [round(1000 * x, 2) for x in truth],
                "look_error_mm": round(1000 * float(np.linalg.norm(
                    np.asarray(look["offset"]) - truth)), 2) if look["ok"] else None,
                "look_inliers": look["inliers"],
                "first_shift_mm": [round(1000 * x, 2) for x in look["first_shift"]],
                "first_rotation_deg": round(look["first_rotation_deg"], 2)}
    return row


def table(rows: list[dict]) -> str:
    lines = ["| condition | object | succeeded | rate (Wilson 95 %) | failures |",
             "|---|---|---|---|---|"]
    keys = sorted({(r["condition"], r["object"]) for r in rows})
    for condition, obj in keys + sorted({(r["condition"], "all") for r in rows}):
        cell = [r for r in rows if r["condition"] == condition and obj in ("all", r["object"])]
        k, n = sum(r["success"] for r in cell), len(cell)
        low, high = wilson_interval(k, n)
        failures = "; ".join(sorted({r["failure_reason"] for r in cell if not r["success"]}))
        lines.append(f"| {condition} | {obj} | {k}/{n} | {100 * k / n:.0f} % "
                     f"({100 * low:.0f}-{100 * high:.0f} %) | {failures or '-'} |")
    return "\n".join(lines)


def look_table(rows: list[dict]) -> str:
    """How far each condition's looks were from the truth (the last look of each run)."""
    lines = ["| condition | looks (fitted / taken) | true offset, median (mm) | "
             "look error, median (max) (mm) | error < true offset |", "|---|---|---|---|---|"]
    for condition in sorted({r["condition"] for r in rows if "look_ok" in r}):
        looks = [r for r in rows if r["condition"] == condition and "look_ok" in r]
        fitted = [r for r in looks if r["look_ok"]]
        true = [float(np.linalg.norm(r["true_offset_mm"])) for r in looks]
        errors = [r["look_error_mm"] for r in fitted]
        better = sum(e < float(np.linalg.norm(r["true_offset_mm"]))
                     for e, r in zip(errors, fitted, strict=True))
        spread = f"{np.median(errors):.1f} ({max(errors):.1f})" if errors else "-"
        lines.append(f"| {condition} | {len(fitted)} / {len(looks)} | {np.median(true):.1f} | "
                     f"{spread} | {better} of {len(fitted)} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=["sugar_box", "little_cup"])
    parser.add_argument("--grasp", default="lateral",
                        help="the in-hand grasp, or 'paper': each object's Table 3 grasps")
    parser.add_argument("--trials", type=int, default=2)
    parser.add_argument("--first-trial", type=int, default=0)
    parser.add_argument("--base-seed", type=int, default=22)
    parser.add_argument("--conditions", nargs="+", choices=sorted(CONDITIONS),
                        default=list(CONDITIONS))
    parser.add_argument("--scenario", type=Path, default=SCENARIO)
    parser.add_argument("--max-time", type=float, default=None,
                        help="simulated s per run (default: the supervisor's longest run); "
                             "about 8 s ends the runs after the first look")
    parser.add_argument("--out", type=Path, required=True)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "runs.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines()] if path.exists() else []
    done = {(r["object"], r["grasp"], r["trial"], r["condition"]) for r in rows}
    gmm = GraspGMM.load(DEFAULT_GMM) if DEFAULT_GMM.is_file() else None
    cells = [(obj, grasp) for obj in args.objects
             for grasp in (PAPER_GRASPS.get(obj, ("lateral",)) if args.grasp == "paper"
                           else (args.grasp,))]
    for trial in range(args.first_trial, args.first_trial + args.trials):
        for obj, grasp in cells:
            spec = TrialSpec(obj, grasp, "a", True, trial, args.base_seed)
            for condition in args.conditions:
                if (obj, grasp, trial, condition) in done:
                    continue
                row = run(spec, condition, gmm, args.scenario, args.max_time)
                print(json.dumps(row), flush=True)
                rows.append(row)
                with path.open("a") as stream:
                    stream.write(json.dumps(row) + "\n")
    print(table(rows))
    print()
    print(look_table(rows))


if __name__ == "__main__":
    main()
