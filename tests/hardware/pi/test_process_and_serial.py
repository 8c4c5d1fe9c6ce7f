"""The emulator as a separate process, and the client over pyserial's socket:// URL."""

from __future__ import annotations

import re
import selectors
import signal
import subprocess
import sys
import time
from collections.abc import Callable

import pytest

from micropush.emulate.pi_gcs import GcsEmulator, main
from micropush.hardware.pi import GcsClient, GcsTimeout, SerialTransport

pytestmark = [
    pytest.mark.timing,
    pytest.mark.filterwarnings("error::ResourceWarning"),
    pytest.mark.filterwarnings("error::pytest.PytestUnraisableExceptionWarning"),
]

UM = 1e-6
LISTENING = re.compile(r"pi-gcs emulator listening on 127\.0\.0\.1:(\d+)")


def first_line(proc: subprocess.Popen[str], timeout_s: float) -> str:
    assert proc.stdout is not None
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        if not sel.select(timeout_s):
            raise AssertionError(f"the emulator printed nothing within {timeout_s} s")
    return proc.stdout.readline()


@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT])
def test_the_emulator_runs_as_a_process(how: signal.Signals) -> None:
    args = ["-m", "micropush.emulate.pi_gcs", "--port", "0", "--travel-um", "-10", "10"]
    proc = subprocess.Popen(
        [sys.executable, *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        line = first_line(proc, 10.0)
        match = LISTENING.fullmatch(line.strip())
        assert match, line
        port = int(match.group(1))
        assert port > 0
        with GcsClient.tcp("127.0.0.1", port, 0.5) as client:
            assert "emulator" in client.identify()
            assert client.travel(["1"]) == {"1": pytest.approx((-10 * UM, 10 * UM), abs=1e-12)}
            client.set_servo("1", True)
            client.move({"1": 5 * UM})
        proc.send_signal(how)
        assert proc.wait(5.0) == 0
        _, err = proc.communicate(timeout=5.0)
        assert err == ""
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def test_main_refuses_bad_arguments(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as e:
        main(["--port", "0", "--travel-um", "10", "-10"])
    assert e.value.code == 2
    assert "--travel-um" in capsys.readouterr().err


def test_main_reports_a_port_in_use(capsys: pytest.CaptureFixture[str]) -> None:
    with GcsEmulator(0) as emu:
        assert main(["--port", str(emu.port)]) == 1
    assert f"127.0.0.1:{emu.port}" in capsys.readouterr().err


def test_the_client_over_a_serial_socket_url(
    emulator: GcsEmulator, wait: Callable[..., float]
) -> None:
    transport = SerialTransport(f"socket://127.0.0.1:{emulator.port}", 115200, 0.3)
    with GcsClient(transport, timeout_s=0.3) as client:
        assert client.axes() == ["1", "2"]
        assert client.ready() is True
        client.set_servo("2", True)
        client.set_velocity({"2": 2e-3})
        client.move({"2": -40 * UM})  # a 20 ms ramp
        assert client.motion_status() == {"2"}
        wait(lambda: client.on_target(["2"]) == {"2": True})
        assert abs(client.positions()["2"] + 40 * UM) < 0.01 * UM
        emulator.inject("silence")
        start = time.monotonic()
        with pytest.raises(GcsTimeout):
            client.positions()
        assert time.monotonic() - start < 0.3 + 0.25 + 0.2
        emulator.clear_faults()
        assert client.servo_states() == {"1": False, "2": True}
