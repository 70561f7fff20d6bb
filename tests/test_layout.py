"""The layering of the code, checked from its import graph (every import, module-level or not).

Layers, lowest first: ``bench.core`` < ``bench.data`` < ``bench.harness`` < ``bench.perf``;
``bcnd`` stands alone; ``baselines`` build on the harness; ``reports`` read records only; the
command line (``bench.cli``, ``bench.catalog``) is the one place that composes them all.
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
PACKAGES = ("bench", "bcnd", "baselines", "reports")

#: layer -> the module prefixes it may import from (itself included)
ALLOWED: dict[str, tuple[str, ...]] = {
    "bcnd": ("bcnd",),
    "bench.core": ("bench.core",),
    "bench.data": ("bench.core", "bench.data"),
    "bench.harness": ("bench.core", "bench.data", "bench.harness"),
    "bench.perf": ("bench.core", "bench.data", "bench.harness", "bench.perf", "bcnd"),
    "baselines": ("bench.core", "bench.data", "bench.harness", "bcnd", "baselines"),
    "reports": ("bench.core", "bench.harness.records", "reports"),
    "bench.cli": PACKAGES,
    "bench.catalog": ("bench.core", "bench.data", "bench.harness"),
    "bench": ("bench.core",),  # bench/__init__.py
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(REPO).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _layer(module: str) -> str:
    best = max((k for k in ALLOWED if module == k or module.startswith(k + ".")), key=len,
               default="")
    return best


def all_imports() -> list[tuple[str, str, int]]:
    """(importing module, imported module, line) for every absolute import in the packages,
    project or not; ``from m import a`` also gives ``m.a`` where ``m`` is a package or a
    top-level module (``a`` may be a module); relative imports appear as a marker."""
    out = []
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            me = _module_name(path)
            for node in ast.walk(ast.parse(path.read_text())):
                targets: list[str] = []
                if isinstance(node, ast.Import):
                    targets = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level > 0:
                    out.append((me, f"(relative import, line {node.lineno})", node.lineno))
                elif isinstance(node, ast.ImportFrom) and node.module:
                    targets = [node.module]
                    if node.module in PACKAGES or node.module.count(".") == 1:
                        targets += [f"{node.module}.{a.name}" for a in node.names]
                out += [(me, t, node.lineno) for t in targets]
    return out


def project_imports() -> list[tuple[str, str, int]]:
    """(importing module, imported project module, line) for every import in the packages."""
    return [(me, t, line) for me, t, line in all_imports()
            if t.startswith("(relative import") or t.split(".")[0] in PACKAGES]


def _is_module(name: str) -> bool:
    rel = Path(*name.split("."))
    return (REPO / rel.with_suffix(".py")).exists() or (REPO / rel / "__init__.py").exists()


def test_no_import_runs_against_the_layers():
    bad = []
    for me, target, line in project_imports():
        if target.startswith("(relative import"):
            bad.append(f"{me}:{line} uses a relative import; the rules read absolute ones")
            continue
        if not _is_module(target):
            continue  # `from bench.core.errors import BenchError`: the module is what counts
        allowed = ALLOWED[_layer(me)]
        if not any(target == a or target.startswith(a + ".") for a in allowed):
            bad.append(f"{me}:{line} imports {target}")
    assert not bad, "imports against the layers:\n" + "\n".join(bad)


def import_graph() -> dict[str, set[str]]:
    """{module: the project modules it imports}, from every import statement, module-level
    or inside a function.  ``from pkg import name`` imports the module ``pkg.name`` where
    there is one, else ``pkg``; the parent packages Python initialises on the way are not
    edges (else every package whose ``__init__`` imports its own modules would be a loop)."""
    graph: dict[str, set[str]] = {}
    for pkg in PACKAGES:
        for path in sorted((REPO / pkg).rglob("*.py")):
            me = _module_name(path)
            graph.setdefault(me, set())
            for node in ast.walk(ast.parse(path.read_text())):
                if isinstance(node, ast.Import):
                    targets = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                    targets = [f"{node.module}.{a.name}" if _is_module(f"{node.module}.{a.name}")
                               else node.module for a in node.names]
                else:
                    continue
                graph[me] |= {t for t in targets if t.split(".")[0] in PACKAGES and _is_module(t)}
    return graph


def import_cycles() -> list[list[str]]:
    """Every cycle of the project's import graph (:func:`import_graph`), each as the list of
    its modules: the strongly connected components of more than one module, and modules
    importing themselves (Tarjan's algorithm, iterative)."""
    graph = import_graph()
    for targets in list(graph.values()):
        for t in targets:
            graph.setdefault(t, set())
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    cycles = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = len(index)
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 or node in graph[node]:
                    cycles.append(sorted(component))
    return cycles


def test_no_import_cycles():
    """No two project modules import each other, directly or around a loop, not even from
    inside a function (an import hidden in a function to dodge a cycle still is one)."""
    cycles = import_cycles()
    assert not cycles, "import cycles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_the_rules_see_every_module():
    names = {_module_name(p) for pkg in PACKAGES for p in (REPO / pkg).rglob("*.py")}
    assert {"bench.core.errors", "bench.data.datasets", "bench.harness.runner",
            "bench.perf.bcnd", "reports.report", "baselines.bc", "bcnd.trainer"} <= names
    unplaced = [n for n in names if _layer(n) not in ALLOWED]
    assert not unplaced
    flat = sorted(p.name for p in (REPO / "bench").glob("*.py"))
    assert flat == ["__init__.py", "catalog.py", "cli.py"]  # everything else lives in a layer


def test_harness_and_reports_never_see_the_command_line():
    """The command line turns its arguments into typed options (``RunOptions``,
    ``ReportOptions``); the harness and the reports never see argparse."""
    bad = [f"{me}:{line} imports {target}" for me, target, line in all_imports()
           if _layer(me) in ("bench.harness", "reports") and target.split(".")[0] == "argparse"]
    assert not bad, "argparse outside the command line:\n" + "\n".join(bad)


@pytest.mark.parametrize("statement, forbidden", [
    ("import bench", ("baselines", "reports", "torch")),
    ("from bench.core.errors import BenchError", ("torch", "gymnasium", "baselines")),
    ("import bench.harness.runner", ("baselines", "reports")),
    ("import reports", ("baselines", "bench.harness.runner")),
])
def test_imports_stay_light(statement, forbidden):
    code = (f"import sys; {statement}; "
            f"print(sorted({{m.split('.')[0] if m.split('.')[0] != 'bench' else m "
            f"for m in sys.modules}}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=REPO, timeout=120)
    assert out.returncode == 0, out.stderr
    loaded = set(ast.literal_eval(out.stdout.strip().splitlines()[-1]))
    assert not loaded & set(forbidden), f"{statement} loaded {sorted(loaded & set(forbidden))}"


def test_every_registered_baseline_is_listed():
    from bench.harness.methods import BUILTIN_METHODS, load_methods

    declared = {}
    for path in sorted((REPO / "baselines").glob("*.py")):
        for node in ast.parse(path.read_text()).body:
            if isinstance(node, ast.ClassDef) and any(
                    getattr(d, "id", None) == "register_method" for d in node.decorator_list):
                name = next(st.value.value for st in node.body if isinstance(st, ast.Assign)
                            and getattr(st.targets[0], "id", None) == "name")
                declared[name] = f"baselines.{path.stem}:{node.name}"
    assert declared == BUILTIN_METHODS
    reg = load_methods()
    for name in BUILTIN_METHODS:
        assert reg.spec(name).name == name
