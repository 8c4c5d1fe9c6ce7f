"""Build hooks: ship the top-level YAML folders as package data.

The canonical macros, experiments and hardware profiles live at the repository's
top level. ``build_py`` copies their ``*.yaml`` into ``micropush/data/<folder>/`` of
the build directory (never the source tree), and ``sdist`` includes them, so a
plain ``pip install .`` resolves built-in names. All metadata is in pyproject.toml.
"""

from __future__ import annotations

import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

ROOT = Path(__file__).resolve().parent
FOLDERS = ("macros", "experiments", "hardware_profiles")


def _yaml_files() -> list[Path]:
    return sorted(p for folder in FOLDERS for p in (ROOT / folder).glob("*.yaml"))


class BuildPyWithData(build_py):
    """``build_py`` that also copies the top-level YAML folders into ``micropush/data``."""

    def run(self) -> None:
        super().run()
        for source in _yaml_files():
            target = Path(self.build_lib) / "micropush" / "data" / source.parent.name
            target.mkdir(parents=True, exist_ok=True)
            shutil.copy2(source, target / source.name)


class SdistWithData(sdist):
    """``sdist`` that includes the top-level YAML folders."""

    def make_release_tree(self, base_dir: str, files: list[str]) -> None:
        extra = [str(p.relative_to(ROOT)) for p in _yaml_files()]
        super().make_release_tree(base_dir, [*files, *(f for f in extra if f not in files)])


setup(cmdclass={"build_py": BuildPyWithData, "sdist": SdistWithData})
