"""Import time of package modules, each in fresh interpreters: the best wall and CPU time
of N runs and which handover_drake modules (and heavy third-party packages) it loads.

    python scripts/bench_import.py handover_drake.station.builder handover_drake.scenario
    python scripts/bench_import.py --root /path/to/other/tree handover_drake.station.builder

--root imports the package from another checkout (e.g. an older commit exported with
`git archive`), for a before/after comparison on the same machine. The CPU time (user + system
of the importing process) depends less on the machine's load than the wall time.
"""

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

HEAVY = ("open3d", "trimesh", "scipy", "pydrake.multibody.inverse_kinematics", "pydrake.solvers")

PROBE = """
import json, sys, time
start, cpu = time.perf_counter(), time.process_time()
import {module}
seconds, cpu = time.perf_counter() - start, time.process_time() - cpu
print(json.dumps({{
    "seconds": seconds,
    "cpu_seconds": cpu,
    "package": sorted(m for m in sys.modules if m.startswith("handover_drake")),
    "heavy": [h for h in {heavy!r} if h in sys.modules],
}}))
"""


def measure(module: str, root: Path, runs: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(root))
    probe = PROBE.format(module=module, heavy=HEAVY)
    results = [
        json.loads(subprocess.run([sys.executable, "-c", probe], env=env, cwd=root,
                                  check=True, capture_output=True, text=True).stdout)
        for _ in range(runs)
    ]
    best = min(results, key=lambda r: r["cpu_seconds"])
    return {"module": module, "best_seconds": round(min(r["seconds"] for r in results), 3),
            "best_cpu_seconds": round(best["cpu_seconds"], 3),
            "package_modules": len(best["package"]), "heavy": best["heavy"],
            "loads": best["package"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("modules", nargs="+")
    parser.add_argument("--root", type=Path, default=Path(__file__).resolve().parent.parent)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--json", action="store_true", help="print the full result as JSON")
    args = parser.parse_args()
    rows = [measure(m, args.root.resolve(), args.runs) for m in args.modules]
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(f"| module | wall, best of {args.runs} (s) | CPU, best of {args.runs} (s) "
          "| handover_drake modules loaded | heavy packages loaded |")
    print("|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['module']} | {r['best_seconds']} | {r['best_cpu_seconds']} | "
              f"{r['package_modules']} | {', '.join(r['heavy']) or '-'} |")


if __name__ == "__main__":
    main()
