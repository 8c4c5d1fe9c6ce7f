"""Say so when numba compiles the simulator's kernels, so a first run does not look hung.

numba compiles each kernel on its first call and keeps the machine code in its on-disk
cache (next to the module, or in the user's cache directory where that is read-only), so
this happens once per install. Later processes load the kernels from that cache, and
numba's ``numba:compile`` event, which fires on a cache miss only, stays silent.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from contextlib import contextmanager

from numba.core import event

__all__ = ["COMPILE_NOTICE", "compile_notice"]

COMPILE_NOTICE = (
    "compiling the simulator's kernels with numba (once per install, about a minute; "
    "later runs load them from numba's cache)"
)


class _FirstCompile(event.Listener):
    """Calls ``say`` at the start of the first compilation it hears of."""

    def __init__(self, say: Callable[[str], None]) -> None:
        self.say = say
        self.heard = False

    def on_start(self, event: event.Event) -> None:
        if not self.heard:
            self.heard = True
            self.say(COMPILE_NOTICE)

    def on_end(self, event: event.Event) -> None:
        pass


@contextmanager
def compile_notice(say: Callable[[str], None]) -> Iterator[None]:
    """While the block runs, ``say`` the notice once if numba starts compiling."""
    with event.install_listener("numba:compile", _FirstCompile(say)):
        yield
