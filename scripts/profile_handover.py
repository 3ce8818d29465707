"""Profile a CLI command (default: the default `handover run`) with cProfile.

Runs `handover_drake.cli.main(ARGS)` in this process under cProfile, then prints the
--top entries sorted by cumulative time (and, with --tottime, by own time), so anyone
can see where the wall time goes. Imports are profiled too (the CLI imports lazily).

    PYTHONPATH=$PWD .venv/bin/python scripts/profile_handover.py [--top 40] [-- hold ...]
"""

import argparse
import cProfile
import io
import pstats
import sys
import time


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--top", type=int, default=40, help="entries to print (default 40)")
    parser.add_argument("--tottime", action="store_true",
                        help="also print the top entries by own (internal) time")
    parser.add_argument("--out", help="also dump the raw profile to this file (pstats format)")
    parser.add_argument("command", nargs="*", default=["run"],
                        help="CLI arguments after `handover` (default: run)")
    args = parser.parse_args()
    profiler = cProfile.Profile()
    start = time.perf_counter()
    profiler.enable()
    try:
        from handover_drake.cli import main as cli_main

        code = cli_main(args.command)
    except SystemExit as exit_:
        code = exit_.code
    finally:
        profiler.disable()
    wall = time.perf_counter() - start
    stream = io.StringIO()
    stats = pstats.Stats(profiler, stream=stream)
    stats.sort_stats("cumulative").print_stats(args.top)
    if args.tottime:
        stats.sort_stats("tottime").print_stats(args.top)
    if args.out:
        stats.dump_stats(args.out)
    print(stream.getvalue())
    print(f"handover {' '.join(args.command)}: exit {code}, {wall:.1f} s wall under the profiler")
    return 0


if __name__ == "__main__":
    sys.exit(main())
