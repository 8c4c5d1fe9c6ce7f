"""``micropush bench interrupt`` and ``micropush bench diskfull``: runs ended from outside.

Each trial runs ``micropush run`` on the built-in ``push_once`` experiment as a separate
process and ends it the way the world would:

* **interrupt**: the run is paced to the wall clock (the simulated profile with
  ``pacing: wall``) and gets SIGINT or SIGTERM (alternately) at an instant drawn
  uniformly over its wall-clock span, measured from the moment its record exists. The
  trial passes if the process exits with 128 + the signal's number, the record is
  complete and consistent (:func:`~micropush.report.check.record_problems`), the run
  ended ``aborted`` with the reason ``interrupted (SIG...)`` and every move that began
  ended (motion stopped). The shutdown time runs from the signal to the process's exit.
* **diskfull**: the run's disk fills at a point drawn uniformly over the record's full
  size. With the rights to mount one (root on Linux) every other trial's run directory
  is a tmpfs of that size (the recorder sees the disk fill and stops short of it); the
  other trials, or all of them without those rights, give the process that file-size
  limit (``RLIMIT_FSIZE``: a write past it fails inside HDF5 with "File too large").
  The trial passes if the process exits 1 (no crash, no internal error), prints no
  traceback, and either writes a summary whose reason says why the record failed or
  says on stderr that it could not.
"""

from __future__ import annotations

import json
import os
import random
import resource
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from micropush.record import SIGNALS_FILE, SUMMARY_FILE, read_summary
from micropush.report.check import record_problems
from micropush.resources import DEFAULT_PROFILE, builtin_file

__all__ = [
    "bench_disk_full",
    "bench_interrupt",
    "format_trial",
]

_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def _experiment() -> Path:
    path = builtin_file("experiments", "push_once")
    assert path is not None
    return path


def _command(out: Path) -> list[str]:
    return [sys.executable, "-m", "micropush", "run", str(_experiment()), "--out", str(out)]


def _wall_profile(where: Path) -> Path:
    """The simulated profile, paced to the wall clock."""
    source = builtin_file("hardware_profiles", DEFAULT_PROFILE)
    assert source is not None
    text = source.read_text(encoding="utf-8")
    lines = [
        "pacing: wall" if ln.startswith("pacing:") else ln
        for ln in text.splitlines()
        if not ln.startswith("name:")
    ]
    path = where / "simulated_wall.yaml"
    path.write_text("name: simulated_wall\n" + "\n".join(lines) + "\n", encoding="utf-8")
    return path


def _wait_for(path: Path, proc: subprocess.Popen[bytes], timeout_s: float) -> bool:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        if path.exists():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.005)
    return False


def bench_interrupt(
    runs: int = 50, seed: int = 0, on_trial: Callable[[dict[str, Any]], None] | None = None
) -> dict[str, Any]:
    """Send SIGINT/SIGTERM at ``runs`` random instants of wall-paced runs; see the module
    docstring. Returns the counts and the shutdown times."""
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="micropush-interrupt-") as tmp:
        root = Path(tmp)
        profile = _wall_profile(root)
        first = root / "virtual"
        subprocess.run(
            [*_command(first), "--no-progress"], capture_output=True, check=False, timeout=600
        )
        span = read_summary(first).virtual_time_s
        trials = []
        for i in range(runs):
            sig = _SIGNALS[i % 2]
            out = root / f"run{i}"
            at = rng.uniform(0.0, 0.95 * span)
            proc = subprocess.Popen(
                [*_command(out), "--profile", str(profile), "--no-progress"],
                stdout=subprocess.PIPE,
                stderr=subprocess.PIPE,
            )
            began = _wait_for(out / SIGNALS_FILE, proc, 600.0)
            time.sleep(at)
            sent = time.monotonic()
            proc.send_signal(sig)
            _stdout, stderr = proc.communicate(timeout=600)
            shutdown = time.monotonic() - sent
            trial = _judge_interrupt(out, sig, proc.returncode, stderr.decode(), began)
            trial.update(instant_s=at, shutdown_s=shutdown)
            trials.append(trial)
            if on_trial is not None:
                on_trial(trial)
            shutil.rmtree(out, ignore_errors=True)
    shutdowns = [t["shutdown_s"] for t in trials]
    return {
        "runs": runs,
        "passed": sum(t["passed"] for t in trials),
        "complete_and_consistent": sum(not t["problems"] for t in trials),
        "aborted_interrupted": sum(t["aborted"] for t in trials),
        "exit_status_ok": sum(t["exit_ok"] for t in trials),
        "shutdown_s_median": statistics.median(shutdowns) if shutdowns else None,
        "shutdown_s_max": max(shutdowns) if shutdowns else None,
        "span_s": span,
        "failures": [t for t in trials if not t["passed"]],
    }


def _judge_interrupt(
    out: Path, sig: signal.Signals, status: int, stderr: str, began: bool
) -> dict[str, Any]:
    problems = record_problems(out) if began else ["the run never began"]
    aborted = False
    if (out / SUMMARY_FILE).is_file() and not problems:
        s = read_summary(out)
        aborted = s.status == "aborted" and s.reason.startswith(f"interrupted ({sig.name})")
    exit_ok = status == 128 + int(sig)
    clean = "Traceback" not in stderr and "internal error" not in stderr
    return {
        "signal": sig.name,
        "exit_status": status,
        "problems": problems,
        "aborted": aborted,
        "exit_ok": exit_ok,
        "passed": bool(began and not problems and aborted and exit_ok and clean),
    }


def _can_mount() -> bool:
    """Whether this process may mount a tmpfs (tried once, on an empty directory)."""
    if not (sys.platform.startswith("linux") and os.geteuid() == 0 and shutil.which("mount")):
        return False
    with tempfile.TemporaryDirectory(prefix="micropush-mount-") as probe:
        tried = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=64k", "tmpfs", probe],
            capture_output=True,
            check=False,
        )
        if tried.returncode != 0:
            return False
        subprocess.run(["umount", probe], capture_output=True, check=False)
    return True


def bench_disk_full(
    runs: int = 10, seed: int = 0, on_trial: Callable[[dict[str, Any]], None] | None = None
) -> dict[str, Any]:
    """Fill the run's disk at ``runs`` random points of its record; see the module
    docstring. Returns the counts and how the disk was filled."""
    rng = random.Random(seed)
    modes = ("tmpfs", "file-size limit") if _can_mount() else ("file-size limit",)
    with tempfile.TemporaryDirectory(prefix="micropush-diskfull-") as tmp:
        root = Path(tmp)
        full = root / "full"
        subprocess.run(
            [*_command(full), "--no-progress"], capture_output=True, check=False, timeout=600
        )
        total = sum(p.stat().st_size for p in full.iterdir())
        trials = []
        for i in range(runs):
            size = int(rng.uniform(0.02, 1.0) * total)
            mode = modes[i % len(modes)]
            trial = _disk_trial(root / f"t{i}", size, mode)
            trial.update(size_bytes=size, mode=mode)
            trials.append(trial)
            if on_trial is not None:
                on_trial(trial)
    return {
        "runs": runs,
        "modes": list(modes),
        "record_bytes": total,
        "passed": sum(t["passed"] for t in trials),
        "summaries_written": sum(t["summary"] for t in trials),
        "crashes": sum(t["exit_status"] not in (0, 1, 2) for t in trials),
        "failures": [t for t in trials if not t["passed"]],
    }


def _disk_trial(where: Path, size: int, mode: str) -> dict[str, Any]:
    where.mkdir()
    mounted = False
    try:
        if mode == "tmpfs":
            kib = max(4, size // 1024)
            subprocess.run(
                ["mount", "-t", "tmpfs", "-o", f"size={kib}k", "tmpfs", str(where)], check=True
            )
            mounted = True

        def limit() -> None:
            if mode != "tmpfs":
                signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
                resource.setrlimit(resource.RLIMIT_FSIZE, (size, size))

        out = where / "run"
        proc = subprocess.run(
            [*_command(out), "--no-progress"],
            capture_output=True,
            preexec_fn=limit,
            check=False,
            timeout=600,
        )
        stderr = proc.stderr.decode()
        summary = (out / SUMMARY_FILE).is_file()
        reason = read_summary(out).reason if summary else ""
        said = summary and "the run record failed" in reason
        said = said or (not summary and "error: no summary.json" in stderr)
        said = said or (not summary and "cannot write" in stderr)
        finished = summary and read_summary(out).status == "succeeded"
        clean = "Traceback" not in stderr and "internal error" not in stderr
        return {
            "exit_status": proc.returncode,
            "summary": summary,
            "reason": reason or stderr.strip().splitlines()[-1:],
            "passed": bool(clean and (finished or (proc.returncode == 1 and said))),
        }
    finally:
        if mounted:
            subprocess.run(["umount", str(where)], check=False)


def format_trial(trial: dict[str, object]) -> str:
    """One trial of ``bench interrupt`` or ``bench diskfull`` as a line: ``ok`` or
    ``FAIL``, then its figures as JSON."""
    verdict = "ok  " if trial["passed"] else "FAIL"
    rest = {k: v for k, v in trial.items() if k != "passed"}
    return f"{verdict} {json.dumps(rest, default=str)}"
