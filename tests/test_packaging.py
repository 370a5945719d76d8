"""The installed import names: ``warehouse_env`` and ``warehouse_rl`` (the folder ``trainers/``), nothing generic."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import tomllib

ROOT = Path(__file__).resolve().parent.parent


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_every_source_package_is_installed_under_its_import_name():
    setuptools = _pyproject()["tool"]["setuptools"]
    folders = {import_name: folder for import_name, folder in setuptools["package-dir"].items()}
    assert folders == {"warehouse_rl": "trainers"}
    listed = set(setuptools["packages"])
    found = set()
    for top, import_name in (("warehouse_env", "warehouse_env"), ("trainers", "warehouse_rl")):
        for init in (ROOT / top).rglob("__init__.py"):
            parts = init.parent.relative_to(ROOT / top).parts
            found.add(".".join((import_name, *parts)))
    assert listed == found, f"pyproject's packages {sorted(listed)} differ from the folders {sorted(found)}"


def test_nothing_imports_the_folder_name():
    bare = re.compile(r"^\s*(from|import)\s+trainers\b", re.MULTILINE)
    offenders = [str(path.relative_to(ROOT)) for folder in ("warehouse_env", "trainers", "benchmarks", "tests",
                                                            "examples")
                 for path in (ROOT / folder).rglob("*.py") if bare.search(path.read_text())]
    assert offenders == [], f"import warehouse_rl, not trainers, in {offenders}"


def test_installed_name_is_the_source_folder():
    out = subprocess.run([sys.executable, "-c", "import warehouse_rl.commands.cli, sys; print(warehouse_rl.commands.cli.__file__)"],
                         capture_output=True, text=True, check=True, cwd="/")
    assert Path(out.stdout.strip()) == ROOT / "trainers" / "commands" / "cli.py"
