"""The pipython adapter: GCS lines carried through a ``GCSDevice``-like object.

pipython itself is not installed here (nor needed by micropush). The stand-in device
below has the two raw calls the adapter uses and talks to the E-727 emulator over its
own socket, as pipython would to a controller: ``GcsCommandset`` sends a line,
``ReadGCSCommand`` sends one and returns the whole answer as a string, and raises when
none comes. It answers either as the lines arrived or with pipython's possible tidying
(no trailing spaces, no last LF); the client must read both the same.
"""

from __future__ import annotations

import socket
import sys
import types
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from repo_paths import REPO

from micropush.emulate.pi_gcs import IDN, GcsEmulator
from micropush.errors import HardwareError
from micropush.hardware.pi import GcsClient, GcsError, GcsLimitError, PipythonTransport
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.runtime.session import run_experiment

pytestmark = pytest.mark.timing

ROOT = REPO.root
TIMEOUT_S = 0.3


class StandInDevice:
    """A pipython-like device over TCP to a GCS controller (see the module's docstring)."""

    def __init__(self, tidy: bool = False) -> None:
        self.tidy = tidy
        self.sock: socket.socket | None = None
        self.sent: list[str] = []
        self.closed = False

    def ConnectTCPIP(self, ipaddress: str, ipport: int = 50000) -> None:
        self.sock = socket.create_connection((ipaddress, ipport), timeout=TIMEOUT_S)

    def GcsCommandset(self, tosend: str) -> None:
        assert self.sock is not None
        self.sent.append(tosend)
        self.sock.sendall(tosend.encode("latin-1") + (b"" if len(tosend) == 1 else b"\n"))

    def ReadGCSCommand(self, tosend: str) -> str:
        self.GcsCommandset(tosend)
        assert self.sock is not None
        data = b""
        while True:
            try:
                chunk = self.sock.recv(65536)
            except TimeoutError:
                raise RuntimeError("GCSError: timeout, no answer") from None
            data += chunk
            if tosend == "\x07" and data:
                return data.decode("latin-1")
            if data.endswith(b"\n") and not data.endswith(b" \n"):
                break
        text = data.decode("ascii")
        if self.tidy:
            return "\n".join(line.rstrip(" ") for line in text.rstrip("\n").split("\n"))
        return text

    def CloseConnection(self) -> None:
        self.closed = True
        if self.sock is not None:
            self.sock.close()


@pytest.fixture(params=[False, True], ids=["as-sent", "tidied"])
def device(request: pytest.FixtureRequest, emulator: GcsEmulator) -> Iterator[StandInDevice]:
    dev = StandInDevice(tidy=request.param)
    dev.ConnectTCPIP("127.0.0.1", emulator.port)
    yield dev
    dev.CloseConnection()


@pytest.fixture
def client(device: StandInDevice) -> Iterator[GcsClient]:
    with GcsClient(PipythonTransport(device), timeout_s=TIMEOUT_S) as c:
        yield c


def test_identity_axes_and_a_move_go_through_the_device(
    client: GcsClient, device: StandInDevice
) -> None:
    assert client.identify() == IDN
    assert client.syntax_version() == "2.0"
    assert client.axes() == ["1", "2"]
    client.set_servo("1", True)
    client.move({"1": 12e-6})
    move = next(i for i, line in enumerate(device.sent) if line.startswith("MOV 1 12"))
    assert device.sent[move + 1] == "ERR?"  # the client still checks every command
    for _ in range(200):
        if client.on_target(["1"])["1"]:
            break
    assert client.positions(["1"])["1"] == pytest.approx(12e-6, abs=0.02e-6)


def test_multi_line_answers_and_the_data_recorder(client: GcsClient) -> None:
    travel = client.travel(["1", "2"])
    assert set(travel) == {"1", "2"} and all(lo < hi for lo, hi in travel.values())
    client.configure_recorder(1, "1", 2)
    client.configure_recorder(2, "2", 2)
    client.set_record_rate(1)
    for _ in range(1000):
        if client.recorded_count(1) >= 20:
            break
    xy = client.recorded_positions(1, 20, [1, 2])
    assert xy.shape == (20, 2) and np.all(np.isfinite(xy))


def test_controller_errors_arrive_as_micropushs(client: GcsClient) -> None:
    client.set_servo("1", True)
    with pytest.raises(GcsLimitError):  # error 7, out of limits
        client.move({"1": 1.0})
    with pytest.raises(GcsError):  # a refused query: no answer, then ERR?
        client.query("POS? 9")
    assert client.identify() == IDN  # the link is still in step


def test_single_character_commands(client: GcsClient) -> None:
    assert client.byte_command(7) in (b"\xb0", b"\xb1")
    assert client.byte_command(5) is not None
    assert client.byte_command(24) is None


def test_a_device_without_the_raw_calls_is_refused() -> None:
    with pytest.raises(HardwareError, match="no GcsCommandset"):
        PipythonTransport(object())  # type: ignore[arg-type]


def test_a_closed_device_is_not_written_to(device: StandInDevice) -> None:
    transport = PipythonTransport(device)
    transport.close()
    assert device.closed
    with pytest.raises(HardwareError, match="closed"):
        transport.write(b"*IDN?\n")


def _pipython_profile(port: int) -> Any:
    profile = resolve_profile("pi_p611_e727")
    controller = profile.controller.model_copy(
        update={"interface": "pipython_tcp", "port": port, "timeout": 0.2}
    )
    return profile.model_copy(update={"controller": controller})


def test_without_pipython_the_profile_fails_open_in_one_line(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setitem(sys.modules, "pipython", None)  # as if not installed
    experiment = load_experiment(ROOT / "experiments" / "push_once.yaml")
    result = run_experiment(
        experiment, _pipython_profile(1), resolve_macro, out_dir=tmp_path / "run"
    )
    assert result.summary.status == "aborted"
    assert "pipython is not installed" in result.summary.reason
    assert "\n" not in result.summary.reason


def test_push_once_runs_through_a_pipython_profile(
    emulator: GcsEmulator, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    made: list[StandInDevice] = []

    def gcs_device(model: str) -> StandInDevice:
        assert model == "E-727"
        made.append(StandInDevice())
        return made[-1]

    monkeypatch.setitem(sys.modules, "pipython", types.SimpleNamespace(GCSDevice=gcs_device))
    experiment = load_experiment(ROOT / "experiments" / "push_once.yaml")
    profile = _pipython_profile(emulator.port)
    assert profile.link().endswith("(pipython)")
    result = run_experiment(experiment, profile, resolve_macro, out_dir=tmp_path / "run")
    assert result.summary.status == "succeeded", result.summary.reason
    assert made and all(d.closed for d in made)
    assert any(s.startswith("MOV") for d in made for s in d.sent)
