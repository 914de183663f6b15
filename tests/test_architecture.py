"""The import graph of ``sphval`` follows one-way layers, and private names stay private.

Every module of the package (found on disk, parsed with :mod:`ast`; imports inside
functions count as much as those at the top) belongs to one layer of :data:`LAYERS`, and a
module imports only from its own layer or the layers below.  Within a layer the imports
form no cycle.  A name with a leading underscore is never imported from another module nor
reached as an attribute of another module (``sphval.x._y``).

``SPHVAL_ARCH_SRC=/path/to/sphval pytest tests/test_architecture.py`` checks another tree
(e.g. an older checkout) with the same rules.
"""

from __future__ import annotations

import ast
import os
from dataclasses import dataclass
from pathlib import Path

import pytest

SRC = Path(os.environ.get("SPHVAL_ARCH_SRC", Path(__file__).resolve().parents[1] / "sphval"))

#: lowest first; a module belongs to the layer of its longest matching prefix (the
#: package itself, ``sphval``, matches only itself)
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("core", ("sphval", "sphval._build", "sphval._core", "sphval.core")),
    ("model", ("sphval.analytic", "sphval.model")),
    ("run", ("sphval.run", "sphval.output", "sphval.formats", "sphval.check",
             "sphval.checkpoint")),
    ("cases", ("sphval.cases", "sphval.api")),
    ("studies", ("sphval.studies",)),
    ("report", ("sphval.report",)),
    ("cli", ("sphval.cli", "sphval.__main__")),
)
#: (importer, imported) pairs allowed to cross a private name, with the reason
PRIVATE_ALLOWED = {
    ("sphval.core", "sphval._core"): "the cffi binding loads its compiled extension",
}


@dataclass(frozen=True)
class Edge:
    """One import of a sphval module by another, with the names taken from it."""

    src: str
    dst: str
    names: tuple[str, ...]
    line: int


def module_name(path: Path, root: Path) -> str:
    """Dotted module name of a file below the package folder ``root``."""
    rel = path.relative_to(root.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules(root: Path = SRC) -> dict[str, Path]:
    """Every module of the package by name."""
    return {module_name(p, root): p for p in sorted(root.rglob("*.py"))
            if "__pycache__" not in p.parts}


def _resolve(src: str, is_pkg: bool, level: int, mod: str | None) -> str:
    """Absolute name of a relative import ``from .{level}mod import ...`` in ``src``."""
    if level == 0:
        return mod or ""
    base = src.split(".")
    base = base if is_pkg else base[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([mod] if mod else []))


def edges(root: Path = SRC) -> tuple[list[Edge], list[str]]:
    """Every import between sphval modules (also inside functions), and every attribute
    access ``alias._private`` on an imported sphval module ("src:line: text")."""
    mods = modules(root)
    out: list[Edge] = []
    private_uses: list[str] = []
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), filename=str(path))
        is_pkg = path.name == "__init__.py"
        aliases: dict[str, str] = {}
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] != "sphval":
                        continue
                    target = a.name
                    while target not in mods and "." in target:
                        target = target.rsplit(".", 1)[0]
                    out.append(Edge(name, target, (), node.lineno))
                    aliases[a.asname or a.name.split(".")[0]] = (a.asname and a.name) or "sphval"
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_pkg, node.level, node.module)
                if base.split(".")[0] != "sphval":
                    continue
                plain: list[str] = []
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    if sub in mods:  # a submodule
                        out.append(Edge(name, sub, (), node.lineno))
                        aliases[a.asname or a.name] = sub
                    else:
                        plain.append(a.name)
                if plain:
                    out.append(Edge(name, base, tuple(plain), node.lineno))
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and _is_private(node.attr):
                chain = _dotted(node.value)
                if chain is None:
                    continue
                head, _, rest = chain.partition(".")
                if head not in aliases:
                    continue
                target = aliases[head] + ("." + rest if rest else "")
                if target in mods and target != name:
                    private_uses.append(f"{name}:{node.lineno}: {chain}.{node.attr}")
    return out, private_uses


def _dotted(node: ast.expr) -> str | None:
    if isinstance(node, ast.Name):
        return node.id
    if isinstance(node, ast.Attribute):
        inner = _dotted(node.value)
        return None if inner is None else f"{inner}.{node.attr}"
    return None


def _is_private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def layer_of(module: str) -> int | None:
    """Index in :data:`LAYERS` of a module (None: no layer claims it)."""
    best, best_len = None, -1
    for k, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            below = "." in p and module.startswith(p + ".")
            if (module == p or below) and len(p) > best_len:
                best, best_len = k, len(p)
    return best


def upward_imports(root: Path = SRC) -> list[str]:
    """Imports from a higher layer than the importer's ("src -> dst (layer a -> b)")."""
    bad = []
    for e in edges(root)[0]:
        a, b = layer_of(e.src), layer_of(e.dst)
        if a is not None and b is not None and b > a:
            bad.append(f"{e.src}:{e.line} imports {e.dst} ({LAYERS[a][0]} -> {LAYERS[b][0]})")
    return bad


def cycles(root: Path = SRC) -> list[list[str]]:
    """Strongly connected components of more than one module (Tarjan)."""
    graph: dict[str, set[str]] = {m: set() for m in modules(root)}
    for e in edges(root)[0]:
        if e.dst in graph and e.dst != e.src:
            graph[e.src].add(e.dst)
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def private_crossings(root: Path = SRC) -> list[str]:
    """Private names imported from, or used as attributes of, another sphval module."""
    es, uses = edges(root)
    bad = list(uses)
    for e in es:
        if (e.src, e.dst) in PRIVATE_ALLOWED:
            continue
        if e.src != e.dst and any(_is_private(p) for p in e.dst.split(".")):
            bad.append(f"{e.src}:{e.line} imports the private module {e.dst}")
        bad += [f"{e.src}:{e.line} imports {e.dst}.{n}" for n in e.names if _is_private(n)]
    return bad


def test_the_package_is_found():
    found = modules()
    # a wrong root or a parser that sees nothing must not pass the checks below vacuously
    assert "sphval.core" in found and len(found) > 10, sorted(found)
    assert len(edges()[0]) > 30


def test_every_module_has_a_layer():
    assert [m for m in modules() if layer_of(m) is None] == []


def test_no_import_against_the_layer_order():
    assert upward_imports() == []


def test_no_import_cycle():
    assert cycles() == []


def test_no_private_name_across_modules():
    assert private_crossings() == []


@pytest.mark.parametrize("src, expect", [
    ("from sphval.cli import write_outputs\n", "upward"),
    ("from sphval.report import _fig\n", "private"),
    ("def f():\n    import sphval.studies.sweep as s\n    return s._executor\n", "private"),
])
def test_the_checks_see_a_violation(tmp_path, src, expect):
    # a throw-away package with a model module that breaks one rule
    pkg = tmp_path / "sphval"
    (pkg / "model").mkdir(parents=True)
    (pkg / "studies").mkdir()
    for p in (pkg / "__init__.py", pkg / "model" / "__init__.py", pkg / "studies" / "__init__.py",
              pkg / "core.py", pkg / "cli.py", pkg / "report.py", pkg / "studies" / "sweep.py"):
        p.write_text("")
    (pkg / "model" / "bad.py").write_text(src)
    if expect == "upward":
        assert upward_imports(pkg) == ["sphval.model.bad:1 imports sphval.cli (model -> cli)"]
    else:
        assert len(private_crossings(pkg)) == 1, private_crossings(pkg)
