"""The package's layering (pyproject.toml's import-linter contract): checked here so a plain pytest run
catches a wrong-way import, and docs/architecture.md states the same layers."""

import ast
import re
from pathlib import Path

import grimp
import pytest
import tomllib
from importlinter.cli import lint_imports

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "evaltool"
#: the CLI imports each command's library when the command runs (its fast start): exempt as a whole
CLI = PACKAGE / "cli"
#: packages and modules whose function-level imports wait to be hoisted after their redesign (not checked yet)
PENDING: set[str] = set()
PENDING_FILES: set[str] = set()
#: what a function-level import of our own modules may be for: its comment names one of these
REASONS = ("open3d", "torch", "ray", "mcap", "cycle", "optional extra", "fast start", "ignored import")


def contract() -> dict:
    doc = tomllib.loads((ROOT / "pyproject.toml").read_text())
    (layers,) = [c for c in doc["tool"]["importlinter"]["contracts"] if c["type"] == "layers"]
    return layers


def test_the_layer_contract_is_kept(capsys):
    assert lint_imports(config_filename=str(ROOT / "pyproject.toml"), no_cache=True, no_logo=True) == 0, \
        capsys.readouterr().out


def test_the_contract_sees_function_level_imports():
    # the decision maker of log replay reads episode logs inside a method: the graph holds that arrow,
    # so a layer order that put logs above agent would break the contract
    graph = grimp.build_graph("evaltool", cache_dir=None)
    assert graph.direct_import_exists(importer="evaltool.agent.log_replay", imported="evaltool.logs.reader")
    assert not graph.find_shortest_chain(importer="evaltool.data", imported="evaltool.agent")


def test_every_module_of_the_package_is_in_a_layer():
    names = {n for layer in contract()["layers"] for n in re.split(r"[|:]", layer)}
    names = {n.strip() for n in names}
    present = {p.stem for p in PACKAGE.iterdir() if (p.suffix == ".py" and p.stem != "__init__") or (p / "__init__.py").is_file()}
    assert present == names


def test_docs_architecture_states_the_contract_layers_in_order():
    text = (ROOT / "docs" / "architecture.md").read_text()
    rows = re.findall(r"^\| *\d+ *\| *([^|]+?) *\|", text, flags=re.M)
    stated = [" | ".join(sorted(s.strip(" `") for s in row.split(","))) for row in rows]
    wanted = [" | ".join(sorted(n.strip() for n in layer.split("|"))) for layer in contract()["layers"]]
    assert stated == wanted


def _function_level_imports(path: Path):
    lines = path.read_text().splitlines()
    tree = ast.parse("\n".join(lines))
    for func in ast.walk(tree):
        if not isinstance(func, (ast.FunctionDef, ast.AsyncFunctionDef)):
            continue
        for node in ast.walk(func):
            if isinstance(node, ast.ImportFrom) and (node.level or (node.module or "").startswith("evaltool")):
                yield node.lineno, lines[node.lineno - 2], lines[node.lineno - 1]
            elif isinstance(node, ast.Import) and any(a.name.startswith("evaltool") for a in node.names):
                yield node.lineno, lines[node.lineno - 2], lines[node.lineno - 1]


@pytest.mark.parametrize("package", sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()
                                           and p.name not in PENDING and p != CLI))
def test_function_level_imports_of_our_modules_say_why(package):
    # an import inside a function hides an arrow from the reader: it is only for an optional extra or a
    # real cycle, and a comment on it (or the line above) says which
    bare = []
    for path in sorted((PACKAGE / package).rglob("*.py")):
        if str(path.relative_to(PACKAGE)) in PENDING_FILES:
            continue
        for lineno, above, line in _function_level_imports(path):
            said = (line.split("#", 1)[1] if "#" in line else "") + (above.split("#", 1)[1] if "#" in above.strip()[:1] else "")
            if not any(r in said for r in REASONS):
                bare.append(f"{path.relative_to(ROOT)}:{lineno}")
    assert not bare
