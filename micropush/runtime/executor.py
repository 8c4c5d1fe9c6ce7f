"""Execute an experiment's state machine against a rig, block by block, forward only.

States only *describe* actions; this executor carries them out through a registry of
action handlers (``tare``, ``wait``, ``move_to``, ``approach``, ``move``), each built on
one primitive, the guarded move: move along a line at a speed until one of a set of
events, the end of the move, the force limit or a fault. The rig's guard carries it out
(:class:`~micropush.hardware.protocols.Guard`), wherever it runs: in the rig's fast
loop, or on the host over each block the rig reads; the move's status carries the event
that ended it, and every block the rig delivers carries the events its guard found.

The rig only ever runs forward, and every guarded move records the event's sample and
the sample on which motion stopped. The state machine (``transitions``) reacts
to the outcome events only; its transitions are recorded.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol, cast

import numpy as np
from pydantic import ValidationError

from micropush.errors import (
    HardwareError,
    MicropushError,
    RecordError,
    SafetyViolation,
)
from micropush.events import SAFETY_EVENTS, Event
from micropush.fsm import CompiledMachine
from micropush.hardware.block import Frame, SampleBlock
from micropush.hardware.protocols import Rig, StreamingGuard
from micropush.hardware.status import MoveStatus
from micropush.hardware.streams import MotionStream, StreamRequest
from micropush.mechanics.geometry import (
    EDGE_DIRECTIONS,
    edge_facing,
    edge_point,
    fit_edge,
    inside_friction_cone,
    outward_normals,
    pose_from_edge,
    push_angle,
    rotation,
)
from micropush.runtime.interrupt import StopRequest
from micropush.runtime.safety import Limits, Supervisor
from micropush.signals.bank import force_rate
from micropush.spec.expressions import (
    EdgeView,
    EventView,
    ExpressionError,
    PartView,
    PoseView,
    TipView,
    evaluate,
)
from micropush.spec.machine import si_value

__all__ = [
    "Abort",
    "Executor",
    "Outcome",
    "Recording",
    "Scope",
    "Steer",
    "StopRecord",
    "robust_rms",
]


#: Camera frames the final pose estimate averages over.
ESTIMATE_FRAMES = 5

#: A streamed move's steering: given the block just read (None before the first) and the
#: stream, send commands and say how many samples to read next (None: the usual block).
Steer = Callable[[SampleBlock | None, MotionStream], int | None]

#: The unit a stream command's value is recorded in, by mode.
_COMMAND_UNITS = {"velocity": "um_per_s", "setpoint": "um"}

#: What an aborted stream's reason means, for the run's summary.
_ABORT_REASONS = {
    "speed": "a command asked for more than its speed bound",
    "travel": "it reached the edge of its travel box",
    "silence": "its commands stopped coming for longer than its timeout",
}


def robust_rms(x: np.ndarray) -> float:
    """The RMS of Gaussian noise that has this median absolute deviation (N): a noise
    figure that a spike or a step in the samples does not inflate."""
    finite = x[np.isfinite(x)]
    if not len(finite):
        return float("nan")
    return float(1.4826 * np.median(np.abs(finite - np.median(finite))))


class StateTimeout(Exception):
    """Raised inside the executor when a state's ``timeout`` has passed (motion has
    stopped); ``owner`` is the index of that state's deadline, so the machine that owns
    the state ends it with the ``timeout`` event and inner machines unwind."""

    def __init__(self, owner: int) -> None:
        super().__init__(f"deadline {owner} passed")
        self.owner = owner


@dataclass(frozen=True)
class _Pause:
    """A wait of ``duration`` (s) the runtime makes itself (while a stage turns)."""

    duration: float


class Abort(Exception):
    """Raised inside the executor to end the run as ``aborted``; ``event`` names what
    ended it (``force_limit``, ``fault``, ``travel_limit``, ``interrupted``,
    ``record_failed``, or ``aborted`` for a nested macro's abort), as its transitions
    record it."""

    def __init__(self, reason: str, event: str = "aborted") -> None:
        super().__init__(reason)
        self.reason = reason
        self.event = event


@dataclass
class Outcome:
    """How an action ended: the event name the state machine reacts to, and the
    event's time (s) and value where a detector found it."""

    event: str
    detail: str = ""
    t: float = field(default=math.nan, compare=False)
    value: float = field(default=math.nan, compare=False)


@dataclass
class Scope:
    """One running machine and what its guards, ``set`` actions and ``"$variable"``
    references see: its bound values and variables (SI), the visits of each state, the
    current state and the latest outcome."""

    machine: Any
    values: dict[str, object]
    variables: dict[str, object]
    visits: Counter[str]
    state: str = ""
    outcome: Outcome | None = None


@dataclass(frozen=True)
class StopRecord:
    """One guarded move that ended on an event: when it fell and when motion stopped."""

    event: str
    event_sample: int
    stop_sample: int
    latency_s: float
    travel_m: float


class Recording(Protocol):
    """What the executor writes to (a :class:`~micropush.runtime.recorder.Recorder`)."""

    def append(self, block: Mapping[str, Any], run_time_s: float) -> None: ...

    def append_frames(
        self, t: Any, vertices: Any, pose: Any, run_time_s: float | None = None
    ) -> None: ...

    def event(self, record: Mapping[str, Any]) -> None: ...

    def transition(self, record: Mapping[str, Any]) -> None: ...


class Executor:
    """Runs state machines on a rig; records blocks, events and transitions.

    Args:
        rig: an open rig.
        recorder: where blocks, events and transitions go.
        limits: the force limit and travel box in force.
        policy: the profile's run policy (``runtime:``).
        detectors: the detector specs by name.
        baseline: the zero's drift tracking (``baseline:`` spec).
        workpiece: the nominal part the actions refer to.
        block_samples: samples per read.
        resolve_macro: a macro spec by name.
        on_block: called with the run time (s) and the state path after each block.
        pacer: holds virtual time back to the wall clock (``pacing: wall``).
        stop: a stop request (from a signal) looked at after every block: motion is
            stopped and the run aborted.
        tip_friction: the pusher tip's friction coefficient, which a push whose alpha
            a variable gives is checked against when it runs (None: unknown, unchecked).
    """

    def __init__(
        self,
        rig: Rig,
        recorder: Recording,
        limits: Limits,
        policy: Any,
        detectors: Mapping[str, Any],
        baseline: Any,
        workpiece: Any,
        block_samples: int,
        resolve_macro: Callable[[str], Any],
        on_block: Callable[[float, str], None] | None = None,
        pacer: Any = None,
        stop: StopRequest | None = None,
        tip_friction: float | None = None,
    ) -> None:
        self.rig = rig
        self.tip_friction = tip_friction
        self.stop_request = stop
        self.record_failure = ""
        self.recorder = recorder
        self.supervisor = Supervisor(limits)
        self.policy = policy
        self.workpiece = workpiece
        self.block = block_samples
        self.resolve_macro = resolve_macro
        self.on_block = on_block
        self.pacer = pacer
        self.guard = rig.guard
        self.guard.configure(
            detectors,
            force_limit_N=limits.force,
            fault_stall_s=policy.fault_stall,
            baseline=baseline,
        )
        self.tare_offset = 0.0
        self._tared = False
        self._max_raw = 0.0
        self._max_tared = 0.0
        self.event_counts: Counter[str] = Counter()
        self.stops: list[StopRecord] = []
        self.frames: deque[Frame] = deque(maxlen=ESTIMATE_FRAMES)
        self.state_path = ""
        self.machine_path = ""
        self.failure_detail = ""
        self._in_move = False
        self.handlers: dict[str, Callable[[Any], Outcome]] = {
            "tare": self._tare,
            "wait": self._wait,
            "move_to": self._move_to,
            "approach": self._approach,
            "move": self._move,
            "push": self._push,
            "set": self._set,
            "rotate": self._rotate,
            "probe": self._probe,
            "estimate": self._estimate,
            "stream": self._stream,
        }
        self.edge = EdgeView(math.nan, math.nan, math.nan, math.nan, 0)
        self.part = PartView.of(workpiece.shape.vertices())
        self.edge_side = ""
        nominal = workpiece.nominal_pose
        self.pose = np.array([nominal.x, nominal.y, nominal.theta])
        self.scopes: list[Scope] = []
        self.deadlines: list[float] = []

    # ------------------------------------------------------------------ machine
    def run_machine(self, machine: Any, name: str) -> str:
        """Run a machine spec to a terminal state and return that state's name."""
        scope = Scope(
            machine,
            {k: si_value(v) for k, v in machine.values.items()},
            {k: si_value(v) for k, v in machine.variables.items()},
            Counter(),
        )
        self.scopes.append(scope)
        fsm = CompiledMachine(machine, guard=lambda when: self._holds(when, scope))
        parent = self.state_path
        self.machine_path = f"{parent}/{name}" if parent else name
        try:
            while not fsm.finished:
                current = fsm.state
                self.state_path = f"{self.machine_path}.{current}"
                scope.state = current
                scope.visits[current] += 1
                bound = fsm.current().max_visits
                if bound is not None and scope.visits[current] > bound:
                    self._transition(
                        current, "failed", "max_visits", f"entered more than {bound} times"
                    )
                    return "failed"
                outcome = self._timed_state(fsm.current(), current)
                scope.outcome = outcome
                if not fsm.accepts(outcome.event):
                    self._transition(
                        current,
                        "failed",
                        outcome.event,
                        f"{outcome.detail} (no transition for {outcome.event!r})"
                        if outcome.detail
                        else f"no transition for {outcome.event!r} in state {current!r}",
                    )
                    return "failed"
                target = fsm.fire(outcome.event)
                if target is None:
                    self._transition(
                        current,
                        "failed",
                        outcome.event,
                        f"no exit for {outcome.event!r} in state {current!r} whose guard holds",
                    )
                    return "failed"
                self._transition(current, target, outcome.event, outcome.detail)
            return fsm.state
        except Abort as exc:
            self._transition(fsm.state, "aborted", exc.event, exc.reason)
            raise
        except RecordError:
            raise
        except MicropushError as exc:
            # a device that failed mid-state (a lost link, a controller's error)
            self._transition(fsm.state, "aborted", "fault", f"{type(exc).__name__}: {exc}")
            raise
        except StateTimeout:
            self._transition(fsm.state, "failed", "timeout", "an enclosing state timed out")
            raise
        finally:
            self.scopes.pop()
            self.state_path = parent
            self.machine_path = parent.rsplit(".", 1)[0] if parent else ""

    def _timed_state(self, spec: Any, name: str) -> Outcome:
        """Execute a state under its ``timeout`` (if any): a deadline that passes ends it
        with ``timeout``; an outer state's deadline unwinds through it."""
        if spec.timeout is None:
            return self._execute_state(spec)
        self.deadlines.append(self.rig.time + spec.timeout)
        owner = len(self.deadlines) - 1
        try:
            return self._execute_state(spec)
        except StateTimeout as exc:
            if exc.owner != owner:
                raise
            return Outcome("timeout", f"state {name!r} took longer than {spec.timeout:g} s")
        finally:
            del self.deadlines[owner:]

    def _deadline_passed(self) -> None:
        """Raise :class:`StateTimeout` for the outermost state whose deadline has passed."""
        for i, deadline in enumerate(self.deadlines):
            if self.rig.time >= deadline - 0.5 / self.rig.sample_rate_Hz:
                raise StateTimeout(i)

    def _until_deadline(self, n: int) -> int:
        """``n`` samples, or fewer if a state's deadline comes first."""
        if not self.deadlines:
            return n
        left = (min(self.deadlines) - self.rig.time) * self.rig.sample_rate_Hz
        return max(0, min(n, math.ceil(left - 1e-9)))

    def _names(self, scope: Scope) -> dict[str, object]:
        """The names an expression of ``scope``'s machine sees, now."""
        latest = scope.outcome or Outcome("")
        return {
            **scope.values,
            **scope.variables,
            "pose": PoseView(*(float(c) for c in self.pose)),
            "event": EventView(latest.event, latest.t, latest.value),
            "visits": scope.visits[scope.state],
            "edge": self.edge,
            "part": self.part,
            "tip": TipView(math.inf if self.tip_friction is None else self.tip_friction),
        }

    def _holds(self, when: str, scope: Scope) -> bool:
        """Whether a guard holds; one that cannot be evaluated aborts the run."""
        try:
            value = evaluate(when, self._names(scope))
        except ExpressionError as e:
            raise Abort(f"{self.state_path}: guard {when!r}: {e.message}", "fault") from None
        if not isinstance(value, bool):
            raise Abort(
                f"{self.state_path}: guard {when!r} gave {value!r}, not true/false", "fault"
            )
        return value

    def _set(self, action: Any) -> Outcome:
        """Assign the current machine's variables, in order."""
        scope = self.scopes[-1]
        for name, given in action.values.items():
            value = si_value(given)
            if isinstance(value, str):
                try:
                    value = evaluate(value, self._names(scope))
                except ExpressionError as e:
                    text = f"{self.state_path}: set {name}: {e.message}"
                    raise Abort(text, "aborted") from None
            scope.variables[name] = value
        return Outcome("done")

    def _execute_state(self, spec: Any) -> Outcome:
        if spec.use is not None:
            macro = self.resolve_macro(spec.use)
            result = self.run_machine(macro.bind(dict(spec.with_)), spec.use)
            if result == "aborted":
                raise Abort(f"macro {spec.use!r} aborted", "aborted")
            return Outcome(result, self.failure_detail if result == "failed" else "")
        scope = self.scopes[-1]
        try:
            action = scope.machine.action_of(scope.state, scope.variables)
        except ValidationError as e:
            problems = "; ".join(
                f"{'.'.join(map(str, err['loc'][1:]))}: {err['msg']} (got {err['input']!r})"
                for err in e.errors()
            )
            raise Abort(f"{self.state_path}: its action from the variables: {problems}") from None
        if action.kind == "push" and "alpha" in scope.machine.computed_fields(scope.state):
            self._check_cone(action)
        return self.handlers[action.kind](action)

    def _check_cone(self, action: Any) -> None:
        """Refuse, before it moves, a push whose computed alpha lies outside the friction
        cone of its edge as the plan's pose estimate has it (``inside_cone``)."""
        mu = self.tip_friction
        if mu is None or not action.inside_cone:
            return
        edge, _ = self._edge(action.edge)
        head_on = push_angle(self.workpiece.shape.vertices(), self.pose, edge)
        if inside_friction_cone(action.alpha, head_on, mu):
            return
        lo, hi = (math.degrees(head_on + s * math.atan(mu)) for s in (-1.0, 1.0))
        raise Abort(
            f"{self.state_path}: alpha {math.degrees(action.alpha):.1f} deg (from a variable) "
            f"is outside the friction cone of the {action.edge} edge, {lo:.1f} to {hi:.1f} "
            f"deg (tip friction {mu:g}); the tip would slide along the edge"
        )

    def _transition(self, src: str, dst: str, event: str, detail: str = "") -> None:
        if dst == "failed":
            self.failure_detail = f"{self.machine_path}.{src}: {detail or event}"
        self.recorder.transition(
            {
                "t": self.rig.time,
                "machine": self.machine_path,
                "from": src,
                "to": dst,
                "event": event,
                "detail": detail,
            }
        )

    # ------------------------------------------------------------------ actions
    def _tare(self, action: Any) -> Outcome:
        self._tare_for(action.duration)
        return Outcome("done")

    def _tare_for(self, duration: float) -> None:
        """Average the force at rest for ``duration`` s and take it as the zero."""
        n = max(1, round(duration * self.rig.sample_rate_Hz))
        forces = []
        while n > 0:
            blk, _ = self._read(min(n, self.block))
            forces.append(blk.force)
            n -= len(blk)
        samples = np.concatenate(forces)
        self.tare_offset = float(np.mean(samples))
        noise = robust_rms(samples)
        self.guard.tare(self.tare_offset, noise)
        self._tared = True
        end = self.rig.samples - 1
        self._event(Event("tare", self.rig.time, "runtime", self.tare_offset, end), noise=noise)
        stated = self.rig.force.facts.noise_rms_N
        if stated > 0 and noise > self.policy.noise_warning * stated:
            self._event(
                Event(
                    "noise_warning",
                    self.rig.time,
                    "runtime",
                    noise,
                    end,
                    f"the tare's noise, {noise * 1e6:.3g} uN RMS, is "
                    f"{noise / stated:.1f} times the sensor's stated "
                    f"{stated * 1e6:.3g} uN: a loose cable or a vibrating table?",
                )
            )

    def _wait(self, action: Any) -> Outcome:
        n = round(action.duration * self.rig.sample_rate_Hz)
        while n > 0:
            step = self._until_deadline(min(n, self.block))
            if step == 0:
                self._deadline_passed()
            blk, _ = self._read(step)
            n -= len(blk)
        return Outcome("done")

    def _rotate(self, action: Any) -> Outcome:
        """Turn the substrate with the rotation stage and wait while it turns; the plan's
        pose estimate turns about the stage's axis by the commanded angle."""
        stage = self.rig.rotation
        if stage is None:
            raise Abort(f"{self.state_path}: rig {self.rig.name!r} has no rotation stage")
        try:
            duration = stage.rotate(action.angle)
        except HardwareError as e:
            raise Abort(f"{self.state_path}: {e}", "fault") from None
        axis = np.array(stage.axis_xy)
        x, y, theta = (float(c) for c in self.pose)
        moved = rotation(action.angle) @ (np.array([x, y]) - axis) + axis
        self.pose = np.array([moved[0], moved[1], theta + action.angle])
        self._event(
            Event("rotate", self.rig.time, "runtime", action.angle, self.rig.samples - 1),
            duration_s=duration,
        )
        return self._wait(_Pause(duration))

    def _move_to(self, action: Any) -> Outcome:
        return self.guarded_move((action.x, action.y), action.speed, {"contact"})

    def _approach(self, action: Any) -> Outcome:
        """Go to ``standoff`` in front of the nominal edge point, tare, and advance along
        the edge's inward normal by at most ``max_distance`` until an ``until`` event."""
        return self._approach_edge(action, set(action.until))

    def _push(self, action: Any) -> Outcome:
        """Touch the edge as an approach does, then push along ``alpha`` by the action's
        travel until an ``until`` event."""
        touch = self._approach_edge(action, {"contact"})
        if touch.event != "contact":
            return touch
        x, y = self.rig.stage.position()
        d = action.distance()
        target = (x + d * math.sin(action.alpha), y + d * math.cos(action.alpha))
        return self.guarded_move(target, action.speed, set(action.until), action.max_force)

    def _stream(self, action: Any) -> Outcome:
        """Stream the action's velocity program: each direction of ``alphas`` for
        ``every`` s in turn, for ``duration`` s, from where the stage is."""
        request = StreamRequest(
            max_speed_m_per_s=action.speed,
            reach_xy_m=(action.reach, action.reach),
            duration_s=action.duration,
            timeout_s=action.timeout,
            until=frozenset(action.until),
            max_force_N=action.max_force,
        )
        rate = self.rig.sample_rate_Hz
        every = max(1, round(action.every * rate))
        first = self.rig.samples
        velocities = [
            (action.speed * math.sin(a), action.speed * math.cos(a)) for a in action.alphas
        ]

        def steer(_blk: SampleBlock | None, stream: MotionStream) -> int:
            k = (self.rig.samples - first) // every
            index = k % len(velocities)
            if len(stream.sent) <= k:
                stream.velocity(velocities[index])
            return first + (k + 1) * every - self.rig.samples

        return self.streamed_move(request, steer)

    def _probe(self, action: Any) -> Outcome:
        """Touch the edge at each offset, back off, and fit the edge to the touches."""
        v = self.workpiece.shape.vertices()
        edge, out_normal = self._edge(action.edge)
        along = rotation(self.pose[2]) @ (v[(edge + 1) % len(v)] - v[edge])
        touches: list[np.ndarray] = []
        for offset in action.offsets:
            out = self._approach_edge(action, {"contact"}, offset)
            if out.event not in ("contact", "distance"):
                return out
            here = np.array(self.rig.stage.position())
            if out.event == "contact":
                touches.append(here + self.stops[-1].travel_m * out_normal)
                back = here + action.standoff * out_normal
            else:
                back = here + action.max_distance * out_normal
            speed = max(action.speed, self.policy.positioning_speed)
            self.guarded_move((float(back[0]), float(back[1])), speed, set())
        if len(touches) < 2:
            return Outcome("distance", f"the probe touched the edge {len(touches)} time(s)")
        centre, theta, extent = fit_edge(touches, math.atan2(along[1], along[0]))
        self.edge = EdgeView(float(centre[0]), float(centre[1]), theta, extent, len(touches))
        self.edge_side = action.edge
        self._event(
            Event("probe", self.rig.time, "runtime", theta, self.rig.samples - 1, action.edge),
            x_um=self.edge.x * 1e6,
            y_um=self.edge.y * 1e6,
            extent_um=extent * 1e6,
            touches=len(touches),
        )
        return Outcome("done")

    def _estimate(self, action: Any) -> Outcome:
        """Update the pose the plan aims by, from the camera or the last probe."""
        if action.source == "camera":
            seen = self.estimated_pose()
            if seen is None:
                return Outcome("failed", "no camera frame to estimate the pose from")
            self.pose = np.array(seen)
        else:
            if not self.edge.touches:
                return Outcome("failed", "no probed edge to estimate the pose from")
            v = self.workpiece.shape.vertices()
            edge, _ = self._edge(self.edge_side)
            point = (self.edge.x, self.edge.y)
            self.pose = pose_from_edge(v, self.pose, edge, point, self.edge.theta)
        x, y, theta = (float(c) for c in self.pose)
        self._event(
            Event("estimate", self.rig.time, "runtime", theta, self.rig.samples - 1, action.source),
            x_um=x * 1e6,
            y_um=y * 1e6,
        )
        return Outcome("done")

    def _edge(self, side: str) -> tuple[int, np.ndarray]:
        """The part's edge on ``side`` as the plan's pose estimate has it: its index and
        its outward normal in the world."""
        v = self.workpiece.shape.vertices()
        edge = edge_facing(v, self.pose, EDGE_DIRECTIONS[side])
        return edge, outward_normals(v)[edge] @ rotation(self.pose[2]).T

    def _approach_edge(self, action: Any, until: set[str], offset: float | None = None) -> Outcome:
        """Go to ``standoff`` before the edge point at ``offset`` (the action's own if
        None), tare, and advance by at most ``max_distance`` until an ``until`` event."""
        v = self.workpiece.shape.vertices()
        edge, normal = self._edge(action.edge)
        at = action.offset if offset is None else offset
        point = edge_point(v, self.pose, edge, at)
        start = point + action.standoff * normal
        self._tare_for(self.policy.approach_tare)
        speed = max(action.speed, self.policy.positioning_speed)
        out = self.guarded_move(tuple(start), speed, {"contact"})
        if out.event != "done":
            return Outcome(
                "failed", f"touched something ({out.event}) on the way to the approach start"
            )
        self._tare_for(self.policy.approach_tare)
        target = start - action.max_distance * normal
        travel = self.guarded_move(tuple(target), action.speed, until)
        if travel.event == "done":
            return Outcome("distance", "no contact within max_distance")
        return travel

    def _move(self, action: Any) -> Outcome:
        x, y = self.rig.stage.position()
        d = np.array([math.sin(action.alpha), math.cos(action.alpha)])
        target = (x + action.distance * d[0], y + action.distance * d[1])
        return self.guarded_move(target, action.speed, set(action.until), action.max_force)

    # ---------------------------------------------------------------- primitive
    def guarded_move(
        self,
        target: tuple[float, float],
        speed: float,
        until: Collection[str],
        max_force: float | None = None,
    ) -> Outcome:
        """Move the pusher base to ``target`` (m) at ``speed`` (m/s) until an event.

        Returns ``done`` when the target is reached, ``timeout`` when the move outlived
        the deadline the stage set for it, or the event that ended the move; with
        ``max_force`` (N), ``pressed`` when the zeroed force reached it. The force
        limit and faults end every move and abort the run, once motion has stopped.
        """
        if max_force is not None:
            until = {*until, "pressed"}
        self._check_travel(target)
        start = self.rig.stage.position()
        rate = force_rate(start, target, speed, self.rig.force.facts.stiffness_N_per_m)
        status = self.guard.move(target, speed, until, max_force)
        self._event(
            Event(
                "move", self.rig.time, "runtime", rate, status.start_sample, ",".join(sorted(until))
            ),
            target_um=[target[0] * 1e6, target[1] * 1e6],
            speed_um_per_s=speed * 1e6,
            **({} if max_force is None else {"max_force_uN": max_force * 1e6}),
        )
        return self._follow(status, set(until), start)

    def _check_travel(self, target: tuple[float, float], what: str = "") -> None:
        """Abort the run, recording a ``travel_limit`` event, if ``target`` (m) lies
        outside the supervisor's travel box; ``what`` says what the target is."""
        try:
            self.supervisor.check_target(target)
        except SafetyViolation as exc:
            self._event(
                Event(
                    "travel_limit",
                    self.rig.time,
                    "supervisor",
                    0.0,
                    self.rig.samples - 1,
                    f"{what}{exc}",
                ),
                target_um=[target[0] * 1e6, target[1] * 1e6],
            )
            raise Abort(f"{what}{exc}", "travel_limit") from exc

    def streamed_move(self, request: StreamRequest, steer: Steer) -> Outcome:
        """Move under the armed guard while ``steer`` changes the velocity or setpoint.

        ``steer(block, stream)`` is called before the first read (``block`` None) and
        after every block read while the stream runs; it sends its commands through
        ``stream`` and returns how many samples to read next (None: the usual block).
        Returns ``done`` when the stream ran its duration or ``steer`` ended it, or the
        event that ended it. A stream that broke a bound (a command beyond its speed, a
        point outside its travel box, commands that stopped coming) aborts the run once
        motion has stopped, as the force limit and faults do.
        """
        if "streaming" not in self.rig.capabilities:
            raise Abort(f"rig {self.rig.name!r} cannot stream motion", "fault")
        start = self.rig.stage.position()
        x0, x1, y0, y1 = request.box(start)
        for corner in ((x0, y0), (x1, y1)):
            self._check_travel(corner, "the stream's travel box: ")
        guard = cast(StreamingGuard, self.guard)
        stream = guard.stream(request)
        until = set(request.events)
        self._event(
            Event(
                "move",
                self.rig.time,
                "runtime",
                self.rig.force.facts.stiffness_N_per_m * request.max_speed_m_per_s,
                stream.status.start_sample,
                ",".join(sorted(until)),
            ),
            streamed=True,
            max_speed_um_per_s=request.max_speed_m_per_s * 1e6,
            reach_um=[r * 1e6 for r in request.reach_xy_m],
            duration_s=request.duration_s,
            timeout_s=request.timeout_s,
            **({} if request.max_force_N is None else {"max_force_uN": request.max_force_N * 1e6}),
        )
        # read often enough that silence is the host's choice, never a long block's
        most = max(1, min(self.block, round(0.5 * request.timeout_s * self.rig.sample_rate_Hz)))
        recorded = 0

        def step(blk: SampleBlock | None) -> int:
            nonlocal recorded
            ask = steer(blk, stream) if stream.running else None
            for sample, (mode, value) in stream.sent[recorded:]:
                self._event(
                    Event("command", self.rig.time, "runtime", math.hypot(*value), sample, mode),
                    **{f"{mode}_{_COMMAND_UNITS[mode]}": [v * 1e6 for v in value]},
                )
            recorded = len(stream.sent)
            return most if ask is None else max(1, min(int(ask), most))

        return self._follow(stream.status, until, start, step)

    def _follow(
        self,
        status: MoveStatus,
        until: set[str],
        start: tuple[float, float],
        step: Callable[[SampleBlock | None], int] | None = None,
    ) -> Outcome:
        """Read the rig until the move ``status`` ends, and say what its end means; a
        streamed move's ``step`` is called before the first read and after every block,
        and says how many samples to read next."""
        stop_on = until | set(SAFETY_EVENTS)
        found: Event | None = None
        safety: Event | None = None
        at_event = final = np.array(self.rig.stage.position())
        self._in_move = True
        interrupted = False
        late = False
        try:
            n = step(None) if step is not None else self.block
            while not status.done:
                blk, events = self._read(max(1, self._until_deadline(n)))
                final = blk.stage[-1]
                if not interrupted and self._stop_requested():
                    interrupted = True
                    self.rig.stage.stop()
                if not late and self.deadlines and self._until_deadline(1) == 0:
                    late = True
                    self.rig.stage.stop()
                end = status.stop_sample if status.done else None
                hits = [
                    e
                    for e in events
                    if e.type in stop_on
                    and e.sample >= status.start_sample
                    and (end is None or e.sample <= end)
                ]
                if hits and found is None:
                    found = hits[0]
                    at_event = blk.stage[found.sample - blk.first_sample]
                if safety is None:
                    # the guard watches every sample, in the move or after it
                    safety = next((e for e in events if e.type in SAFETY_EVENTS), None)
                if step is not None and not status.done and not interrupted and not late:
                    n = step(blk)
        finally:
            self._in_move = False
        travel = float(np.hypot(*(final - at_event)))
        self._event(
            Event(
                "move_end",
                self.rig.time,
                "runtime",
                float(np.hypot(*(final - start))),
                status.stop_sample if status.stop_sample is not None else self.rig.samples - 1,
                status.outcome or "",
            ),
            **({} if status.reason is None else {"reason": status.reason}),
        )
        outcome = self._ended(status, found, until, travel)
        if safety is not None:  # also when another event had already stopped the move
            self._abort_on(safety)
        if interrupted:
            self._interrupt()
        if late and found is None:
            self._deadline_passed()
        return outcome

    def _ended(
        self, status: MoveStatus, found: Event | None, until: set[str], travel: float
    ) -> Outcome:
        """What a move's end means for the machine: record its event (with the stop's
        sample and the stage's ``travel``, m, from the event to the last sample read)."""
        if status.outcome == "failed":
            raise Abort(f"the stage failed: {status.error}", "fault")
        if status.outcome == "timeout":
            self._event(
                Event("timeout", self.rig.time, "stage", status.deadline_s, status.stop_sample or 0)
            )
            return Outcome("timeout")
        event = status.event
        if status.outcome == "aborted" and (event is None or event.type not in SAFETY_EVENTS):
            why = _ABORT_REASONS.get(status.reason or "", status.reason or "a bound")
            raise Abort(
                f"the streamed move was aborted at t = {self.rig.time:.4f} s: {why}; "
                "motion has stopped",
                "stream_" + (status.reason or "aborted"),
            )
        if event is None or (event.type not in until and event.type not in SAFETY_EVENTS):
            return Outcome("done")
        stop = status.stop_sample if status.stop_sample is not None else self.rig.samples - 1
        record = StopRecord(
            event.type,
            event.sample,
            stop,
            (stop - event.sample) / self.rig.sample_rate_Hz,
            travel,
        )
        self.stops.append(record)
        self._event(
            event,
            stop_sample=stop,
            stop_latency_ms=record.latency_s * 1e3,
            travel_after_event_um=record.travel_m * 1e6,
        )
        if event.type in SAFETY_EVENTS:
            self._abort_on(event, recorded=True)
        return Outcome(event.type, event.detector, event.t, event.value)

    def _abort_on(self, event: Event, recorded: bool = False) -> None:
        """End the run on a safety event (motion has stopped by now)."""
        if not recorded:
            self._event(event)
        if event.type == "fault":
            raise Abort(f"sensor fault ({event.detail or 'fault'}) at t = {event.t:.4f} s", "fault")
        raise Abort(
            f"force limit {self.supervisor.limits.force * 1e6:.1f} uN reached: "
            f"{event.value * 1e6:.2f} uN at t = {event.t:.4f} s",
            "force_limit",
        )

    # ---------------------------------------------------------------- reading
    def _read(self, n: int) -> tuple[SampleBlock, list[Event]]:
        """Read ``n`` samples as the rig's guard saw them (its events, the zero it used),
        record them, and abort on a safety event when no move waits for it (the guard has
        stopped the stage)."""
        blk = self.rig.read(n)
        events = list(blk.events)
        zero = blk.zero if blk.zero is not None else np.zeros(len(blk))
        self._record(blk, zero)
        if not self._in_move:
            for e in events:
                if e.type in SAFETY_EVENTS:
                    self._abort_on(e)
            if self._stop_requested():
                self._interrupt()
        return blk, events

    def _stop_requested(self) -> bool:
        if self.record_failure:
            return True
        return self.stop_request is not None and self.stop_request.requested

    def _interrupt(self) -> None:
        """End the run on a stop request or a failed record; motion has stopped by now."""
        if self.record_failure:
            kind, reason = "record_failed", f"the run record failed: {self.record_failure}"
        else:
            assert self.stop_request is not None
            kind, reason = "interrupted", self.stop_request.reason
        self._event(Event(kind, self.rig.time, "runtime", 0.0, self.rig.samples - 1, reason))
        raise Abort(reason, kind)

    @property
    def max_force(self) -> float:
        """Largest |force| (N) seen: tared, counted from the first tare on, if there was one."""
        return self._max_tared if self._tared else self._max_raw

    def _record(self, blk: SampleBlock, zero: np.ndarray) -> None:
        ok = np.isfinite(blk.force)
        if np.any(ok):
            peak = float(np.max(np.abs(blk.force[ok] - self.tare_offset)))
            if self._tared:
                self._max_tared = max(self._max_tared, peak)
            else:
                self._max_raw = max(self._max_raw, peak)
        end = float(blk.t[-1]) if len(blk) else self.rig.time
        try:
            self.recorder.append(
                {"t": blk.t, "force": blk.force, "stage": blk.stage, "zero": zero}, end
            )
            for fr in blk.frames:
                self.recorder.append_frames([fr.t], [fr.vertices_m], [fr.pose_estimate], end)
        except RecordError as exc:
            # Stop as on a stop request: motion first, then abort (see _interrupt).
            self.record_failure = self.record_failure or getattr(self.recorder, "failure", str(exc))
        self.frames.extend(blk.frames)
        if self.pacer is not None:
            self.pacer.wait_until(end)
        if self.on_block is not None:
            self.on_block(end, self.state_path)

    def estimated_pose(self) -> tuple[float, float, float] | None:
        """The part's pose as the rig sees it: the mean of the last camera frames' pose
        estimates (m, m, rad), or None without frames."""
        if not self.frames:
            return None
        poses = np.array([f.pose_estimate for f in self.frames])
        theta = math.atan2(float(np.mean(np.sin(poses[:, 2]))), float(np.mean(np.cos(poses[:, 2]))))
        return (float(np.mean(poses[:, 0])), float(np.mean(poses[:, 1])), theta)

    def _event(self, ev: Event, **extra: Any) -> None:
        self.event_counts[ev.type] += 1
        rec = ev.as_record()
        if not rec.get("detail"):
            rec.pop("detail", None)
        rec["state"] = self.state_path
        rec.update(extra)
        self.recorder.event(rec)
