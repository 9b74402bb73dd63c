"""The package's layout rules (docs/architecture.md): imports go one way, modules stay readable.

Every ``import`` statement of the package's own modules counts, also those
inside functions and under ``TYPE_CHECKING``: a lazy import is still a
dependency.  A package importing its own submodules (``backends/__init__``
re-exporting ``backends.hull``) is not a cycle of design and is left out.
"""

from __future__ import annotations

import ast
from pathlib import Path

import icr_opt

PACKAGE = Path(icr_opt.__file__).parent
ROOT_NAME = "icr_opt"

#: No module of the package may be longer than this (lines).
MAX_MODULE_LINES = 700


def _modules() -> dict:
    """Dotted module name -> path, for every ``.py`` file of the package (a package named by its ``__init__``)."""
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = [ROOT_NAME, *path.relative_to(PACKAGE).with_suffix("").parts]
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _targets(name: str, path: Path, node, modules: dict) -> set:
    """The package modules an import statement of module ``name`` names (the longest existing prefix of each)."""
    if isinstance(node, ast.Import):
        names = [a.name for a in node.names]
    else:
        base = name.split(".")
        if node.level:
            keep = len(base) - node.level + (1 if path.name == "__init__.py" else 0)
            base = base[:keep]
        else:
            base = []
        prefix = ".".join(base + ([node.module] if node.module else []))
        names = [prefix] + [f"{prefix}.{a.name}" for a in node.names]
    out = set()
    for n in names:
        while n and n not in modules:
            n = n.rpartition(".")[0]
        if n and n != name:
            out.add(n)
    return out


def _import_graph() -> dict:
    modules = _modules()
    graph = {}
    for name, path in modules.items():
        edges = set()
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                edges |= _targets(name, path, node, modules)
        # a package and its own submodules: re-exports, not a cycle of design
        graph[name] = {t for t in edges if not (t.startswith(name + ".") or name.startswith(t + "."))}
    return graph


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (iterative Tarjan)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], [], [0]
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == v:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_the_package_has_no_import_cycle():
    assert _cycles(_import_graph()) == []


def test_the_cycle_finder_finds_a_cycle():
    """The check above can fail: a made-up graph with a cycle of three modules and a lone one."""
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert _cycles(graph) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


def test_relative_imports_resolve_to_package_modules():
    graph = _import_graph()
    assert "icr_opt.backends" in graph["icr_opt.analysis"]
    assert "icr_opt.backends.conic.solver" in graph["icr_opt.backends.conic.circular"]
    assert "icr_opt.contacts" in graph["icr_opt.analysis"]


def test_no_module_is_longer_than_the_limit():
    long = {str(p.relative_to(PACKAGE)): n for p in PACKAGE.rglob("*.py")
            if (n := len(p.read_text().splitlines())) > MAX_MODULE_LINES}
    assert long == {}


def test_there_is_no_parallel_3d_package():
    assert not (PACKAGE / "three_d").exists()
    for name in ("mesh", "object3d", "wrench3d", "icr_mesh", "search_mesh", "plotting_mesh"):
        assert (PACKAGE / f"{name}.py").is_file()
    assert (PACKAGE / "backends" / "conic" / "circular.py").is_file()
