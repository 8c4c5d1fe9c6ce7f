"""Wire-level emulators of the rigs micropush drives, for tests, benches and a lab's
rehearsals: each speaks what the real device speaks, on 127.0.0.1.

:mod:`.pi_gcs`
    A PI E-727 GCS2 controller on TCP (``micropush emulate pi-gcs``).
:mod:`.rt_target`
    A realtime target: the simulated world at the sample rate behind a CAN bus
    (``micropush emulate rt-target``).
:mod:`.socketcand`
    A socketcand server: a python-can bus over TCP, as python-can's ``socketcand``
    client reaches it.

Each is imported only when asked for, so running one as a module does not import it
twice.
"""

from __future__ import annotations

__all__: list[str] = []
