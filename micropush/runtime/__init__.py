"""The runtime: the only layer that owns time, devices and files.

It executes an experiment's state machine against a rig (:mod:`.executor`), enforces
the limits (:mod:`.safety`) and writes the run directory (:mod:`.recorder`).
"""

from micropush.runtime.clock import WallPacer
from micropush.runtime.executor import Abort, Executor, Outcome, Scope, StopRecord
from micropush.runtime.interrupt import StopRequest, catch_signals
from micropush.runtime.recorder import Channel, Recorder
from micropush.runtime.safety import Limits, Supervisor
from micropush.runtime.session import (
    CHANNELS,
    RunResult,
    TruthRelay,
    check_capabilities,
    default_run_dir,
    run_experiment,
)

__all__ = [
    "CHANNELS",
    "Abort",
    "Channel",
    "Executor",
    "Limits",
    "Outcome",
    "Recorder",
    "RunResult",
    "Scope",
    "StopRecord",
    "StopRequest",
    "Supervisor",
    "TruthRelay",
    "WallPacer",
    "catch_signals",
    "check_capabilities",
    "default_run_dir",
    "run_experiment",
]
