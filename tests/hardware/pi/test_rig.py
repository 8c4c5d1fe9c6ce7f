"""The PI rig against the in-process E-727 emulator: opening, reading, moves and stops,
the controller's faults, and whole runs through the runtime and the command line.

The emulator runs on the monotonic clock (10 kHz servo cycles), so everything here is
real time: moves are kept short, and the whole runs (about 2.3 s of run time each) are
the slowest tests. Timing checks are made on the controller's own clock, the sample
numbers of its data recorder, not on the host's wall clock.
"""

from __future__ import annotations

import math
import re
import socket
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.cli import main
from micropush.emulate.pi_gcs import IDN, GcsEmulator
from micropush.errors import ConnectionFailed, HardwareError, SafetyViolation
from micropush.hardware.block import SampleBlock
from micropush.hardware.pi import GcsClient, GcsError, GcsLimitError, TcpTransport
from micropush.hardware.pi.rig import PiRig
from micropush.hardware.registry import make_rig
from micropush.hardware.status import MoveStatus
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import (
    SIGNALS_FILE,
    read_events,
    read_signals,
    read_summary,
    read_transitions,
)
from micropush.runtime.session import run_experiment

pytestmark = pytest.mark.timing

ROOT = REPO.root
PROFILE_FILE = ROOT / "hardware_profiles" / "pi_p611_e727.yaml"
#: The controller timeout of the rigs under test, s (a local round trip is < 1 ms).
TIMEOUT_S = 0.2
UM = 1e-6
#: Samples the host reads at a time in these tests (5 ms, the profile's block).
BLOCK = 50


# ---------------------------------------------------------------------------- fixtures


@pytest.fixture(scope="module")
def push_once() -> Any:
    return load_experiment(ROOT / "experiments" / "push_once.yaml")


@pytest.fixture(scope="module")
def shipped_profile() -> Any:
    return resolve_profile("pi_p611_e727")


def at_port(profile: Any, port: int, timeout_s: float = TIMEOUT_S) -> Any:
    """``profile`` with its controller at 127.0.0.1:``port`` and a ``timeout_s`` timeout."""
    controller = profile.controller.model_copy(
        update={"host": "127.0.0.1", "port": port, "timeout": timeout_s}
    )
    return profile.model_copy(update={"controller": controller})


@pytest.fixture
def profile(shipped_profile: Any, emulator: GcsEmulator) -> Any:
    """The shipped PI profile pointing at the test's emulator."""
    return at_port(shipped_profile, emulator.port)


@pytest.fixture
def rig(profile: Any, push_once: Any) -> Iterator[PiRig]:
    """An open PI rig on the emulator, playing ``push_once``'s scene; closed after."""
    made = make_rig(profile, push_once, seed=1)
    assert isinstance(made, PiRig)
    with made:
        yield made


@pytest.fixture
def profile_file(tmp_path: Path, emulator: GcsEmulator) -> Path:
    """A copy of the shipped profile file with the emulator's port."""
    text, found = re.subn(
        r"(?m)^(\s+port:\s*).*$",
        rf"\g<1>{emulator.port}",
        PROFILE_FILE.read_text(encoding="utf-8"),
    )
    assert found == 1, "expected one controller port in the shipped profile"
    path = tmp_path / "pi_emulated.yaml"
    path.write_text(text, encoding="utf-8")
    return path


# ---------------------------------------------------------------------------- helpers


def side_client(emu: GcsEmulator) -> GcsClient:
    """A second connection to the emulator, to see the controller as it is."""
    return GcsClient.tcp("127.0.0.1", emu.port, timeout_s=0.5)


def read_until_done(
    rig: PiRig, status: MoveStatus, n: int = BLOCK, limit_s: float = 5.0
) -> tuple[np.ndarray, int]:
    """Read blocks of ``n`` until ``status`` completes; the blocks' stage positions,
    ``(samples, 2)``, and the run-wide number of the first."""
    blocks: list[SampleBlock] = []
    while not status.done:
        blocks.append(rig.read(n))
        assert rig.time < limit_s + status.deadline_s, "the move never ended"
    if not blocks:
        return np.zeros((0, 2)), rig.samples
    return np.concatenate([b.stage for b in blocks]), blocks[0].first_sample


def at_rest_at(xy: np.ndarray, point: np.ndarray) -> bool:
    """Whether every sample of ``xy`` is within the controller's settle window (0.01 um)
    of ``point``: the stage has not moved."""
    return bool(np.all(np.hypot(*(xy - point).T) < 0.01 * UM))


def is_still(emu: GcsEmulator, wait_s: float = 0.03) -> bool:
    """Whether the emulator's axes are at rest: none in motion (#5), positions the same
    ``wait_s`` apart."""
    with side_client(emu) as c:
        before = c.positions()
        time.sleep(wait_s)
        after = c.positions()
        return not c.motion_status() and before == after


# ---------------------------------------------------------------------------- open, read


def test_open_identifies_the_controller_and_brings_the_tip_to_the_start(
    rig: PiRig, push_once: Any, emulator: GcsEmulator, client: GcsClient
) -> None:
    assert IDN in rig.stage.identify()
    assert f"127.0.0.1:{emulator.port}" in rig.stage.identify()
    start = np.array(push_once.scene.pusher_start)
    here = client.positions(["1", "2"])
    assert np.hypot(here["1"] - start[0], here["2"] - start[1]) < 0.01 * UM
    assert all(client.servo_states().values())
    assert np.allclose(rig.stage.position(), start, atol=0.01 * UM)


def test_read_returns_contiguous_blocks_of_the_recorded_positions_and_the_force(
    rig: PiRig, profile: Any, push_once: Any, client: GcsClient
) -> None:
    sizes = [1, 37, 250, 512]
    blocks = [rig.read(n) for n in sizes]
    first = 0
    for n, blk in zip(sizes, blocks, strict=True):
        assert blk.first_sample == first
        assert len(blk) == n and blk.force.shape == (n,) and blk.stage.shape == (n, 2)
        np.testing.assert_allclose(blk.t, (first + np.arange(1, n + 1)) / 10_000.0)
        first += n
    assert rig.samples == first
    force = np.concatenate([b.force for b in blocks])
    stage = np.concatenate([b.stage for b in blocks])

    # the stage positions are the controller's recorded points 1 .. n, in m
    recorded = client.read_records(1, first, [1, 2]) * UM
    np.testing.assert_allclose(stage, recorded, rtol=0, atol=1e-12)
    assert np.allclose(stage, push_once.scene.pusher_start, atol=0.01 * UM)

    # the tip is off the part: the reading is the sensor's offset and its noise
    sensor = profile.force.sensor
    assert np.all(np.isfinite(force))
    assert abs(force.mean() - sensor.offset) < 0.05 * UM
    assert 0.7 * sensor.noise_rms < force.std() < 1.3 * sensor.noise_rms
    assert rig.force.facts.noise_rms_N == pytest.approx(0.05 * UM)


def test_read_of_nothing_and_of_a_negative_count(rig: PiRig) -> None:
    empty = rig.read(0)
    assert len(empty) == 0 and empty.first_sample == 0 and rig.samples == 0
    with pytest.raises(ValueError):
        rig.read(-1)
    assert rig.read(5).first_sample == 0


# ---------------------------------------------------------------------------- moves


def test_a_move_arrives_on_a_straight_line_in_distance_over_speed(
    rig: PiRig, client: GcsClient
) -> None:
    """A diagonal move whose axes travel different distances: each axis gets its share
    of the speed, so both arrive together and the tip stays on the line."""
    start = np.array(rig.stage.position())
    target = start + np.array([30.0, 40.0]) * UM  # 50 um
    speed = 1e-3
    expected_s = 50 * UM / speed  # 50 ms
    status = rig.stage.move((float(target[0]), float(target[1])), speed)
    assert not status.done
    xy, first = read_until_done(rig, status)

    assert status.outcome == "arrived" and status.success
    assert np.hypot(*(np.array(rig.stage.position()) - target)) < 0.1 * UM
    here = client.positions(["1", "2"])
    assert np.hypot(here["1"] - target[0], here["2"] - target[1]) < 0.1 * UM

    # timing on the controller's clock: from leaving the start to within 0.1 um
    moved = np.hypot(*(xy - start).T)
    left = np.hypot(*(xy - target).T)
    onset = int(np.argmax(moved > 0.01 * UM))
    arrival = int(np.argmax(left < 0.1 * UM))
    assert moved[onset] > 0.01 * UM and left[arrival] < 0.1 * UM
    took = (arrival - onset) / rig.sample_rate_Hz
    assert took == pytest.approx(expected_s, rel=0.2)

    # the path: every sample on the line, both axes on target at about the same time
    d = (target - start) / np.linalg.norm(target - start)
    off_line = np.abs((xy[:, 0] - start[0]) * d[1] - (xy[:, 1] - start[1]) * d[0])
    assert off_line.max() < 0.1 * UM
    assert np.all(np.abs(xy - start) <= np.abs(target - start) + 0.01 * UM)
    per_axis = [int(np.argmax(np.abs(xy[:, i] - target[i]) < 0.1 * UM)) for i in (0, 1)]
    assert abs(per_axis[0] - per_axis[1]) < 0.05 * (arrival - onset)

    # the status: its samples bracket the motion the controller recorded
    assert status.start_sample <= first + onset
    assert first + arrival <= status.stop_sample < rig.samples  # type: ignore[operator]
    assert np.hypot(*(xy[status.stop_sample - first] - target)) < 0.1 * UM  # type: ignore[operator]


def test_a_move_is_timed_on_the_controllers_clock_when_the_host_lags(rig: PiRig) -> None:
    """A host that fell 2 s behind the data recorder and catches up in one long read
    must not time out a move the controller is still carrying out: the move starts,
    and its deadline runs, on the recorder's clock, not on the samples read so far."""
    rig.read(10)
    time.sleep(2.0)  # the recorder goes on: the host is 2 s behind
    start = np.array(rig.stage.position())
    target = start + np.array([0.0, 300.0]) * UM  # 0.3 s at 1 mm/s
    status = rig.stage.move((float(target[0]), float(target[1])), 1e-3)
    behind = rig.samples
    catch_up = rig.read(17_000)  # 1.7 s of samples, all recorded before the move
    assert not status.done
    read_until_done(rig, status, n=500)

    assert status.outcome == "arrived", status.outcome
    assert np.hypot(*(np.array(rig.stage.position()) - target)) < 0.1 * UM
    # the move began where the recorder was, not where the host had read to
    assert status.start_sample >= behind + 15_000
    assert at_rest_at(catch_up.stage, start)


def test_stop_during_a_move_halts_the_stage(
    rig: PiRig, client: GcsClient, wait: Callable[..., float]
) -> None:
    start = np.array(rig.stage.position())
    target = start + np.array([0.0, 500.0]) * UM  # 0.5 s at 1 mm/s
    status = rig.stage.move((float(target[0]), float(target[1])), 1e-3)
    for _ in range(200):
        rig.read(BLOCK)
        if rig.stage.position()[1] - start[1] > 20 * UM:
            break
    rig.stage.stop()
    xy, first = read_until_done(rig, status)

    assert status.outcome == "stopped" and status.success
    halted = np.array(rig.stage.position())
    assert 20 * UM < halted[1] - start[1] < 400 * UM
    assert status.stop_sample is not None and status.stop_sample < rig.samples
    after = xy[status.stop_sample - first + 1 :]
    assert np.all(after == halted)
    # and it stays put: later samples, and the controller itself
    time.sleep(0.03)
    later = rig.read(300).stage
    assert np.all(later == halted)
    assert client.motion_status() == set()
    here = client.positions(["1", "2"])
    assert (here["1"], here["2"]) == pytest.approx(tuple(halted), abs=1e-12)


def test_a_move_after_a_stop_runs_straight_from_where_the_stop_left_the_stage(
    rig: PiRig,
) -> None:
    """A push stopped short (a contact) leaves the stage short of its target; the next
    move's axis velocities are shared from where the stage is held, not from the old
    target, so it arrives on time (a share from the old target would crawl along y)."""
    start = np.array(rig.stage.position())
    far = start + np.array([0.0, 500.0]) * UM
    status = rig.stage.move((float(far[0]), float(far[1])), 1e-3)
    for _ in range(200):
        rig.read(BLOCK)
        if rig.stage.position()[1] - start[1] > 50 * UM:
            break
    rig.stage.stop()
    read_until_done(rig, status)
    here = np.array(rig.stage.position())
    target = here + np.array([40.0, 30.0]) * UM  # 50 um, short of the old target in y
    second = rig.stage.move((float(target[0]), float(target[1])), 1e-3)
    xy, _ = read_until_done(rig, second)
    assert second.outcome == "arrived"
    took = (second.stop_sample + 1 - second.start_sample) / rig.sample_rate_Hz  # type: ignore[operator]
    assert took == pytest.approx(50 * UM / 1e-3, rel=0.2)
    d = (target - here) / np.linalg.norm(target - here)
    off_line = np.abs((xy[:, 0] - here[0]) * d[1] - (xy[:, 1] - here[1]) * d[0])
    assert off_line.max() < 0.2 * UM


@pytest.mark.parametrize(("axis", "side"), [(0, "high"), (1, "low")])
def test_a_move_outside_the_travel_is_refused_before_anything_moves(
    rig: PiRig, client: GcsClient, axis: int, side: str
) -> None:
    travel = client.travel(["1", "2"])
    lo, hi = travel[str(axis + 1)]
    start = np.array(rig.stage.position())
    target = start.copy()
    target[axis] = hi + 1 * UM if side == "high" else lo - 1 * UM
    targets_before = client.targets(["1", "2"])
    with pytest.raises(SafetyViolation, match="outside the travel"):
        rig.stage.move((float(target[0]), float(target[1])), 1e-3)
    assert client.targets(["1", "2"]) == targets_before
    time.sleep(0.01)
    assert at_rest_at(rig.read(200).stage, start)
    assert client.motion_status() == set()


@pytest.mark.parametrize(
    ("code", "cls", "safety"), [(7, GcsLimitError, True), (5, GcsError, False)]
)
def test_a_controller_error_on_the_move_surfaces_as_micropushs(
    rig: PiRig,
    emulator: GcsEmulator,
    monkeypatch: pytest.MonkeyPatch,
    code: int,
    cls: type[GcsError],
    safety: bool,
) -> None:
    """The controller refuses the MOV itself (error 7: out of limits, a safety matter;
    5: servo off, a plain hardware error); nothing moves, and the rig moves afterwards."""
    armed = [True]
    command = GcsClient.command

    def refuse_the_move(self: GcsClient, cmd: str) -> None:
        if armed[0] and cmd.startswith("MOV "):
            armed[0] = False
            emulator.inject("error", code)
        command(self, cmd)

    monkeypatch.setattr(GcsClient, "command", refuse_the_move)
    start = np.array(rig.stage.position())
    with pytest.raises(cls) as caught:
        rig.stage.move((float(start[0]), float(start[1] + 20 * UM)), 1e-3)
    assert not armed[0], "the rig sent no MOV"
    assert caught.value.code == code and caught.value.command.startswith("MOV ")
    assert isinstance(caught.value, SafetyViolation) is safety
    time.sleep(0.01)
    assert at_rest_at(rig.read(200).stage, start)

    status = rig.stage.move((float(start[0]), float(start[1] + 10 * UM)), 1e-3)
    read_until_done(rig, status)
    assert status.outcome == "arrived"


# ---------------------------------------------------------------------------- faults


@pytest.mark.parametrize("fault", ["silence", "disconnect"])
def test_a_controller_lost_mid_move_fails_the_read_and_close_stops_what_it_can(
    shipped_profile: Any, push_once: Any, fault: str
) -> None:
    """Silent: ``read`` gives up within a few controller timeouts, and ``close`` does not
    hang on the stop that cannot get through. Disconnected: ``read`` fails at once, and
    ``close`` stops the stage over a new connection, since the controller still runs."""
    with GcsEmulator(0) as emu:
        rig = make_rig(at_port(shipped_profile, emu.port), push_once, seed=1)
        rig.open()
        try:
            start = rig.stage.position()
            rig.stage.move((start[0], start[1] + 300 * UM), 1e-3)
            rig.read(100)
            emu.inject(fault)  # type: ignore[arg-type]
            t0 = time.monotonic()
            with pytest.raises(HardwareError, match="PI controller") as caught:
                for _ in range(20):  # read on: whatever was buffered, then the failure
                    rig.read(BLOCK)
            failed_after = time.monotonic() - t0
        finally:
            t1 = time.monotonic()
            rig.close()
            closed_after = time.monotonic() - t1
        assert not isinstance(caught.value, SafetyViolation)
        assert failed_after < 5 * TIMEOUT_S
        assert closed_after < 5 * TIMEOUT_S
        emu.clear_faults()
        if fault == "disconnect":
            assert is_still(emu), "the stage was not stopped"


def test_a_controller_of_another_gcs_syntax_is_refused_at_open(
    profile: Any, push_once: Any, emulator: GcsEmulator
) -> None:
    emulator._controller.handlers["CSV?"] = lambda args: ["1.0"]  # a GCS 1 controller
    rig = make_rig(profile, push_once, seed=1)
    with pytest.raises(ConnectionFailed) as caught:
        rig.open()
    assert "speaks GCS 1.0, micropush speaks GCS 2" in str(caught.value)
    assert not rig.is_open
    rig.close()


def test_a_refused_connection_fails_open_quickly_naming_device_and_address(
    shipped_profile: Any, push_once: Any
) -> None:
    with socket.socket() as s:  # a port nobody listens on any more
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    rig = make_rig(at_port(shipped_profile, port), push_once, seed=1)
    t0 = time.monotonic()
    with pytest.raises(ConnectionFailed) as caught:
        rig.open()
    assert time.monotonic() - t0 < 1.0
    assert set(caught.value.errors) == {"stage"}
    text = str(caught.value)
    assert "stage" in text and f"127.0.0.1:{port}" in text and "refused" in text
    assert not rig.is_open
    rig.close()


# ---------------------------------------------------------------------------- whole runs


def within_goal(summary: Any, experiment: Any) -> bool:
    """Whether the summary's final pose estimate is within the experiment's goal."""
    goal, pose = experiment.goal, summary.final_pose
    assert pose is not None
    distance = math.hypot(pose.x_um - goal.x / UM, pose.y_um - goal.y / UM)
    angle = abs((pose.theta_deg - math.degrees(goal.theta) + 180.0) % 360.0 - 180.0)
    return distance <= goal.tolerance_position / UM and angle <= math.degrees(goal.tolerance_angle)


def test_push_once_runs_on_the_pi_rig(profile: Any, push_once: Any, tmp_path: Path) -> None:
    result = run_experiment(push_once, profile, resolve_macro, out_dir=tmp_path / "run")
    run = result.run_dir
    assert result.summary.status == "succeeded", result.summary.reason
    for name in ("summary.json", "events.jsonl", SIGNALS_FILE):
        assert (run / name).is_file(), name
    summary = read_summary(run)
    assert summary.status == "succeeded" and summary.profile == "pi_p611_e727"
    assert within_goal(summary, push_once)
    assert summary.stops is not None and summary.stops.guard_site == "host"
    types = [e["type"] for e in read_events(run)]
    assert "contact" in types
    signals = read_signals(run)
    assert len(signals["force"]) == summary.samples > 0
    assert signals["stage"].shape == (summary.samples, 2)
    # the recorded stage is the controller's: it went from the start ~300 um along +y
    assert np.allclose(signals["stage"][0], push_once.scene.pusher_start, atol=0.01 * UM)
    assert signals["stage"][:, 1].max() - signals["stage"][0, 1] > 300 * UM


def test_push_once_runs_from_the_command_line_with_a_pi_profile_file(
    profile_file: Path, tmp_path: Path
) -> None:
    out = tmp_path / "cli-run"
    argv = [
        "run",
        str(ROOT / "experiments" / "push_once.yaml"),
        "--profile",
        str(profile_file),
        "--no-progress",
        "--out",
        str(out),
    ]
    assert main(argv) == 0
    summary = read_summary(out)
    assert summary.status == "succeeded" and summary.profile == "pi_p611_e727"


@pytest.mark.parametrize("fault", ["silence, then back", "silence for good", "disconnect"])
def test_losing_the_controller_mid_run_aborts_with_the_record_intact(
    profile: Any,
    push_once: Any,
    emulator: GcsEmulator,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
    fault: str,
) -> None:
    """The controller goes silent (or drops the link) 0.1 s into the push. The run ends
    ``aborted`` soon after, its record readable, and the host sends a stop; a controller
    that answers again by then (back from its silence, or on a new connection) has its
    stage stopped short of the push's end."""
    sent: list[tuple[float, bytes]] = []
    write = TcpTransport.write

    def spy(self: TcpTransport, data: bytes) -> None:
        sent.append((time.monotonic(), bytes(data)))
        write(self, data)

    monkeypatch.setattr(TcpTransport, "write", spy)
    if fault == "silence, then back":
        read = PiRig.read

        def back_once_given_up(self: PiRig, n: int) -> SampleBlock:
            try:
                return read(self, n)
            except HardwareError:
                emulator.clear_faults()  # the controller answers again
                raise

        monkeypatch.setattr(PiRig, "read", back_once_given_up)

    injected: list[float] = []
    push_blocks = [0]

    def on_block(t: float, state: str) -> None:
        if state.endswith(".push") and not injected:
            push_blocks[0] += 1
            if push_blocks[0] == 20:
                injected.append(time.monotonic())
                emulator.inject("disconnect" if fault == "disconnect" else "silence")

    result = run_experiment(
        push_once, profile, resolve_macro, out_dir=tmp_path / "run", on_block=on_block
    )
    ended = time.monotonic()
    assert injected, "the run never reached the push"
    assert ended - injected[0] < 8 * TIMEOUT_S + 0.5

    summary = read_summary(result.run_dir)
    assert summary.status == "aborted"
    assert "PI controller" in summary.reason
    assert read_transitions(result.run_dir)
    read_events(result.run_dir)
    signals = read_signals(result.run_dir)
    assert len(signals["force"]) == summary.samples > 0

    stops = [d for t, d in sent if t > injected[0] and re.search(rb"STP|HLT|\x18", d)]
    assert stops, "the host never told the stage to stop"
    emulator.clear_faults()
    if fault != "silence for good":
        assert is_still(emulator), "the stage is still moving"
        with side_client(emulator) as c:
            assert c.positions(["2"])["2"] < push_once.scene.pusher_start[1] + 550 * UM


# ---------------------------------------------------------------------------- check-profile


def test_check_profile_identifies_the_emulator_and_reads_the_noise(
    profile_file: Path, emulator: GcsEmulator, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["check-profile", str(profile_file)]) == 0
    out = capsys.readouterr().out
    assert IDN in out and f"127.0.0.1:{emulator.port}" in out
    found = re.search(r"force_noise_uN: ([0-9.eE+-]+) \(stated 0\.05\)", out)
    assert found, out
    assert 0.5 * 0.05 < float(found.group(1)) < 1.5 * 0.05
    assert out.rstrip().endswith("ok")
