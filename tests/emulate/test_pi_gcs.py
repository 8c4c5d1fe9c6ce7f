"""The GCS client against the E-727 emulator over TCP on 127.0.0.1.

Expected motion comes from the emulator's stated model (velocity limit, first-order lag
of tau = 1 ms in 0.1 ms servo cycles) computed here, and from time bounds measured
around each command: never from the emulator's own numbers.
"""

from __future__ import annotations

import math
import re
import socket
import time
from collections.abc import Callable

import numpy as np
import pytest

from micropush.emulate.pi_gcs import GcsEmulator
from micropush.errors import HardwareError, SafetyViolation
from micropush.hardware.pi import (
    GcsClient,
    GcsError,
    GcsLimitError,
    GcsProtocolError,
    GcsTimeout,
    TcpTransport,
)

pytestmark = [
    pytest.mark.timing,
    pytest.mark.filterwarnings("error::ResourceWarning"),
    pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning"),
]

UM = 1e-6
WINDOW_M = 0.01 * UM  # the settle window
TAU_S = 1e-3
CYCLE_S = 1e-4
TIMEOUT_S = 0.3  # the suite conftest client's answer timeout (GCS_TIMEOUT_S), s
Wait = Callable[..., float]


def servo_on(client: GcsClient, *axes: str) -> None:
    for axis in axes or ("1", "2"):
        client.set_servo(axis, True)


def settled(client: GcsClient, *axes: str) -> Callable[[], bool]:
    return lambda: all(client.on_target(list(axes) or None).values())


def test_identify_says_it_is_an_e727_emulator(client: GcsClient) -> None:
    idn = client.identify()
    assert "E-727" in idn and "emulator" in idn
    assert client.query("*IDN?") == [idn]


def test_it_speaks_gcs_2(client: GcsClient) -> None:
    assert client.syntax_version() == "2.0"
    assert client.query("CSV?") == ["2.0"]


def test_axes_come_in_controller_order(client: GcsClient) -> None:
    assert client.axes() == ["1", "2"]
    assert client.query("SAI?") == ["1", "2"]


def test_multi_line_answers_have_one_line_per_axis(client: GcsClient) -> None:
    lines = client.query("POS?")
    assert len(lines) == 2
    assert all(re.fullmatch(r"[12]=-?\d+\.\d{7}", line) for line in lines)
    assert client.query("TMN? 2 1") == ["2=-5000.0000000", "1=-5000.0000000"]


def test_servo_starts_open_and_closes(client: GcsClient) -> None:
    assert client.servo_states() == {"1": False, "2": False}
    client.set_servo("1", True)
    assert client.servo_states() == {"1": True, "2": False}
    client.set_servo("1", False)
    assert client.servo_states() == {"1": False, "2": False}


def test_a_move_with_the_servo_off_is_error_5(client: GcsClient) -> None:
    before = client.positions()
    with pytest.raises(GcsError) as e:
        client.move({"1": 10 * UM})
    assert e.value.code == 5 and not isinstance(e.value, SafetyViolation)
    assert "servo off" in str(e.value) and '"MOV 1 10.000000"' in str(e.value)
    assert client.positions() == before


def test_a_move_ramps_at_the_velocity_limit_and_settles(client: GcsClient, wait: Wait) -> None:
    servo_on(client)
    targets = {"1": 100 * UM, "2": -50 * UM}
    start = time.monotonic()
    client.move(targets)
    assert client.on_target() == {"1": False, "2": False}
    assert client.targets() == pytest.approx(targets, abs=1e-12)
    wait(settled(client))
    elapsed = time.monotonic() - start
    # 100 um at 10 mm/s is a 10 ms ramp, then the lag decays into the window, then 1 ms
    assert elapsed > 0.010 + 1e-3
    positions = client.positions()
    for axis, target in targets.items():
        assert abs(positions[axis] - target) < WINDOW_M


def test_a_relative_move_adds_to_the_target(client: GcsClient, wait: Wait) -> None:
    servo_on(client, "1")
    client.move({"1": 20 * UM})
    wait(settled(client, "1"))
    client.move_relative({"1": 5 * UM})
    assert client.targets()["1"] == pytest.approx(25 * UM, abs=1e-12)
    wait(settled(client, "1"))
    assert abs(client.positions()["1"] - 25 * UM) < WINDOW_M
    with pytest.raises(GcsLimitError) as e:
        client.move_relative({"1": 6000 * UM})
    assert e.value.code == 7
    assert client.targets()["1"] == pytest.approx(25 * UM, abs=1e-12)


def test_on_target_goes_false_during_a_move_and_true_after(client: GcsClient, wait: Wait) -> None:
    servo_on(client, "1")
    wait(settled(client, "1"))
    client.move({"1": 30 * UM})
    assert client.on_target(["1"]) == {"1": False}
    wait(settled(client, "1"))
    assert client.on_target(["1"]) == {"1": True}
    # off target from the MOV on, even when asked within the same servo cycle (moves of
    # 100 um, which take 10 ms and more, so a host held up for a few ms cannot miss it)
    for k in range(30):
        client.move({"1": (31 + 100 * (k % 2)) * UM})
        assert client.on_target(["1"]) == {"1": False}
        assert client.motion_status() == {"1"}
        wait(settled(client, "1"))


def test_velocity_limits_the_speed(client: GcsClient) -> None:
    speed = 1e-3  # m/s
    servo_on(client, "1")
    client.set_velocity({"1": speed})
    assert client.velocities()["1"] == pytest.approx(speed, rel=1e-9)
    before = time.monotonic()
    client.move({"1": 200 * UM})
    sent = time.monotonic()
    time.sleep(0.05)
    t1 = time.monotonic()
    position = client.positions()["1"]
    t2 = time.monotonic()
    # the setpoint ramps from when MOV arrived; the position lags it by about speed * tau
    assert position <= speed * (t2 - before) + 1e-9
    assert position >= speed * (t1 - sent) - speed * TAU_S - 2 * speed * CYCLE_S
    with pytest.raises(GcsError) as e:
        client.set_velocity({"1": 0.0})
    assert e.value.code == 17 and not isinstance(e.value, GcsLimitError)


def test_travel_is_reported_in_metres(client: GcsClient) -> None:
    travel = client.travel()
    assert set(travel) == {"1", "2"}
    for low, high in travel.values():
        assert (low, high) == pytest.approx((-5e-3, 5e-3), abs=1e-12)


def test_travel_follows_the_emulators_setting() -> None:
    with (
        GcsEmulator(0, travel_um=(0.0, 100.0)) as emu,
        GcsClient.tcp("127.0.0.1", emu.port, TIMEOUT_S) as client,
    ):
        assert client.travel(["1"]) == {"1": pytest.approx((0.0, 100 * UM), abs=1e-12)}
        client.set_servo("1", True)
        with pytest.raises(GcsLimitError):
            client.move({"1": 101 * UM})
        client.move({"1": 100 * UM})


def test_an_out_of_limit_move_is_refused_and_nothing_moves(client: GcsClient, wait: Wait) -> None:
    servo_on(client)
    client.move({"1": 10 * UM, "2": 20 * UM})
    wait(settled(client))
    before = client.positions()
    with pytest.raises(GcsLimitError) as e:
        client.move({"2": 40 * UM, "1": 6e-3})
    err = e.value
    assert err.code == 7 and isinstance(err, SafetyViolation)
    assert str(err) == (
        'PI controller: error 7 (position out of limits) after "MOV 2 40.000000 1 6000.000000"'
    )
    time.sleep(0.005)
    assert client.targets() == pytest.approx({"1": 10 * UM, "2": 20 * UM}, abs=1e-12)
    assert client.positions() == pytest.approx(before, abs=WINDOW_M)
    assert client.on_target() == {"1": True, "2": True}


def test_unknown_commands_bad_axes_and_syntax_are_mapped(client: GcsClient) -> None:
    cases = [("FOO 1", 2), ("MOV 9 1", 15), ("MOV 1", 1), ("SVO 1 x", 1), ("DRC 9 1 2", 56)]
    for cmd, code in cases:
        with pytest.raises(GcsError) as e:
            client.command(cmd)
        assert e.value.code == code, cmd
        assert type(e.value) is GcsError
    assert client.error() == 0


def test_refused_queries_raise_their_error_not_a_timeout(client: GcsClient) -> None:
    for call, code in [
        (lambda: client.query("FOO?"), 2),
        (lambda: client.positions(["9"]), 15),
        (lambda: client.read_records(1, 1, [9]), 56),
    ]:
        start = time.monotonic()
        with pytest.raises(GcsError) as e:
            call()
        assert e.value.code == code
        assert time.monotonic() - start < TIMEOUT_S + 0.5
    assert client.identify()  # still in step


def test_stop_during_a_move_stops_at_once_and_swallows_error_10(
    client: GcsClient, wait: Wait
) -> None:
    servo_on(client)
    client.set_velocity({"1": 1e-3, "2": 1e-3})
    client.move({"1": 500 * UM, "2": -500 * UM})
    time.sleep(0.03)
    assert client.motion_status() == {"1", "2"}
    client.stop()
    stopped = client.positions()
    assert 1 * UM < stopped["1"] < 250 * UM and -250 * UM < stopped["2"] < -1 * UM
    time.sleep(0.02)
    assert client.positions() == pytest.approx(stopped, abs=1e-12)
    assert client.targets() == pytest.approx(stopped, abs=1e-12)
    assert client.error() == 0
    wait(settled(client))


def test_halt_stops_only_the_axes_named(client: GcsClient) -> None:
    servo_on(client)
    client.set_velocity({"1": 1e-3, "2": 1e-3})
    client.move({"1": 500 * UM, "2": 500 * UM})
    time.sleep(0.02)
    client.halt(["1"])
    first = client.positions()
    time.sleep(0.02)
    second = client.positions()
    assert second["1"] == pytest.approx(first["1"], abs=1e-12)
    assert second["2"] - first["2"] > 10 * UM  # 1 mm/s for 20 ms
    assert client.error() == 0


def test_single_byte_commands(client: GcsClient, wait: Wait) -> None:
    assert client.ready() is True
    assert client.byte_command(7) == b"\xb1"
    servo_on(client)
    wait(settled(client))
    assert client.motion_status() == set()
    client.set_velocity({"2": 1e-3})
    client.move({"2": 300 * UM})
    assert client.motion_status() == {"2"}
    assert client.byte_command(5) == b"2"
    time.sleep(0.01)
    assert client.byte_command(24) is None
    stopped = client.positions()["2"]
    assert 0.0 < stopped < 100 * UM
    time.sleep(0.01)
    assert client.positions()["2"] == pytest.approx(stopped, abs=1e-12)
    assert client.error() == 0  # #24's error 10 was read and swallowed
    wait(lambda: client.motion_status() == set())


def test_the_data_recorder_follows_the_motion_at_the_record_rate(
    client: GcsClient, wait: Wait
) -> None:
    servo_on(client, "1")
    wait(settled(client, "1"))
    client.configure_recorder(1, "1", 2)
    client.configure_recorder(2, "1", 1)
    client.set_record_rate(10)
    assert client.record_rate() == 10
    assert client.recorder_config([1, 2]) == {1: ("1", 2), 2: ("1", 1)}
    client.move({"1": 100 * UM})
    wait(settled(client, "1"))
    count = client.recorded_count(1)
    array = client.read_array(1, count, [1, 2])
    assert array.data.shape == (count, 2)
    assert array.sample_time_s == pytest.approx(10 * CYCLE_S)
    assert array.names == ["Actual Position of axis 1", "Commanded Position of axis 1"]
    actual, commanded = array.data[:, 0], array.data[:, 1]
    # the setpoint ramps at 10 mm/s: at most 10 um per 1 ms point, and reaches the target
    assert np.all(np.diff(commanded) <= 10.0 + 1e-6) and np.all(np.diff(commanded) >= 0.0)
    assert commanded[-1] == pytest.approx(100.0, abs=1e-9)
    assert np.all(np.diff(actual) >= -1e-9) and abs(actual[-1] - 100.0) < 0.01
    # a first-order lag behind a ramp of s per cycle settles at s (1 - b) / b
    beta = 1.0 - math.exp(-CYCLE_S / TAU_S)
    lag_um = 1.0 * (1.0 - beta) / beta
    ramp = (commanded > 0.0) & (commanded < 100.0)
    assert ramp.sum() >= 8
    assert (commanded - actual)[ramp].max() == pytest.approx(lag_um, rel=0.02)
    # positions in metres; more points arrive at 1 kHz
    np.testing.assert_allclose(
        client.recorded_positions(1, count, [1, 2]), array.data * UM, rtol=0, atol=1e-15
    )
    t0 = time.monotonic()
    n1 = client.recorded_count(1)
    t1 = time.monotonic()
    time.sleep(0.05)
    t2 = time.monotonic()
    n2 = client.recorded_count(1)
    t3 = time.monotonic()
    assert (t2 - t1) / 1e-3 - 2 <= n2 - n1 <= (t3 - t0) / 1e-3 + 2


def test_the_recorder_refuses_points_it_does_not_hold(client: GcsClient) -> None:
    client.set_record_rate(1)
    count = client.recorded_count(1)
    with pytest.raises(GcsError) as e:
        client.read_records(count + 100_000, 5, [1])
    assert e.value.code == 17
    with pytest.raises(GcsError) as e:
        client.configure_recorder(5, "1", 2)
    assert e.value.code == 56
    with pytest.raises(GcsError) as e:
        client.configure_recorder(1, "1", 99)
    assert e.value.code == 17


def test_the_recorder_reads_an_analog_input(
    client: GcsClient, emulator: GcsEmulator, wait: Wait
) -> None:
    emulator.apply_input_voltage("2", 2.5)
    client.configure_recorder(3, "2", 81)
    client.set_record_rate(5)
    wait(lambda: client.recorded_count(3) >= 4)
    data = client.read_records(1, 4, [3])
    np.testing.assert_array_equal(data[:, 0], [2.5] * 4)
    with pytest.raises(ValueError, match="do not record positions"):
        client.recorded_positions(1, 4, [3])


def test_a_silent_controller_times_out_and_its_motion_goes_on(
    client: GcsClient, emulator: GcsEmulator, wait: Wait
) -> None:
    servo_on(client, "1")
    client.set_velocity({"1": 1e-3})
    client.move({"1": 400 * UM})
    before = client.positions()["1"]
    emulator.inject("silence")
    start = time.monotonic()
    with pytest.raises(GcsTimeout) as e:
        client.positions()
    elapsed = time.monotonic() - start
    assert TIMEOUT_S <= elapsed < TIMEOUT_S + 0.25 + 0.2
    assert str(e.value) == f'PI controller: no answer to "POS?" within {TIMEOUT_S:g} s'
    start = time.monotonic()
    with pytest.raises(GcsTimeout, match='"ERR\\? after SVO 2 1"'):
        client.set_servo("2", True)
    assert TIMEOUT_S <= time.monotonic() - start < TIMEOUT_S + 0.2
    emulator.clear_faults()
    assert client.positions()["1"] > before + 100 * UM


def test_a_malformed_answer_is_a_protocol_error(client: GcsClient, emulator: GcsEmulator) -> None:
    expected = client.positions()
    emulator.inject("garbage")
    with pytest.raises(GcsProtocolError) as e:
        client.positions()
    assert "garbage" in str(e.value) and '"POS?"' in str(e.value)
    assert client.positions() == expected  # the stream is still in step
    emulator.inject("garbage")
    with pytest.raises(GcsProtocolError):
        client.ready()
    assert client.ready() is True


def test_an_injected_error_code_reaches_the_caller(
    client: GcsClient, emulator: GcsEmulator
) -> None:
    emulator.inject("error", code=4242)
    with pytest.raises(GcsError) as e:
        client.set_servo("1", True)
    assert type(e.value) is GcsError and e.value.code == 4242
    assert "unknown error code" in str(e.value)
    assert client.servo_states()["1"] is False  # not carried out
    client.set_servo("1", True)
    assert client.servo_states()["1"] is True


def test_a_dropped_connection_is_a_hardware_error(
    client: GcsClient, emulator: GcsEmulator, wait: Wait
) -> None:
    assert client.identify()
    emulator.inject("disconnect")
    start = time.monotonic()
    with pytest.raises(HardwareError, match="closed the connection") as e:
        client.positions()
    assert not isinstance(e.value, GcsTimeout)
    assert time.monotonic() - start < TIMEOUT_S
    wait(lambda: emulator.connection_count == 0)
    with GcsClient.tcp("127.0.0.1", emulator.port, TIMEOUT_S) as again:
        assert again.axes() == ["1", "2"]


def test_a_second_connection_does_not_disturb_the_first(
    client: GcsClient, emulator: GcsEmulator, wait: Wait
) -> None:
    with GcsClient.tcp("127.0.0.1", emulator.port, TIMEOUT_S) as second:
        assert second.identify() == client.identify()
        wait(lambda: emulator.connection_count == 2)
    wait(lambda: emulator.connection_count == 1)
    assert client.axes() == ["1", "2"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_refused_connection_names_host_and_port() -> None:
    port = free_port()
    with pytest.raises(HardwareError) as e:
        TcpTransport("127.0.0.1", port, timeout_s=0.5)
    assert f"127.0.0.1:{port}" in str(e.value) and "refused" in str(e.value)
    assert not isinstance(e.value, OSError)
    assert "\n" not in str(e.value)
    with pytest.raises(HardwareError, match=f"127.0.0.1:{port}"):
        GcsClient.tcp("127.0.0.1", port, 0.5)


def test_a_stopped_emulator_ends_the_link_and_starts_again(
    client: GcsClient, emulator: GcsEmulator, wait: Wait
) -> None:
    servo_on(client, "1")
    client.move({"1": 7 * UM})
    wait(settled(client, "1"))
    emulator.stop()
    with pytest.raises(HardwareError):
        client.positions()
    emulator.start()
    with GcsClient.tcp("127.0.0.1", emulator.port, TIMEOUT_S) as again:
        assert abs(again.positions()["1"] - 7 * UM) < WINDOW_M
        again.move({"1": 9 * UM})
        wait(settled(again, "1"))
        assert abs(again.positions()["1"] - 9 * UM) < WINDOW_M
