"""Two campaigns on the same trial seeds compared trial by trial (a paired comparison).

Each `handover experiments` trial is seeded by its object, grasp, initial pose, trial index and
base seed, so two campaigns with the same base seed draw the same noise trial for trial and
differ only by their code or settings. Prints a markdown table per cell (successes with Wilson
95 % intervals, and the trials the second campaign won and lost), the failure reasons of
each, the changed trials, and the two-sided sign test of the wins against the losses.

Usage: python scripts/paired_campaigns.py OLD/results.csv NEW/results.csv
       [--names old new]
Bad input (a missing file, no trial in common): one line on stderr, exit 2.
"""

import argparse
import csv
import sys
from collections import Counter
from pathlib import Path

from handover_drake.experiments.stats import sign_test, wilson_interval

KEY = ("object", "grasp", "initial_pose", "stabilization", "trial", "seed")


def read(path: Path) -> dict[tuple, dict]:
    """The campaign's rows by trial key."""
    with path.open(newline="") as file:
        return {tuple(row[k] for k in KEY): row for row in csv.DictReader(file)}


def rate(successes: int, trials: int) -> str:
    low, high = wilson_interval(successes, trials)
    return f"{successes}/{trials} ({100 * low:.0f}-{100 * high:.0f} %)"


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("old", type=Path)
    parser.add_argument("new", type=Path)
    parser.add_argument("--names", nargs=2, default=("old", "new"))
    args = parser.parse_args()
    try:
        old, new = read(args.old), read(args.new)
    except (OSError, KeyError) as error:
        print(f"paired_campaigns: cannot read a campaign's results.csv: {error}", file=sys.stderr)
        return 2
    keys = sorted(old.keys() & new.keys(), key=lambda k: (k[0], k[1], k[2], int(k[4])))
    if not keys:
        print("paired_campaigns: the two campaigns have no trial in common (same base seed?)",
              file=sys.stderr)
        return 2
    a, b = args.names
    cells: dict[tuple, list] = {}
    for key in keys:
        cells.setdefault(key[:3], []).append(key)
    print(f"| object | grasp | pose | {a} | {b} | won | lost |")
    print("|---|---|---|---|---|---|---|")
    total = Counter()
    for cell, members in cells.items():
        s_old = sum(old[k]["success"] == "1" for k in members)
        s_new = sum(new[k]["success"] == "1" for k in members)
        won = sum(old[k]["success"] == "0" and new[k]["success"] == "1" for k in members)
        lost = sum(old[k]["success"] == "1" and new[k]["success"] == "0" for k in members)
        total.update(old=s_old, new=s_new, won=won, lost=lost, trials=len(members))
        print(f"| {cell[0]} | {cell[1]} | {cell[2]} | {rate(s_old, len(members))} | "
              f"{rate(s_new, len(members))} | {won} | {lost} |")
    print(f"| **all** | | | {rate(total['old'], total['trials'])} | "
          f"{rate(total['new'], total['trials'])} | {total['won']} | {total['lost']} |")
    print(f"\nwon {total['won']}, lost {total['lost']}: two-sided sign test "
          f"p = {sign_test(total['won'], total['lost']):.3g}\n")
    for name, rows in ((a, old), (b, new)):
        reasons = Counter(rows[k]["failure_reason"] for k in keys if rows[k]["success"] == "0")
        print(f"{name} failures: " + (", ".join(f"{r} {n}" for r, n in reasons.most_common())
                                      or "none"))
    print("\n| object | grasp | trial | seed | " + a + " | " + b + " |")
    print("|---|---|---|---|---|---|")
    for key in keys:
        if old[key]["success"] != new[key]["success"]:
            outcome = [("succeeded" if rows[key]["success"] == "1"
                        else rows[key]["failure_reason"]) for rows in (old, new)]
            print(f"| {key[0]} | {key[1]} | {key[4]} | {key[5]} | {outcome[0]} | {outcome[1]} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
