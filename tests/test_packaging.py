"""The built-in YAML ships as package data and resolves after a non-editable install.

Builds from a copy of the source tree, so the checkout and its editable install
are never touched. The wheel test needs a ``bdist_wheel`` command available to
the build (setuptools >= 70.1, or the ``wheel`` package); without it, it skips.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
import setuptools
from repo_paths import REPO

ROOT = REPO.root
FOLDERS = ("macros", "experiments", "hardware_profiles")
EXPECTED = sorted(
    f"micropush/data/{folder}/{p.name}"
    for folder in FOLDERS
    for p in (ROOT / folder).glob("*.yaml")
)


def _copy_source(dest: Path) -> Path:
    src = dest / "src"
    src.mkdir()
    for name in ("pyproject.toml", "setup.py", "README.md", "LICENSE"):
        if (ROOT / name).exists():
            shutil.copy2(ROOT / name, src / name)
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc", "data")
    for name in ("micropush", *FOLDERS):
        shutil.copytree(ROOT / name, src / name, ignore=ignore)
    return src


def _can_build_wheels() -> bool:
    version = tuple(int(p) for p in setuptools.__version__.split(".")[:2])
    return version >= (70, 1) or importlib.util.find_spec("wheel") is not None


def test_build_py_copies_the_yaml_folders(tmp_path: Path) -> None:
    src = _copy_source(tmp_path)
    lib = tmp_path / "lib"
    subprocess.run(
        [sys.executable, "setup.py", "-q", "build_py", "--build-lib", str(lib)],
        cwd=src,
        check=True,
        capture_output=True,
    )
    built = sorted(str(p.relative_to(lib)) for p in (lib / "micropush" / "data").rglob("*.yaml"))
    assert built == EXPECTED
    assert not (src / "micropush" / "data").exists(), "the source tree must stay clean"


@pytest.mark.skipif(not _can_build_wheels(), reason="no bdist_wheel: needs the 'wheel' package")
def test_wheel_ships_and_resolves_builtins(tmp_path: Path) -> None:
    src = _copy_source(tmp_path)
    dist = tmp_path / "dist"
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    subprocess.run(
        [*pip, "wheel", str(src), "-w", str(dist), "--no-deps", "--no-build-isolation"],
        check=True,
        capture_output=True,
    )
    [wheel] = dist.glob("micropush-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert sorted(n for n in names if n.startswith("micropush/data/")) == EXPECTED
    assert "micropush/py.typed" in names
    assert "micropush/hardware/rt/micropush_rt.dbc" in names  # the target's message set

    target = tmp_path / "site"
    subprocess.run(
        [*pip, "install", "--no-deps", "--no-index", "--target", str(target), str(wheel)],
        check=True,
        capture_output=True,
    )
    code = (
        "import micropush.resources as r, micropush.loader as l\n"
        "print(r.builtin_dir('macros'))\n"
        "print(l.resolve_macro('approach_push_retract').name)\n"
        "print(l.resolve_profile('simulated').name)\n"
    )
    env = {**os.environ, "PYTHONPATH": str(target)}
    out = subprocess.run(
        [sys.executable, "-c", code],
        cwd=tmp_path,
        env=env,
        check=True,
        capture_output=True,
        text=True,
    ).stdout.splitlines()
    assert out == [
        str(target / "micropush" / "data" / "macros"),
        "approach_push_retract",
        "simulated",
    ]
