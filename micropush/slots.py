"""Named slots for compiled kernels: a kernel's state and parameter arrays, read by name.

A compiled kernel keeps its state, and takes its parameters, in flat float arrays (numba
compiles them fast and a bank of kernels stacks them). So that no slot number is written
anywhere but in one table beside the kernel, the table is a named tuple of slot indices
(:func:`slots`): the kernel reads ``st[S.peak]`` (numba compiles a global named tuple as
constants), and the Python side builds the parameter array by name through the same
table (:func:`pack`), which refuses a name missing or unknown. A field of another shape
than a float (an array, a count) goes in a named tuple of its own instead, which numba
compiles too.
"""

from __future__ import annotations

from collections import namedtuple
from typing import Any

import numpy as np
import numpy.typing as npt

__all__ = ["extends", "pack", "slots"]


def slots(name: str, fields: str) -> Any:
    """A table of named slots: a named tuple whose field ``f`` holds the index of slot
    ``f`` (``slots("S", "a b").b == 1``)."""
    names = fields.split()
    return namedtuple(name, names)(*range(len(names)))


def pack(table: Any, **values: float) -> npt.NDArray[np.float64]:
    """The parameter array of a kernel whose slots ``table`` names, from one value per
    slot name (booleans as 0/1). Raises TypeError for a name missing or unknown."""
    names = tuple(table._fields)
    missing = sorted(set(names) - set(values))
    unknown = sorted(set(values) - set(names))
    if missing or unknown:
        raise TypeError(
            f"{type(table).__name__}: missing {', '.join(missing) or 'none'}, "
            f"unknown {', '.join(unknown) or 'none'}"
        )
    return np.array([float(values[n]) for n in names], dtype=np.float64)


def extends(table: Any, base: Any) -> Any:
    """``table``, checked to keep each slot of ``base`` where ``base`` has it (helpers
    shared by several kernels read those slots by ``base``'s names); a ``base`` field
    named ``own_*`` is a slot each kernel uses for its own.

    Raises:
        AssertionError: a slot of ``base`` is elsewhere in ``table``.
    """
    for name, index in zip(base._fields, base, strict=True):
        if not name.startswith("own_") and getattr(table, name) != index:
            raise AssertionError(f"{type(table).__name__}.{name} is not at slot {index}")
    return table
