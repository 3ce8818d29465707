"""The original's closing without stabilization, on faked tactile readings and finger angles."""

import math

import numpy as np
import pytest

from handover_drake.grasp.baseline import BaselineClosing, BaselineConfig, contact_threshold
from handover_drake.grasp.controllers import ApproachConfig

PERIOD = 0.002
SPEED = math.radians(20.0)
STILL = 30 + 100  # the 0.06 s median fills in 30 periods; 100 more calibrate (0.2 s)


def closing() -> BaselineClosing:
    return BaselineClosing(BaselineConfig(), ApproachConfig(), 2.0, PERIOD)


def run(forces, blocked_at=(np.inf, np.inf, np.inf), periods=1000, q0=0.1):
    """Steps the machine; each finger tracks its reference exactly until it reaches its
    `blocked_at` angle. forces(k) gives the readings at period k (0-based). Returns the
    states after each period and the angles they were given."""
    machine = closing()
    q = np.full(3, q0)
    s = machine.start(q)
    states, angles = [], []
    for k in range(periods):
        s, _ = machine.update(s, q, forces(k), PERIOD)
        states.append(s)
        angles.append(q.copy())
        q = np.minimum(s.targets, blocked_at)
    return states, np.array(angles)


def noise(k: int) -> np.ndarray:
    """An untouched skin: readings 0, 0.01, 0.02, 0.01, 0 ... N on every finger."""
    return np.full(3, [0.0, 0.01, 0.02, 0.01][k % 4])


def test_contact_threshold_rule():
    config = BaselineConfig()
    np.testing.assert_allclose(
        contact_threshold(np.array([0.1, 0.0, 0.05]), np.array([0.2, 0.1, 0.05]), config),
        [0.25, 0.15, 0.06])


def test_still_while_calibrating_then_closing_at_20_deg_s():
    states, angles = run(noise, periods=STILL + 50)
    assert all(np.all(s.targets == 0.1) for s in states[:STILL - 1])
    # Untouched median: 0.01 every period, so mean = max = 0.01 and the threshold 0.012.
    np.testing.assert_allclose(states[STILL - 1].threshold, 0.012)
    steps = np.diff([s.targets for s in states[STILL - 1:]], axis=0)
    np.testing.assert_allclose(steps, SPEED * PERIOD)
    assert not np.any(states[-1].stopped)


def closing_period(states, finger: int) -> int:
    """The period of closing (1 = the first) in which `finger` stopped."""
    k = next(k for k, s in enumerate(states) if s.stopped[finger])
    return k + 1 - (STILL - 1)


def test_a_touch_stops_that_finger_at_the_angle_it_reached():
    touch = STILL + 100  # the index's reading 0.1 N from this period on, 0.01 N before

    def forces(k):
        return np.array([0.01, 0.01 + 0.09 * (k >= touch), 0.01])

    states, angles = run(forces, periods=STILL + 300)
    # Threshold 1.2 x 0.01; the 30-sample median (the mean of the middle two) passes it once
    # 15 samples touch.
    first = next(k for k, s in enumerate(states) if s.stopped[1])
    assert first == touch + 14
    assert states[first].q_hold[1] == angles[first][1]
    assert all(s.targets[1] == angles[first][1] for s in states[first:])
    assert not np.any([s.stopped[[0, 2]] for s in states])
    assert states[-1].targets[0] > states[first].targets[0] + 0.05


def test_a_spike_is_not_a_touch():
    def forces(k):
        return noise(k) + 10.0 * (k in (STILL + 40, STILL + 41))

    states, _ = run(forces, periods=STILL + 200)
    assert not np.any(states[-1].stopped)


def test_stall_rule_after_its_delay():
    """Thumb blocked from the start: stalls at 0.7 s of closing, not before. Index blocked
    after 1 s of closing: stalls once it moved under 1.5 deg in 0.5 s (at 1.425 s)."""
    q0 = 0.1
    blocked = (q0, q0 + SPEED * 1.0, np.inf)
    states, angles = run(noise, blocked_at=blocked, periods=STILL + 900)
    assert closing_period(states, 0) == 351  # the first period after 0.7 s (350 periods)
    index = closing_period(states, 1)
    assert index * PERIOD == pytest.approx(1.0 + 0.5 - 1.5 / 20.0, abs=2 * PERIOD)
    assert states[-1].q_hold[1] == pytest.approx(blocked[1], abs=1e-9)
    assert not states[-1].stopped[2]


def test_hold_is_the_finger_pd_on_the_reached_angle():
    machine = closing()
    states, angles = run(noise, blocked_at=(0.3, 0.4, 0.5), periods=STILL + 900)
    s = states[-1]
    assert machine.done(s) and not machine.done(states[STILL + 400])
    np.testing.assert_allclose(s.q_hold, [0.3, 0.4, 0.5])
    pushed = np.array([0.29, 0.4, 0.52])
    np.testing.assert_allclose(machine.hold(s, pushed), 0.5 * np.array([0.01, 0.0, -0.02]))
    _, tau = machine.update(s, pushed, noise(0), PERIOD)
    np.testing.assert_allclose(tau, 0.5 * np.array([0.01, 0.0, -0.02]))
