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
                                                      "planner.plans", "planner.bounds"))}


def test_no_source_cites_the_private_spec():
    offenders = [str(p.relative_to(ROOT)) for pkg in ("planner", "baselines", "analysis", "tests")
                 for p in _sources(pkg) if "SPEC §" in p.read_text(encoding="utf-8")
                 and p.name != "test_architecture.py"]
    assert not offenders
    # the docs a clone reads point at nothing outside the repository
    for doc in ("README.md", "docs/model.md"):
        assert "../" not in (ROOT / doc).read_text(encoding="utf-8"), doc


# ------------------------------------------------------------------ modules by job
PACKAGES = ("planner", "baselines", "analysis")
MAX_FILE_LINES, MAX_FUNCTION_LINES = 400, 80


def _modules() -> dict[str, Path]:
    found = {}
    for pkg in PACKAGES:
        for p in _sources(pkg):
            parts = list(p.relative_to(ROOT).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            found[".".join(parts)] = p
    return found


MODULES = _modules()


def _resolve(name: str) -> str | None:
    while name and name not in MODULES:
        name = name.rpartition(".")[0]
    return name or None


def _edges(module: str, path: Path) -> tuple[set[str], list[str]]:
    """Project modules ``module`` imports (anywhere in it, lazy imports included), and the
    private names it imports from another module."""
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    deps, private = set(), []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            deps |= {r for a in node.names if (r := _resolve(a.name))}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[:len(package.split(".")) - node.level + 1]
                full = ".".join(base + ([node.module] if node.module else []))
            else:
                full = node.module or ""
            for a in node.names:
                target = _resolve(f"{full}.{a.name}") or _resolve(full)
                if target:
                    deps.add(target)
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        private.append(f"{a.name} from {full}")
    deps.discard(module)
    return deps, private


def test_no_file_or_function_is_too_long():
    long_files = {str(p.relative_to(ROOT)): n for p in MODULES.values()
                  if (n := p.read_text(encoding="utf-8").count("\n")) >= MAX_FILE_LINES}
    long_functions = [f"{p.relative_to(ROOT)}:{node.name} ({node.end_lineno - node.lineno + 1})"
                      for p in MODULES.values()
                      for node in ast.walk(ast.parse(p.read_text(encoding="utf-8")))
                      if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef))
                      and node.end_lineno - node.lineno + 1 > MAX_FUNCTION_LINES]
    assert long_files == {} and long_functions == []


def test_no_import_cycle_and_no_private_name_crosses_a_module():
    graph, private = {}, {}
    for module, path in MODULES.items():
        graph[module], names = _edges(module, path)
        if names:
            private[module] = names
    assert private == {}
    # depth-first search for a back edge: any cycle among project modules
    state, cycle = {}, []

    def visit(m, stack):
        state[m] = "open"
        for d in sorted(graph[m]):
            if state.get(d) == "open":
                cycle.append(stack[stack.index(d):] + [d])
            elif d not in state:
                visit(d, stack + [d])
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert cycle == []


def test_nothing_cites_a_tracker_outside_the_repository():
    import re

    texts = [p for pkg in (*PACKAGES, "tests", "notebooks", "scenarios", "docs")
             for p in (ROOT / pkg).rglob("*") if p.suffix in {".py", ".md", ".ipynb", ".toml"}]
    offenders = [str(p.relative_to(ROOT)) for p in texts + [ROOT / "README.md"]
                 if p.name != "test_architecture.py"
                 and re.search(r"\bissue \d|\bissue #\d", p.read_text(encoding="utf-8"), re.I)]
    assert offenders == []
