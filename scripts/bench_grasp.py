"""Bench of the stable grasp (Sec. 3.1): every object through the handover motion, over seeds,
stabilization on vs off. Prints a markdown table.

Each trial shifts the object's start in the hand by a seeded uniform draw of up to
--jitter (default 2 mm) per hand axis. A trial is held only with status "held" (no fall,
all fingertips on the object, the object still in the hand at the end); falls, unstable
grasps and contact-solver failures are counted as such.

    .venv/bin/python scripts/bench_grasp.py --seeds 3 [--stabilization on] [--objects ...]
        [--scenario FILE]

--scenario starts every trial from that scenario file (default: the default scenario), so
that controller or hand settings can be compared on the same trials. --grasp-model steers
alpha_o with that GMM, as `handover run` and the campaigns do (default: none, alpha_o held
at its first value); `--grasp-model default` is models/grasp/grasp_gmm.yaml.
"""

import argparse
import statistics

from handover_drake.apps.hold import hold_object
from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
from handover_drake.objects import registered_objects
from handover_drake.scenario import load_scenario


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--motion", choices=["handover", "shake"], default="handover")
    parser.add_argument("--jitter", type=float, default=0.002, help="start offset bound [m]")
    parser.add_argument("--objects", nargs="*", default=None)
    parser.add_argument("--stabilization", choices=["on", "off", "both"], default="both")
    parser.add_argument("--scenario", default=None, help="scenario YAML (default: the default)")
    parser.add_argument("--grasp-model", default=None,
                        help="GMM YAML steering alpha_o, or 'default' (default: none)")
    args = parser.parse_args()
    gmm = None if args.grasp_model is None else GraspGMM.load(
        DEFAULT_GMM if args.grasp_model == "default" else args.grasp_model)
    objects = args.objects or registered_objects()
    rows = ["| object | stabilization | held | fell | unstable | failed | "
            "median slip of held [mm] | max slip of held [mm] | median rotation of held [deg] | "
            "max rotation of held [deg] |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for name in objects:
        for stabilization in {"on": (True,), "off": (False,), "both": (True, False)}[
                args.stabilization]:
            results = [hold_object(load_scenario(args.scenario, object=name, seed=seed,
                                                 stabilization=stabilization),
                                   args.motion, gmm=gmm, jitter=args.jitter)
                       for seed in range(args.seeds)]
            count = {s: sum(r.status == s for r in results)
                     for s in ("held", "fell", "unstable", "failed")}
            held = [r for r in results if r.status == "held"]
            slip = [r.displacement_mm for r in held]
            rotation = [r.rotation_deg for r in held]
            cells = (f"{statistics.median(slip):.2f} | {max(slip):.2f} | "
                     f"{statistics.median(rotation):.2f} | {max(rotation):.2f}") if held \
                else "- | - | - | -"
            n = len(results)
            rows.append(f"| {name} | {'on' if stabilization else 'off'} | {count['held']}/{n} | "
                        f"{count['fell']}/{n} | {count['unstable']}/{n} | {count['failed']}/{n} | "
                        f"{cells} |")
            print(rows[-1], flush=True)
    print(f"\n{args.motion} motion, {args.seeds} seeds, start jitter {1000 * args.jitter:g} mm, "
          f"scenario {args.scenario or 'default'}, GMM {args.grasp_model or 'none'}\n")
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
