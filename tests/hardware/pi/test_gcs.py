"""The GCS client on its own: framing, parsing, unit conversion and the error mapping,
against a scripted transport; the transports' framing over pyserial's loop:// and a bare
TCP server."""

from __future__ import annotations

import socket
import threading
import time
from collections.abc import Iterator

import numpy as np
import pytest

from micropush.errors import HardwareError, MicropushError, SafetyViolation
from micropush.hardware.pi import (
    GCS_ERRORS,
    MAX_LINE_BYTES,
    GcsClient,
    GcsError,
    GcsLimitError,
    GcsProtocolError,
    GcsTimeout,
    GcsTransport,
    SerialTransport,
    TcpTransport,
    error_for,
    parse_gcs_array,
)

pytestmark = [
    pytest.mark.timing,
    pytest.mark.filterwarnings("error::ResourceWarning"),
    pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning"),
]


class Scripted:
    """A transport that answers each line written with the bytes scripted for it."""

    def __init__(self, answers: dict[bytes, bytes] | None = None) -> None:
        self.answers = dict(answers or {})
        self.written: list[bytes] = []
        self.inbox = bytearray()
        self.closed = False

    def write(self, data: bytes) -> None:
        self.written.append(data)
        if data in self.answers:
            self.inbox += self.answers[data]
            return
        for line in data.splitlines(keepends=True):
            self.inbox += self.answers.get(line, b"")

    def readline(self, timeout_s: float) -> bytes:
        end = self.inbox.find(b"\n")
        if end < 0:
            raise TimeoutError("nothing scripted")
        line = bytes(self.inbox[: end + 1])
        del self.inbox[: end + 1]
        return line

    def read_byte(self, timeout_s: float) -> bytes:
        if not self.inbox:
            raise TimeoutError("nothing scripted")
        byte = bytes(self.inbox[:1])
        del self.inbox[:1]
        return byte

    def close(self) -> None:
        self.closed = True


def test_the_scripted_transport_meets_the_protocol() -> None:
    assert isinstance(Scripted(), GcsTransport)


def test_multi_line_answers_are_joined_until_a_line_without_trailing_space() -> None:
    t = Scripted({b"POS?\n": b"1=1.5000000 \n2=-2.2500000\n"})
    client = GcsClient(t)
    assert client.query("POS?") == ["1=1.5000000", "2=-2.2500000"]
    t.answers[b"POS?\n"] = b"1=1.5 \n2=-2.25\n"
    assert client.positions() == pytest.approx({"1": 1.5e-6, "2": -2.25e-6}, abs=1e-15)


def test_helpers_send_micrometres() -> None:
    t = Scripted({b"ERR?\n": b"0\n"})
    client = GcsClient(t)
    client.move({"1": 1.5e-4, "2": -2e-9})
    client.set_velocity({"1": 1e-2})
    client.move_relative({"2": 5e-7})
    assert t.written == [
        b"MOV 1 150.000000 2 -0.002000\nERR?\n",
        b"VEL 1 10000.000000\nERR?\n",
        b"MVR 2 0.500000\nERR?\n",
    ]


def test_a_non_finite_target_is_never_sent() -> None:
    t = Scripted({b"ERR?\n": b"0\n"})
    with pytest.raises(SafetyViolation, match="non-finite target"):
        GcsClient(t).move({"1": float("nan")})
    assert t.written == []


def test_an_error_after_a_command_raises_its_mapped_exception() -> None:
    t = Scripted({b"ERR?\n": b"7\n"})
    with pytest.raises(GcsLimitError) as e:
        GcsClient(t).command("MOV 1 150")
    assert str(e.value) == 'PI controller: error 7 (position out of limits) after "MOV 1 150"'
    assert (e.value.code, e.value.command) == (7, "MOV 1 150")
    assert isinstance(e.value, SafetyViolation) and isinstance(e.value, MicropushError)


@pytest.mark.parametrize(
    ("code", "command", "cls", "text"),
    [
        (1, "SVO 1", GcsError, "parameter syntax error"),
        (2, "FOO", GcsError, "unknown command"),
        (5, "MOV 1 2", GcsError, "servo off"),
        (7, "MOV 1 9999", GcsLimitError, "position out of limits"),
        (10, "MOV 1 2", GcsError, "stopped by command"),
        (15, "POS? 9", GcsError, "invalid axis identifier"),
        (17, "MOV 1 9999", GcsLimitError, "parameter out of range"),
        (17, "MVR 1 9999", GcsLimitError, "parameter out of range"),
        (17, "VEL 1 0", GcsError, "parameter out of range"),
        (56, "DRC 9 1 2", GcsError, "data record table does not exist"),
        (4242, "XYZ", GcsError, "unknown error code"),
        (-7, "XYZ", GcsError, "unknown error code"),
    ],
)
def test_error_mapping(code: int, command: str, cls: type, text: str) -> None:
    err = error_for(code, command)
    assert type(err) is cls
    assert err.code == code and err.command == command
    assert text in str(err) and f"error {code} " in str(err) and f'"{command}"' in str(err)


def test_the_mapping_table_names_the_documented_codes() -> None:
    assert {0, 1, 2, 5, 7, 10, 15, 17, 56} <= set(GCS_ERRORS)
    assert GCS_ERRORS[7][1] is GcsLimitError


def test_stop_swallows_the_expected_error_10_but_not_others() -> None:
    t = Scripted({b"ERR?\n": b"10\n"})
    client = GcsClient(t)
    client.stop()
    client.halt(["1"])
    assert t.written == [b"STP\nERR?\n", b"HLT 1\nERR?\n"]
    t.answers[b"ERR?\n"] = b"15\n"
    with pytest.raises(GcsError) as e:
        client.halt(["7"])
    assert e.value.code == 15


def test_a_refused_query_raises_the_error_it_left() -> None:
    t = Scripted({b"ERR?\n": b"15\n"})
    with pytest.raises(GcsError) as e:
        GcsClient(t, timeout_s=0.05).positions(["9"])
    assert e.value.code == 15 and e.value.command == "POS? 9"


def test_an_unanswered_query_without_error_is_a_timeout() -> None:
    t = Scripted({b"ERR?\n": b"0\n"})
    with pytest.raises(GcsTimeout) as e:
        GcsClient(t, timeout_s=0.05).positions()
    assert e.value.command == "POS?" and e.value.timeout_s == 0.05
    assert str(e.value) == 'PI controller: no answer to "POS?" within 0.05 s'


def test_a_malformed_axis_answer_shows_the_line_truncated() -> None:
    t = Scripted({b"POS?\n": b"1=" + b"x" * 300 + b"\n"})
    with pytest.raises(GcsProtocolError) as e:
        GcsClient(t).positions()
    message = str(e.value)
    assert '"<axis>=<number>"' in message and "POS?" in message and message.endswith(" ...")
    assert len(message) < 200
    t.answers[b"POS?\n"] = b"\xff\xfe\n"
    with pytest.raises(GcsProtocolError, match="ASCII"):
        GcsClient(t).positions()


def test_a_bad_line_inside_an_answer_leaves_none_of_it_behind() -> None:
    t = Scripted({b"POS?\n": b"1=\xff \n2=3\n", b"*IDN?\n": b"PI E-727\n"})
    client = GcsClient(t)
    with pytest.raises(GcsProtocolError):
        client.positions()
    assert client.identify() == "PI E-727"


@pytest.mark.parametrize("answer", [b"two\n", b"2.0 \n1.0\n", b"\n"])
def test_a_syntax_version_that_is_not_one_is_a_protocol_error(answer: bytes) -> None:
    t = Scripted({b"CSV?\n": answer})
    with pytest.raises(GcsProtocolError, match="syntax version"):
        GcsClient(t).syntax_version()


def test_motion_status_maps_the_hex_mask_to_axes_in_sai_order() -> None:
    t = Scripted({b"SAI?\n": b"A \nB \nC\n", b"\x05": b"5\n", b"\x07": b"\xb0"})
    client = GcsClient(t)
    assert client.motion_status() == {"A", "C"}
    assert client.ready() is False
    t.answers[b"\x05"] = b"8\n"  # a bit for an axis that does not exist
    with pytest.raises(GcsProtocolError):
        client.motion_status()
    with pytest.raises(ValueError):
        client.byte_command(6)


def test_a_command_with_a_line_feed_is_refused_before_sending() -> None:
    t = Scripted()
    with pytest.raises(ValueError):
        GcsClient(t).command("MOV 1 1\nSTP")
    with pytest.raises(ValueError):
        GcsClient(t).set_servo("1 2", True)
    assert t.written == []


ARRAY = [
    "# VERSION = 1",
    "# TYPE = 1",
    "# SEPARATOR = 32",
    "# DIM = 2",
    "# SAMPLE_TIME = 0.0001",
    "# NDATA = 3",
    "# NAME0 = Actual Position of axis 1",
    "# NAME1 = Commanded Position of axis 1",
    "# END_HEADER",
    "0.5 1.0",
    "1.5 2.0",
    "2.5 3.0",
]


def test_a_gcs_array_is_parsed_with_its_header() -> None:
    array = parse_gcs_array(ARRAY)
    np.testing.assert_array_equal(array.data, [[0.5, 1.0], [1.5, 2.0], [2.5, 3.0]])
    assert array.sample_time_s == pytest.approx(1e-4)
    assert array.names == ["Actual Position of axis 1", "Commanded Position of axis 1"]


@pytest.mark.parametrize(
    ("lines", "expected"),
    [
        (ARRAY[:-1], "3 rows"),
        ([line for line in ARRAY if line != "# END_HEADER"], "END_HEADER"),
        ([*ARRAY[:-1], "2.5 x"], "a row of numbers"),
        ([*ARRAY[:-1], "2.5"], "rows of 2 values"),
    ],
)
def test_a_broken_gcs_array_is_a_protocol_error(lines: list[str], expected: str) -> None:
    with pytest.raises(GcsProtocolError, match=expected):
        parse_gcs_array(lines)


def test_read_records_sends_drr_and_returns_rows_by_table() -> None:
    answer = " \n".join(ARRAY).encode() + b"\n"
    t = Scripted({b"DRR? 1 3 1 2\n": answer})
    data = GcsClient(t).read_records(1, 3, [1, 2])
    assert data.shape == (3, 2) and data[2, 1] == 3.0


def test_serial_loop_url_frames_lines_and_bytes() -> None:
    transport = SerialTransport("loop://", 115200, timeout_s=0.2)
    try:
        transport.write(b"1=2 \n2=3\n\xb1")
        assert transport.readline(0.2) == b"1=2 \n"
        assert transport.readline(0.2) == b"2=3\n"
        assert transport.read_byte(0.2) == b"\xb1"
        start = time.monotonic()
        with pytest.raises(TimeoutError):
            transport.readline(0.1)
        assert 0.09 <= time.monotonic() - start < 0.5
    finally:
        transport.close()


def test_serial_that_cannot_open_is_a_hardware_error() -> None:
    with pytest.raises(HardwareError, match="/dev/nonexistent-micropush"):
        SerialTransport("/dev/nonexistent-micropush", 115200, 0.1)


@pytest.fixture
def blurting_server() -> Iterator[int]:
    """A TCP server on 127.0.0.1 that answers its client's first byte with one endless
    line (no LF). It waits for the request: pyserial drops what arrives before it opened."""
    server = socket.create_server(("127.0.0.1", 0))
    port = server.getsockname()[1]

    def serve() -> None:
        conn, _ = server.accept()
        with conn:
            conn.recv(1)
            conn.sendall(b"9" * (MAX_LINE_BYTES + 4096))
            conn.recv(1)  # until the client closes

    thread = threading.Thread(target=serve)
    thread.start()
    yield port
    thread.join(5)
    server.close()


@pytest.mark.parametrize("kind", ["tcp", "serial"])
def test_reads_are_bounded(blurting_server: int, kind: str) -> None:
    transport: TcpTransport | SerialTransport
    if kind == "tcp":
        transport = TcpTransport("127.0.0.1", blurting_server, timeout_s=1.0)
    else:
        transport = SerialTransport(f"socket://127.0.0.1:{blurting_server}", 115200, 1.0)
    try:
        transport.write(b"?")
        with pytest.raises(GcsProtocolError, match="at most"):
            transport.readline(2.0)
    finally:
        transport.close()
