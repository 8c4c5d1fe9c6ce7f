"""Tests of stop requests: SIGINT and SIGTERM stop motion and end the run ``aborted``."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from micropush.bench.faults import _wall_profile
from micropush.loader import load_experiment, resolve_macro, resolve_profile
from micropush.record import (
    read_events,
    read_summary,
    read_transitions,
    read_truth,
)
from micropush.report.check import record_problems
from micropush.resources import builtin_file
from micropush.runtime.interrupt import StopRequest, catch_signals
from micropush.runtime.session import run_experiment

pytestmark = pytest.mark.timing

PUSH_ONCE = builtin_file("experiments", "push_once")


def test_signals_become_a_stop_request_and_a_second_puts_the_handlers_back() -> None:
    before = signal.getsignal(signal.SIGINT)
    with catch_signals() as stop:
        assert not stop.requested and stop.exit_status == 0
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(0.01)
        assert stop.requested
        assert stop.reason == "interrupted (SIGTERM)"
        assert stop.exit_status == 128 + signal.SIGTERM
        assert signal.getsignal(signal.SIGINT) is not before  # still caught
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.01)
        assert stop.reason == "interrupted (SIGTERM); SIGINT came during the shutdown"
        assert signal.getsignal(signal.SIGINT) is before  # a third acts at once
    assert signal.getsignal(signal.SIGINT) is before
    assert signal.getsignal(signal.SIGTERM) == signal.SIG_DFL


@pytest.mark.parametrize(("blocks", "state"), [(1, "tare"), (8, "approach"), (30, "push")])
def test_a_stop_request_stops_motion_and_aborts_with_a_complete_record(
    tmp_path: Path, blocks: int, state: str
) -> None:
    assert PUSH_ONCE is not None
    stop = StopRequest()
    seen: list[str] = []

    def on_block(_t: float, path: str) -> None:
        seen.append(path)
        if len(seen) == blocks:
            stop.request("SIGTERM")

    result = run_experiment(
        load_experiment(PUSH_ONCE),
        resolve_profile("simulated"),
        resolve_macro,
        out_dir=tmp_path / "run",
        on_block=on_block,
        stop=stop,
    )
    run = result.run_dir
    assert seen[blocks - 1].endswith(state)
    assert result.summary.status == "aborted"
    assert result.summary.reason == "interrupted (SIGTERM)"
    assert record_problems(run) == []
    events = read_events(run)
    assert events[-1]["type"] == "interrupted" and events[-1]["state"].endswith(state)
    last = read_transitions(run)[-1]
    assert (last["from"], last["to"], last["event"]) == (state, "aborted", "interrupted")
    # Motion had ended when the run ended: the stage's last moves are done, and it
    # stood still over the last samples recorded.
    stage = read_truth(run)["stage_actual"]
    assert np.ptp(stage[-20:], axis=0).max() < 0.05e-6
    if state != "tare":
        ends = [e for e in events if e["type"] == "move_end"]
        assert ends[-1]["detail"] in ("stopped", "arrived")
    assert len(seen) <= blocks + 3  # the shutdown is a few blocks at most


def _start(profile: Path, out: Path) -> subprocess.Popen[bytes]:
    proc = subprocess.Popen(
        [
            *(sys.executable, "-m", "micropush", "run", str(PUSH_ONCE)),
            *("--profile", str(profile), "--out", str(out), "--no-progress"),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )
    deadline = time.monotonic() + 300
    while not (out / "signals.h5").exists():
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline
        time.sleep(0.01)
    return proc


@pytest.mark.parametrize(
    ("signals", "after_s"),
    [((signal.SIGTERM,), 0.3), ((signal.SIGINT,), 1.2), ((signal.SIGINT, signal.SIGINT), 0.8)],
)
def test_a_signal_to_a_wall_paced_run_ends_it_aborted_and_complete(
    tmp_path: Path, signals: tuple[signal.Signals, ...], after_s: float
) -> None:
    profile = _wall_profile(tmp_path)
    out = tmp_path / "run"
    proc = _start(profile, out)
    time.sleep(after_s)
    for sig in signals:
        proc.send_signal(sig)
        time.sleep(0.002)
    _stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signals[0], stderr
    assert b"Traceback" not in stderr and b"internal error" not in stderr
    assert record_problems(out) == []
    s = read_summary(out)
    assert s.status == "aborted"
    assert s.reason.startswith(f"interrupted ({signals[0].name})")
    if len(signals) > 1:
        assert "SIGINT came during the shutdown" in s.reason
    assert 0.0 < s.virtual_time_s < 2.4  # the whole run takes 2.41 s
    assert not list(out.glob(".*.tmp"))
