"""No call in native/ passes a numba kernel more than MAX_POSITIONAL positional arguments: a
kernel with more inputs takes them as named records (native/kernels/state.py).

Reads every module of native/ with ast (module names and file paths as tests/test_imports.py
resolves them). A numba kernel is a function decorated with numba's `njit` or `jit` (called or
not). A call counts when its target resolves to one: a name defined or imported (`from .x import
f`) in the calling module, or an attribute of an imported module (`B.sample(...)` after `from .
import bsdf as B`). Through the scheduler (kernels/sched.py), `run(kernel, n, *args)` and
`run_blocks(kernel, n, *args)` call `kernel(ctr, chunk, n, *args)`: the kernel receives
len(args) + 3 positional arguments. A starred argument (`f(*xs)`) cannot be counted, so native/
may not pass one to a kernel. Record constructors (namedtuples) are not kernels. The analyser
checks itself on a small package first, so the test cannot pass by finding nothing.
"""
from __future__ import annotations

import ast
import os

from test_imports import ROOT, _resolve, modules

MAX_POSITIONAL = 12
# Scheduler entry points: the kernel is their first argument and receives (ctr, chunk) before the rest.
SCHEDULERS = {"run", "run_blocks"}


def _is_jit(decorator) -> bool:
    node = decorator.func if isinstance(decorator, ast.Call) else decorator
    name = node.attr if isinstance(node, ast.Attribute) else getattr(node, "id", None)
    return name in ("njit", "jit")


def _parse(path: str):
    with open(path, encoding="utf-8") as f:
        return ast.parse(f.read(), path)


def kernels_of(trees: dict) -> dict:
    """{module: set of names of its module-level numba kernels}."""
    return {m: {n.name for n in t.body if isinstance(n, ast.FunctionDef) and any(map(_is_jit, n.decorator_list))}
            for m, t in trees.items()}


def _bindings(name: str, path: str, imports: list, known: set) -> tuple:
    """({local name: (module, attribute)}, {local name: module}) of module `name`'s imports."""
    package = name if path.endswith("__init__.py") else name.rsplit(".", 1)[0]
    attrs, mods = {}, {}
    for node in imports:
        if isinstance(node, ast.Import):
            for a in node.names:
                target = _resolve(a.name, known)
                if target and a.asname:
                    mods[a.asname] = target
        else:
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                module = ".".join(base + ([node.module] if node.module else []))
            else:
                module = node.module or ""
            for a in node.names:
                local = a.asname or a.name
                if f"{module}.{a.name}" in known:
                    mods[local] = f"{module}.{a.name}"
                elif module in known:
                    attrs[local] = (module, a.name)
    return attrs, mods


def _target(func, module: str, attrs: dict, mods: dict):
    """(module, name) a call's function expression names, or None."""
    if isinstance(func, ast.Name):
        return attrs.get(func.id, (module, func.id))
    if isinstance(func, ast.Attribute) and isinstance(func.value, ast.Name) and func.value.id in mods:
        return mods[func.value.id], func.attr
    return None


def long_calls(root: str = ROOT, package: str = "native", limit: int = MAX_POSITIONAL) -> tuple:
    """([places that pass a kernel more than `limit` positional arguments or a starred one],
    number of kernel calls found)."""
    files = modules(root, package)
    trees = {m: _parse(p) for m, p in files.items()}
    jit = kernels_of(trees)
    known = set(files)

    def kernel(t):
        return t is not None and t[1] in jit.get(t[0], ())

    bad, count = [], 0
    for m, tree in trees.items():
        nodes = [n for n in ast.walk(tree) if isinstance(n, (ast.Call, ast.Import, ast.ImportFrom))]
        attrs, mods = _bindings(m, files[m], [n for n in nodes if not isinstance(n, ast.Call)], known)
        for node in nodes:
            if not isinstance(node, ast.Call):
                continue
            t = _target(node.func, m, attrs, mods)
            args = node.args
            if t is not None and t[1] in SCHEDULERS and t[0].endswith("kernels.sched") and args:
                t = _target(args[0], m, attrs, mods)
                args = [None, None] + args[1:]                # ctr, chunk, then n and the rest
            if not kernel(t):
                continue
            count += 1
            where = f"{os.path.relpath(files[m], root)}:{node.lineno} {t[1]}"
            if any(isinstance(a, ast.Starred) for a in args if a is not None):
                bad.append(f"{where}: a starred argument")
            elif len(args) > limit:
                bad.append(f"{where}: {len(args)} positional arguments")
    return sorted(bad), count


def _write(root, files: dict) -> None:
    for rel, text in files.items():
        path = os.path.join(root, rel)
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)


def test_the_analyser_counts_direct_scheduled_and_imported_calls(tmp_path):
    """A package whose kernels are called directly, through an imported module, by an imported
    name, through the scheduler and with a starred argument; plain functions are not counted."""
    sched = "def run(kernel, n, *args):\n    pass\ndef run_blocks(kernel, n, *args):\n    pass\n"
    _write(tmp_path, {
        "pkg/__init__.py": "",
        "pkg/kernels/__init__.py": "",
        "pkg/kernels/sched.py": sched,
        "pkg/kernels/k.py": ("import numba\nfrom numba import njit\n"
                             "@njit(cache=True)\ndef wide(*a):\n    pass\n"
                             "@numba.njit\ndef narrow(a):\n    pass\n"
                             "def plain(*a):\n    pass\n"
                             "@njit\ndef inner(a):\n    wide(1, 2, 3, 4, 5, 6, 7)\n"),
        "pkg/user.py": ("from .kernels import k as K\nfrom .kernels.k import wide, plain\n"
                        "from .kernels.sched import run as _run, run_blocks\n"
                        "K.wide(1, 2, 3, 4, 5)\n"             # 5: fine
                        "wide(1, 2, 3, 4, 5, 6)\n"            # 6: too many
                        "plain(1, 2, 3, 4, 5, 6, 7, 8)\n"     # not a kernel
                        "_run(K.wide, 10, 1, 2, 3)\n"         # ctr, chunk, n + 3 = 6: too many
                        "run_blocks(wide, 10, 1, 2)\n"        # 5: fine
                        "K.narrow(*[1])\n"),                  # starred
    })
    bad, count = long_calls(str(tmp_path), "pkg", limit=5)
    assert count == 6
    assert bad == [os.path.join("pkg", "kernels", "k.py") + ":13 wide: 7 positional arguments",
                   os.path.join("pkg", "user.py") + ":5 wide: 6 positional arguments",
                   os.path.join("pkg", "user.py") + ":7 wide: 6 positional arguments",
                   os.path.join("pkg", "user.py") + ":9 narrow: a starred argument"]


def test_no_kernel_call_in_native_passes_more_than_twelve_positional_arguments():
    bad, count = long_calls()
    assert count > 200, f"only {count} kernel calls found in native/: the analyser is broken"
    assert not bad, (f"kernel calls with more than {MAX_POSITIONAL} positional arguments (pass a record of "
                     "native/kernels/state.py):\n" + "\n".join(bad))
