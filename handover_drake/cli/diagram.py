"""`handover diagram`: render the station or the whole handover Diagram through Graphviz."""

import argparse
import shutil
import subprocess
from pathlib import Path

from handover_drake.cli._common import add_scenario_options, scenario_from
from handover_drake.errors import UserInputError


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser("diagram", help="render the station or handover Diagram as SVG")
    add_scenario_options(parser)
    parser.add_argument("--what", choices=["station", "handover"], default="station",
                        help="the station alone or the whole pipeline (default: station)")
    parser.add_argument("--out", type=Path, help="SVG path (default: diagrams/<what>.svg)")
    parser.add_argument("--depth", type=int, default=1, help="Graphviz nesting depth")
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    if args.out is None:
        args.out = Path("diagrams") / f"{args.what}.svg"
    if args.out.suffix != ".svg":
        raise UserInputError(f"--out {args.out}: give a .svg path")
    dot = shutil.which("dot")
    if dot is None:
        raise UserInputError("Graphviz 'dot' not found; install the Debian package graphviz")
    scenario = scenario_from(args)
    if args.what == "station":
        from handover_drake.station.builder import build_station

        diagram = build_station(scenario).diagram
    else:
        from handover_drake.handover.pipeline import build_handover

        diagram = build_handover(scenario).diagram
    graph = diagram.GetGraphvizString(max_depth=args.depth)
    svg = subprocess.run([dot, "-Tsvg"], input=graph, capture_output=True, text=True, check=True)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(svg.stdout)
    print(f"wrote {args.out}")
    return 0
