"""``train``'s learner options come from the config dataclasses; the modules' imports point one way."""

from __future__ import annotations

import ast
import dataclasses
from pathlib import Path

from warehouse_env.validation import doc_of
from warehouse_rl.algorithms.dqn import DQNConfig
from warehouse_rl.algorithms.tabular_q import QConfig
from warehouse_rl.commands.cli import COMMAND_MODULES, build_parser
from warehouse_rl.commands.options import field_docs

ROOT = Path(__file__).resolve().parents[1]


def _train_parser():
    return build_parser()._subparsers._group_actions[0].choices["train"]


def test_each_learner_has_its_own_option_group_built_from_its_fields():
    groups = {g.title: g for g in _train_parser()._action_groups}
    for title, cls in (("q options", QConfig), ("dqn options", DQNConfig)):
        assert cls.__name__ in groups[title].description
    dqn = {a.dest: a for a in groups["dqn options"]._group_actions}
    backend = dqn["opt_backend"]
    assert tuple(backend.choices) == ("stacked", "torch") and "[dqn: stacked]" in backend.help
    assert doc_of(next(f for f in dataclasses.fields(DQNConfig) if f.name == "backend")) in backend.help
    q = {a.dest for a in groups["q options"]._group_actions}
    assert "opt_alpha" in q and "opt_alpha" not in dqn, "a shared field is one option, in the first group"
    assert "--alpha" in groups["dqn options"].description


def test_field_docs_are_the_fields_metadata():
    for cls in (QConfig, DQNConfig):
        assert field_docs(cls) == {f.name: doc_of(f) for f in dataclasses.fields(cls)}


def _imports(path: Path, package: str) -> set[str]:
    """The ``package.*`` modules that the module at ``path`` imports (at the top or inside functions)."""
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith(package):
            found.add(node.module)
        elif isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name.startswith(package))
    return found


def _graph() -> dict[str, set[str]]:
    graph = {}
    for path in sorted((ROOT / "trainers" / "warehouse_rl").rglob("*.py")):
        name = "warehouse_rl." + ".".join(path.relative_to(ROOT / "trainers" / "warehouse_rl").with_suffix("").parts)
        graph[name.removesuffix(".__init__")] = _imports(path, "warehouse_rl")
    return graph


def test_command_modules_are_not_libraries_and_the_env_never_imports_the_trainers():
    commands = {f"warehouse_rl.commands.{name}" for name in COMMAND_MODULES}
    for module, imported in _graph().items():
        assert not (imported & commands), f"{module} imports the command module(s) {imported & commands}"
    for path in [*(ROOT / "benchmarks").glob("*.py"), *(ROOT / "warehouse_env").rglob("*.py")]:
        assert not (_imports(path, "warehouse_rl") & commands), path.name
    for path in (ROOT / "warehouse_env").rglob("*.py"):
        assert not _imports(path, "warehouse_rl"), path.name


def test_the_trainers_import_graph_has_no_cycle():
    graph = _graph()
    done: set[str] = set()

    def visit(module: str, path: tuple[str, ...]) -> None:
        assert module not in path, " -> ".join((*path, module))
        if module in done or module not in graph:
            return
        for other in sorted(graph[module]):
            visit(other, (*path, module))
        done.add(module)

    for module in graph:
        visit(module, ())
