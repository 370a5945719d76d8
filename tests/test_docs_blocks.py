"""Every ```python block of the docs is executed by a test: here, or by the test of its page named below."""

from __future__ import annotations

import importlib.util
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
RUN_ELSEWHERE = {
    "README.md": "tests/test_readme.py",
    "docs/index.md": "tests/test_readme.py",
    "docs/environment.md": "tests/test_readme.py",
    "docs/planning.md": "tests/test_planning.py",
    "docs/trainers.md": "tests/test_trainers.py",
    "docs/vector_env.md": "tests/test_vector_env.py",
    "docs/determinism.md": "tests/test_determinism.py",
}
"""Pages whose blocks another test runs (beside its own checks of their output)."""
RUN_HERE = {"docs/benchmarks.md": None, "docs/shared_policy.md": "stable_baselines3"}
"""Pages whose blocks this file runs, with the module they need (skipped without it)."""


def python_blocks(page: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```$", (ROOT / page).read_text(), re.S | re.M)


def test_every_page_with_python_is_run_somewhere():
    pages = {str(p.relative_to(ROOT)) for p in [ROOT / "README.md", *(ROOT / "docs").glob("*.md")]}
    with_code = {page for page in pages if python_blocks(page)}
    assert with_code == set(RUN_ELSEWHERE) | set(RUN_HERE), "name the test that runs each page's blocks"
    for page, test in RUN_ELSEWHERE.items():
        assert page.split("/")[-1] in (ROOT / test).read_text(), f"{test} does not read {page}"


@pytest.mark.parametrize("page", sorted(RUN_HERE))
def test_blocks_run(page, tmp_path, monkeypatch):
    needs = RUN_HERE[page]
    if needs and importlib.util.find_spec(needs) is None:
        pytest.skip(f"{page} needs {needs}")
    monkeypatch.chdir(tmp_path)
    namespace = {"__name__": "__doc_block__"}
    for code in python_blocks(page):  # one namespace per page: later blocks may use earlier names
        exec(compile(code, page, "exec"), namespace)
