"""The docstrings are the API reference (mkdocstrings, ``docstring_style: google``): they must
render there as written.

- no reST role (``:class:`World```, ``:func:`x```): Markdown shows it as literal text; a
  cross-reference is ``[`World`][apf_robot.maze.world.World]`` (mkdocs-autorefs; a target
  that the reference does not render fails ``mkdocs build --strict``), or a backticked name;
- every function exported by the package root documents every parameter of its signature in
  an ``Args:`` section, says what it returns (``Returns:``) and what it raises (``Raises:``),
  and every public dataclass documents its fields in ``Attributes:`` (the reference renders
  these sections as tables).
"""

from __future__ import annotations

import ast
import dataclasses
import inspect
import re
from pathlib import Path

import pytest

import apf_robot

PACKAGE = Path(apf_robot.__file__).resolve().parent
ROLE = re.compile(r":(?:py:)?(?:class|func|data|mod|meth|attr|exc|obj|ref|const|term):`")
SECTION = re.compile(r"^(\w[\w ]*):\s*$")


def docstrings() -> list[tuple[str, int, str]]:
    """Every module, class and function docstring of the package: (file, line, text)."""
    out = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
                text = ast.get_docstring(node, clean=False)
                if text:
                    line = node.body[0].lineno if node.body else 1
                    out.append((str(path.relative_to(PACKAGE.parent)), line, text))
    return out


def sections(doc: str) -> dict[str, list[str]]:
    """A Google-style docstring's sections: title -> the names its entries document (for
    ``Args:`` and ``Attributes:``, the text before each entry's colon; ``*args`` and
    ``**kwargs`` keep their stars)."""
    lines = inspect.cleandoc(doc).splitlines()
    out: dict[str, list[str]] = {}
    title = None
    indent = None
    for line in lines:
        m = SECTION.match(line)
        if m and m.group(1) in ("Args", "Arguments", "Returns", "Raises", "Attributes", "Yields"):
            title = m.group(1)
            out[title] = []
            indent = None
            continue
        if title is None or not line.strip():
            continue
        if not line.startswith(" "):  # back to prose
            title = None
            continue
        here = len(line) - len(line.lstrip())
        if indent is None:
            indent = here
        if here == indent:
            name = line.strip().split(":", 1)[0].split(" (", 1)[0]
            out[title].append(name)
    return out


def test_the_section_reader_reads_what_it_is_meant_to():
    doc = """Summary.

    Args:
        world: a world, or its name.
        seed: the run's seed; a long
            description goes on, indented.
        **overrides: by key name.

    Returns:
        The run.

    Raises:
        InputError: a bad argument.
    """
    got = sections(doc)
    assert got["Args"] == ["world", "seed", "**overrides"]
    assert got["Raises"] == ["InputError"]
    assert "Returns" in got


def test_no_docstring_holds_a_rest_role():
    found = [
        f"{file}:{line}: {m.group(0)}"
        for file, line, text in docstrings()
        for m in ROLE.finditer(text)
    ]
    assert not found, "reST roles (use [`name`][apf_robot.path] or `name`):\n" + "\n".join(found)


def test_the_role_check_sees_a_role():
    # the scan itself: a role in a docstring is found (so the test above can fail)
    tree = ast.parse('def f():\n    """See :class:`World` and :func:`~a.b`."""\n')
    text = ast.get_docstring(tree.body[0])
    assert len(ROLE.findall(text or "")) == 2


def public() -> list[tuple[str, object]]:
    """The objects the package root exports (the lazy ones need their extras)."""
    out = []
    for name in apf_robot.__all__:
        try:
            out.append((name, getattr(apf_robot, name)))
        except ImportError:  # from_gymnasium & co. without gymnasium or minigrid
            pass
    return out


def documented_parameters(fn: object) -> tuple[list[str], list[str]]:
    """(the signature's parameters, the names its ``Args:`` section documents)."""
    params = []
    for p in inspect.signature(fn).parameters.values():  # type: ignore[arg-type]
        if p.name in ("self", "cls"):
            continue
        stars = {p.VAR_POSITIONAL: "*", p.VAR_KEYWORD: "**"}.get(p.kind, "")
        params.append(stars + p.name)
    doc = inspect.getdoc(fn) or ""
    return params, sections(doc).get("Args", [])


FUNCTIONS = [(n, o) for n, o in public() if inspect.isfunction(o)]
# functions that raise nothing of their own would be listed here (said in their Returns, no
# Raises section); today every exported function refuses a bad argument
RAISE_NOTHING: set[str] = set()
CLASSES = [(n, o) for n, o in public() if inspect.isclass(o) and not issubclass(o, Exception)]


@pytest.mark.parametrize("name,fn", FUNCTIONS, ids=[n for n, _ in FUNCTIONS])
def test_every_exported_function_documents_its_parameters_return_and_errors(name, fn):
    params, documented = documented_parameters(fn)
    assert documented == params, f"{name}: Args {documented} but the signature has {params}"
    got = sections(inspect.getdoc(fn) or "")
    assert "Returns" in got, f"{name}: no Returns section"
    if name in RAISE_NOTHING:
        assert "Raises" not in got and "raises nothing" in (inspect.getdoc(fn) or "")
    else:
        assert got.get("Raises"), f"{name}: no Raises section"


def test_run_grid_and_run_robot_are_among_them():
    names = [n for n, _ in FUNCTIONS]
    for name in ("run_grid", "run_robot", "compare", "potential", "load_world"):
        assert name in names


@pytest.mark.parametrize("name,cls", CLASSES, ids=[n for n, _ in CLASSES])
def test_every_exported_class_documents_its_fields_or_constructor(name, cls):
    doc = inspect.getdoc(cls) or ""
    if dataclasses.is_dataclass(cls):
        fields = [f.name for f in dataclasses.fields(cls) if not f.name.startswith("_")]
        documented = sections(doc).get("Attributes", [])
        assert sorted(documented) == sorted(fields), (
            f"{name}: Attributes {documented} but the fields are {fields}"
        )
    else:
        params, documented = documented_parameters(cls)
        documented = documented or sections(inspect.getdoc(cls.__init__) or "").get("Args", [])
        assert documented == params, f"{name}: Args {documented} but the signature has {params}"


def test_the_parameter_check_sees_an_undocumented_parameter():
    def f(a: int, b: int, **kw: int) -> int:
        """Sum.

        Args:
            a: one.
            **kw: more.

        Returns:
            The sum.
        """
        return a + b

    params, documented = documented_parameters(f)
    assert params == ["a", "b", "**kw"] and documented == ["a", "**kw"]
