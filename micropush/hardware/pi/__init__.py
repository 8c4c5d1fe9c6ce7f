"""PI piezo controllers over GCS 2.0: the protocol client and a controller emulator.

:mod:`~micropush.hardware.pi.gcs` is the client (TCP or RS-232, written from PI's protocol
documentation; pipython is neither required nor used); :mod:`~micropush.hardware.pi.emulator`
emulates an E-727 for tests (``python -m micropush.hardware.pi.emulator``). The emulator
is imported only when asked for, so running it as a module does not import it twice.
"""

from __future__ import annotations

from typing import Any

from micropush.hardware.pi.gcs import (
    BYTE_COMMANDS,
    DEFAULT_BAUDRATE,
    DEFAULT_TCP_PORT,
    GCS_ERRORS,
    MAX_LINE_BYTES,
    RECORD_OPTIONS,
    GcsArray,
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

__all__ = [
    "BYTE_COMMANDS",
    "DEFAULT_BAUDRATE",
    "DEFAULT_TCP_PORT",
    "GCS_ERRORS",
    "MAX_LINE_BYTES",
    "RECORD_OPTIONS",
    "GcsArray",
    "GcsClient",
    "GcsEmulator",
    "GcsError",
    "GcsLimitError",
    "GcsProtocolError",
    "GcsTimeout",
    "GcsTransport",
    "SerialTransport",
    "TcpTransport",
    "error_for",
    "parse_gcs_array",
]


def __getattr__(name: str) -> Any:
    if name == "GcsEmulator":
        from micropush.hardware.pi.emulator import GcsEmulator

        return GcsEmulator
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
