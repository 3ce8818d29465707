"""The grasp controllers (paper Sec. 3.1, Eq. 1, Fig. 2-3) against small numpy plants."""

import dataclasses
import math
import re

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed

from handover_drake.errors import UserInputError
from handover_drake.grasp.controllers import (
    SQUEEZE_MODE,
    Approach,
    ApproachConfig,
    ForcePI,
    ForcePIConfig,
    ObjectPositionPID,
    ObjectPositionPIDConfig,
    force_setpoints,
    grip_strength,
    holding_matrix,
    object_position_alpha,
    required_grip_strength,
    triangle_edges,
)
from handover_drake.grasp.stabilizer import (
    GraspMode,
    GraspStabilizerConfig,
    GraspStateMachine,
)
from handover_drake.scenario import load_scenario

PERIOD = 0.002
EFFORT_LIMIT = 2.0


def steps(duration: float) -> range:
    """The control periods in `duration` seconds."""
    return range(round(duration / PERIOD))


class FingerPlant:
    """Three damping-dominated proximal joints (the station's figures) pressing fixed walls.

    I q'' = tau - b q' - r f, f = max(0, k r (q - q_contact) + d r q') past the wall.
    """

    inertia, damping, lever, stiffness, contact_damping = 5e-5, 0.01, 0.026, 3000.0, 2.0
    substep = 5e-5

    def __init__(self, q_contact=(0.3, 0.3, 0.3), q=(0.0, 0.0, 0.0)):
        self.q_contact = np.asarray(q_contact, dtype=float)
        self.q = np.asarray(q, dtype=float)
        self.v = np.zeros(3)

    def force(self) -> np.ndarray:
        penetration = self.lever * (self.q - self.q_contact)
        f = self.stiffness * penetration + self.contact_damping * self.lever * self.v
        return np.where(penetration > 0.0, np.maximum(f, 0.0), 0.0)

    def advance(self, tau: np.ndarray, duration: float = PERIOD) -> None:
        for _ in range(round(duration / self.substep)):
            a = (tau - self.damping * self.v - self.lever * self.force()) / self.inertia
            self.v = self.v + a * self.substep
            self.q = self.q + self.v * self.substep


class TestGripStrength:
    def test_eq1(self):
        assert grip_strength(forces=[3.0, 1.5, 1.5]) == pytest.approx(3.0, abs=1e-12)
        assert grip_strength(forces=[0.0, 3.0, 0.0]) == pytest.approx(1.0, abs=1e-12)

    @pytest.mark.parametrize("g", [0.5, 3.0, 8.0])
    @pytest.mark.parametrize("u", [-2.0, -0.3, 0.0, 0.7, 5.0])
    def test_setpoints_keep_grip_strength(self, g, u):
        f = force_setpoints(g=g, u=u)
        assert grip_strength(forces=f) == pytest.approx(g, abs=1e-12)
        assert f[1] == f[2]
        assert f[0] == pytest.approx(g - u / 3.0, abs=1e-12)


class TestRequiredGripStrength:
    def test_two_pad_minimum_without_moment(self):
        assert required_grip_strength(mass=0.5, friction=0.8) == pytest.approx(
            0.5 * 9.81 / 1.6, abs=1e-12)

    def test_moment_term(self):
        base = required_grip_strength(mass=0.2, friction=0.5)
        # d = s / 4 doubles it; d = s multiplies it by 5.
        assert required_grip_strength(0.2, 0.5, moment_arm=0.01,
                                      finger_spread=0.04) == pytest.approx(2 * base, abs=1e-12)
        assert required_grip_strength(0.2, 0.5, moment_arm=0.03,
                                      finger_spread=0.03) == pytest.approx(5 * base, abs=1e-12)

    def test_bad_spread(self):
        with pytest.raises(ValueError, match="finger_spread must be positive"):
            required_grip_strength(0.2, 0.5, moment_arm=0.01, finger_spread=0.0)


class TestTriangleEdges:
    def test_right_triangle(self):
        contacts = np.array([[0.0, 0.0, 0.0], [0.03, 0.0, 0.0], [0.03, 0.04, 0.0]])
        np.testing.assert_allclose(triangle_edges(contacts=contacts), [0.03, 0.04, 0.05],
                                   atol=1e-15)


class TestObjectPositionAlpha:
    A, B = np.array([0.0, -0.02, 0.0]), np.array([0.0, 0.02, 0.0])

    def alpha(self, centroid):
        c = np.asarray(centroid, dtype=float)
        offsets = np.array([[0.01, 0.0, 0.0], [-0.005, 0.01, 0.0], [-0.005, -0.01, 0.0]])
        p = c + offsets
        return object_position_alpha(p_thumb=p[0], p_index=p[1], p_middle=p[2],
                                     p_A=self.A, p_B=self.B)

    def test_known_triangles(self):
        assert self.alpha([0.04, 0.0, 0.0]) == pytest.approx(math.pi / 2, abs=1e-12)
        assert self.alpha([0.04, 0.04, 0.0]) == pytest.approx(math.pi / 4, abs=1e-12)
        assert self.alpha([0.04, -0.04, 0.0]) == pytest.approx(3 * math.pi / 4, abs=1e-12)
        assert self.alpha([0.0, 0.0, 0.04]) == pytest.approx(math.pi / 2, abs=1e-12)

    def test_grows_towards_thumb(self):
        alphas = [self.alpha([0.04, y, 0.0]) for y in (0.01, 0.0, -0.01)]
        assert alphas[0] < alphas[1]
        assert alphas[1] < alphas[2]


class TestApproach:
    def test_closes_at_constant_speed_and_stops_per_finger(self):
        config = ApproachConfig()
        approach = Approach(config=config, effort_limit=EFFORT_LIMIT)
        plant = FingerPlant(q_contact=(0.3, 0.5, 0.7))
        state = approach.start(q=plant.q)
        stop_times = [None, None, None]
        for k in steps(3.0):
            previous = state.targets.copy()
            state, tau = approach.update(state=state, q=plant.q, forces=plant.force(), dt=PERIOD)
            assert np.all(np.abs(tau) <= EFFORT_LIMIT)
            moving = ~state.stopped
            np.testing.assert_allclose(state.targets[moving] - previous[moving],
                                       config.speed * PERIOD, rtol=1e-12)
            for i in range(3):
                if state.stopped[i] and stop_times[i] is None:
                    stop_times[i] = k * PERIOD
            plant.advance(tau=tau)
            if Approach.done(state):
                break
        assert Approach.done(state)
        # Each finger stops once its target has passed its wall at 20 deg/s, within 0.1 s of
        # tracking lag.
        for i, q_contact in enumerate((0.3, 0.5, 0.7)):
            reach = q_contact / config.speed
            assert stop_times[i] is not None and reach < stop_times[i] < reach + 0.1
        assert np.all(plant.force() > 0.0)

    def test_close_limit_and_saturation(self):
        config = ApproachConfig(close_limit=0.2, position_gain=100.0)
        approach = Approach(config=config, effort_limit=EFFORT_LIMIT)
        state = approach.start(q=np.zeros(3))
        for _ in steps(2.0):
            state, tau = approach.update(state=state, q=np.zeros(3), forces=np.zeros(3),
                                         dt=PERIOD)
        np.testing.assert_array_equal(state.targets, [0.2, 0.2, 0.2])
        np.testing.assert_array_equal(tau, [EFFORT_LIMIT] * 3)
        assert not Approach.done(state)

    def test_hold_keeps_targets(self):
        approach = Approach(config=ApproachConfig(), effort_limit=EFFORT_LIMIT)
        state = approach.start(q=np.array([0.1, 0.2, 0.3]))
        np.testing.assert_allclose(approach.hold(state=state, q=np.array([0.1, 0.2, 0.3])), 0.0)
        tau = approach.hold(state=state, q=np.array([0.0, 0.2, 0.3]))
        assert tau[0] == pytest.approx(0.1 * ApproachConfig().position_gain, abs=1e-12)


class TestForcePI:
    def pressed_plant(self):
        plant = FingerPlant(q=(0.3, 0.3, 0.3))
        plant.advance(tau=np.full(3, 0.005), duration=0.2)
        return plant

    # The walls' 3000 N/m let a finger sink 0.05 rad at 4 N: the PI is checked against the
    # spring it was tuned with (2 N m/rad), not against a centring that outweighs the force.
    def test_step_response_settles(self):
        pi = ForcePI(config=ForcePIConfig(centring_stiffness=2.0), effort_limit=EFFORT_LIMIT)
        plant = self.pressed_plant()
        q_grasp, state = plant.q.copy(), pi.start()
        f_ref = np.array([4.0, 2.0, 2.0])
        history = []
        for _ in steps(1.5):
            state, tau = pi.update(state=state, f_ref=f_ref, forces=plant.force(), q=plant.q,
                                   q_grasp=q_grasp, dt=PERIOD)
            plant.advance(tau=tau)
            history.append(plant.force())
        history = np.array(history)
        np.testing.assert_allclose(history[-1], f_ref, rtol=0.005)
        np.testing.assert_allclose(history[400:], np.broadcast_to(f_ref, history[400:].shape),
                                   rtol=0.02)
        assert np.all(history.max(axis=0) < 1.1 * f_ref)

    def test_centring_spring(self):
        config = ForcePIConfig()
        pi = ForcePI(config=config, effort_limit=EFFORT_LIMIT)
        _, tau = pi.update(state=pi.start(), f_ref=np.zeros(3), forces=np.zeros(3),
                           q=np.array([0.5, 0.4, 0.3]), q_grasp=np.full(3, 0.4), dt=PERIOD)
        np.testing.assert_allclose(tau, config.centring_stiffness * np.array([-0.1, 0.0, 0.1]),
                                   atol=1e-15)

    def test_holding_spring_spares_the_squeeze(self):
        config = ForcePIConfig(centring_stiffness=2.0, holding_stiffness=8.0)
        pi = ForcePI(config=config, effort_limit=EFFORT_LIMIT)
        q_rest = np.full(3, 0.4)
        for mode, stiffness in ((np.array([0.01, -0.01, -0.01]), 10.0),
                                (0.01 * SQUEEZE_MODE, 2.0)):
            _, tau = pi.update(state=pi.start(), f_ref=np.zeros(3), forces=np.zeros(3),
                               q=q_rest + mode, q_grasp=q_rest, dt=PERIOD, q_hold=q_rest)
            np.testing.assert_allclose(tau, -stiffness * mode, atol=1e-15)
        _, tau = pi.update(state=pi.start(), f_ref=np.zeros(3), forces=np.zeros(3),
                           q=q_rest + 0.01, q_grasp=q_rest, dt=PERIOD)
        np.testing.assert_allclose(tau, np.full(3, -0.02), atol=1e-15)

    def test_saturation_and_anti_windup(self):
        pi = ForcePI(config=ForcePIConfig(centring_stiffness=2.0), effort_limit=EFFORT_LIMIT)
        plant = self.pressed_plant()
        q_grasp, state = plant.q.copy(), pi.start()
        for _ in steps(0.2):
            state, tau = pi.update(state=state, f_ref=np.full(3, 200.0), forces=plant.force(),
                                   q=plant.q, q_grasp=q_grasp, dt=PERIOD)
            np.testing.assert_array_equal(tau, np.full(3, EFFORT_LIMIT))
            plant.advance(tau=tau)
        np.testing.assert_array_equal(state.integral, np.zeros(3))
        f_ref = np.full(3, 2.0)
        for _ in steps(1.0):
            state, tau = pi.update(state=state, f_ref=f_ref, forces=plant.force(), q=plant.q,
                                   q_grasp=q_grasp, dt=PERIOD)
            plant.advance(tau=tau)
        np.testing.assert_allclose(plant.force(), f_ref, rtol=0.03)


class TestObjectPositionPID:
    """alpha' = kappa (u - d): net squeeze imbalance moves the object, d a gravity offset."""

    kappa, disturbance = 0.5, 0.3

    def test_step_response_settles_and_keeps_eq1(self):
        config = ObjectPositionPIDConfig()
        pid = ObjectPositionPID(config=config)
        state, alpha, target = pid.start(), 1.3, 1.5
        # Five of the integral's time constants Kp / Ki.
        for _ in steps(5.0 * config.proportional_gain / config.integral_gain):
            state, f_ref, u = pid.update(state=state, alpha_target=target, alpha=alpha,
                                         dt=PERIOD)
            assert grip_strength(forces=f_ref) == pytest.approx(config.grip_strength, abs=1e-12)
            alpha += self.kappa * (u - self.disturbance) * PERIOD
        assert alpha == pytest.approx(target, abs=1e-4)
        assert u == pytest.approx(self.disturbance, abs=1e-3)

    def test_grip_strength_override_keeps_eq1_and_limits(self):
        config = ObjectPositionPIDConfig()
        pid = ObjectPositionPID(config=config)
        state = pid.start()
        for _ in range(50):
            state, f_ref, u = pid.update(state=state, alpha_target=3.0, alpha=0.0, dt=PERIOD,
                                         grip_strength=9.0)
            assert grip_strength(forces=f_ref) == pytest.approx(9.0, abs=1e-12)
        assert u == pid.action_limits(grip_strength=9.0)[1]
        assert pid.action_limits(grip_strength=9.0)[1] > pid.action_limits()[1]

    def test_saturation_and_anti_windup(self):
        config = ObjectPositionPIDConfig()
        pid = ObjectPositionPID(config=config)
        low, high = pid.action_limits()
        state = pid.start()
        for _ in range(50):
            state, f_ref, u = pid.update(state=state, alpha_target=3.0, alpha=0.0, dt=PERIOD)
        assert u == high
        assert f_ref.min() == pytest.approx(config.min_force, abs=1e-12)
        assert state.integral == 0.0
        state, f_ref, u = pid.update(state=state, alpha_target=0.0, alpha=3.0, dt=PERIOD)
        assert u == low
        assert f_ref.min() == pytest.approx(config.min_force, abs=1e-12)


class TestGraspStateMachine:
    points = np.array([[0.03, -0.005, 0.0], [0.06, 0.01, 0.0], [0.06, -0.01, 0.0]])

    def run_machine(self, config, duration, grasp=True, machine_state=None, plant=None):
        machine = GraspStateMachine(config=config)
        s = machine_state or machine.initial_state()
        plant = plant or FingerPlant()
        for _ in steps(duration):
            f = plant.force()
            s = machine.step(s, grasp=grasp, q=plant.q, forces=f, points=self.points,
                             in_contact=f > 0.05)
            plant.advance(tau=s.effort, duration=PERIOD)
        return s, plant

    def test_approach_then_stabilize(self):
        config = GraspStabilizerConfig()
        s, plant = self.run_machine(config=config, duration=2.0)
        assert s.mode == GraspMode.STABILIZE
        g = config.object_position.grip_strength
        np.testing.assert_allclose(s.f_ref, [g, g / 2, g / 2], atol=1e-9)
        np.testing.assert_allclose(plant.force(), s.f_ref, rtol=0.02)

    def test_grip_strength_argument_replaces_the_config(self):
        machine = GraspStateMachine(config=GraspStabilizerConfig())
        s, plant = machine.initial_state(), FingerPlant()
        for _ in steps(2.0):
            f = plant.force()
            s = machine.step(s, grasp=True, q=plant.q, forces=f, points=self.points,
                             in_contact=f > 0.05, grip_strength=6.0)
            plant.advance(tau=s.effort, duration=PERIOD)
        assert s.mode == GraspMode.STABILIZE
        assert grip_strength(forces=s.f_ref) == pytest.approx(6.0, abs=1e-9)
        assert grip_strength(forces=plant.force()) == pytest.approx(6.0, abs=0.12)

    def test_baseline_holds_and_release_opens(self):
        config = dataclasses.replace(GraspStabilizerConfig(), stabilization=False)
        s, plant = self.run_machine(config=config, duration=1.5)
        assert s.mode == GraspMode.HOLD
        assert np.all(plant.force() > 0.0)
        s, plant = self.run_machine(config=config, duration=1.0, grasp=False, machine_state=s,
                                    plant=plant)
        assert s.mode == GraspMode.OPEN
        np.testing.assert_allclose(plant.force(), 0.0)
        np.testing.assert_allclose(plant.q, 0.0, atol=0.02)


class TestConfigYaml:
    def test_load_typed(self):
        config = yaml_load_typed(schema=GraspStabilizerConfig, data="""
period: 0.004
stabilization: false
open_non_proximal: [0.1, 0.2]
force: {integral_gain: 0.3}
object_position: {grip_strength: 6.0}
""")
        assert config.period == 0.004
        assert not config.stabilization
        assert config.open_non_proximal == [0.1, 0.2]
        assert config.force.integral_gain == 0.3
        assert config.force.lever_arm == ForcePIConfig().lever_arm
        assert config.object_position.grip_strength == 6.0
        assert config.approach == ApproachConfig()


class TestConfigValidation:
    """A stabilizer config it cannot run with is refused in one line naming the field."""

    def test_defaults_pass(self):
        GraspStabilizerConfig().validate()

    @pytest.mark.parametrize(("change", "field"), [
        (lambda c: setattr(c.approach, "speed", 0.0), "grasp_controller.approach.speed"),
        (lambda c: setattr(c, "period", math.inf), "grasp_controller.period"),
        (lambda c: setattr(c.force, "holding_stiffness", -1.0),
         "grasp_controller.force.holding_stiffness"),
        (lambda c: setattr(c.object_position, "integral_gain", math.nan),
         "grasp_controller.object_position.integral_gain"),
        (lambda c: setattr(c, "open_proximal", [0.0, 0.0]), "grasp_controller.open_proximal"),
    ])
    def test_bad_field_named(self, change, field):
        config = GraspStabilizerConfig()
        change(config)
        with pytest.raises(UserInputError, match=re.escape(field + " = ")) as error:
            config.validate()
        assert "\n" not in str(error.value)

    def test_scenario_file(self, tmp_path):
        path = tmp_path / "slow.scenario.yaml"
        path.write_text("grasp_controller:\n  approach: {speed: 0.0}\n")
        with pytest.raises(UserInputError, match="grasp_controller.approach.speed"):
            load_scenario(path)


class TestHoldingMatrix:
    """The holding spring acts against the object's motion in the hand, not on the squeeze."""

    config = ForcePIConfig(holding_stiffness=8.0)

    def test_modes_are_eigenvectors(self):
        K = holding_matrix(self.config)
        np.testing.assert_allclose(K, K.T, atol=0.0)
        np.testing.assert_allclose(K @ SQUEEZE_MODE, np.zeros(3), atol=1e-14)
        for mode in (np.array([1.0, -1.0, -1.0]), np.array([0.0, 1.0, -1.0])):
            np.testing.assert_allclose(K @ mode, 8.0 * mode, atol=1e-14)

    def test_squeeze_follows_eq_1(self):
        # The thumb's force is the two fingers' sum in Eq. 1's balanced grip.
        np.testing.assert_allclose(SQUEEZE_MODE / SQUEEZE_MODE[1], [2.0, 1.0, 1.0])
        assert np.linalg.norm(SQUEEZE_MODE) == pytest.approx(1.0, abs=1e-15)

    def test_zero_stiffness_is_no_spring(self):
        np.testing.assert_array_equal(holding_matrix(ForcePIConfig(holding_stiffness=0.0)),
                                      np.zeros((3, 3)))

    def test_state_follows_the_matrix_between_updates(self):
        machine = GraspStateMachine(GraspStabilizerConfig(force=self.config))
        s = dataclasses.replace(machine.initial_state(),
                                stiffness=machine.force.stiffness(holding=True),
                                q_sample=np.full(3, 0.4))
        drift = np.array([0.01, -0.01, -0.01])
        np.testing.assert_allclose(s.effort_at(np.full(3, 0.4) + drift, EFFORT_LIMIT),
                                   -10.0 * drift, atol=1e-15)
        squeeze = 0.01 * SQUEEZE_MODE
        np.testing.assert_allclose(s.effort_at(np.full(3, 0.4) + squeeze, EFFORT_LIMIT),
                                   -2.0 * squeeze, atol=1e-15)


class FixedTarget:
    """A stand-in GMM predicting one alpha_o target and fixed non-proximal joints [rad]."""

    n_outputs = 4

    def __init__(self, alpha_target: float, non_proximal=(0.0, 0.0, 0.0)):
        self.alpha_target = alpha_target
        self.non_proximal = np.asarray(non_proximal, dtype=float)

    def predict(self, edges: np.ndarray) -> tuple[float, np.ndarray]:
        return self.alpha_target, self.non_proximal.copy()


class TestNonProximalTargets:
    """The GMM's non-proximal targets are reached at the fingers' closing speed, not in a step
    that would pull the fingertips off the object."""

    points = TestGraspStateMachine.points
    config = GraspStabilizerConfig(open_non_proximal=[0.3, 0.3, 0.3])

    def run(self, predicted, periods: int) -> list[np.ndarray]:
        machine = GraspStateMachine(self.config, FixedTarget(1.5, predicted))
        s = dataclasses.replace(machine.initial_state(), mode=GraspMode.STABILIZE,
                                q_grasp=np.full(3, math.nan))
        targets = []
        for _ in range(periods):
            s = machine.step(s, grasp=True, q=np.full(3, 0.3), forces=np.ones(3),
                             points=self.points, in_contact=np.ones(3, dtype=bool))
            targets.append(s.non_proximal)
        return targets

    def test_one_period_moves_at_the_closing_speed(self):
        step = self.config.approach.speed * self.config.period
        first = self.run([0.05, 0.3 + 0.5 * step, 0.9], periods=1)[0]
        np.testing.assert_allclose(first, [0.3 - step, 0.3 + 0.5 * step, 0.3 + step],
                                   rtol=0, atol=1e-12)

    def test_reaches_the_prediction_without_overshoot(self):
        predicted = np.array([0.05, 0.3, 0.5])
        targets = np.array(self.run(predicted, periods=40))
        np.testing.assert_allclose(targets[-1], predicted, rtol=0, atol=1e-12)
        assert np.all(targets[:, 0] >= predicted[0])
        assert np.all(targets[:, 2] <= predicted[2])
        assert not np.allclose(targets[25], predicted)


class TestSpringRests:
    """The centring holds the grasp all three fingertips make; the holding spring waits for
    alpha_o at its target."""

    points = TestGraspStateMachine.points
    q = np.array([0.3, 0.35, 0.4])
    config = GraspStabilizerConfig(force=ForcePIConfig(holding_stiffness=8.0))

    def stabilizing(self, gmm=None):
        machine = GraspStateMachine(self.config, gmm)
        s = dataclasses.replace(machine.initial_state(), mode=GraspMode.STABILIZE,
                                q_grasp=np.full(3, math.nan))
        return machine, s

    def step(self, machine, s, in_contact, q=None):
        return machine.step(s, grasp=True, q=self.q if q is None else q, forces=np.ones(3),
                            points=self.points, in_contact=np.asarray(in_contact))

    def alpha(self) -> float:
        c = self.config
        return object_position_alpha(*self.points, c.thumb_base, c.middle_base)

    def test_centring_follows_until_every_fingertip_touches(self):
        machine, s = self.stabilizing()
        for _ in range(3):
            s = self.step(machine, s, [True, True, False])
            assert np.isnan(s.q_grasp).all()
        s = self.step(machine, s, [True, True, True])
        np.testing.assert_array_equal(s.q_grasp, self.q)
        s = self.step(machine, s, [True, True, True], q=self.q + 0.01)
        np.testing.assert_array_equal(s.q_grasp, self.q)

    def test_no_spring_while_following(self):
        machine, s = self.stabilizing()
        s = self.step(machine, s, [True, True, False])
        still = self.step(machine, s, [True, True, False])
        moved = self.step(machine, s, [True, True, False], q=self.q + np.array([0.02, -0.02, 0]))
        np.testing.assert_array_equal(moved.effort, still.effort)

    def test_holding_waits_for_alpha_near_its_target(self):
        tolerance = self.config.force.holding_tolerance
        machine, s = self.stabilizing(FixedTarget(self.alpha() + 2.0 * tolerance))
        for _ in range(50):
            s = self.step(machine, s, [True, True, True])
        np.testing.assert_array_equal(s.q_grasp, self.q)
        assert np.isnan(s.q_hold).all()
        np.testing.assert_array_equal(s.stiffness, machine.force.stiffness(holding=False))
        machine, s = self.stabilizing(FixedTarget(self.alpha() + 0.5 * tolerance))
        s = self.step(machine, s, [True, True, True])
        np.testing.assert_array_equal(s.q_hold, self.q)
        np.testing.assert_array_equal(s.stiffness, machine.force.stiffness(holding=True))
