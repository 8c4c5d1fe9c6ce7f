"""The first compilation of a numba kernel is announced once; a cached one is silent."""

from __future__ import annotations

import numpy as np
from numba import njit

from micropush.hardware.sim.compile_notice import COMPILE_NOTICE, compile_notice


def test_a_compilation_is_announced_once_and_a_compiled_kernel_is_silent() -> None:
    @njit  # a new function: it cannot be in any cache
    def twice(x: np.ndarray) -> np.ndarray:
        return 2 * x

    @njit
    def thrice(x: np.ndarray) -> np.ndarray:
        return 3 * x

    said: list[str] = []
    with compile_notice(said.append):
        twice(np.ones(3))
        thrice(np.ones(3))
    assert said == [COMPILE_NOTICE]
    said.clear()
    with compile_notice(said.append):
        twice(np.ones(3))
    assert said == []
