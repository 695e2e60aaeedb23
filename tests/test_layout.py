"""The package's layout: no import circle (module-level or inside a function), and every
exception class in ``apf_robot/errors.py``.

The graph is read from the source with ``ast``, not from ``sys.modules``, so an import
inside a function that no test happens to call counts too.
"""

from __future__ import annotations

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "apf_robot"


def module_files(root: Path = PACKAGE) -> dict[str, Path]:
    """Every module of the package by dotted name (a package by its ``__init__.py``)."""
    found = {}
    for path in root.rglob("*.py"):
        parts = list(path.relative_to(root.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        found[".".join(parts)] = path
    return found


def import_graph(files: dict[str, Path]) -> dict[str, set[str]]:
    """Module -> the package's modules it imports, anywhere in its source (a function's
    body, ``if TYPE_CHECKING:`` included). ``from a.b import c`` is an edge to ``a.b.c``
    when that is a module, else to ``a.b``. Importing ``a.b`` also runs ``a/__init__.py``,
    but that is no edge here: a package's ``__init__`` importing its own modules would
    otherwise make every module a circle."""
    graph: dict[str, set[str]] = {name: set() for name in files}
    for name, path in files.items():
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                graph[name].update(a.name for a in node.names if a.name in files)
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:  # a relative import: from .x import y
                    up = package.split(".")[: len(package.split(".")) - node.level + 1]
                    base = ".".join(up + ([base] if base else []))
                for alias in node.names:
                    target = f"{base}.{alias.name}"
                    if target in files:
                        graph[name].add(target)
                    elif base in files:
                        graph[name].add(base)
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected groups of more than one module (or a module importing
    itself): each is at least one circle. Tarjan's algorithm, iterative."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            v, children = work[-1]
            for w in children:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on_stack.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                    break
                if w in on_stack:
                    low[v] = min(low[v], index[w])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[v])
                if low[v] == index[v]:
                    group = []
                    while True:
                        w = stack.pop()
                        on_stack.discard(w)
                        group.append(w)
                        if w == v:
                            break
                    if len(group) > 1 or v in graph[v]:
                        found.append(sorted(group))
    return found


def test_the_cycle_finder_finds_a_circle_and_only_a_circle():
    # hand-made graphs: a -> b -> c -> a is one circle; d -> a hangs off it; e imports itself
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": {"e"}, "f": set()}
    assert sorted(cycles(graph)) == [["a", "b", "c"], ["e"]]
    assert cycles({"a": {"b"}, "b": {"c"}, "c": set()}) == []


def test_the_graph_sees_imports_inside_functions(tmp_path):
    pkg = tmp_path / "pkg"
    (pkg / "sub").mkdir(parents=True)
    (pkg / "__init__.py").write_text("")
    (pkg / "sub" / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from pkg.sub import b\n")
    (pkg / "sub" / "b.py").write_text("def f():\n    from ..a import x\n    import pkg.c\n")
    (pkg / "c.py").write_text("")
    graph = import_graph(module_files(pkg))
    assert graph["pkg.a"] == {"pkg.sub.b"}
    assert graph["pkg.sub.b"] == {"pkg.a", "pkg.c"}
    assert cycles(graph) == [["pkg.a", "pkg.sub.b"]]


def test_no_import_circle_in_the_package():
    files = module_files()
    assert "apf_robot.errors" in files and "apf_robot.maze.world" in files  # the right tree
    graph = import_graph(files)
    assert sum(len(v) for v in graph.values()) > 100  # the package's imports were read
    assert cycles(graph) == []


def _is_exception(base: ast.expr) -> bool:
    name = base.attr if isinstance(base, ast.Attribute) else getattr(base, "id", "")
    return name.endswith(("Error", "Exception", "Fault", "Interrupt", "Exit")) or name in (
        "Terminated",
        "Warning",
    )


def exception_classes(files: dict[str, Path]) -> dict[str, list[str]]:
    """Module -> the classes it defines (anywhere) whose base is named like an exception."""
    found: dict[str, list[str]] = {}
    for name, path in files.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.ClassDef) and any(_is_exception(b) for b in node.bases):
                found.setdefault(name, []).append(node.name)
    return found


def test_every_exception_class_is_in_errors():
    found = exception_classes(module_files())
    assert {m for m in found if m != "apf_robot.errors"} == set()
    import apf_robot.errors as errors

    # and errors.py holds nothing but exception classes (and the two names they need)
    own = {
        name
        for name, value in vars(errors).items()
        if getattr(value, "__module__", None) == "apf_robot.errors"
    }
    assert own == set(found["apf_robot.errors"])
    assert all(issubclass(getattr(errors, name), BaseException) for name in own)


def test_the_method_reaches_no_further_into_the_package_than_errors_and_params():
    # method/ knows nothing of mazes, robots or files: what it imports from the package
    # outside method/, followed through, is errors.py and params.py and what they import,
    # none of which imports anything but the standard library
    graph = import_graph(module_files())
    seen, todo = set(), [m for m in graph if m.startswith("apf_robot.method.")]
    while todo:
        for dep in graph.get(todo.pop(), ()):
            if dep.startswith("apf_robot") and dep not in seen:
                seen.add(dep)
                todo.append(dep)
    outside = {m for m in seen if not m.startswith("apf_robot.method")} - {"apf_robot"}
    assert outside == {"apf_robot.errors", "apf_robot.messages", "apf_robot.params"}


def test_the_package_holds_no_compiled_binary():
    """The wheel is pure Python (py3-none-any, issue 23): a compiled extension in the
    package tree (the old ahead-of-time build's ``_aot_*.so`` came back in a merge) would
    ship in it, built for one platform, and nothing imports it."""
    binary = [
        str(f.relative_to(PACKAGE))
        for f in PACKAGE.rglob("*")
        if f.suffix in (".so", ".pyd", ".dylib", ".dll") and "__pycache__" not in f.parts
    ]
    assert binary == []
