"""The layout rule (issue 25, item 3; dist_tlc/tools/__init__.py): nothing in the training path
imports dist_tlc/tools/. Every module of the package outside tools/ and commands/ is read as an AST
and each import is resolved to the module it names, relative or absolute."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "dist_tlc"
OUTSIDE_THE_RULE = ("tools", "commands")  # the tools themselves, and the commands that run them


def module_name(path: Path) -> str:
    parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def imported(source: str, module: str, is_package: bool = False) -> list[str]:
    """Every module an import in `source` (the text of `module`) names, resolved to its full name;
    `from X import a` gives X.a as well (a may be a submodule), and import_module("X") gives X."""
    package = module if is_package else module.rpartition(".")[0]
    out: list[str] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            out += [target, *(f"{target}.{alias.name}" for alias in node.names)]
        elif (isinstance(node, ast.Call) and node.args and isinstance(node.args[0], ast.Constant)
              and isinstance(node.args[0].value, str)
              and getattr(node.func, "attr", getattr(node.func, "id", None)) in ("import_module", "__import__")):
            out.append(node.args[0].value)
    return out


def names_tools(name: str) -> bool:
    return name == "dist_tlc.tools" or name.startswith("dist_tlc.tools.")


@pytest.mark.parametrize("source, module, is_package, expected", [
    ("from .tools.tensorboard import TensorBoardSink", "dist_tlc.learner", False, True),
    ("from ..tools import bench_util", "dist_tlc.env.network_env", False, True),
    ("from . import tools", "dist_tlc.wiring", False, True),
    ("from .. import tools", "dist_tlc.algos", True, True),  # in dist_tlc/algos/__init__.py, .. is dist_tlc
    ("from . import tools", "dist_tlc.algos", True, False),  # there, . is dist_tlc.algos
    ("import dist_tlc.tools.report", "dist_tlc.episodes", False, True),
    ("from dist_tlc import tools", "dist_tlc.episodes", False, True),
    ("def f():\n    from .tools.outputs import watchers\n", "dist_tlc.evaluator", False, True),
    ("importlib.import_module('dist_tlc.tools.video')", "dist_tlc.episodes", False, True),
    ("from .tensorboard import TensorBoardSink", "dist_tlc.learner", False, False),
    ("from .toolsmith import x", "dist_tlc.learner", False, False),
])
def test_the_import_reader_resolves_relative_and_absolute_imports(source, module, is_package, expected):
    assert any(map(names_tools, imported(source, module, is_package))) is expected


def test_nothing_in_the_training_path_imports_tools():
    checked, found = 0, []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] in OUTSIDE_THE_RULE:
            continue
        checked += 1
        names = imported(path.read_text(), module_name(path), path.name == "__init__.py")
        found += [f"dist_tlc/{rel}: {name}" for name in names if names_tools(name)]
    assert checked > 20  # the walk found the package
    assert found == [], "the training path imports dist_tlc/tools/ (move what it needs out of tools/):\n" + "\n".join(found)
