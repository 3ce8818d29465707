"""A trial's log messages (Drake's solver warnings) go to its log file, not to the terminal: the
campaign's progress bar stays one line."""

import io
import logging

from pydrake.solvers import IpoptSolver, MathematicalProgram, SolverOptions

from handover_drake.experiments.campaign import (
    LOGS,
    CampaignSettings,
    TrialSpec,
    run_campaign,
    trial_log,
    trial_specs,
)

IPOPT_LIMIT = "IPOPT terminated after exceeding the maximum iteration limit."


def solve_to_the_iteration_limit() -> None:
    """One Ipopt solve stopped after one iteration: Drake logs IPOPT_LIMIT as a warning."""
    prog = MathematicalProgram()
    x = prog.NewContinuousVariables(2)
    prog.AddCost((x[0] - 1.0) ** 4 + (x[0] * x[1] - 2.0) ** 2)
    options = SolverOptions()
    options.SetOption(IpoptSolver().solver_id(), "max_iter", 1)
    assert not IpoptSolver().Solve(prog, [3.0, 3.0], options).is_success()


def solver_trial(spec: TrialSpec, settings: CampaignSettings) -> dict:
    """Stand-in trial: its even trials hit the iteration limit, its odd ones log nothing."""
    if spec.trial % 2 == 0:
        solve_to_the_iteration_limit()
    return {"success": spec.trial % 2 == 1, "failure_reason": "" if spec.trial % 2 else "limit"}


def test_trial_log_takes_drakes_warning(tmp_path, capfd):
    drake = logging.getLogger("drake")
    handlers, propagate = list(drake.handlers), drake.propagate
    with trial_log(tmp_path / "trial.log"):
        solve_to_the_iteration_limit()
    assert IPOPT_LIMIT not in capfd.readouterr().err
    assert (tmp_path / "trial.log").read_text().startswith(f"WARNING drake: {IPOPT_LIMIT}")
    assert (drake.handlers, drake.propagate) == (handlers, propagate)
    with trial_log(tmp_path / "quiet.log"):
        pass
    assert not (tmp_path / "quiet.log").exists()


def test_campaign_bar_stays_one_line(tmp_path, capfd):
    specs = trial_specs(["sugar_box"], ["lateral"], ["a"], 2, "on")
    stream = io.StringIO()
    summary = run_campaign(specs, tmp_path, workers=1, trial_fn=solver_trial, progress=stream)
    assert summary.ran == 2
    bar = stream.getvalue()
    assert bar.count("\n") == 1 and bar.endswith("\n")
    assert len(bar.split("\r")) == 4  # the empty start, then 0/2, 1/2 and 2/2 trials
    assert IPOPT_LIMIT not in capfd.readouterr().err
    logs = sorted(p.name for p in (tmp_path / LOGS).iterdir())
    assert logs == ["sugar_box-lateral-a-on-0.log"]
    assert IPOPT_LIMIT in (tmp_path / LOGS / logs[0]).read_text()
