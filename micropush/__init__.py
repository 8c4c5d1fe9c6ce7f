"""micropush: force-controlled point-contact pushing of micro-parts."""

from micropush.errors import (
    ConfigError,
    HardwareError,
    Issue,
    MechanicsError,
    MicropushError,
    ResolutionError,
    RunError,
    SafetyViolation,
)

__version__ = "0.1.0"

__all__ = [
    "ConfigError",
    "HardwareError",
    "Issue",
    "MechanicsError",
    "MicropushError",
    "ResolutionError",
    "RunError",
    "SafetyViolation",
    "__version__",
]
