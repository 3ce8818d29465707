"""The handover supervisor (paper Sec. 3.5 and Fig. 1), a pure state machine.

Stages, on simulation time (no sleeps):

1. FIRST_GRASP: the first hand grasps and stabilizes (Sec. 3.1); we go on
   once it has held the object by touch for `settle` seconds.
2. GAZE: the neck turns to put the first hand on the optical axis (the
   `gaze` service gives the neck target).
3. PERCEIVE: acquire and filter the cloud, localize, select the pose (Secs.
   3.2-3.4). This is one call to the `perceive` service, which returns a
   plan or a failure with its reason.
4. APPROACH: both arms move to the selected configuration q_j*, the second
   hand passing its approach waypoint (Sec. 3.5). The last segment stops at the second
   hand's first fingertip contact (corrections.guarded_approach; slowly with
   corrections.tactile_second_grasp); the contacts re-centre the grasp pose, and the hand
   steps off the surface they met before it goes on and closes.
5. SECOND_GRASP: the second hand grasps, with the grip strength the plan
   asks for the selected pose; it must hold by touch for `stable_duration`
   seconds and then grip with `min_grip_fraction` of that strength.
6. RELEASE: only then does the first hand open.
7. RETRACT: the open first hand backs off the object (the plan's retreat
   posture, chosen so that the move home from it keeps clear of the object).
8. CHECK: both arms move home, the second carrying the object. The paper's
   success criterion is that the object stays in the second hand while the
   arm moves (Table 3).

Safety: the first hand's command becomes RELEASE in exactly one transition,
SECOND_GRASP -> RELEASE, which requires the second hand to hold. A failure
before it (first grasp, perception, second grasp) is retried up to
`max_attempts` times where a retry makes sense (after a failed second grasp
the second hand backs off through its waypoint and both arms return home,
where the camera sees the first hand), then ends in ABORTED with the object
still in the first hand and the reason recorded.

Faults (issue 23): a fingertip sensor that reads NaN (dropped out) or repeats a nonzero
reading bit for bit for `stale_samples` samples (frozen) makes its hand's touch invalid: that
hand neither holds nor counts as having lost the object until the sensor is back, so a frozen
reading cannot fake the second hand's hold. PERCEIVE does not look with the first hand's
sensor invalid, or with an encoder reading `max_tracking_error` off its command (the cloud
filter and the pose selection read the encoders); either is a failed attempt, retried. From
GAZE to the end of APPROACH the first hand must keep holding, lapses up to `lost_grace`
aside (an object pushed out of it ends the run, with the second hand not yet at it).
"""

import dataclasses
import enum
from typing import Protocol

import numpy as np

from handover_drake.grasp.controllers import grip_strength
from handover_drake.grasp.stabilizer import GraspCommand
from handover_drake.handover.config import SupervisorConfig
from handover_drake.handover.trajectory import Segment, evaluate


class Stage(enum.IntEnum):
    FIRST_GRASP = 0
    GAZE = 1
    PERCEIVE = 2
    APPROACH = 3
    SECOND_GRASP = 4
    RELEASE = 5
    RETRACT = 6
    CHECK = 7
    DONE = 8
    ABORTED = 9


@dataclasses.dataclass(frozen=True)
class Touch:
    """What one hand's touch says: its stabilizer engaged, contacts, fingertip forces."""

    stabilized: bool
    in_contact: tuple[bool, bool, bool]
    forces: tuple[float, float, float]
    setpoints: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """The stabilizer's force set-points (N)."""
    valid: tuple[bool, bool, bool] = (True, True, True)
    """Per fingertip, whether its sensor reads (not dropped out or frozen); set by the
    supervisor from the readings' history."""

    @property
    def sensed(self) -> bool:
        """Every fingertip sensor reads: what the touch says can be believed."""
        return all(self.valid)

    def holds(self, min_force: float) -> bool:
        return (self.sensed and self.stabilized and all(self.in_contact)
                and min(self.forces) >= min_force)

    def contacts(self, threshold: float) -> np.ndarray:
        """Which fingertips touch (bool (3,)): a valid sensor reading a finite force above
        `threshold` (N); a dropped-out (NaN) or frozen reading never counts, since it says
        nothing of where the object is."""
        forces = np.asarray(self.forces, dtype=float)
        return np.asarray(self.valid, dtype=bool) & (np.nan_to_num(forces, nan=0.0) > threshold)

    def grips(self, fraction: float) -> bool:
        """Whether the grip strength (Eq. 1) has reached `fraction` of its set-points'."""
        return grip_strength(self.forces) >= fraction * grip_strength(self.setpoints)


@dataclasses.dataclass(frozen=True)
class Plan:
    """Controlled-joint targets (torso, neck, left arm, right arm) of the approach and of
    the first hand's retreat after the release (q_final with the first arm backed off)."""

    q_waypoint: np.ndarray
    q_final: np.ndarray
    q_retreat: np.ndarray | None = None
    """None: no retreat, the first arm goes straight home."""
    second_grip_strength: float = 0.0
    """The second hand's grip strength g for the selected pose (N); 0: its config's."""
    second_holds_alpha: bool = False
    """The selected pose is a fingertip pinch: the second hand holds alpha_o where its grasp
    put it instead of seeking the GMM's target, because the GMM learnt palm grasps and its
    target pushes a pinch's thumb against its fingers; palm grasps keep the target (see
    docs/decisions.md, "Fingertip pinches hold alpha_o")."""
    approach: tuple[np.ndarray, ...] = ()
    """Targets on the straight approach between q_waypoint and q_final, from the waypoint on:
    the second hand moves through them to the object and back."""

    def back_off(self, q_reference: np.ndarray, second_arm: np.ndarray) -> tuple:
        """The approach's via points in reverse, q_reference elsewhere than the second arm."""
        via = []
        for q in self.approach[::-1]:
            point = np.array(q_reference, dtype=float)
            point[second_arm] = q[second_arm]
            via.append(point)
        return tuple(via)


def look_point(plan: Plan) -> np.ndarray:
    """Where the second hand stops for the look at both hands: the approach's last via
    point, nearest the object (the calibration's rotation moves the hands apart in the cloud
    in proportion to their distance), or the waypoint when the approach has none."""
    return plan.approach[-1] if plan.approach else plan.q_waypoint


@dataclasses.dataclass(frozen=True)
class PerceptionResult:
    """The outcome of one acquisition -> filter -> localization -> selection."""

    ok: bool
    reason: str = ""
    plan: Plan | None = None
    record: dict = dataclasses.field(default_factory=dict)
    """Whatever the pipeline reports (per-stage seconds, estimate, selected candidate)."""


class Services(Protocol):
    """What the supervisor asks of the rest of the pipeline."""

    def gaze(self, q_reference: np.ndarray) -> np.ndarray:
        """The controlled-joint target that looks at the first hand from `q_reference`."""

    def perceive(self, attempt: int) -> PerceptionResult:
        """Acquire, filter, localize and select; one attempt."""

    def correct(self, plan: Plan) -> tuple[Plan, dict]:
        """The plan with its approach corrected by a look at both hands, and what the look
        measured (called at the look point, the approach's last via point, when
        config.corrections.second_hand_look is on)."""

    def hand_travel(self, q_start: np.ndarray, q_end: np.ndarray) -> float:
        """How far the second hand moves between two controlled-joint targets (m, by the
        encoders' kinematics): the slow final approach's length
        (config.corrections.tactile_second_grasp)."""

    def recentre(self, plan: Plan, q_now: np.ndarray, second: Touch
                 ) -> tuple[Plan, np.ndarray, dict]:
        """The plan with its grasp pose moved by the second hand's first contacts; q_from,
        q_now with the second hand moved the same and corrections.touch_clearance further
        off the surface the contacts met; and what they measured (called at the first
        contact of the watched final approach, the arms commanded at q_now)."""


@dataclasses.dataclass(frozen=True)
class SupervisorState:
    stage: Stage
    stage_start: float
    attempt: int
    first_command: GraspCommand
    second_command: GraspCommand
    segments: tuple[Segment, ...]
    hold_since: float | None = None
    lost_since: float | None = None
    failure: str = ""
    retries: tuple[tuple[float, str], ...] = ()
    """The failures that were retried, with their times."""
    perception: PerceptionResult | None = None
    history: tuple[tuple[float, str], ...] = ()
    last_forces: tuple[tuple[float, ...], ...] = ((), ())
    """The first and the second hand's fingertip forces at the previous step (N)."""
    unchanged: tuple[tuple[int, ...], ...] = ((0, 0, 0), (0, 0, 0))
    """Per hand and fingertip, how many steps in a row its nonzero force read the same."""
    sensed: tuple[tuple[bool, ...], ...] = ((True, True, True), (True, True, True))
    """Per hand and fingertip, whether its sensor read at the previous step (Touch.valid)."""
    alarms: tuple[tuple[float, str], ...] = ()
    """The sensor faults noticed, with their times (a fingertip's sensor going invalid)."""
    looking: bool = False
    """APPROACH stops at its last via point for the look (corrections.second_hand_look): the
    rest of the approach is planned once the look has corrected it."""
    touching: bool = False
    """The last segment is the final approach, watched for the second hand's first contact
    (corrections.guarded_approach, corrections.tactile_second_grasp)."""

    @property
    def finished(self) -> bool:
        return self.stage in (Stage.DONE, Stage.ABORTED)

    def __deepcopy__(self, memo: dict) -> "SupervisorState":
        """The value is immutable (never changed in place), so Drake's state copies share it."""
        return self


class Supervisor:
    """The state machine; `q_home` is the controlled-joint posture at start (20 values).

    `first_arm` and `second_arm` are the index arrays of each arm's 7 joints in
    the controlled-joint vector.
    """

    def __init__(
        self,
        config: SupervisorConfig,
        q_home: np.ndarray,
        first_arm: np.ndarray,
        second_arm: np.ndarray,
    ):
        self.config = config
        self.q_home = np.asarray(q_home, dtype=float)
        self.first_arm = np.asarray(first_arm)
        self.second_arm = np.asarray(second_arm)

    def initial(self, t: float = 0.0) -> SupervisorState:
        return SupervisorState(
            stage=Stage.FIRST_GRASP,
            stage_start=t,
            attempt=0,
            first_command=GraspCommand.GRASP,
            second_command=GraspCommand.RELEASE,
            segments=(),
            history=((t, Stage.FIRST_GRASP.name),),
        )

    def _goto(self, state: SupervisorState, stage: Stage, t: float, **changes) -> SupervisorState:
        return dataclasses.replace(
            state,
            stage=stage,
            stage_start=t,
            hold_since=None,
            lost_since=None,
            history=state.history + ((t, stage.name),),
            **changes,
        )

    def _reference(self, state: SupervisorState) -> np.ndarray:
        """Where the arms were last sent."""
        return state.segments[-1].q_end if state.segments else self.q_home

    def _move(self, state: SupervisorState, t: float, q: np.ndarray, duration: float,
              via: tuple[np.ndarray, ...] = ()):
        return state.segments + (Segment(t, t + duration, self._reference(state), q, via),)

    def _abort(self, state: SupervisorState, t: float, reason: str) -> SupervisorState:
        """Stop with the object in the first hand; the second hand opens and goes home,
        backing off through its approach waypoint first when it is at the object."""
        decided = t
        segments = state.segments
        at_object = state.stage in (Stage.APPROACH, Stage.SECOND_GRASP)
        if at_object and state.perception is not None and state.perception.plan is not None:
            plan = state.perception.plan
            q = self._reference(state).copy()
            q[self.second_arm] = plan.q_waypoint[self.second_arm]
            segments = self._move(state, t, q, self.config.final_duration,
                                  plan.back_off(q, self.second_arm))
            state = dataclasses.replace(state, segments=segments)
            t = segments[-1].t_end
        q = self._reference(state).copy()
        q[self.second_arm] = self.q_home[self.second_arm]
        if not np.allclose(q, self._reference(state)):
            segments = self._move(state, t, q, self.config.approach_duration)
        return self._goto(
            state,
            Stage.ABORTED,
            decided,
            failure=reason,
            second_command=GraspCommand.RELEASE,
            segments=segments,
        )

    def _watch(self, state: SupervisorState, t: float, first: Touch,
               second: Touch) -> tuple[SupervisorState, Touch, Touch]:
        """Mark each fingertip's sensor invalid while it reads NaN, or the same nonzero force
        for stale_samples steps in a row (a live contact force never repeats to the bit)."""
        touches, unchanged, alarms = [], [], state.alarms
        for role, touch, last, counts, before in zip(
                ("first", "second"), (first, second), state.last_forces, state.unchanged,
                state.sensed, strict=True):
            counts = tuple(
                count + 1 if last and f == last[i] and f != 0.0 else 0
                for i, (f, count) in enumerate(zip(touch.forces, counts, strict=True))
            )
            valid = tuple(bool(np.isfinite(f)) and count < self.config.stale_samples
                          for f, count in zip(touch.forces, counts, strict=True))
            for finger, (f, was, now) in enumerate(zip(touch.forces, before, valid,
                                                       strict=True)):
                if was and not now:
                    what = "frozen" if np.isfinite(f) else "dropped out"
                    alarms += ((t, f"{role} hand's fingertip {finger} sensor {what}"),)
            touches.append(dataclasses.replace(touch, valid=valid))
            unchanged.append(counts)
        state = dataclasses.replace(
            state, last_forces=(first.forces, second.forces), unchanged=tuple(unchanged),
            sensed=(touches[0].valid, touches[1].valid), alarms=alarms)
        return state, touches[0], touches[1]

    def _tracking_error(self, state: SupervisorState, t: float,
                        q_measured: np.ndarray | None) -> float:
        """The largest difference between the encoders' reading and the command (rad)."""
        if q_measured is None:
            return 0.0
        q_command, _ = evaluate(state.segments, self.q_home, t)
        return float(np.max(np.abs(np.asarray(q_measured) - q_command)))

    def _kept_by_first(self, state: SupervisorState, t: float,
                       first: Touch) -> tuple[SupervisorState, bool]:
        """Whether the first hand has not lost the object for longer than lost_grace; an
        invalid sensor says nothing either way."""
        if not first.sensed or first.holds(self.config.min_hold_force):
            return dataclasses.replace(state, lost_since=None), True
        since = t if state.lost_since is None else state.lost_since
        return dataclasses.replace(state, lost_since=since), t - since <= self.config.lost_grace

    def _look(self, state: SupervisorState, t: float, services: Services) -> SupervisorState:
        """Turn the neck to the first hand (from where the arms were last sent), then GAZE."""
        target = services.gaze(self._reference(state))
        segments = self._move(state, t, target, self.config.gaze_duration)
        return self._goto(state, Stage.GAZE, t, segments=segments)

    def _after_look(self, state: SupervisorState, t: float, services: Services) -> SupervisorState:
        """The approach from the look point on, as the look at both hands corrected it; the
        corrected plan replaces the perceived one (the back-off follows it too)."""
        plan, look = services.correct(state.perception.plan)
        record = dict(state.perception.record, second_hand_look=look)
        perception = dataclasses.replace(state.perception, plan=plan, record=record)
        state = dataclasses.replace(state, perception=perception, looking=False)
        return self._final(state, t, plan, services)

    def _final(self, state: SupervisorState, t: float, plan: Plan, services: Services,
               via: tuple[np.ndarray, ...] = ()) -> SupervisorState:
        """The last segment, from where the arms were last sent to the grasp pose: in
        final_duration (watched for the first contact with corrections.guarded_approach), or
        slowly and watched with corrections.tactile_second_grasp."""
        q_start = self._reference(state)
        corrections = self.config.corrections
        if not corrections.tactile_second_grasp:
            final = Segment(t, t + self.config.final_duration, q_start, plan.q_final, via)
            return dataclasses.replace(state, segments=state.segments + (final,),
                                       touching=corrections.guarded_approach)
        duration = corrections.touch_duration(services.hand_travel(q_start, plan.q_final))
        final = Segment(t, t + duration, q_start, plan.q_final)
        return dataclasses.replace(state, segments=state.segments + (final,), touching=True)

    def _watch_touch(self, state: SupervisorState, t: float, second: Touch,
                     services: Services) -> SupervisorState:
        """During the watched final approach: at the second hand's first contact, the rest of
        the approach goes from where the arms are commanded now, through the step off the
        surface (Services.recentre's q_from), to the grasp pose the contacts re-centred, at
        corrections.touch_speed; at the planned end without one, nothing."""
        corrections = self.config.corrections
        final = state.segments[-1]
        if t < final.t_start:  # still on the way to the approach's last via point
            return state
        touched = second.contacts(corrections.contact_force)
        if not touched.any():
            if t < final.t_end:
                return state
            if not corrections.tactile_second_grasp:
                return dataclasses.replace(state, touching=False)
            record = dict(state.perception.record, tactile_second_grasp={"contact": False})
            return dataclasses.replace(state, touching=False, perception=dataclasses.replace(
                state.perception, record=record))
        q_now, _ = evaluate(state.segments, self.q_home, t)
        plan, q_from, measured = services.recentre(state.perception.plan, q_now, second)
        measured = dict(measured, contact=True, t=t, touched=touched.tolist())
        record = dict(state.perception.record, tactile_second_grasp=measured)
        perception = dataclasses.replace(state.perception, plan=plan, record=record)
        duration = corrections.touch_duration(services.hand_travel(q_now, q_from)
                                              + services.hand_travel(q_from, plan.q_final))
        rest = Segment(t, t + duration, q_now, plan.q_final, (q_from,))
        return dataclasses.replace(state, perception=perception, touching=False,
                                   segments=state.segments + (rest,))

    def _held_long_enough(
        self, state: SupervisorState, t: float, touch: Touch, duration: float
    ) -> tuple[SupervisorState, bool]:
        if not touch.holds(self.config.min_hold_force):
            return dataclasses.replace(state, hold_since=None), False
        since = t if state.hold_since is None else state.hold_since
        return dataclasses.replace(state, hold_since=since), t - since >= duration

    def step(
        self,
        state: SupervisorState,
        t: float,
        first: Touch,
        second: Touch,
        services: Services,
        q_measured: np.ndarray | None = None,
    ) -> SupervisorState:
        """Advance the state machine at time t; `q_measured` is the encoders' reading of the
        controlled joints (None: not checked)."""
        c = self.config
        elapsed = t - state.stage_start
        state, first, second = self._watch(state, t, first, second)
        if state.stage == Stage.FIRST_GRASP:
            state, ready = self._held_long_enough(state, t, first, c.settle)
            if ready:
                return self._look(state, t, services)
            if elapsed > c.first_grasp_timeout:
                return self._abort(state, t, "first grasp not stable")
            return state
        if state.stage in (Stage.GAZE, Stage.APPROACH):
            state, kept = self._kept_by_first(state, t, first)
            if not kept:
                return self._abort(state, t, "object lost from the first hand")
        if state.stage == Stage.GAZE:
            if t >= state.segments[-1].t_end + c.gaze_duration:
                return self._goto(state, Stage.PERCEIVE, t)
            return state
        if state.stage == Stage.PERCEIVE:
            error = self._tracking_error(state, t, q_measured)
            if not first.sensed:
                result = PerceptionResult(ok=False, reason="first hand's fingertip sensor "
                                          "dropped out or frozen")
            elif error > c.max_tracking_error:
                result = PerceptionResult(ok=False, reason=f"encoder reading {error:.3f} rad "
                                          f"off its command (> {c.max_tracking_error:g} rad)")
            elif not first.holds(c.min_hold_force):
                return self._abort(state, t, "object lost from the first hand")
            else:
                result = services.perceive(state.attempt)
            state = dataclasses.replace(state, perception=result, attempt=state.attempt + 1)
            if not result.ok:
                if state.attempt >= c.max_attempts:
                    return self._abort(state, t, result.reason)
                state = dataclasses.replace(state, retries=state.retries + ((t, result.reason),))
                return self._look(state, t, services)
            segments = self._move(state, t, result.plan.q_waypoint, c.approach_duration)
            if c.corrections.second_hand_look:
                plan = result.plan
                start = segments[-1].t_end
                look = Segment(start, start + c.final_duration, plan.q_waypoint,
                               look_point(plan), plan.approach[:-1])
                return self._goto(state, Stage.APPROACH, t, segments=segments + (look,),
                                  looking=True)
            plan = result.plan
            start = segments[-1].t_end
            via = plan.approach
            if c.corrections.tactile_second_grasp and plan.approach:
                # At the usual pace to the approach's last via point, slowly from there.
                segments += (Segment(start, start + c.final_duration, plan.q_waypoint,
                                     look_point(plan), plan.approach[:-1]),)
                start, via = segments[-1].t_end, ()
            state = self._goto(state, Stage.APPROACH, t, segments=segments)
            return self._final(state, start, plan, services, via)
        if state.stage == Stage.APPROACH:
            if state.looking:
                if t >= state.segments[-1].t_end + c.corrections.look_settle:
                    return self._after_look(state, t, services)
                return state
            if state.touching:
                return self._watch_touch(state, t, second, services)
            if t >= state.segments[-1].t_end + c.arrive_settle:
                return self._goto(state, Stage.SECOND_GRASP, t, second_command=GraspCommand.GRASP)
            return state
        if state.stage == Stage.SECOND_GRASP:
            state, ready = self._held_long_enough(state, t, second, c.stable_duration)
            if ready and second.grips(c.min_grip_fraction) and first.holds(c.min_hold_force):
                return self._goto(state, Stage.RELEASE, t, first_command=GraspCommand.RELEASE)
            if elapsed > c.second_grasp_timeout:
                if state.attempt >= c.max_attempts:
                    return self._abort(state, t, "second grasp not stable")
                # Back off through the waypoint, both arms home (in view), look again.
                state = dataclasses.replace(
                    state, retries=state.retries + ((t, "second grasp not stable"),)
                )
                plan = state.perception.plan
                back = self._move(state, t, plan.q_waypoint, c.final_duration,
                                  plan.back_off(plan.q_waypoint, self.second_arm))
                state = dataclasses.replace(
                    state, second_command=GraspCommand.RELEASE, segments=back
                )
                q_home = self._reference(state).copy()
                q_home[self.first_arm] = self.q_home[self.first_arm]
                q_home[self.second_arm] = self.q_home[self.second_arm]
                home = self._move(state, back[-1].t_end, q_home, c.approach_duration)
                state = dataclasses.replace(state, segments=home)
                return self._look(state, home[-1].t_end, services)
            return state
        if state.stage == Stage.RELEASE:
            if elapsed >= c.release_duration:
                if not second.holds(c.min_hold_force):
                    return self._goto(state, Stage.ABORTED, t, failure="dropped at release")
                plan = state.perception.plan
                if plan.q_retreat is None:
                    return self._goto(state, Stage.RETRACT, t)
                q = self._reference(state).copy()
                q[self.first_arm] = plan.q_retreat[self.first_arm]
                return self._goto(
                    state, Stage.RETRACT, t,
                    segments=self._move(state, t, q, c.retreat_duration),
                )
            return state
        if state.stage == Stage.RETRACT:
            if t >= state.segments[-1].t_end:
                q = self._reference(state).copy()
                q[self.first_arm] = self.q_home[self.first_arm]
                q[self.second_arm] = self.q_home[self.second_arm]
                return self._goto(
                    state, Stage.CHECK, t, segments=self._move(state, t, q, c.check_duration)
                )
            return state
        if state.stage == Stage.CHECK:
            if second.holds(c.min_hold_force):
                state = dataclasses.replace(state, lost_since=None)
            elif second.sensed:
                since = t if state.lost_since is None else state.lost_since
                state = dataclasses.replace(state, lost_since=since)
                if t - since > c.check_grace:
                    return self._goto(
                        state, Stage.ABORTED, t, failure="object fell from the second hand"
                    )
            if elapsed >= c.check_duration:
                return self._goto(state, Stage.DONE, t)
            return state
        return state
