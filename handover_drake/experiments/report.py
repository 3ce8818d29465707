"""DIR/tables.md and PNG plots of a campaign's results.csv, beside the paper's numbers.

Our Tables 1 (success without stabilization), 2 (pose selection time), 3 (success with
stabilization), 4 (failure causes) and 5 (success over the initial poses (a)-(f)) of Sec. 4,
each with the paper's column. Tables 1, 3 and 4 count the trials of initial tilt 0 ((a) or
(d)): the paper's Table 3 lateral rows are its Table 5 (a) and (d). Table 5 counts the
lateral trials with stabilization, matching a paper pose to ours by its tilt (d-f are a-c's
tilts, station.config.INITIAL_POSES).
"""

import collections
import statistics
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402 - after choosing the file backend

from handover_drake.experiments.campaign import PAPER_GRASPS, PAPER_OBJECTS  # noqa: E402
from handover_drake.experiments.classifier import CAUSES, OUTCOMES  # noqa: E402
from handover_drake.experiments.stats import wilson_interval  # noqa: E402
from handover_drake.station.config import INITIAL_POSES  # noqa: E402

NAMES = {
    "sugar_box": "Sugar box",
    "chocolate_pudding_box": "Chocolate box",
    "mustard_bottle": "Mustard box",
    "chips_can": "Chips tube",
    "little_cup": "Little cup",
}
"""The paper's names of the objects."""
PAPER_TABLE1 = {
    ("sugar_box", "lateral"): 0.5, ("sugar_box", "top"): 0.5,
    ("chocolate_pudding_box", "lateral"): 0.6, ("chocolate_pudding_box", "top"): 0.5,
    ("mustard_bottle", "lateral"): 0.4, ("mustard_bottle", "bottom"): 0.3,
    ("chips_can", "lateral"): 0.3, ("little_cup", "lateral"): 0.2,
}
"""Table 1: success without grasp stabilization, 10 trials each."""
PAPER_TABLE2 = {"sugar_box": 3.10, "chocolate_pudding_box": 3.10, "mustard_bottle": 3.10,
                "chips_can": 9.45, "little_cup": 7.02}
"""Table 2: pose selection time (s)."""
PAPER_CANDIDATES = {"sugar_box": 8, "chocolate_pudding_box": 8, "mustard_bottle": 8,
                    "chips_can": 24, "little_cup": 16}
"""Sec. 4: second-hand candidates per object."""
PAPER_TABLE3 = {
    ("sugar_box", "lateral"): 0.9, ("sugar_box", "top"): 0.9,
    ("chocolate_pudding_box", "lateral"): 0.9, ("chocolate_pudding_box", "top"): 1.0,
    ("mustard_bottle", "lateral"): 0.8, ("mustard_bottle", "bottom"): 0.8,
    ("chips_can", "lateral"): 0.8, ("little_cup", "lateral"): 0.5,
}
"""Table 3: success with grasp stabilization, 10 trials each."""
PAPER_TABLE4 = {
    ("sugar_box", "lateral"): "uninformative point cloud",
    ("sugar_box", "top"): "uninformative point cloud",
    ("chocolate_pudding_box", "lateral"): "uninformative point cloud",
    ("chocolate_pudding_box", "top"): "none",
    ("mustard_bottle", "lateral"): "slippery object surface",
    ("mustard_bottle", "bottom"): "slippery object surface",
    ("chips_can", "lateral"): "slippery object surface",
    ("little_cup", "lateral"): "fingers overlapping",
}
"""Table 4: the main cause of failure."""
PAPER_TABLE5 = {
    ("sugar_box", "a"): 0.9, ("sugar_box", "b"): 0.8, ("sugar_box", "c"): 1.0,
    ("chocolate_pudding_box", "d"): 0.9, ("chocolate_pudding_box", "e"): 1.0,
    ("chocolate_pudding_box", "f"): 0.9,
}
"""Table 5: success with stabilization over the initial poses of Fig. 17, 10 trials each."""

Rows = list[dict[str, str]]


def _name(obj: str) -> str:
    return NAMES.get(obj, obj)


PAPER_TRIALS = 10
"""Trials per cell of the paper's Tables 1, 3 and 5."""


def _interval(wins: int, trials: int) -> str:
    low, high = wilson_interval(wins, trials)
    return f"{100 * low:.0f}-{100 * high:.0f} %"


def _rate(rows: Rows) -> str:
    """Success rate, wins/trials and the Wilson 95 % interval of the rate."""
    if not rows:
        return "-"
    wins = sum(row["success"] == "1" for row in rows)
    return f"{100 * wins / len(rows):.0f} % ({wins}/{len(rows)}; {_interval(wins, len(rows))})"


def _fraction(rows: Rows) -> float:
    return sum(row["success"] == "1" for row in rows) / len(rows) if rows else float("nan")


def _paper(value: float | None) -> str:
    """The paper's rate of PAPER_TRIALS trials with its Wilson 95 % interval."""
    if value is None:
        return "-"
    wins = round(value * PAPER_TRIALS)
    return f"{100 * value:.0f} % ({wins}/{PAPER_TRIALS}; {_interval(wins, PAPER_TRIALS)})"


def _table(header: list[str], lines: list[list[str]]) -> str:
    rows = [header, ["---"] * len(header), *lines]
    return "\n".join("| " + " | ".join(row) + " |" for row in rows)


def _conditions(rows: Rows) -> list[tuple[str, str]]:
    """(object, grasp) of the results and of the paper, paper order first."""
    seen = {(row["object"], row["grasp"]) for row in rows}
    paper = [(o, g) for o in PAPER_OBJECTS for g in PAPER_GRASPS[o]]
    return paper + sorted(seen - set(paper))


def _select(rows: Rows, obj: str, grasp: str | None = None, stabilization: str | None = None,
            tilt: float | None = 0.0) -> Rows:
    return [row for row in rows if row["object"] == obj
            and (grasp is None or row["grasp"] == grasp)
            and (stabilization is None or row["stabilization"] == stabilization)
            and (tilt is None or INITIAL_POSES[row["initial_pose"]] == tilt)]


def success_table(rows: Rows, stabilization: str, paper: dict) -> str:
    """Table 1 (stabilization "off") or 3 ("on"): success per object and grasp."""
    lines = [[_name(o), g, _rate(_select(rows, o, g, stabilization)), _paper(paper.get((o, g)))]
             for o, g in _conditions(rows)]
    return _table(["object", "grasp", "ours", "paper"], lines)


def _seconds(rows: Rows, column: str) -> str:
    values = [float(row[column]) for row in rows if row[column]]
    if not values:
        return "-"
    spread = statistics.stdev(values) if len(values) > 1 else 0.0
    return f"{statistics.mean(values):.2f} ± {spread:.2f}"


def time_table(rows: Rows) -> str:
    """Table 2: pose selection wall time per object (and the MUPF's, Sec. 4: about 45 s)."""
    objects = list(PAPER_OBJECTS) + sorted({r["object"] for r in rows} - set(PAPER_OBJECTS))
    lines = []
    for obj in objects:
        selected = _select(rows, obj, tilt=None)
        lines.append([
            _name(obj), _seconds(selected, "pose_selection_seconds"),
            f"{PAPER_TABLE2[obj]:.2f}" if obj in PAPER_TABLE2 else "-",
            str(PAPER_CANDIDATES.get(obj, "-")), _seconds(selected, "localization_seconds"),
        ])
    return _table(["object", "pose selection ours (s)", "paper (s)", "paper candidates",
                   "localization ours (s, paper ~45)"], lines)


def cause_table(rows: Rows) -> str:
    """Table 4: failures by cause (trials with stabilization, tilt 0) and the paper's cause."""
    lines = []
    for obj, grasp in _conditions(rows):
        selected = _select(rows, obj, grasp, "on")
        counts = collections.Counter(row["cause"] for row in selected if row["success"] != "1")
        ours = ", ".join(f"{c} {counts[c]}" for c in CAUSES if counts[c]) or "none"
        lines.append([_name(obj), grasp, f"{sum(counts.values())}/{len(selected)}",
                      ours if selected else "-", PAPER_TABLE4.get((obj, grasp), "-")])
    return _table(["object", "grasp", "failures", "ours: causes", "paper: main cause"], lines)


def pose_table(rows: Rows) -> str:
    """Table 5: success with stabilization, lateral grasp, per initial pose."""
    lines = []
    for (obj, pose), paper in PAPER_TABLE5.items():
        selected = _select(rows, obj, "lateral", "on", INITIAL_POSES[pose])
        lines.append([_name(obj), f"({pose}) {INITIAL_POSES[pose]:+.0f} deg", _rate(selected),
                      _paper(paper)])
    return _table(["object", "initial pose (tilt)", "ours", "paper"], lines)


def tables_markdown(rows: Rows) -> str:
    """The five tables of Sec. 4, ours beside the paper's, as markdown."""
    total = len(rows)
    wins = sum(row["success"] == "1" for row in rows)
    return "\n\n".join([
        "# Handover experiments: our tables beside the paper's (Vezzani et al. 2017, Sec. 4)",
        f"{total} trials, {wins} succeeded. Success: the object held by the second hand "
        "without falling while the arms move (Table 3's criterion). Tables 1, 3 and 4 count "
        "the trials of initial tilt 0 ((a)/(d)). Each rate is given as wins/trials and its "
        "Wilson 95 % score interval (the paper's of its 10 trials a cell).",
        "## Table 1: success without grasp stabilization",
        success_table(rows, "off", PAPER_TABLE1),
        "## Table 2: computation time of pose selection (wall time, 2-core machine)",
        time_table(rows),
        "## Table 3: success with grasp stabilization",
        success_table(rows, "on", PAPER_TABLE3),
        "## Table 4: causes of failure (with stabilization), classified from each trial's record",
        cause_table(rows),
        "## Table 5: success over the initial poses (with stabilization, lateral grasp)",
        pose_table(rows),
        "![success rates](success_rates.png)\n\n![initial poses](initial_poses.png)",
    ]) + "\n"


def _outcome_line(label: str, rows: Rows) -> list[str]:
    counts = collections.Counter(row["outcome"] for row in rows)
    retried = sum(bool(row["retries"]) for row in rows)
    alarmed = sum(bool(row["alarms"]) for row in rows)
    return [label, str(len(rows)), *(str(counts[o]) for o in OUTCOMES),
            str(len(rows) - sum(counts[o] for o in OUTCOMES)), str(retried), str(alarmed)]


def fault_table(rows: Rows, column: str) -> str:
    """Outcomes of a fault campaign's trials per value of `column` (fault or object), and
    how many trials retried something and raised a sensor alarm."""
    values = sorted({row[column] for row in rows}, key=lambda v: (v not in PAPER_OBJECTS, v))
    lines = [_outcome_line(_name(v) if column == "object" else v,
                           [row for row in rows if row[column] == v]) for v in values]
    lines.append(_outcome_line("all", rows))
    return _table([column, "trials", *OUTCOMES, "not classified (trial raised)", "retried",
                   "sensor alarm"], lines)


def faults_markdown(rows: Rows) -> str:
    """The tables of a fault campaign (issue 23): outcomes per fault kind and per object."""
    dropped = sum(row["outcome"] == "dropped_by_release" for row in rows)
    return "\n\n".join([
        "# Fault campaign: what became of the object",
        f"{len(rows)} trials, {dropped} dropped because the first hand opened while the second "
        "did not hold. recovered: handed over despite the fault; aborted_holding: the run "
        "stopped with a hand holding the object; fell: lost for a physical reason (out of a "
        "closed hand, or from the second hand after it had held); dropped_by_release: lost "
        "as the first hand opened. retried: trials in which the supervisor retried a failure; "
        "sensor alarm: trials in which it found a fingertip sensor dropped out or frozen.",
        "## Per fault kind",
        fault_table(rows, "fault"),
        "## Per object",
        fault_table(rows, "object"),
    ]) + "\n"


def _bar_chart(path: Path, labels: list[str], series: dict[str, list[float]], title: str,
               size: tuple[float, float]) -> None:
    """Grouped bars of success (%) per label, one group member per series, saved as PNG."""
    figure, ax = plt.subplots(figsize=size)
    width = 0.8 / len(series)
    for i, (name, values) in enumerate(series.items()):
        ax.bar([x + (i - (len(series) - 1) / 2) * width for x in range(len(labels))],
               [100 * v for v in values], width, label=name)
    ax.set_xticks(range(len(labels)), labels, rotation=30, ha="right")
    ax.set_ylabel("success (%)")
    ax.set_ylim(0, 105)
    ax.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.0, 1.0))
    ax.set_title(title)
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    plt.close(figure)


def plot_success(rows: Rows, path: Path) -> None:
    """Bars of success per object and grasp: ours and the paper's, with and without
    stabilization (Tables 1 and 3)."""
    conditions = _conditions(rows)
    series = {
        "ours, stabilization": [_fraction(_select(rows, o, g, "on")) for o, g in conditions],
        "paper, stabilization (T3)": [PAPER_TABLE3.get(c, float("nan")) for c in conditions],
        "ours, none": [_fraction(_select(rows, o, g, "off")) for o, g in conditions],
        "paper, none (T1)": [PAPER_TABLE1.get(c, float("nan")) for c in conditions],
    }
    _bar_chart(path, [f"{_name(o)}\n{g}" for o, g in conditions], series,
               "Handover success (Tables 1 and 3)", (9, 4.5))


def plot_poses(rows: Rows, path: Path) -> None:
    """Bars of success per initial pose, ours and the paper's (Table 5)."""
    keys = list(PAPER_TABLE5)
    series = {
        "ours": [_fraction(_select(rows, o, "lateral", "on", INITIAL_POSES[p])) for o, p in keys],
        "paper (T5)": [PAPER_TABLE5[k] for k in keys],
    }
    _bar_chart(path, [f"{_name(o)} ({p})" for o, p in keys], series,
               "Success over the initial poses (Table 5)", (7, 4))


def write_report(out_dir: Path, rows: Rows) -> Path:
    """Write DIR/tables.md, DIR/success_rates.png and DIR/initial_poses.png (a fault
    campaign's: DIR/tables.md of its outcomes alone); returns the tables' path."""
    out_dir = Path(out_dir)
    if rows and "outcome" in rows[0]:
        path = out_dir / "tables.md"
        path.write_text(faults_markdown(rows))
        return path
    plot_success(rows, out_dir / "success_rates.png")
    plot_poses(rows, out_dir / "initial_poses.png")
    path = out_dir / "tables.md"
    path.write_text(tables_markdown(rows))
    return path
