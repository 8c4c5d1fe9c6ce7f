"""The repository's paths, stated once for the whole suite (the ``repo`` fixture of the
suite's conftest gives the same object)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

__all__ = ["REPO", "RepoPaths"]


@dataclass(frozen=True)
class RepoPaths:
    """Where things are in a checkout: the repository, the package, the built-in YAML
    files and the tests' own fixtures."""

    root: Path

    @property
    def package(self) -> Path:
        return self.root / "micropush"

    @property
    def experiments(self) -> Path:
        return self.root / "experiments"

    @property
    def macros(self) -> Path:
        return self.root / "macros"

    @property
    def hardware_profiles(self) -> Path:
        return self.root / "hardware_profiles"

    @property
    def tests(self) -> Path:
        return self.root / "tests"

    @property
    def fixtures(self) -> Path:
        return self.root / "tests" / "fixtures"


REPO = RepoPaths(Path(__file__).resolve().parents[1])
