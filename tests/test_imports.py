"""The package's import graph has no cycle, function-local imports included.

Every module under ``assetkit/`` is parsed with :mod:`ast`; every ``import`` statement anywhere
in it (module level, inside functions, under ``if TYPE_CHECKING:``) becomes an edge. Relative
imports are resolved against the module's package, and ``from pkg import name`` points at the
submodule ``pkg.name`` when such a module exists (else at ``pkg`` itself). Importing a
submodule also runs its packages' ``__init__``, but those edges are implicit and a package
``__init__`` that imports nothing keeps them harmless, so only written imports count.

Module names written as strings in a domain declaration count too: any string constant naming
an assetkit module inside a call to ``lazy(...)`` or ``Domain(...)`` (``lazy("assetkit.poses.ingest",
"ingest_pose_files")``, ``qa_rule_modules=("assetkit.qa.pose_rules",)``) is an edge, since the
declaration imports that module when used.

Layering rule that keeps the graph acyclic: leaves (errors, schema, atomic, library, domain,
ingest_types, findings, each domain's ``paths``) import no orchestrator; domain packages import
leaves and each other downwards; :mod:`assetkit.domains` imports the domain declarations; the
orchestrators (ingest, info, qa, default_library, cli) import the registry.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = "assetkit"
# Calls whose string arguments name modules imported later (see assetkit.domain.lazy).
LAZY_CALLS = frozenset({"lazy", "Domain"})
ROOT = Path(__file__).resolve().parents[1] / PACKAGE


def module_names(root: Path = ROOT) -> dict[str, Path]:
    """``{dotted module name: file}`` for every ``.py`` under ``root`` (packages by their ``__init__``)."""
    out: dict[str, Path] = {}
    for path in sorted(root.rglob("*.py")):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts.pop()
        out[".".join(parts)] = path
    return out


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """assetkit modules that module ``name`` (file ``path``) imports, anywhere in its body."""
    is_package = path.name == "__init__.py"
    package = name if is_package else name.rpartition(".")[0]
    tree = ast.parse(path.read_text(), filename=str(path))
    out: set[str] = set()

    def add(target: str) -> None:
        # "a.b.c" that is not a module (an attribute path) counts as its longest module prefix
        while target and target not in known:
            target = target.rpartition(".")[0]
        if target and target != name:
            out.add(target)

    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and _called_name(node.func) in LAZY_CALLS:
            for arg in [*node.args, *(k.value for k in node.keywords)]:
                for const in ast.walk(arg):
                    if isinstance(const, ast.Constant) and isinstance(const.value, str):
                        if const.value.split(".")[0] == PACKAGE:
                            add(const.value)
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == PACKAGE:
                    add(alias.name)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base_parts = package.split(".")
                if node.level > 1:
                    base_parts = base_parts[: len(base_parts) - (node.level - 1)]
                base = ".".join(base_parts)
                base = f"{base}.{node.module}" if node.module else base
            else:
                base = node.module or ""
            if base.split(".")[0] != PACKAGE:
                continue
            for alias in node.names:
                sub = f"{base}.{alias.name}"
                add(sub if sub in known else base)
    return out


def _called_name(func: ast.expr) -> str | None:
    if isinstance(func, ast.Name):
        return func.id
    if isinstance(func, ast.Attribute):
        return func.attr
    return None


def import_graph(root: Path = ROOT) -> dict[str, set[str]]:
    mods = module_names(root)
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), each as one
    concrete cycle through its members, sorted for a stable message."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    comps: list[list[str]] = []
    counter = [0]

    def strong(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph.get(v, ())):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                comps.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return [_one_cycle(graph, comp) for comp in sorted(comps)]


def _one_cycle(graph: dict[str, set[str]], comp: list[str]) -> list[str]:
    """A shortest cycle through the component's first member (breadth-first inside it)."""
    members = set(comp)
    start = comp[0]
    prev: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(graph[v] & members):
                if w == start:
                    path = [v]
                    while path[-1] != start:
                        path.append(prev[path[-1]])
                    return [*reversed(path), start]
                if w not in prev:
                    prev[w] = v
                    nxt.append(w)
        frontier = nxt
    return comp  # pragma: no cover - a strongly connected component always has a cycle


def test_no_import_cycles():
    cycles = find_cycles(import_graph())
    assert not cycles, "import cycles (function-local imports included):\n" + "\n".join(
        "  " + " -> ".join(c) for c in cycles
    )


def test_the_parser_sees_every_kind_of_import(tmp_path):
    """The graph builder itself: relative, function-local, TYPE_CHECKING and ``from . import x``
    imports all count, and a planted two-module cycle is found."""
    pkg = tmp_path / PACKAGE
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("def f():\n    from .sub import b\n")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "sub" / "b.py").write_text("from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..c import X\n")
    (pkg / "c.py").write_text("import assetkit.a\nfrom . import d\n")
    (pkg / "d.py").write_text("from .sub.b import thing\n")
    graph = import_graph(pkg)
    assert graph["assetkit.a"] == {"assetkit.sub.b"}
    assert graph["assetkit.sub.b"] == {"assetkit.c"}
    assert graph["assetkit.c"] == {"assetkit.a", "assetkit.d"}
    assert graph["assetkit.d"] == {"assetkit.sub.b"}
    cycles = find_cycles(graph)
    assert len(cycles) == 1
    assert cycles[0][0] == cycles[0][-1] and set(cycles[0]) == {"assetkit.a", "assetkit.sub.b", "assetkit.c"}


def test_the_parser_sees_lazy_declarations(tmp_path):
    """Module names given to ``lazy(...)`` or ``Domain(...)`` are edges, and a cycle closed only
    through one is found."""
    pkg = tmp_path / PACKAGE
    (pkg / "dom").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "domain.py").write_text("def lazy(module, attr): ...\nclass Domain: ...\n")
    (pkg / "dom" / "__init__.py").write_text("")
    (pkg / "dom" / "domain.py").write_text(
        "from .. import domain\n"
        "from ..domain import Domain, lazy\n"
        'D = Domain(run=lazy("assetkit.dom.impl", "run"), rules=("assetkit.rules",), inputs="texture roots")\n'
        'X = domain.lazy("assetkit.dom.impl.not_a_module", "f")\n'
        'Y = print("assetkit.rules")\n'
    )
    (pkg / "dom" / "impl.py").write_text("")
    (pkg / "rules.py").write_text("from .dom import domain\n")
    graph = import_graph(pkg)
    assert graph["assetkit.dom.domain"] == {"assetkit.domain", "assetkit.dom.impl", "assetkit.rules"}
    cycles = find_cycles(graph)
    assert len(cycles) == 1 and set(cycles[0]) == {"assetkit.dom.domain", "assetkit.rules"}


# Distribution that provides each top-level module assetkit imports (where the names differ).
DISTRIBUTIONS = {
    "pxr": "usd-core",
    "OpenImageIO": "openimageio",
    "sklearn": "scikit-learn",
    "colour": "colour-science",
    "usd_validation_nvidia": "usd-validation-nvidia",
    "PIL": "pillow",
}


def _declared() -> set[str]:
    import re
    import tomllib

    project = tomllib.loads((ROOT.parent / "pyproject.toml").read_text())["project"]
    specs = list(project["dependencies"]) + [s for extra in project["optional-dependencies"].values() for s in extra]
    return {re.split(r"[\s\[<>=!~;]", s, maxsplit=1)[0].lower().replace("_", "-") for s in specs}


def test_every_third_party_import_is_declared():
    """Every module assetkit imports, anywhere (function-local included), is the standard
    library's, assetkit's own, or comes from a distribution pyproject.toml declares."""
    import sys

    found: dict[str, str] = {}
    for name, path in module_names().items():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                tops = [a.name.split(".")[0] for a in node.names]
            elif isinstance(node, ast.ImportFrom) and not node.level and node.module:
                tops = [node.module.split(".")[0]]
            else:
                continue
            for top in tops:
                if top != PACKAGE and top not in sys.stdlib_module_names:
                    found.setdefault(top, name)
    declared = _declared()
    missing = {
        top: where
        for top, where in found.items()
        if DISTRIBUTIONS.get(top, top).lower().replace("_", "-") not in declared
    }
    assert not missing, f"imported but not declared in pyproject.toml: {missing}"
