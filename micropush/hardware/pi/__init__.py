"""PI piezo controllers over GCS 2.0: the protocol client and the rig.

:mod:`~micropush.hardware.pi.gcs` is the client (TCP or RS-232, written from PI's protocol
documentation; pipython is neither required nor used);
:mod:`~micropush.hardware.pi.pipython_link` carries the client's lines through a lab's
own pipython ``GCSDevice``, for labs that connect their controllers with it. An emulated
E-727 for tests is :mod:`micropush.emulate.pi_gcs`.
"""

from __future__ import annotations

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
from micropush.hardware.pi.pipython_link import GcsDevice, PipythonTransport, open_pipython_device

__all__ = [
    "BYTE_COMMANDS",
    "DEFAULT_BAUDRATE",
    "DEFAULT_TCP_PORT",
    "GCS_ERRORS",
    "MAX_LINE_BYTES",
    "RECORD_OPTIONS",
    "GcsArray",
    "GcsClient",
    "GcsDevice",
    "GcsError",
    "GcsLimitError",
    "GcsProtocolError",
    "GcsTimeout",
    "GcsTransport",
    "PipythonTransport",
    "SerialTransport",
    "TcpTransport",
    "error_for",
    "open_pipython_device",
    "parse_gcs_array",
]
