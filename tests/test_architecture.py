"""The tree's rules, checked on the source: imports point one way."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CLI_MODULES = {"planner/solve.py", "planner/simulate.py"}  # entry points sit on top


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            names.add(node.module)
    return names


def _sources(package: str):
    return sorted((ROOT / package).rglob("*.py"))


@pytest.mark.parametrize("path", [p for p in _sources("planner")
                                  if str(p.relative_to(ROOT)) not in CLI_MODULES],
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_planner_below_the_clis_never_imports_analysis(path):
    top = {name.split(".")[0] for name in _imports(path)}
    assert "analysis" not in top


@pytest.mark.parametrize("path", _sources("planner") + _sources("baselines"),
                         ids=lambda p: str(p.relative_to(ROOT)))
def test_model_and_laws_do_not_import_the_layer_above(path):
    rel = str(path.relative_to(ROOT))
    names = _imports(path)
    if rel.startswith("planner/model/"):
        # the engagement model depends on nothing else of the project
        assert not {n for n in names if n.startswith(("planner.", "baselines", "analysis"))
                    and not n.startswith("planner.model")}
    if rel.startswith("planner/executor/"):
        assert not {n for n in names if n.startswith(("baselines", "analysis",
                                                      "planner.plan", "planner.bounds"))}


def test_no_source_cites_the_private_spec():
    offenders = [str(p.relative_to(ROOT)) for pkg in ("planner", "baselines", "analysis", "tests")
                 for p in _sources(pkg) if "SPEC §" in p.read_text(encoding="utf-8")
                 and p.name != "test_architecture.py"]
    assert not offenders
    # the docs a clone reads point at nothing outside the repository
    for doc in ("README.md", "docs/model.md"):
        assert "../" not in (ROOT / doc).read_text(encoding="utf-8"), doc
