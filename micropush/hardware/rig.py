"""What every rig shares: its lifecycle, its sample count and times, its capabilities,
its moves, and the read that passes every block through the rig's guard.

:class:`RigBase` connects a rig's devices side by side, each within the rig's connect
timeout (the rig enforces it, whatever a driver does), gathers every failure and raises
one :class:`~micropush.errors.ConnectionFailed` naming all of them. ``close`` stops
motion and releases the devices; it runs once however often it is called, and on every
exit path of a ``with`` block.

A backend supplies its hooks: :meth:`RigBase.read_samples` (the next samples of the
device), :meth:`RigBase.halt` and :meth:`RigBase.release`, its devices, and the move
hooks its stage needs (start a move, stop, tell how a move ended, through
:attr:`RigBase.moves`). Sample ``k`` of a run is at run time ``(k + 1) / sample_rate_Hz``
on every rig.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from types import TracebackType
from typing import Any, Self

import numpy as np
import numpy.typing as npt

from micropush.errors import ConnectionFailed, HardwareError
from micropush.hardware.block import SampleBlock
from micropush.hardware.moves import MovePolicy, MoveTracker
from micropush.hardware.protocols import Device, Guard

__all__ = ["RigBase"]


class RigBase:
    """Base of rigs (see the module docstring).

    Args:
        profile: the rig's hardware profile: its name, sample rate, capabilities and
            move policy (``runtime``).
    """

    connect_timeout_s: float = 10.0
    guard: Guard

    def __init__(self, profile: Any) -> None:
        self.profile = profile
        self.name: str = profile.name
        self.sample_rate_Hz = float(profile.sample_rate)
        self.dt = 1.0 / self.sample_rate_Hz
        policy = profile.runtime
        self.moves = MoveTracker(
            MovePolicy(float(policy.move_timeout_factor), float(policy.move_timeout_margin)),
            self.sample_rate_Hz,
            self.stop_move,
        )
        self._samples = 0
        self._open = False
        self._closed = False

    # ------------------------------------------------------------------ facts

    @property
    def capabilities(self) -> frozenset[str]:
        """What the rig has: its profile's capabilities."""
        return frozenset(self.profile.capabilities())

    @property
    def samples(self) -> int:
        """Samples read so far."""
        return self._samples

    @property
    def time(self) -> float:
        """Run time of the last sample read, s."""
        return self._samples * self.dt

    def times(self, first_sample: int, n: int) -> npt.NDArray[np.float64]:
        """The run times (s) of ``n`` samples from run-wide sample ``first_sample``."""
        return (first_sample + np.arange(1, n + 1, dtype=np.float64)) * self.dt

    # ------------------------------------------------------------------ hooks

    def devices(self) -> Mapping[str, Device]:
        """The rig's devices by name, each with a ``connect()`` and an ``identify()``."""
        raise NotImplementedError

    def read_samples(self, first_sample: int, n: int) -> SampleBlock:
        """The device's next ``n`` samples, the first being run-wide ``first_sample``
        (waiting for them on hardware, stepping the world in simulation); a backend that
        learns there that its move ended tells :attr:`moves`."""
        raise NotImplementedError

    def stop_move(self, reason: str) -> None:
        """Stop the stage at once; ``reason`` is ``timeout`` when a move outlived its
        deadline, ``host_request`` otherwise."""
        raise NotImplementedError

    def halt(self) -> None:
        """Stop all motion at once (called by :meth:`close`)."""

    def release(self) -> None:
        """Let go of connections and files (called by :meth:`close`)."""

    # ------------------------------------------------------------------ reading

    def read(self, n: int) -> SampleBlock:
        """The next ``n`` samples as the guard saw them (its events, the zero it used);
        then a move whose deadline passed is stopped, and one whose end has been read is
        complete."""
        if n < 0:
            raise ValueError(f"n must be >= 0, got {n}")
        first = self._samples
        block = self.read_samples(first, n)
        self._samples = first + n
        block = self.guard.watch(block)
        self.moves.update(self._samples)
        return block

    # ------------------------------------------------------------------ lifecycle

    @property
    def is_open(self) -> bool:
        """Whether :meth:`open` succeeded and :meth:`close` has not run."""
        return self._open and not self._closed

    def open(self) -> None:
        """Connect every device; raise one ConnectionFailed naming each that failed."""
        if self._closed:
            raise HardwareError(f"rig {self.name!r} is closed; make a new one")
        if self._open:
            return
        errors: dict[str, BaseException] = {}
        threads = []
        for name, device in self.devices().items():
            thread = threading.Thread(
                target=self._connect_one, args=(name, device, errors), daemon=True
            )
            thread.start()
            threads.append((name, thread))
        for name, thread in threads:
            thread.join(self.connect_timeout_s)
            if thread.is_alive():
                errors.setdefault(
                    name, TimeoutError(f"no answer within {self.connect_timeout_s:g} s")
                )
        if errors:
            self.release()
            raise ConnectionFailed(self.name, errors)
        self._open = True

    @staticmethod
    def _connect_one(name: str, device: Device, errors: dict[str, BaseException]) -> None:
        try:
            device.connect()
        except Exception as exc:  # every failure is reported, whatever its type
            errors[name] = exc

    def close(self) -> None:
        """Stop motion and release the devices; safe to call more than once."""
        if self._closed:
            return
        self._closed = True
        try:
            if self._open:
                self.halt()
        finally:
            self.release()

    def __enter__(self) -> Self:
        self.open()
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()
