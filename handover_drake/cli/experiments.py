"""`handover experiments`: a campaign of handover trials and its tables (paper Sec. 4)."""

import argparse
import os
from pathlib import Path

from handover_drake.cli._common import checked_object
from handover_drake.errors import UserInputError

INITIAL_POSES = ("a", "b", "c", "d", "e", "f")


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "experiments",
        help="run handover trials into DIR/results.csv (resumable) and write DIR/tables.md",
    )
    parser.add_argument("--objects", nargs="+",
                        help="registered object names or object YAML files "
                             "(default: the paper's five)")
    parser.add_argument("--grasps", nargs="+", choices=["lateral", "top", "bottom", "auto"],
                        help="in-hand grasps: lateral, top, bottom (Table 3) or auto "
                             "(synthesized from the mesh); default each object's of Tables 1 "
                             "and 3, auto for an object YAML file")
    parser.add_argument("--initial-poses", nargs="+", choices=INITIAL_POSES, default=["a"],
                        help="initial poses of Table 5 (default: a)")
    parser.add_argument("--trials", type=int, default=20,
                        help="trials per condition (default: 20, the size of a published "
                             "campaign; the paper ran 10, too few to tell 90 %% from 100 %%)")
    parser.add_argument("--stabilization", choices=["on", "off", "both"],
                        help="grasp stabilization (on: Table 3, off: Table 1; default both, "
                             "with --faults on)")
    parser.add_argument("--faults", metavar="KIND[,KIND...]",
                        help="a fault campaign: each condition once per fault kind (tactile_"
                             "dropout, tactile_freeze, camera_empty, camera_black, "
                             "encoder_glitch, push, localization_offset, solve_failure, or all; "
                             "experiments.campaign.FAULT_PRESETS); results.csv gets an outcome "
                             "column (default --out: ./experiments/faults)")
    parser.add_argument("--workers", type=int, default=os.cpu_count() or 1,
                        help="trials run at once (default: the CPU count)")
    parser.add_argument("--backend", choices=["process", "ray"], default="process",
                        help="local processes, or a Ray cluster (default: process)")
    parser.add_argument("--address",
                        help="with --backend ray: an existing cluster (default: a local one)")
    parser.add_argument("--out", type=Path,
                        help="output directory (default: ./experiments, with --faults "
                             "./experiments/faults)")
    parser.add_argument("--scenario", help="scenario YAML every trial starts from "
                        "(default: handover_drake/experiments/realistic.scenario.yaml)")
    parser.add_argument("--grasp-model", type=Path, help="GMM of stable grasps (YAML)")
    parser.add_argument("--max-time", type=float,
                        help="simulated seconds at most per trial (default: the supervisor's "
                             "longest run, all retries included)")
    parser.add_argument("--seed", type=int, default=0,
                        help="base seed mixed into every trial's seed (default: 0); give each "
                             "published campaign a fresh one and name it beside its tables "
                             "(docs/results.md)")
    parser.add_argument("--report-only", action="store_true",
                        help="run nothing; rewrite the tables from DIR/results.csv")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from handover_drake.experiments.campaign import (
        PAPER_OBJECTS,
        CampaignSettings,
        parse_faults,
        read_results,
        run_campaign,
        trial_specs,
    )
    from handover_drake.experiments.report import write_report
    from handover_drake.scenario import load_scenario

    faults = parse_faults(args.faults) if args.faults is not None else []
    stabilization = args.stabilization or ("on" if faults else "both")
    if args.out is None:
        args.out = Path("experiments") / ("faults" if faults else "")
    if args.max_time is not None and not args.max_time > 0:
        raise UserInputError(f"--max-time must be positive, got {args.max_time}")
    if args.address and args.backend != "ray":
        raise UserInputError("--address needs --backend ray")
    if args.grasp_model is not None and not args.grasp_model.is_file():
        raise UserInputError(f"--grasp-model {args.grasp_model} does not exist")
    settings = CampaignSettings(max_time=args.max_time, base_seed=args.seed,
                                grasp_model=str(args.grasp_model or ""))
    if args.scenario:
        settings.scenario = args.scenario
    base = load_scenario(settings.scenario)
    objects = args.objects or list(PAPER_OBJECTS)
    specs = trial_specs(objects, args.grasps, args.initial_poses, args.trials,
                        stabilization, args.seed, faults)
    for grasp, pose in dict.fromkeys((spec.grasp, spec.initial_pose) for spec in specs):
        load_scenario(settings.scenario, grasp=grasp, initial_pose=pose)  # validates the pair
    for obj, grasp in dict.fromkeys((spec.object, spec.grasp) for spec in specs):
        checked_object(obj, base.hand, grasp, base.second_hand)
    if not args.report_only:
        summary = run_campaign(specs, args.out, settings, args.workers, args.backend,
                               args.address)
        print(f"{summary.ran} trials run, {summary.skipped} already in "
              f"{args.out / 'results.csv'}")
    rows = read_results(args.out)
    if not rows:
        raise UserInputError(f"{args.out / 'results.csv'} has no trials; run a campaign first")
    print(f"tables: {write_report(args.out, rows)}")
    return 0
