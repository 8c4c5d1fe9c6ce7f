"""micropush: force-controlled point-contact pushing of micro-parts."""

from micropush.errors import (
    ConfigError,
    ConnectionFailed,
    HardwareError,
    Issue,
    MechanicsError,
    MicropushError,
    RecordError,
    ResolutionError,
    RunError,
    SafetyViolation,
)
from micropush.version import __version__

# Loading YAML and running experiments are re-exported lazily, so that importing the
# package (or running ``micropush validate``) does not compile the simulator.
_LAZY = {
    "load_experiment": "micropush.loader",
    "load_macro": "micropush.loader",
    "load_profile": "micropush.loader",
    "resolve_macro": "micropush.loader",
    "resolve_profile": "micropush.loader",
    "run_experiment": "micropush.runtime.session",
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module 'micropush' has no attribute {name!r}")


__all__ = [
    "ConfigError",
    "ConnectionFailed",
    "HardwareError",
    "Issue",
    "MechanicsError",
    "MicropushError",
    "RecordError",
    "ResolutionError",
    "RunError",
    "SafetyViolation",
    "__version__",
    "load_experiment",
    "load_macro",
    "load_profile",
    "resolve_macro",
    "resolve_profile",
    "run_experiment",
]
