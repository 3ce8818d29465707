"""Real-time factor of the default handover, old code and new side by side (issues 7, 21).

Each trial is one `handover run --json` process (default scenario unless --objects/--first-hand
/--initial-pose say otherwise) run from a source tree with its own PYTHONPATH; with --old TREE
(e.g. a `git worktree add /tmp/rt_old main` checkout) the old tree's and this tree's trials
alternate, so both see the same machine load. Per trial: the simulated time, the run's own wall
time from the first step to the end of the check (build excluded; perception, localization and
pose selection included), its real-time factor, the whole process's wall time (imports and
build included) and the process's CPU time (user + system: what the run cost, whatever else
shares the machine). Prints a markdown table and writes it to --out.

    .venv/bin/python scripts/bench_handover.py --old /tmp/rt_old --reps 2
"""

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def trial(tree: Path, args: list[str]) -> dict:
    """One `handover run --json` from `tree`; its result plus process wall and CPU seconds."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "handover_drake.cli", "run", "--json", *args],
                          cwd=tree, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    try:  # older code may print solver lines before its JSON
        result, _ = json.JSONDecoder().raw_decode(done.stdout[done.stdout.index("{"):])
    except (ValueError, json.JSONDecodeError):
        result = {"success": False, "failure_reason": done.stderr.strip().splitlines()[-1:],
                  "simulated_seconds": 0.0, "wall_seconds": float("nan"),
                  "real_time_factor": 0.0}
    return dict(result, process_wall=wall, process_cpu=cpu)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", type=Path, help="source tree of the old code (omit: new only)")
    parser.add_argument("--reps", type=int, default=1, help="trials per tree and case")
    parser.add_argument("--objects", nargs="+", default=[None],
                        help="objects (default: the default scenario's)")
    parser.add_argument("--first-hand", choices=["left", "right"])
    parser.add_argument("--initial-pose", choices=list("abcdef"))
    parser.add_argument("--out", type=Path, default=Path("out/bench_handover.md"))
    args = parser.parse_args()
    trees = ([("old", args.old.resolve())] if args.old else []) + [("new", HERE)]
    rows = [
        f"`handover run` per source tree, {os.cpu_count()} cores "
        f"(load average {os.getloadavg()[0]:.1f} at start)",
        "",
        "| code | object | first hand | success | simulated (s) | run wall (s) | "
        "real-time factor | process wall (s) | process CPU (s) | sim s per CPU s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    summary: dict[str, list[dict]] = {name: [] for name, _ in trees}
    for obj in args.objects:
        extra = [] if obj is None else ["--object", obj]
        if args.first_hand:
            extra += ["--first-hand", args.first_hand]
        if args.initial_pose:
            extra += ["--initial-pose", args.initial_pose]
        for _ in range(args.reps):
            for name, tree in trees:
                r = trial(tree, extra)
                summary[name].append(r)
                sim = r["simulated_seconds"]
                rows.append(
                    f"| {name} | {r.get('object', obj)} | {r.get('first_hand', '-')} | "
                    f"{'yes' if r['success'] else 'no: ' + str(r['failure_reason'])} | "
                    f"{sim:.1f} | {r['wall_seconds']:.1f} | {r['real_time_factor']:.2f} | "
                    f"{r['process_wall']:.1f} | {r['process_cpu']:.1f} | "
                    f"{sim / r['process_cpu']:.2f} |")
                print(rows[-1], flush=True)
    rows += ["", "| code | trials | succeeded | median real-time factor | "
             "median process CPU (s) | median sim s per CPU s |", "|---|---|---|---|---|---|"]
    for name, results in summary.items():
        rows.append(
            f"| {name} | {len(results)} | {sum(r['success'] for r in results)} | "
            f"{statistics.median(r['real_time_factor'] for r in results):.2f} | "
            f"{statistics.median(r['process_cpu'] for r in results):.1f} | "
            f"{statistics.median(r['simulated_seconds'] / r['process_cpu'] for r in results):.2f}"
            " |")
    table = "\n".join(rows) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table)
    print(table)


if __name__ == "__main__":
    main()
