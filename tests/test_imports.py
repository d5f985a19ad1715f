"""native/ and the add-on (gistyle_addon/) import point down: no import circles, and the kernel
layer (kernels/, shading/, numba_cache.py) imports nothing above it.

Reads every module of a package with ast, imports inside functions included (a lazy import is still
a dependency), and resolves relative and absolute `native.` imports to module files:

    import native.a.b            -> native.a.b
    from native.a import b       -> native.a.b when b is a module of native/a/, else native.a
    from . import b / from ..a import c   resolved against the importing module's package

Importing a submodule also runs its parent packages' __init__ files; those are the packages'
faces, not edges (`native/__init__.py` re-exports from below it, and every module sits under it).
Imports by string (importlib.import_module, __import__) cannot be read this way, so neither
package may use them. The analyser checks itself on a small package with known circles first, so these
tests cannot pass by finding nothing.
"""
from __future__ import annotations

import ast
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def modules(root: str, package: str) -> dict:
    """'native.kernels.path' -> file path, for every module and package under root/package."""
    out = {}
    for d, _, files in os.walk(os.path.join(root, package)):
        for f in files:
            if f.endswith(".py"):
                dotted = os.path.relpath(os.path.join(d, f), root)[:-3].replace(os.sep, ".")
                out[dotted[:-len(".__init__")] if dotted.endswith(".__init__") else dotted] = os.path.join(d, f)
    return out


def _resolve(target: str, known: set) -> str:
    """The longest known module that target names (numpy, numba, ... resolve to '')."""
    while target and target not in known:
        target = target.rpartition(".")[0]
    return target


def imports_of(name: str, path: str, known: set) -> tuple:
    """(modules of `known` that module `name` imports, lines that import by string)."""
    package = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
    with open(path, encoding="utf-8") as f:
        tree = ast.parse(f.read(), path)
    found, by_string = set(), []
    for node in ast.walk(tree):
        targets = []
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                if node.level - 1 >= len(base):
                    raise AssertionError(f"{path}:{node.lineno}: relative import above the top package")
                base = base[:len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            targets = [f"{module}.{a.name}" if f"{module}.{a.name}" in known else module for a in node.names]
        elif isinstance(node, ast.Call):
            func = node.func
            called = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", None)
            if called in ("import_module", "__import__"):
                by_string.append(f"{path}:{node.lineno}")
        for t in targets:
            t = _resolve(t, known)
            if t and t != name:
                found.add(t)
    return found, by_string


def graph(root: str = ROOT, package: str = "native") -> tuple:
    """({module: set of modules it imports}, [places that import by string])."""
    mods = modules(root, package)
    edges, by_string = {}, []
    for m, p in mods.items():
        edges[m], strings = imports_of(m, p, set(mods))
        by_string += strings
    return edges, by_string


def circles(edges: dict) -> list:
    """Every strongly connected component of more than one module (Tarjan), each sorted, with
    one path around it, e.g. 'a -> b -> a'."""
    index, low, on_stack, stack, found = {}, {}, set(), [], []

    def connect(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges[v]):
            if w not in index:
                connect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            connect(v)
    return [_loop(c, edges) for c in sorted(found)]


def _loop(component: list, edges: dict) -> str:
    """A path from component[0] back to itself inside the component (breadth first)."""
    inside, start = set(component), component[0]
    previous, frontier = {start: None}, [start]
    while frontier:
        nxt = []
        for v in frontier:
            for w in sorted(edges[v] & inside):
                if w == start:
                    path = [v]
                    while previous[path[-1]] is not None:
                        path.append(previous[path[-1]])
                    return " -> ".join([start] + path[::-1][1:] + [start])
                if w not in previous:
                    previous[w] = v
                    nxt.append(w)
        frontier = nxt
    raise AssertionError(f"no loop in component {component}")


# The kernel layer: the numba kernels, the shader programs they run per hit (Cycles keeps its SVM
# under kernel/ too) and the numba cache check they share. It imports nothing above itself.
KERNEL_LAYER = ("kernels", "shading", "numba_cache")


def upward_from_kernels(edges: dict, package: str = "native", layer=KERNEL_LAYER) -> list:
    roots = [f"{package}.{name}" for name in layer]
    inside = lambda m: any(m == r or m.startswith(r + ".") for r in roots)  # noqa: E731
    return sorted(f"{m} imports {n}" for m, deps in edges.items() if inside(m) for n in deps if not inside(n))


def _write(root, files: dict) -> None:
    for rel, text in files.items():
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)


def test_the_analyser_finds_known_circles_and_upward_imports(tmp_path):
    """A package with one circle through a function-level `from . import sub`, one through a
    two-level relative import, a kernel that imports above itself, and an import by string."""
    _write(tmp_path, {
        "pkg/__init__.py": "from .a import thing\n",
        "pkg/a.py": "import numpy as np\nfrom pkg.b import x\nthing = 1\n",
        "pkg/b.py": "def f():\n    from . import a\n    return a\nx = 2\n",
        "pkg/c.py": "import pkg.sub.d\n",
        "pkg/sub/__init__.py": "",
        "pkg/sub/d.py": "from .. import c\nfrom ..a import thing\n",
        "pkg/kernels/__init__.py": "",
        "pkg/kernels/k.py": "from . import j\nfrom ..b import x\n",
        "pkg/kernels/j.py": "import math\nimport importlib\nm = importlib.import_module('pkg.a')\n",
    })
    edges, by_string = graph(str(tmp_path), "pkg")
    assert edges["pkg.kernels.k"] == {"pkg.kernels.j", "pkg.b"}
    assert edges["pkg"] == {"pkg.a"}
    assert circles(edges) == ["pkg.a -> pkg.b -> pkg.a", "pkg.c -> pkg.sub.d -> pkg.c"]
    assert upward_from_kernels(edges, "pkg", ("kernels",)) == ["pkg.kernels.k imports pkg.b"]
    assert upward_from_kernels(edges, "pkg", ("kernels", "b")) == ["pkg.b imports pkg.a"]
    assert by_string == [os.path.join(str(tmp_path), "pkg", "kernels", "j.py") + ":3"]


def test_native_has_no_import_circles():
    edges, _ = graph()
    assert {"native", "native.kernels", "native.kernels.path", "native.integrators"} <= set(edges)
    assert sum(map(len, edges.values())) > 50, "native/ seems to import nothing of itself: the analyser is broken"
    found = circles(edges)
    assert not found, "import circles in native/:\n" + "\n".join(found)


def test_kernels_import_nothing_above_them():
    edges, _ = graph()
    bad = upward_from_kernels(edges)
    assert not bad, "the kernel layer imports modules above it:\n" + "\n".join(bad)


def test_native_imports_no_module_by_string():
    _, by_string = graph()
    assert not by_string, "imports by string in native/ (the import test cannot follow them):\n" + "\n".join(by_string)


def test_addon_has_no_import_circles():
    """gistyle_addon/ (engine, live, viewport, last_render, export/, ...): every import points down."""
    edges, by_string = graph(package="gistyle_addon")
    assert {"gistyle_addon", "gistyle_addon.engine", "gistyle_addon.live", "gistyle_addon.viewport",
            "gistyle_addon.export"} <= set(edges)
    assert "gistyle_addon.properties" in edges["gistyle_addon.live"], "the analyser misses the add-on's imports"
    assert sum(map(len, edges.values())) > 30, "the add-on seems to import nothing of itself: the analyser is broken"
    found = circles(edges)
    assert not found, "import circles in gistyle_addon/:\n" + "\n".join(found)
    assert not by_string, "imports by string in gistyle_addon/ (the import test cannot follow them):\n" + \
        "\n".join(by_string)


MAX_LINES = 500


def test_no_file_in_native_is_over_500_lines():
    """One concept per file (pbrt-v4): a native/ module past MAX_LINES holds more than one."""
    long = []
    for dirpath, _dirs, files in os.walk(os.path.join(ROOT, "native")):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(dirpath, f)
                with open(path, encoding="utf-8") as fh:
                    n = sum(1 for _ in fh)
                if n > MAX_LINES:
                    long.append(f"{os.path.relpath(path, ROOT)}: {n} lines")
    assert not long, f"files in native/ over {MAX_LINES} lines:\n" + "\n".join(long)
