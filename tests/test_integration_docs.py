"""The integrations' docs show the code that CI runs: each example verbatim, each library with a CI stage."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib")  # Python 3.11+

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = sorted((ROOT / "examples").glob("*.py"))
PAGES = sorted((ROOT / "docs" / "integrations").glob("*.md"))


def test_there_are_examples_and_pages():
    assert EXAMPLES and PAGES


@pytest.mark.parametrize("example", EXAMPLES, ids=lambda p: p.name)
def test_each_example_is_shown_verbatim_on_its_librarys_page(example):
    library = example.name.split("_")[0]
    page = (ROOT / "docs" / "integrations" / f"{library}.md").read_text()
    marker = f"<!-- example: examples/{example.name} -->\n```python\n"
    assert marker in page, f"docs/integrations/{library}.md lacks the block {marker!r}"
    shown = page.split(marker, 1)[1].split("```\n", 1)[0]
    assert shown == example.read_text(), f"the block in docs/integrations/{library}.md differs from {example}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.stem)
def test_each_library_has_an_extra_a_ci_stage_and_a_line_in_the_index(page):
    library = page.stem
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert library in extras, f"pyproject.toml has no extra {library!r}"
    assert re.search(rf"^\.ci/integration {library}$", (ROOT / ".ci" / "run").read_text(), re.M), \
        f".ci/run does not run the stage `.ci/integration {library}`"
    assert f"(integrations/{library}.md)" in (ROOT / "docs" / "integrations.md").read_text()
    assert (ROOT / "tests" / "integrations" / f"test_{library}.py").is_file()
