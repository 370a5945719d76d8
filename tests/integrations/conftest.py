"""What the integration tests share: the recipe blocks of their docs pages, to run them."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOCS = Path(__file__).resolve().parents[2] / "docs" / "integrations"


@pytest.fixture
def run_recipes(tmp_path, monkeypatch):
    """``run_recipes(library)``: run every ```py block of ``docs/integrations/<library>.md`` in a fresh
    namespace (in a temporary folder); return their namespaces."""

    def run(library: str) -> list[dict]:
        text = (DOCS / f"{library}.md").read_text()
        blocks = re.findall(r"^```py\n(.*?)^```$", text, re.S | re.M)
        assert blocks, f"docs/integrations/{library}.md has no ```py recipe"
        monkeypatch.chdir(tmp_path)
        spaces = []
        for code in blocks:
            spaces.append({"__name__": "__recipe__"})
            exec(compile(code, f"docs/integrations/{library}.md", "exec"), spaces[-1])
        return spaces

    return run
