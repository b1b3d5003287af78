"""docs/design.md is tested like docs/python_api.md (tests/test_docs_examples.py): the page cannot
drift from the code (issue 25, item 5).

- Its Layout table has a row for every module and package directly under dist_tlc/, its algos/
  and tools/ rows name every module and package in them, its commands/ row is one module per
  `dist-tlc` subcommand (a subcommand without one is named in the row), and every path it names
  exists. "Every" is what git tracks, in a checkout: a module being written does not count yet.
- Its ```python blocks run, each as a script in a fresh process from the repository root. A block
  whose first line is `# file: NAME.py` is a module the page shows: written next to each script
  (so a script can import it), not run. The algorithm example's ALGOS is the registry's plus its
  one line, and the "Adding an algorithm" table gives each callable field the arguments A3C's and
  Ape-X's entries take.
- What it puts in backticks as code resolves: `module.name` and `dist_tlc.x.y` by import (the
  module part relative to dist_tlc/, or a submodule's own name where only one has it),
  `Class.attr` where exactly one module of the package defines Class, `section.key` as a config
  key, a bare `CamelCase` or `UPPER_CASE` name or a `call()` as something the package defines
  (EXTERNAL: what it names elsewhere), a dotted name in LIBRARIES by import, and a path with a
  folder ending in .py as a file.
"""
from __future__ import annotations

import ast
import dataclasses
import importlib
import re
import subprocess
import sys
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "dist_tlc"
PAGE = ROOT / "docs" / "design.md"
TEXT = PAGE.read_text()

# ---------------------------------------------------------------- the layout table


def layout_table(text: str = TEXT) -> str:
    section = text[text.index("## Layout\n"):]
    section = section[:section.index("\n## ", 1)]
    lines = [line for line in section.splitlines() if line.startswith("| `")]
    assert len(lines) >= 15, "the Layout section has no module table"
    return "\n".join(lines)


def table_entries(table: str) -> tuple[set[str], dict[str, set[str]]]:
    """(the first column's modules and packages, {package: the files and folders its row names})."""
    rows, inside = set(), {}
    for line in table.splitlines():
        first, role = line.split("|")[1:3]
        names = set(re.findall(r"`([\w/.]+)`", first))
        rows |= names
        for name in names:
            if name.endswith("/"):
                inside[name] = set(re.findall(r"`(\w+(?:\.py|/))`", role))
    return rows, inside


@cache
def tracked() -> set[Path] | None:
    """The files git tracks under dist_tlc/ (a module someone is still writing is not yet the
    tree's); None outside a git checkout, where every file counts."""
    try:
        proc = subprocess.run(["git", "ls-files", "-z", "dist_tlc"], cwd=ROOT, capture_output=True, text=True)
    except OSError:
        return None
    if proc.returncode != 0 or not proc.stdout:
        return None
    return {ROOT / name for name in proc.stdout.split("\0") if name}


def under(folder: Path) -> set[str]:
    """The modules and packages in a folder, as the table writes them (`x.py`, `pkg/`)."""
    files = tracked()
    out = set()
    for path in folder.iterdir():
        if files is not None and not (path in files or path / "__init__.py" in files):
            continue
        if path.suffix == ".py" and path.name not in ("__init__.py", "__main__.py"):
            out.add(path.name)
        elif path.is_dir() and (path / "__init__.py").is_file():
            out.add(path.name + "/")
    return out


def test_every_module_of_the_package_is_in_the_layout_table():
    rows, inside = table_entries(layout_table())
    missing = under(PACKAGE) - rows
    assert not missing, f"docs/design.md's Layout table lacks {sorted(missing)}"
    for package in ("algos/", "tools/"):  # the rows that list their modules
        missing = under(PACKAGE / package) - inside[package]
        assert not missing, f"the Layout table's {package} row lacks {sorted(missing)}"


def test_the_commands_row_is_one_module_per_subcommand():
    from dist_tlc.commands.cli import SUBCOMMANDS
    row = next(line for line in layout_table().splitlines() if line.startswith("| `commands/`"))
    modules = {name.removesuffix(".py") for name in under(PACKAGE / "commands")} - {"cli"}
    assert modules <= set(SUBCOMMANDS), f"commands/ has modules that are no subcommand: {sorted(modules - set(SUBCOMMANDS))}"
    for name in set(SUBCOMMANDS) - modules:  # answered by cli.py itself: the row says so
        assert f"`{name}`" in row, f"`dist-tlc {name}` has no module in commands/, and the Layout table's row does not say so"


def test_every_path_the_layout_table_names_exists():
    rows, inside = table_entries(layout_table())
    for name in rows:
        assert (PACKAGE / name).exists(), f"docs/design.md's Layout table names dist_tlc/{name}, which does not exist"
    for package, names in inside.items():
        for name in names:
            found = ((PACKAGE / package / name).exists() or any((PACKAGE / package).glob(f"*/{name}"))
                     or name.endswith("/") and (ROOT / name).is_dir())  # launch/, at the repository's root
            assert found, f"the Layout table's {package} row names {name}, not in dist_tlc/{package}"


# ---------------------------------------------------------------- the examples

ALL = re.findall(r"```python\n(.*?)```", TEXT, flags=re.S)
FILE = re.compile(r"# file: (\w+\.py)\b")
MODULES = {m.group(1): block for block in ALL if (m := FILE.match(block))}  # written, not run
BLOCKS = [block for block in ALL if not FILE.match(block)]


def test_the_page_has_its_examples():
    assert len(BLOCKS) >= 3


@pytest.mark.parametrize("index", range(len(BLOCKS)))
def test_example_runs(index, tmp_path):
    for name, block in MODULES.items():
        (tmp_path / name).write_text(block)
    script = tmp_path / f"design_example_{index}.py"
    script.write_text(BLOCKS[index])
    proc = subprocess.run([sys.executable, str(script)], cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, f"example {index} of {PAGE.name} failed:\n{BLOCKS[index]}\n{proc.stderr[-3000:]}"


def test_the_algorithm_example_adds_one_entry_to_the_registry():
    from dist_tlc.algos import ALGOS
    (block,) = [block for block in BLOCKS if "ALGOS = " in block]
    shown = ast.literal_eval(re.search(r"^ALGOS = (\{.*\})$", block, flags=re.M).group(1))
    assert {k: v for k, v in shown.items() if k != "reinforce"} == ALGOS


def algo_table(text: str = TEXT) -> list[tuple[str, list[str]]]:
    """(field, its arguments as the table writes them) of each callable field of "Adding an algorithm"."""
    section = text[text.index("### Adding an algorithm\n"):text.index("### Adding an observation\n")]
    cells = [line.split("|")[1] for line in section.splitlines() if line.startswith("| `")]
    calls = re.findall(r"`(\w+)\(([\w, ]*)\)`", "".join(cells))
    assert len(calls) >= 6
    return [(name, [a.strip() for a in args.split(",")]) for name, args in calls]


@pytest.mark.parametrize("algo", ["a3c", "apex"])
def test_the_algorithm_table_gives_each_field_the_arguments_the_code_passes(algo):
    import inspect
    from dist_tlc.algos import get_algo
    entry = get_algo(algo)
    for name, args in algo_table():
        fn = getattr(entry, name)
        if callable(fn):
            assert list(inspect.signature(fn).parameters) == args, \
                f"design.md's Algo table: {name}({', '.join(args)}); {algo}'s takes {inspect.signature(fn)}"


# ---------------------------------------------------------------- the names in backticks

# names the page uses that are not Python names of the package: where they live, or None (not code)
EXTERNAL = {"TraCIException": "traci.exceptions", "FatalTraCIError": "traci.exceptions",
            "ParallelEnv": "pettingzoo", "MAXMSGSIZE": "zmq", "PYTHONHASHSEED": None, "NaN": None,
            "Infinity": None, "DIST_TLC_MALLOPT": None, "None": None,
            "personality": None}  # Linux's personality(2)
LIBRARIES = ("sys", "zmq", "gymnasium")  # dotted names in these are imported and looked up
FILE_SUFFIXES = {"py", "toml", "csv", "pt", "json", "jsonl", "txt", "xml", "md", "tmp"}


@cache
def definitions() -> dict[str, dict[str, set[str]]]:
    """{module: {top-level name: attributes (for a class: its body's names and self.x it sets)}}
    for every module of the package, read as an AST."""
    out: dict[str, dict[str, set[str]]] = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(ROOT).with_suffix("").parts)
        module = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        names: dict[str, set[str]] = {}
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef):
                attrs = set()
                for sub in node.body:  # the class's own names: methods, fields, class attributes
                    if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                        attrs.add(sub.name)
                    elif isinstance(sub, (ast.Assign, ast.AnnAssign)):
                        for target in sub.targets if isinstance(sub, ast.Assign) else [sub.target]:
                            attrs |= {n.id for n in ast.walk(target) if isinstance(n, ast.Name)}
                for sub in ast.walk(node):  # and what its methods set on self
                    if (isinstance(sub, ast.Attribute) and isinstance(sub.ctx, ast.Store)
                            and isinstance(sub.value, ast.Name) and sub.value.id == "self"):
                        attrs.add(sub.attr)
                names[node.name] = attrs
            elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                names[node.name] = set()
            elif isinstance(node, (ast.Assign, ast.AnnAssign)):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                for target in targets:
                    for sub in ast.walk(target):
                        if isinstance(sub, ast.Name):
                            names[sub.id] = set()
        out[module] = names
    return out


def classes_named(name: str) -> list[str]:
    return [module for module, names in definitions().items() if name in names]


def config_key(name: str) -> bool | None:
    """True: `section.key` of the config; False: a section's name with a key it lacks; None: not a section."""
    from dist_tlc.config import Config
    section, _, key = name.partition(".")
    sections = {f.name: f for f in dataclasses.fields(Config) if dataclasses.is_dataclass(f.type)
                or isinstance(f.type, str) and f.type.endswith("Config")}
    if section not in sections or "." in key:
        return None
    section_type = getattr(importlib.import_module("dist_tlc.config"), sections[section].type) \
        if isinstance(sections[section].type, str) else sections[section].type
    return key in {f.name for f in dataclasses.fields(section_type)}


def resolves_by_import(dotted: str) -> bool | None:
    """True or False where a prefix of `dotted` is a module of dist_tlc (relative or absolute); None
    where none is."""
    parts = dotted.split(".")
    if parts[0] == "dist_tlc":
        parts = parts[1:]
    for n in range(len(parts), 0, -1):
        module = "dist_tlc." + ".".join(parts[:n])
        path = PACKAGE.joinpath(*parts[:n])
        if not (path.with_suffix(".py").is_file() or (path / "__init__.py").is_file()):
            continue
        return has(importlib.import_module(module), parts[n:])
    homes = [m for m in definitions() if m.rpartition(".")[2] == parts[0]]
    if len(homes) == 1 and len(parts) > 1:  # a submodule named by its own name: loader.teleport_time
        return has(importlib.import_module(homes[0]), parts[1:])
    return None


def has(obj, attrs: list[str]) -> bool:
    for attr in attrs:
        if not hasattr(obj, attr):
            return False
        obj = getattr(obj, attr)
    return True


def unresolved(code: str) -> str | None:
    """Why a backticked `code` does not name what the package has; None when it does or is not a name."""
    called = "(" in code.split(" = ")[0]
    code = code.split(" = ")[0].split("(")[0].strip()
    if code.endswith(".py") and "/" in code:  # a file: in the repository or under dist_tlc/
        return None if (ROOT / code).is_file() or (PACKAGE / code).is_file() else "no such file"
    if not re.fullmatch(r"[A-Za-z_]\w*(\.[A-Za-z_]\w*)*", code):
        return None  # not a Python name: a command line, a file, a path, a value
    parts = code.split(".")
    if len(parts) > 1 and parts[-1] in FILE_SUFFIXES:
        return None  # a file name: config.toml, eval.csv
    if parts[0] in EXTERNAL:
        if EXTERNAL[parts[0]]:
            return None if hasattr(importlib.import_module(EXTERNAL[parts[0]]), parts[0]) else "not in its library"
        return None
    if parts[0] in LIBRARIES:
        try:
            obj = importlib.import_module(parts[0])
        except ImportError:
            return "the library does not import"
        for attr in parts[1:]:
            if not hasattr(obj, attr):
                return "not in its library"
            obj = getattr(obj, attr)
        return None
    if parts[0] in ("self", "traci", "trafficlight", "Context", "section"):  # an instance's, SUMO's, a placeholder
        return None
    if len(parts) == 1:
        if re.fullmatch(r"[A-Z][a-z]\w*|[A-Z][A-Z0-9_]+", code):  # a class, or a constant
            return None if any(code in names for names in definitions().values()) else "the package defines no such name"
        if called:  # f(...) or f(): a function, method or field of the package
            known = any(code in names or any(code in attrs for attrs in names.values())
                        for names in definitions().values())
            return None if known else "the package defines no such function or method"
        return None
    if (key := config_key(code)) is not None:
        if key:
            return None
    if (found := resolves_by_import(code)) is not None:
        return None if found else "does not import"
    if re.fullmatch(r"[A-Z]\w*", parts[0]) and len(parts) == 2:  # Class.attr
        homes = classes_named(parts[0])
        if len(homes) == 1:
            return None if parts[1] in definitions()[homes[0]][parts[0]] else f"{homes[0]}.{parts[0]} has no {parts[1]}"
        return None if homes else "the package defines no such class"
    if key is False:
        return "not a key of that config section"
    return None


def test_the_names_in_backticks_resolve():
    names = sorted(set(re.findall(r"`([^`\n]+)`", TEXT)))
    failures = [f"`{name}`: {why}" for name in names if (why := unresolved(name))]
    assert not failures, "docs/design.md names what the code does not have:\n" + "\n".join(failures)


@pytest.mark.parametrize("code, ok", [
    ("wiring.make_actor", True), ("wiring.make_actr", False), ("dist_tlc.transport.messages.KINDS", True),
    ("transport.messages.KINDZ", False), ("train.plugins", True), ("train.plugin", False),
    ("Config.fingerprint()", True), ("Config.fingerprnt()", False), ("RunDir.sinks", True), ("RunDir.sink", False), ("EvalPool", True), ("EvalPoool", False),
    ("env/network_env.py", True), ("env/netwrk_env.py", False), ("tests/test_layout.py", True),
    ("TraCIException", True), ("config.toml", True), ("--set scenario.episode_seconds=600", True),
    ("env.reward = \"long_queue\"", True), ("env.rewrd = \"long_queue\"", False),
    ("use_traci()", True), ("use_tracy()", False), ("frame_shape_for()", True), ("zmq.proxy", True),
    ("zmq.proxxy", False), ("loader.teleport_time", True), ("loader.teleport_tme", False),
])
def test_the_name_check_tells_a_name_from_a_typo(code, ok):
    assert (unresolved(code) is None) is ok
