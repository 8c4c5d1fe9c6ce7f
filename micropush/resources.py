"""Where the built-in YAML files live: macros, experiments and hardware profiles.

The canonical files are the repository's top-level ``macros/``, ``experiments/``
and ``hardware_profiles/``. A wheel ships copies as package data in
``micropush/data/<kind>/`` (see ``setup.py``), so names resolve after a plain
``pip install .`` as well as in a source checkout or an editable install.
"""

from __future__ import annotations

from pathlib import Path
from typing import Literal

__all__ = [
    "DEFAULT_EXPERIMENT",
    "DEFAULT_PROFILE",
    "KINDS",
    "BuiltinKind",
    "builtin_dir",
    "builtin_file",
    "builtin_names",
]

BuiltinKind = Literal["macros", "experiments", "hardware_profiles"]
KINDS: tuple[BuiltinKind, ...] = ("macros", "experiments", "hardware_profiles")

#: The built-in profile an experiment runs on unless it names another: the simulator.
DEFAULT_PROFILE = "simulated"
#: The built-in experiment the README's first command runs, and whose scene checks play.
DEFAULT_EXPERIMENT = "push_once"

_PACKAGE = Path(__file__).resolve().parent


def builtin_dir(kind: BuiltinKind) -> Path:
    """The folder of built-in ``kind`` files: packaged data if installed, else the repo's."""
    if kind not in KINDS:
        raise ValueError(f"unknown kind of built-in files {kind!r}; expected one of {KINDS}")
    packaged = _PACKAGE / "data" / kind
    if packaged.is_dir():
        return packaged
    return _PACKAGE.parent / kind


def builtin_names(kind: BuiltinKind) -> list[str]:
    """Names (file stems) of the built-in ``kind`` files, sorted."""
    folder = builtin_dir(kind)
    if not folder.is_dir():
        return []
    return sorted(p.stem for p in folder.glob("*.yaml") if p.is_file())


def builtin_file(kind: BuiltinKind, name: str) -> Path | None:
    """The built-in file called ``name`` (without ``.yaml``), or None if there is none."""
    if not name or "/" in name or "\\" in name or name.startswith("."):
        return None
    path = builtin_dir(kind) / f"{name}.yaml"
    return path if path.is_file() else None
