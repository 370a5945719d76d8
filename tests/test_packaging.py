"""The installed import names: ``warehouse_env`` and ``warehouse_rl``, each in a folder of its own name, nothing generic."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = {"warehouse_env": ROOT / "warehouse_env", "warehouse_rl": ROOT / "trainers" / "warehouse_rl"}
"""Import name -> its folder: each folder is named as it is imported."""


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_source_package_is_installed_from_the_folder_of_its_name():
    hatch = _pyproject()["tool"]["hatch"]
    assert "setuptools" not in _pyproject()["tool"], "one build backend (hatchling), no package-dir map"
    wheel = hatch["build"]["targets"]["wheel"]["packages"]
    assert {Path(p).name: ROOT / p for p in wheel} == PACKAGES
    assert all((folder / "__init__.py").is_file() and (folder / "py.typed").is_file() for folder in PACKAGES.values())
    assert sorted(hatch["build"]["dev-mode-dirs"]) == [".", "trainers"], "an editable install's .pth puts both on sys.path"


def test_nothing_imports_the_folder_name():
    bare = re.compile(r"^\s*(from|import)\s+trainers\b", re.MULTILINE)
    offenders = [str(path.relative_to(ROOT)) for folder in ("warehouse_env", "trainers", "benchmarks", "tests",
                                                            "examples")
                 for path in (ROOT / folder).rglob("*.py") if bare.search(path.read_text())]
    assert offenders == [], f"import warehouse_rl, not trainers, in {offenders}"


def test_installed_name_is_the_source_folder():
    out = subprocess.run([sys.executable, "-c", "import warehouse_rl.commands.cli, sys; print(warehouse_rl.commands.cli.__file__)"],
                         capture_output=True, text=True, check=True, cwd="/")
    assert Path(out.stdout.strip()) == PACKAGES["warehouse_rl"] / "commands" / "cli.py"


def test_an_editable_install_needs_no_import_hook():
    from importlib.metadata import distribution

    files = [str(f) for f in distribution("warehouse-env").files or []]
    if not any(f.endswith(".pth") for f in files):
        return  # a wheel install: nothing to look up
    assert not any("__editable__" in f and f.endswith("_finder.py") for f in files), files
    entries = [line for f in files if f.endswith(".pth")
               for line in Path(distribution("warehouse-env").locate_file(f)).read_text().splitlines()]
    assert {Path(e).resolve() for e in entries} == {ROOT, ROOT / "trainers"}
