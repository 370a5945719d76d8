"""The code in README.md, DESCRIPTION.md, docs/index.md and docs/environment.md runs, and its drawings match the env.

Every ```python block is executed (in a fresh namespace, in a temporary
directory). Recipes for other libraries live in docs/integrations/, where the
integration tests run them in each library's venv.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

import warehouse_env
from warehouse_env import WarehouseConfig

ROOT = Path(__file__).resolve().parents[1]
DOCUMENTS = ("README.md", "DESCRIPTION.md", "docs/index.md", "docs/environment.md")


def blocks(language: str) -> list[tuple[str, int, str]]:
    """``(document, index, code)`` of every fenced block in ``language``."""
    found = []
    for name in DOCUMENTS:
        text = (ROOT / name).read_text()
        for k, match in enumerate(re.finditer(rf"^```{language}\n(.*?)^```$", text, re.S | re.M)):
            found.append((name, k, match.group(1)))
    return found


PYTHON = blocks("python")


def test_each_document_has_python_examples():
    assert {name for name, _, _ in PYTHON} == set(DOCUMENTS)


@pytest.mark.parametrize("code", [c for _, _, c in PYTHON], ids=[f"{n}-{k}" for n, k, _ in PYTHON])
def test_python_block_runs(code, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "<doc block>", "exec"), {"__name__": "__doc_block__"})


def test_no_block_is_left_unrun():
    assert blocks("py") == [], "a ```py block here would not be run: make it ```python, or move it to docs/integrations"


def test_readme_starts_with_the_make_commands():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert lines[0].startswith("# ") and lines[2] == "```bash" and lines[5] == "```"
    assert lines[3].startswith("make reproduce") and lines[4].startswith("make test")


DRAWINGS = [
    (int(case), drawing)
    for cases, drawing in re.findall(
        r"<!-- ((?:paper_case\(\d\) )+)-->\n```text\n(.*?)```", (ROOT / "docs/environment.md").read_text(), re.S
    )
    for case in re.findall(r"\d", cases)
]


def test_every_preset_is_drawn():
    assert sorted(case for case, _ in DRAWINGS) == [1, 2, 3, 4, 5]


@pytest.mark.parametrize(("case", "drawing"), DRAWINGS, ids=[f"case{k}" for k, _ in DRAWINGS])
def test_preset_drawing_matches_the_env(case, drawing):
    env = warehouse_env.env(warehouse_env.paper_case(case), render_mode="ansi")
    env.reset(seed=0)
    assert env.render() == drawing


@pytest.mark.parametrize("field", dataclasses.fields(WarehouseConfig), ids=lambda f: f.name)
def test_every_config_field_is_in_the_docs_table_with_its_default(field):
    row = f"| `{field.name}` | `{field.default!r}` |"
    assert row in (ROOT / "docs/environment.md").read_text(), f"docs/environment.md lacks the row {row}"


def test_the_sixteen_by_sixteen_gif_is_what_its_command_makes(tmp_path):
    import subprocess
    import sys

    readme = (ROOT / "README.md").read_text()
    command = "warehouse-rl plan --map docs/maps/aisles16.txt --gif aisles16.gif"
    assert f"(Made by `{command}`" in readme and "(docs/figures/aisles16_plan.gif)" in readme
    exe = str(Path(sys.executable).with_name("warehouse-rl"))
    out = subprocess.run([exe, "plan", "--map", str(ROOT / "docs/maps/aisles16.txt"), "--no-frames", "--gif",
                          str(tmp_path / "aisles16.gif")], capture_output=True, text=True, check=True).stdout
    assert "optimum: 62.40 (proven optimal" in out and "feasible plan (prioritised planning): 62.20" in out
    assert "62.40 in all, where planning one robot after another gets 62.20" in readme
    assert (tmp_path / "aisles16.gif").read_bytes() == (ROOT / "docs/figures/aisles16_plan.gif").read_bytes()
