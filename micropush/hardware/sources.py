"""Building the force source a profile names (:mod:`micropush.spec.source`): the built-in
simulated cantilever following the stage, or a lab's own DAQ from an entry point."""

from __future__ import annotations

from typing import Any

from micropush.errors import HardwareError
from micropush.hardware.protocols import ForceSource, check_supports
from micropush.spec.source import SourceSpec, source_kind

__all__ = ["make_source"]


def make_source(
    spec: SourceSpec,
    *,
    name: str,
    sample_rate_Hz: float,
    experiment: Any,
    seed: int,
    truth: Any = None,
) -> ForceSource:
    """The source ``spec`` describes, for the rig called ``name`` sampling at
    ``sample_rate_Hz`` (Hz), over ``experiment``'s scene with the run's ``seed``; a
    simulated source sends its truth to ``truth``.

    Raises:
        HardwareError: the kind is unknown, or what its factory built lacks a member of
            :class:`~micropush.hardware.protocols.ForceSource`.
    """
    entry = source_kind(spec.kind)
    if entry is None:
        raise HardwareError(f"rig {name!r}: unknown force source kind {spec.kind!r}")
    source = entry.build()(
        spec,
        name=name,
        sample_rate_Hz=sample_rate_Hz,
        experiment=experiment,
        seed=seed,
        truth=truth,
    )
    check_supports(source, ForceSource)
    built: ForceSource = source
    return built
