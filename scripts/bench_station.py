"""Real-time factor of the station holding an object, old code and new side by side (issues 2, 21).

For each object: build the station, close the first hand on the object with the simple
finger closing of `handover sim`, simulate --duration seconds and time the simulator's
AdvanceTo (build excluded) twice: in wall time, which other work on the machine inflates,
and in the process's CPU time, which it inflates much less. The real-time factors are the
simulated seconds over each. Each run is its own process from a source tree with its own
PYTHONPATH; with --old TREE (e.g. `git worktree add --detach /tmp/rtf_old main`) the old
tree's and this tree's runs alternate, so both see the same machine load. Prints a markdown
table per run, a summary of the medians, and writes both to --out.

    PYTHONPATH=$PWD .venv/bin/python scripts/bench_station.py --old /tmp/rtf_old --reps 3

--callgrind OBJECT runs one hold of OBJECT in this process for a count of instructions,
which the machine's load does not change: under callgrind with the instrumentation off, it
switches it on for the last --window seconds of AdvanceTo only and dumps them ("totals:"):

    PYTHONPATH=$PWD valgrind --tool=callgrind --instr-atstart=no --callgrind-out-file=cg.%p \
        .venv/bin/python scripts/bench_station.py --callgrind little_cup --duration 0.6
    grep totals: cg.*.1
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parents[1]


def _callgrind(*args: str) -> None:
    """Send a command to the callgrind that runs this process."""
    subprocess.run(["callgrind_control", *args, str(os.getpid())], check=True,
                   capture_output=True)


def hold(name: str, duration: float, window: float = 0.0) -> dict:
    """Simulate the station holding `name` for `duration` s with whatever handover_drake is on
    the path; the wall and process CPU seconds of its AdvanceTo and the in-hand motion. With
    `window` > 0 (s), callgrind instruments only the last `window` seconds of AdvanceTo."""
    from pydrake.systems.analysis import Simulator

    from handover_drake.scenario import load_scenario
    from handover_drake.station import sim

    cpu: list[float] = []

    class TimedSimulator(Simulator):
        """A Simulator whose AdvanceTo also records its process CPU seconds."""

        def AdvanceTo(self, boundary_time: float):  # noqa: N802 (Drake's name)
            start = time.process_time()
            if window > 0:
                super().AdvanceTo(boundary_time - window)
                _callgrind("--zero")
                _callgrind("--instr=on")
            status = super().AdvanceTo(boundary_time)
            if window > 0:
                _callgrind("--instr=off")
                _callgrind(f"--dump={name}")
            cpu.append(time.process_time() - start)
            return status

    sim.Simulator = TimedSimulator
    result = sim.simulate_station(load_scenario(object=name), duration)
    return {"object": name, "wall": result.wall_seconds, "cpu": sum(cpu),
            "moved_mm": result.displacement_mm, "rotation_deg": result.rotation_deg,
            "held": not result.fell}


def run(tree: Path, name: str, duration: float) -> dict:
    """One hold in its own process, from the source tree `tree`."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    done = subprocess.run(
        [sys.executable, str(Path(__file__).resolve()), "--worker", name,
         "--duration", str(duration)],
        cwd=tree, env=env, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: {name}: {done.stderr.strip().splitlines()[-1:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0)
    parser.add_argument("--old", type=Path, help="source tree of the old code (omit: new only)")
    parser.add_argument("--reps", type=int, default=1, help="runs per tree and object")
    parser.add_argument("--objects", nargs="+", help="objects (default: every registered one)")
    parser.add_argument("--out", type=Path, default=Path("out/bench_station.md"))
    parser.add_argument("--callgrind", metavar="OBJECT",
                        help="one hold under callgrind, instrumenting its last --window s")
    parser.add_argument("--window", type=float, default=0.1)
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.worker or args.callgrind:
        window = args.window if args.callgrind else 0.0
        print(json.dumps(hold(args.worker or args.callgrind, args.duration, window)))
        return
    if args.objects is None:
        from handover_drake.objects import registered_objects

        args.objects = registered_objects()
    trees = ([("old", args.old.resolve())] if args.old else []) + [("new", HERE)]
    rows = [
        f"Station real-time factor, {args.duration:g} s simulated with the object held "
        f"(left hand, lateral grasp, 2 ms SAP, default contact model, {os.cpu_count()} cores, "
        f"load average {os.getloadavg()[0]:.1f} at the start)",
        "",
        "| code | object | wall (s) | real-time factor | CPU (s) | real-time factor (CPU) | "
        "moved in hand (mm) | rotated (deg) | held |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    results: dict[tuple[str, str], list[dict]] = {}
    for _ in range(args.reps):
        for name in args.objects:
            for code, tree in trees:
                r = run(tree, name, args.duration)
                results.setdefault((code, name), []).append(r)
                rows.append(
                    f"| {code} | {name} | {r['wall']:.2f} | {args.duration / r['wall']:.2f} | "
                    f"{r['cpu']:.2f} | {args.duration / r['cpu']:.2f} | {r['moved_mm']:.2f} | "
                    f"{r['rotation_deg']:.2f} | {'yes' if r['held'] else 'no'} |")
                print(rows[-1], flush=True)
    rows += [
        "", f"Medians over {args.reps} run(s) each; load average {os.getloadavg()[0]:.1f} at "
        "the end", "",
        "| object | " + " | ".join(f"{code} RTF (CPU)" for code, _ in trees) + " | "
        + " | ".join(f"{code} moved (mm)" for code, _ in trees) + " |",
        "|---|" + "---|" * 2 * len(trees),
    ]
    for name in args.objects:
        runs = [results[(code, name)] for code, _ in trees]
        rtf = [args.duration / statistics.median(r["cpu"] for r in rs) for rs in runs]
        moved = [statistics.median(r["moved_mm"] for r in rs) for rs in runs]
        rows.append(f"| {name} | " + " | ".join(f"{v:.2f}" for v in rtf) + " | "
                    + " | ".join(f"{v:.2f}" for v in moved) + " |")
    table = "\n".join(rows) + "\n"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(table)
    print(table)


if __name__ == "__main__":
    main()
