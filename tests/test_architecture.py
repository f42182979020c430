"""The layout rules of docs/architecture.md, checked on the source text (no imports run).

Every ``.py`` file of ``gearsim/`` and ``solvers/`` is parsed with :mod:`ast`. The module graph
has an edge ``A -> B`` for every import of ``B`` anywhere in ``A`` (module level, inside
functions, under ``if TYPE_CHECKING``, in ``try`` blocks):

* ``import a.b.c`` -> ``a.b.c``;
* ``from a.b import c`` -> ``a.b.c`` if that is a module, else ``a.b``;
  relative imports are resolved against the importing module's package;
* ``importlib.import_module("a.b")`` / ``__import__("a.b")`` with a literal -> ``a.b``; with an
  f-string ``f"a.b.{name}"`` -> the package ``a.b``, ``f"a.b.c_{name}"`` -> every module
  ``a.b.c_*``; in a module that calls ``import_module``
  with a computed name, every string literal that names a gearsim/solvers module (e.g. a lazy
  attribute table) is an edge too.

Importing ``a.b.c`` runs ``a/__init__.py`` and ``a/b/__init__.py`` as well, but those implicit
edges are not counted: a package's ``__init__`` is a node only when it is imported explicitly.

Rules:

1. no import cycles (each cycle is reported as a path ``a -> b -> a``);
2. ``solvers`` never imports ``gearsim``;
3. only ``gearsim/cli/`` imports ``gearsim.cli``;
4. no ``matplotlib.use`` / ``pyplot.switch_backend`` outside ``gearsim/cli/``;
5. no string literal of the library (``gearsim/`` outside ``cli/``; docstrings included) names
   a CLI flag (``--something``): library messages name the argument, the CLI translates;
6. every ``plot_*`` function or method of the library accepts ``ax``;
7. every import of a ``gearsim``/``solvers`` module names one that exists (stale names left by
   the move to the new layout show up here even when they hide inside a function).
"""

from __future__ import annotations

import ast
import os
import re
from functools import lru_cache

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
PACKAGES = ("gearsim", "solvers")

#: ``--flag`` in library strings that are not CLI flags: (module, flag) -> reason. Keep short.
FLAG_ALLOWLIST: dict = {}

_FLAG = re.compile(r"(?<![\w-])--[a-z][a-z-]+")


# ------------------------------------------------------------------------- source & graph
@lru_cache(maxsize=None)
def _modules() -> dict:
    """``{module name: (path, is_package)}`` for every .py file of the packages."""
    out = {}
    for pkg in PACKAGES:
        for dirpath, dirnames, filenames in os.walk(os.path.join(ROOT, pkg)):
            dirnames[:] = sorted(d for d in dirnames if d != "__pycache__")
            for fn in sorted(filenames):
                if not fn.endswith(".py"):
                    continue
                path = os.path.join(dirpath, fn)
                parts = os.path.relpath(path, ROOT)[:-3].split(os.sep)
                is_pkg = parts[-1] == "__init__"
                if is_pkg:
                    parts = parts[:-1]
                out[".".join(parts)] = (path, is_pkg)
    return out


@lru_cache(maxsize=None)
def _tree(module: str) -> ast.Module:
    path = _modules()[module][0]
    with open(path, encoding="utf-8") as fh:
        return ast.parse(fh.read(), filename=path)


def _rel(module: str) -> str:
    return os.path.relpath(_modules()[module][0], ROOT)


def _internal(name: str) -> bool:
    return name.split(".")[0] in PACKAGES


def _resolve_relative(module: str, level: int, name: str | None) -> str:
    is_pkg = _modules()[module][1]
    base = module.split(".")
    if not is_pkg:
        base = base[:-1]
    if level > 1:
        base = base[: len(base) - (level - 1)]
    return ".".join(base + ([name] if name else []))


def _call_name(func: ast.expr) -> str:
    if isinstance(func, ast.Attribute):
        return func.attr
    if isinstance(func, ast.Name):
        return func.id
    return ""


@lru_cache(maxsize=None)
def _imports(module: str) -> tuple:
    """``((target, lineno), ...)``: every import of ``module`` (internal and external)."""
    mods = _modules()
    out = []
    dynamic = False
    tree = _tree(module)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = (_resolve_relative(module, node.level, node.module) if node.level
                    else node.module)
            for a in node.names:
                sub = f"{base}.{a.name}"
                out.append((sub if sub in mods else base, node.lineno))
        elif isinstance(node, ast.Call) and _call_name(node.func) in ("import_module",
                                                                      "__import__"):
            arg = node.args[0] if node.args else None
            if isinstance(arg, ast.Constant) and isinstance(arg.value, str):
                out.append((arg.value, node.lineno))
            elif (isinstance(arg, ast.JoinedStr) and arg.values
                  and isinstance(arg.values[0], ast.Constant) and "." in arg.values[0].value):
                prefix = arg.values[0].value
                if prefix.endswith("."):      # f"pkg.{name}": the package
                    out.append((prefix[:-1], node.lineno))
                else:                         # f"pkg.backend_{name}": the modules it can be
                    hits = [t for t in mods if t.startswith(prefix)]
                    out += [(t, node.lineno) for t in hits] or [(prefix.rsplit(".", 1)[0],
                                                                 node.lineno)]
            else:
                dynamic = True
    if dynamic:  # e.g. a lazy table {"load": ("gearsim.model", "load")}
        for node in ast.walk(tree):
            if (isinstance(node, ast.Constant) and isinstance(node.value, str)
                    and node.value in mods and node.value != module):
                out.append((node.value, node.lineno))
    return tuple(out)


@lru_cache(maxsize=None)
def _graph() -> dict:
    """``{module: {internal module it imports: first line}}``."""
    mods = _modules()
    graph = {}
    for m in mods:
        edges = {}
        for target, line in _imports(m):
            if target in mods and target != m:
                edges.setdefault(target, line)
        graph[m] = edges
    return graph


def _cycles(graph: dict) -> list:
    """One shortest cycle through each edge inside a strongly connected component, deduplicated
    (as paths ``[a, b, ..., a]``)."""
    index, low, on, stack, sccs, counter = {}, {}, set(), [], [], [0]

    def strong(v):  # Tarjan, iterative
        work = [(v, iter(sorted(graph[v])))]
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        while work:
            node, it = work[-1]
            for w in it:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on:
                    low[node] = min(low[node], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        w = stack.pop()
                        on.discard(w)
                        comp.append(w)
                        if w == node:
                            break
                    sccs.append(set(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)

    found, seen = [], set()
    for comp in sccs:
        if len(comp) < 2:
            continue
        for a in sorted(comp):
            for b in sorted(set(graph[a]) & comp):
                # shortest path b -> a inside the component, closing the edge a -> b
                prev, frontier = {b: None}, [b]
                while frontier and a not in prev:
                    nxt = []
                    for u in frontier:
                        for w in sorted(set(graph[u]) & comp):
                            if w not in prev:
                                prev[w] = u
                                nxt.append(w)
                    frontier = nxt
                path, u = [], a
                while u is not None:
                    path.append(u)
                    u = prev[u]
                cycle = [a] + path[::-1]          # a -> b -> ... -> a
                ring = cycle[:-1]
                k = ring.index(min(ring))
                key = tuple(ring[k:] + ring[:k])
                if key not in seen:
                    seen.add(key)
                    found.append(list(key) + [key[0]])
    return sorted(found, key=lambda c: (len(c), c))


def _describe(cycle: list) -> str:
    graph = _graph()
    hops = [f"{a} ({_rel(a)}:{graph[a][b]})" for a, b in zip(cycle, cycle[1:])]
    return " -> ".join(hops + [cycle[-1]])


def _library_modules():
    """gearsim modules outside the CLI package."""
    return [m for m in _modules() if m.split(".")[0] == "gearsim"
            and not (m == "gearsim.cli" or m.startswith("gearsim.cli."))]


def _docstring_nodes(tree: ast.Module) -> set:
    ids = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                ids.add(id(body[0].value))
    return ids


def _order(line: str):
    """Sort ``path:line: ...`` messages by path, then line number."""
    path, num, rest = (line.split(":", 2) + ["", ""])[:3]
    return (path, int(num) if num.strip().isdigit() else 0, rest)


# ---------------------------------------------------------------------------------- tests
def test_graph_sees_the_whole_tree():
    """The walk finds the layout's packages, and the graph holds function-level and dynamic
    imports (guards against a test that passes because it sees nothing)."""
    mods = _modules()
    for name in ("gearsim", "gearsim.case.loader", "gearsim.cli", "gearsim.cli.commands",
                 "gearsim.jobs.engine", "solvers"):
        assert name in mods, name
    assert len(mods) > 50
    # gearsim.cli imports its commands through importlib with an f-string
    assert "gearsim.cli.commands" in _graph()["gearsim.cli"]
    # gearsim/__init__ loads gearsim.model lazily through a name table
    assert "gearsim.model" in _graph()["gearsim"]


def test_cycle_finder_on_a_known_graph():
    graph = {"a": {"b": 1}, "b": {"c": 1, "a": 1}, "c": {"a": 1}, "d": {"a": 1}}
    assert _cycles(graph) == [["a", "b", "a"], ["a", "b", "c", "a"]]
    assert _cycles({"a": {"b": 1}, "b": {}}) == []


def test_no_import_cycles():
    """No cycles in the module graph of gearsim/ and solvers/, function-level imports included."""
    cycles = _cycles(_graph())
    assert not cycles, (f"{len(cycles)} import cycle(s):\n  "
                        + "\n  ".join(_describe(c) for c in cycles))


def test_solvers_never_import_gearsim():
    bad = [f"{_rel(m)}:{line} imports {t}" for m in _modules() if m.split(".")[0] == "solvers"
           for t, line in _imports(m) if t.split(".")[0] == "gearsim"]
    assert not bad, "solvers/ must not import gearsim:\n  " + "\n  ".join(bad)


def test_only_the_cli_imports_the_cli():
    bad = [f"{_rel(m)}:{line} imports {t}" for m in _library_modules()
           for t, line in _imports(m) if t == "gearsim.cli" or t.startswith("gearsim.cli.")]
    bad += [f"{_rel(m)}:{line} imports {t}" for m in _modules() if m.split(".")[0] == "solvers"
            for t, line in _imports(m) if t == "gearsim.cli" or t.startswith("gearsim.cli.")]
    assert not bad, "only gearsim/cli/ may import gearsim.cli:\n  " + "\n  ".join(bad)


def test_internal_imports_resolve():
    mods = _modules()
    bad = []
    for m in mods:
        for t, line in _imports(m):
            if _internal(t) and t not in mods:
                bad.append(f"{_rel(m)}:{line} imports {t}, which does not exist")
    assert not bad, "\n  ".join(["imports of missing modules:"] + bad)


def test_no_backend_switch_outside_the_cli():
    """``matplotlib.use`` (or ``pyplot.switch_backend``) changes a notebook's backend: only the
    CLI may choose one."""
    bad = []
    for m in _library_modules() + [m for m in _modules() if m.split(".")[0] == "solvers"]:
        tree = _tree(m)
        mpl_names = {"matplotlib"}
        use_names = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                mpl_names |= {a.asname or a.name for a in node.names if a.name == "matplotlib"}
            elif isinstance(node, ast.ImportFrom) and node.module == "matplotlib":
                use_names |= {a.asname or a.name for a in node.names if a.name == "use"}
        for node in ast.walk(tree):
            if not isinstance(node, ast.Call):
                continue
            f = node.func
            if (isinstance(f, ast.Attribute) and f.attr == "use" and isinstance(f.value, ast.Name)
                    and f.value.id in mpl_names) or \
                    (isinstance(f, ast.Name) and f.id in use_names) or \
                    (isinstance(f, ast.Attribute) and f.attr == "switch_backend"):
                bad.append(f"{_rel(m)}:{node.lineno}: {ast.unparse(node)}")
    assert not bad, ("backend switches outside gearsim/cli/:\n  "
                     + "\n  ".join(sorted(bad, key=_order)))


def test_library_strings_name_no_cli_flags():
    """Library messages (and docstrings) name the argument (``damping``), never the CLI flag
    (``--damping``); the CLI translates."""
    bad = []
    for m in _library_modules():
        tree = _tree(m)
        for node in ast.walk(tree):
            if isinstance(node, ast.Constant) and isinstance(node.value, str):
                for flag in sorted(set(_FLAG.findall(node.value))):
                    if (m, flag) not in FLAG_ALLOWLIST:
                        bad.append(f"{_rel(m)}:{node.lineno}: {flag}")
    assert not bad, (f"{len(bad)} CLI flag name(s) in library strings:\n  "
                     + "\n  ".join(sorted(bad, key=_order)))


def test_library_plot_functions_take_ax():
    """Every ``plot_*`` of the library draws on a given axes: it accepts ``ax``."""
    bad = []
    for m in _library_modules():
        for node in ast.walk(_tree(m)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and \
                    node.name.startswith("plot_"):
                a = node.args
                names = {x.arg for x in a.posonlyargs + a.args + a.kwonlyargs}
                if "ax" not in names:
                    bad.append(f"{_rel(m)}:{node.lineno}: {node.name}()")
    assert not bad, ("plot_* functions without an ax parameter:\n  "
                     + "\n  ".join(sorted(bad, key=_order)))
