"""Hardware backends by profile kind, imported only when asked for.

Like python-can's interface registry: a name maps to ``(module, class)``; the module is
imported lazily, so a missing optional driver only matters to the profile that uses it.
"""

from __future__ import annotations

import importlib
from typing import Any

from micropush.errors import HardwareError

BACKENDS: dict[str, tuple[str, str]] = {
    "simulated": ("micropush.hardware.sim.world", "SimulatedRig"),
}


def make_rig(profile: Any, experiment: Any, seed: int) -> Any:
    """Instantiate the rig for ``profile.kind``."""
    try:
        module_name, cls_name = BACKENDS[profile.kind]
    except KeyError:
        raise HardwareError(
            f"profile {profile.name!r}: no driver for kind {profile.kind!r} is installed "
            f"(available: {', '.join(sorted(BACKENDS))})"
        ) from None
    cls = getattr(importlib.import_module(module_name), cls_name)
    return cls(profile, experiment, seed)
