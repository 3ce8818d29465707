"""Handover campaigns: many `handover run` trials, each with its own seed, into one CSV.

The paper's results are success rates over 10 trials per object, in-hand grasp and initial
pose, with and without grasp stabilization (Sec. 4, Tables 1, 3 and 5). A campaign is the
cross product of objects, grasps, initial poses and stabilization settings, `trials` times.
Each finished trial is appended at once as one flushed row of DIR/results.csv, so an
interrupted campaign loses nothing and a rerun skips the trials already in the file. A
trial's seed depends on its object, grasp, initial pose, index and the campaign's base seed,
not on stabilization: both settings of Tables 1 and 3 meet the same noise draws.

Each trial's log messages (Drake's, such as Ipopt's "terminated after exceeding the maximum
iteration limit", and this package's) go to DIR/logs/<trial>.log, not to the terminal, so the
progress bar stays one line.

A fault campaign (issue 23) runs each condition once per fault of FAULT_PRESETS, the trials of a
condition meeting the same noise draws whatever the fault; its results.csv adds the fault to
the key and the trial's outcome (experiments.classifier.OUTCOMES) with what it is judged from.

Backends: "process" (a ProcessPoolExecutor; each worker builds its own station) and "ray"
(remote tasks on a Ray cluster: a local one by default, or the one at `address`).
"""

import concurrent.futures
import contextlib
import copy
import csv
import dataclasses
import hashlib
import logging
import math
import multiprocessing
import os
import sys
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import TextIO

from handover_drake.errors import UserInputError
from handover_drake.experiments.classifier import classify, outcome
from handover_drake.pose_selection.grasp_choice import default_grasp, resolve_auto_grasp
from handover_drake.station.config import FaultConfig

PAPER_OBJECTS = ("sugar_box", "chocolate_pudding_box", "mustard_bottle", "chips_can", "little_cup")
"""The five YCB objects of Sec. 4, in the order of the paper's tables."""
PAPER_GRASPS = {
    "sugar_box": ("lateral", "top"),
    "chocolate_pudding_box": ("lateral", "top"),
    "mustard_bottle": ("lateral", "bottom"),
    "chips_can": ("lateral",),
    "little_cup": ("lateral",),
}
"""The in-hand grasps ("poses") of Tables 1 and 3 per object; other objects: their
default_grasp (auto for an object YAML file)."""
REALISTIC_SCENARIO = Path(__file__).resolve().parent / "realistic.scenario.yaml"
"""The campaigns' default scenario: the default handover under realistic noise."""
BACKENDS = ("process", "ray")
RESULTS = "results.csv"
LOGS = "logs"
TRIAL_LOGGERS = ("drake", "handover_drake")
"""The loggers whose records of a trial go to its log file: Drake's C++ messages reach Python's
logging under "drake" (pydrake.common), ours are under "handover_drake"."""
COLUMNS = (
    "object", "grasp", "initial_pose", "stabilization", "trial", "seed",
    "success", "failure_reason", "cause", "localization_error", "selected_candidate",
    "last_stage", "simulated_seconds", "wall_seconds", "real_time_factor",
    "localization_seconds", "pose_selection_seconds", "friction_scale", "mass_scale",
)
"""The columns of results.csv: the trial's spec, then what its trial function returned."""
KEY = ("object", "grasp", "initial_pose", "stabilization", "trial")
FAULT_KEY = (*KEY, "fault")
FAULT_COLUMNS = (*FAULT_KEY, *COLUMNS[len(KEY):], "outcome", "held_by", "stages", "retries",
                 "alarms")
"""The columns of a fault campaign's results.csv: COLUMNS with the fault in the key, then the
outcome, the hand that held the object at the end, the supervisor's stages and the failures it
retried and the sensor faults it noticed (each with its simulated time, s)."""
FAULT_START, FAULT_END = 1.5, 2.6
"""The window (s) of the faults aimed at the first perception, which comes at 1.7-2.5 s (the
first grasp settles, then a 1 s look); the retry's, 1 s later, falls outside it."""
FAULT_PRESETS = {
    "tactile_dropout": FaultConfig("tactile_dropout", FAULT_START, FAULT_END - FAULT_START,
                                   hand="first", finger=0),
    "tactile_freeze": FaultConfig("tactile_freeze", 6.0, 1.0, hand="second", finger=1),
    "camera_empty": FaultConfig("camera_empty", FAULT_START, FAULT_END - FAULT_START),
    "camera_black": FaultConfig("camera_black", FAULT_START, FAULT_END - FAULT_START),
    "encoder_glitch": FaultConfig("encoder_glitch", FAULT_START, FAULT_END - FAULT_START, 0.2),
    "push": FaultConfig("push", 3.5, 0.1, 5.0, direction=[0.0, 1.0, 0.0]),
    "localization_offset": FaultConfig("localization_offset", FAULT_START,
                                       FAULT_END - FAULT_START, 0.02),
    "solve_failure": FaultConfig("solve_failure", FAULT_START, FAULT_END - FAULT_START),
}
"""The fault of each kind a fault campaign injects: at the first perception (a sensor of the
first hand, the camera, an elbow encoder 0.2 rad off, the estimate 2 cm off along H1's x, the
solve); the second hand's index sensor frozen for 1 s while it grasps (from 6 s, about 1 s
into SECOND_GRASP); a 5 N sideways push (world y, about the weight of the 0.5 kg boxes) for
0.1 s in the middle of the approach, while the first hand carries the object."""


@dataclasses.dataclass
class CampaignSettings:
    """What every trial of a campaign shares."""

    scenario: str = str(REALISTIC_SCENARIO)
    """The scenario YAML each trial starts from (the trial sets object, grasp, initial pose,
    stabilization and seed)."""
    grasp_model: str = ""
    """GMM of stable grasps (YAML); empty: models/grasp/grasp_gmm.yaml if present."""
    max_time: float | None = None
    """Simulated seconds at most per trial (as `handover run --max-time`); None: the
    supervisor's longest run."""
    base_seed: int = 0
    """Mixed into every trial's seed: another base seed is another campaign."""
    log_dir: str = ""
    """Where each trial's log file goes (run_campaign sets DIR/logs); empty: the messages go
    where logging sends them."""


@dataclasses.dataclass(frozen=True)
class TrialSpec:
    """One trial: object, in-hand grasp, Table 5 initial pose, stabilization, index."""

    object: str
    grasp: str
    initial_pose: str
    stabilization: bool
    trial: int
    base_seed: int = 0
    fault: str = ""
    """A FAULT_PRESETS kind injected into the trial; empty: none."""

    @property
    def seed(self) -> int:
        """A 31-bit seed from everything but stabilization and the fault (paired trials of
        Tables 1 and 3, and of the fault kinds)."""
        text = f"{self.object}/{self.grasp}/{self.initial_pose}/{self.trial}/{self.base_seed}"
        return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") >> 1

    @property
    def key(self) -> tuple[str, ...]:
        """The trial's identity as written in results.csv (see KEY, FAULT_KEY)."""
        key = (self.object, self.grasp, self.initial_pose, on_off(self.stabilization),
               str(self.trial))
        return (*key, self.fault) if self.fault else key

    @property
    def columns(self) -> tuple[str, ...]:
        """The results.csv columns of the trial's campaign."""
        return FAULT_COLUMNS if self.fault else COLUMNS

    def row(self) -> dict[str, str]:
        names = FAULT_KEY if self.fault else KEY
        return dict(zip(names, self.key, strict=True)) | {"seed": str(self.seed)}

    @property
    def log_name(self) -> str:
        """The trial's log file name: its key, the object by its name (a YAML file by stem)."""
        name = Path(self.object).stem if self.object.endswith((".yaml", ".yml")) else self.object
        return "-".join([name, *self.key[1:]]) + ".log"


def parse_faults(text: str) -> list[str]:
    """The fault kinds of `--faults KIND[,KIND...]` ("all": every FAULT_PRESETS kind)."""
    kinds = list(FAULT_PRESETS) if text.strip() == "all" else [
        kind.strip() for kind in text.split(",") if kind.strip()]
    unknown = [kind for kind in kinds if kind not in FAULT_PRESETS]
    if unknown or not kinds:
        raise UserInputError(f"--faults '{text}': name kinds among {', '.join(FAULT_PRESETS)} "
                             "(comma-separated) or all")
    return list(dict.fromkeys(kinds))


TrialFn = Callable[[TrialSpec, CampaignSettings], dict]
"""Runs one trial; returns the result columns of COLUMNS (missing, None and non-finite ones
are left empty: not defined for that trial)."""


def on_off(value: bool) -> str:
    return "on" if value else "off"


def trial_specs(
    objects: Sequence[str] = PAPER_OBJECTS,
    grasps: Sequence[str] | None = None,
    initial_poses: Sequence[str] = ("a",),
    trials: int = 10,
    stabilization: str = "both",
    base_seed: int = 0,
    faults: Sequence[str] = (),
) -> list[TrialSpec]:
    """The campaign's trials, trial index outermost (an interrupted campaign has all
    conditions equally far along). grasps None: each object's PAPER_GRASPS, else its
    default_grasp (auto for an object YAML file); faults: the
    FAULT_PRESETS kinds each condition meets, one trial each (none: no fault)."""
    if trials < 1:
        raise UserInputError(f"--trials must be at least 1, got {trials}")
    settings = {"on": (True,), "off": (False,), "both": (True, False)}
    if stabilization not in settings:
        raise UserInputError(f"--stabilization '{stabilization}': choose on, off or both")
    return [
        TrialSpec(obj, grasp, pose, stab, index, base_seed, fault)
        for index in range(trials)
        for obj in objects
        for grasp in (grasps or PAPER_GRASPS.get(obj, (default_grasp(obj),)))
        for pose in initial_poses
        for stab in settings[stabilization]
        for fault in (faults or ("",))
    ]


def handover_trial(spec: TrialSpec, settings: CampaignSettings) -> dict:
    """One `handover run` of the spec's scenario (the default trial function)."""
    from handover_drake.grasp.gmm import DEFAULT_GMM, GraspGMM
    from handover_drake.handover.pipeline import run_handover
    from handover_drake.objects import load_object
    from handover_drake.scenario import load_scenario
    from handover_drake.station.icub import controlled_joints
    from handover_drake.station.noise import draw_noise

    scenario = load_scenario(
        settings.scenario, object=spec.object, grasp=spec.grasp,
        initial_pose=spec.initial_pose, stabilization=spec.stabilization, seed=spec.seed,
    )
    if scenario.grasp == "auto":
        resolve_auto_grasp(scenario, load_object(scenario.object))
    if spec.fault:
        scenario.faults = [*scenario.faults, copy.deepcopy(FAULT_PRESETS[spec.fault])]
        scenario.validate()
    path = Path(settings.grasp_model) if settings.grasp_model else DEFAULT_GMM
    gmm = GraspGMM.load(path) if path.is_file() else None
    result = run_handover(scenario, gmm=gmm, max_time=settings.max_time)
    draws = draw_noise(scenario.noise, scenario.seed, controlled_joints())
    return {
        "success": result.success,
        "failure_reason": result.failure_reason,
        "localization_error": result.localization_error,
        "selected_candidate": result.selected_candidate,
        "last_stage": result.history[-1][1] if result.history else "",
        "simulated_seconds": result.simulated_seconds,
        "wall_seconds": result.wall_seconds,
        "real_time_factor": result.real_time_factor,
        "localization_seconds": result.stage_seconds.get("localization_wall"),
        "pose_selection_seconds": result.stage_seconds.get("pose_selection_wall"),
        "friction_scale": draws.friction_scale,
        "mass_scale": draws.mass_scale,
        "held_by": result.held_by,
        "stages": " ".join(name for _, name in result.history),
        "retries": "; ".join(f"{t:.2f} s {reason}" for t, reason in result.retries),
        "alarms": "; ".join(f"{t:.2f} s {alarm}" for t, alarm in result.alarms),
    }


@contextlib.contextmanager
def trial_log(path: Path | None):
    """While open, the records of TRIAL_LOGGERS go to the file `path` (created at the first
    record) and nowhere else; None: leave logging as it is."""
    if path is None:
        yield
        return
    handler = logging.FileHandler(path, mode="w", delay=True)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    loggers = [logging.getLogger(name) for name in TRIAL_LOGGERS]
    propagate = [logger.propagate for logger in loggers]
    for logger in loggers:
        logger.addHandler(handler)
        logger.propagate = False
    try:
        yield
    finally:
        for logger, before in zip(loggers, propagate, strict=True):
            logger.removeHandler(handler)
            logger.propagate = before
        handler.close()


def _run_one(trial_fn: TrialFn, spec: TrialSpec, settings: CampaignSettings) -> dict:
    """The spec's CSV row: the trial's result, or its exception as the failure reason; its log
    messages in settings.log_dir (:func:`trial_log`)."""
    log = Path(settings.log_dir) / spec.log_name if settings.log_dir else None
    try:
        with trial_log(log):
            result = trial_fn(spec, settings)
    except Exception as error:  # noqa: BLE001 - one broken trial must not end the campaign
        result = {"success": False,
                  "failure_reason": f"trial raised {type(error).__name__}: {error}"}
    row = spec.row()
    for column in spec.columns[len(row):]:
        value = result.get(column)
        if isinstance(value, bool):
            value = int(value)
        elif isinstance(value, float):
            value = f"{value:.6g}" if math.isfinite(value) else None
        row[column] = "" if value is None else str(value).replace("\n", " ")
    row["cause"] = classify(row["failure_reason"], _float(row["localization_error"]))
    if "outcome" in row:
        # A trial that raised has no stages: what became of the object is not known.
        row["outcome"] = outcome(row["success"] == "1", row["held_by"],
                                 row["stages"].split()) if row["stages"] else ""
    return row


def _float(text: str) -> float | None:
    return float(text) if text else None


def read_results(out_dir: Path) -> list[dict[str, str]]:
    """The complete rows of DIR/results.csv (none if it does not exist)."""
    path = Path(out_dir) / RESULTS
    if not path.is_file():
        return []
    with path.open(newline="") as stream:
        return [row for row in csv.DictReader(stream) if None not in row.values()]


def _open_results(path: Path, columns: tuple[str, ...] = COLUMNS) -> TextIO:
    """results.csv for appending: created with its header, or cut after its last complete
    line (a campaign killed mid-write leaves a partial one)."""
    if not path.is_file() or path.stat().st_size == 0:
        stream = path.open("w", newline="")
        csv.writer(stream).writerow(columns)
        stream.flush()
        return stream
    data = path.read_bytes()
    if not data.endswith(b"\n"):
        path.write_bytes(data[: data.rfind(b"\n") + 1])
    with path.open(newline="") as stream:
        header = next(csv.reader(stream), [])
    if tuple(header) != columns:
        raise UserInputError(f"{path}: not a results file of this version (columns {header})")
    return path.open("a", newline="")


class ProgressBar:
    """A one-line text progress bar: done/total, successes, elapsed and remaining time."""

    def __init__(self, total: int, skipped: int = 0, stream: TextIO = sys.stderr, width: int = 30):
        self.total, self.done, self.successes = total, skipped, 0
        self.stream, self.width = stream, width
        self._start, self._skipped = time.perf_counter(), skipped
        self._draw()

    def update(self, row: dict[str, str]) -> None:
        self.done += 1
        self.successes += row["success"] == "1"
        self._draw()

    def _draw(self) -> None:
        filled = self.width * self.done // max(self.total, 1)
        ran = self.done - self._skipped
        elapsed = time.perf_counter() - self._start
        left = f"~{(self.total - self.done) * elapsed / ran:.0f} s" if ran else "? s"
        self.stream.write(
            f"\r[{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} trials, "
            f"{self.successes} of {ran} new succeeded, {elapsed:.0f} s, {left} left"
        )
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


@dataclasses.dataclass
class CampaignSummary:
    """How a campaign call went: trials run now and trials skipped as already done."""

    ran: int
    skipped: int
    out_dir: Path


TRIALS_PER_WORKER = 8
"""Trials per worker process: the trials go to a fresh pool in batches of this many per
worker, because a worker kept about 0.14 GB per trial it ran (4.7 GB after some 33 trials,
docs/decisions.md) and a 200-trial campaign on two workers would otherwise outgrow a 24 GB
machine. (The executor's own max_tasks_per_child hung here, Python 3.11.) A fresh worker
costs its imports, a few seconds against the trials' 15-40 s each."""


def _process_results(
    trial_fn: TrialFn, specs: list[TrialSpec], settings: CampaignSettings, workers: int
) -> Iterable[dict[str, str]]:
    context = multiprocessing.get_context("spawn")  # no fork of a process holding Drake
    batch = workers * TRIALS_PER_WORKER
    for start in range(0, len(specs), batch):
        with concurrent.futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
            futures = [pool.submit(_run_one, trial_fn, spec, settings)
                       for spec in specs[start:start + batch]]
            try:
                for future in concurrent.futures.as_completed(futures):
                    yield future.result()
            finally:
                for future in futures:
                    future.cancel()


def _ray_results(
    trial_fn: TrialFn, specs: list[TrialSpec], settings: CampaignSettings, workers: int,
    address: str | None,
) -> Iterable[dict[str, str]]:
    import ray

    started = not ray.is_initialized()
    if started:
        if address:
            ray.init(address=address)
        else:
            ray.init(num_cpus=workers, include_dashboard=False)
    try:
        remote = ray.remote(num_cpus=1)(_run_one)
        pending = [remote.remote(trial_fn, spec, settings) for spec in specs]
        while pending:
            finished, pending = ray.wait(pending, num_returns=1)
            yield ray.get(finished[0])
    finally:
        if started:
            ray.shutdown()


def run_campaign(
    specs: Sequence[TrialSpec],
    out_dir: Path,
    settings: CampaignSettings | None = None,
    workers: int = 1,
    backend: str = "process",
    address: str | None = None,
    trial_fn: TrialFn = handover_trial,
    progress: bool | TextIO = True,
) -> CampaignSummary:
    """Run the trials of `specs` not yet in DIR/results.csv, appending one row per trial as it
    finishes. progress: a bar on stderr (True), on the given stream, or none (False)."""
    if backend not in BACKENDS:
        raise UserInputError(f"--backend '{backend}': choose one of {', '.join(BACKENDS)}")
    if workers < 1:
        raise UserInputError(f"--workers must be at least 1, got {workers}")
    out_dir = Path(out_dir)
    (out_dir / LOGS).mkdir(parents=True, exist_ok=True)
    settings = dataclasses.replace(settings or CampaignSettings(), log_dir=str(out_dir / LOGS))
    columns = FAULT_COLUMNS if any(spec.fault for spec in specs) else COLUMNS
    if any(spec.columns != columns for spec in specs):
        raise UserInputError("a campaign's trials must all have a fault or all have none")
    key = FAULT_KEY if columns == FAULT_COLUMNS else KEY
    done = {tuple(row.get(k, "") for k in key) for row in read_results(out_dir)}
    todo = [spec for spec in specs if spec.key not in done]
    skipped = len(specs) - len(todo)
    bar = None
    if progress:
        bar = ProgressBar(len(specs), skipped, sys.stderr if progress is True else progress)
    if not todo:
        if bar is not None:
            bar.close()
        return CampaignSummary(0, skipped, out_dir)
    if backend == "process":
        results = _process_results(trial_fn, todo, settings, min(workers, len(todo)))
    else:
        results = _ray_results(trial_fn, todo, settings, workers, address)
    with _open_results(out_dir / RESULTS, columns) as stream:
        writer = csv.DictWriter(stream, columns)
        for row in results:
            writer.writerow(row)
            stream.flush()
            os.fsync(stream.fileno())
            if bar is not None:
                bar.update(row)
    if bar is not None:
        bar.close()
    return CampaignSummary(len(todo), skipped, out_dir)
