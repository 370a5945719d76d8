"""The package index's long description (DESCRIPTION.md) stands alone: no link into the repository, the README's quickstart."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest
import tomllib

from warehouse_rl.commands.cli import build_parser

ROOT = Path(__file__).resolve().parents[1]
TEXT = (ROOT / "DESCRIPTION.md").read_text()


def _blocks(text: str, language: str) -> list[str]:
    return re.findall(rf"^```{language}\n(.*?)^```$", text, re.S | re.M)


def test_the_package_metadata_uses_it():
    readme = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["readme"]
    assert readme == {"file": "DESCRIPTION.md", "content-type": "text/markdown"}


def test_no_link_or_image_needs_the_repository():
    relative = re.findall(r"\]\((?!https?://)([^)]*)\)", TEXT) + re.findall(r"<img[^>]+src=\"(?!https?://)", TEXT)
    assert relative == [], f"a package index cannot resolve these relative links: {relative}"


def test_its_quickstart_is_the_readme_quickstart():
    assert _blocks(TEXT, "python") == _blocks((ROOT / "README.md").read_text(), "python")[:1]


COMMANDS = [line.split("#")[0].strip() for block in _blocks(TEXT, "bash") for line in block.splitlines()
            if line.startswith("warehouse-rl ")]


def test_it_shows_commands():
    assert len(COMMANDS) >= 4


@pytest.mark.parametrize("line", COMMANDS)
def test_every_command_line_parses(line):
    build_parser().parse_args(shlex.split(line)[1:])


def test_project_urls_are_absolute():
    urls = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["urls"]
    assert urls and all(re.fullmatch(r"https://[\w.-]+/\S*", url) for url in urls.values()), urls
