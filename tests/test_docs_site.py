"""The docs site lists every page, and the docs stand alone (no path or file outside the repository)."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted(p.relative_to(ROOT / "docs").as_posix() for p in (ROOT / "docs").rglob("*.md"))


@pytest.mark.parametrize("page", PAGES)
def test_every_page_is_in_the_site_navigation(page):
    assert re.search(rf":\s*{re.escape(page)}\s*$", (ROOT / "mkdocs.yml").read_text(), re.M), \
        f"mkdocs.yml's nav lacks {page}"


OUTSIDE = re.compile(r"/work/|/root/|/tmp/\w|SPEC\.md|shared/notes|field notes|the issue|(peers|ecosystem|STYLE)\.md", re.I)


@pytest.mark.parametrize("path", ["README.md", "DESCRIPTION.md", *(f"docs/{p}" for p in PAGES)])
def test_docs_point_at_nothing_outside_the_repository(path):
    found = [line for line in (ROOT / path).read_text().splitlines() if OUTSIDE.search(line)]
    assert not found, f"{path} refers to something a reader does not have: {found[:3]}"


CODE = sorted(p.relative_to(ROOT).as_posix() for folder in ("warehouse_env", "trainers", "benchmarks", "examples")
              for p in (ROOT / folder).rglob("*.py"))


@pytest.mark.parametrize("path", CODE)
def test_code_points_at_nothing_outside_the_repository(path):
    found = [line for line in (ROOT / path).read_text().splitlines() if OUTSIDE.search(line)]
    assert not found, f"{path} refers to something a reader does not have: {found[:3]}"


@pytest.mark.parametrize("script", sorted(p.name for p in (ROOT / "benchmarks").glob("*.py")))
def test_every_benchmark_script_is_in_the_benchmarks_index(script):
    assert f"| `{script}` |" in (ROOT / "docs" / "benchmarks.md").read_text(), f"docs/benchmarks.md does not list {script}"
