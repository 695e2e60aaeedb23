"""Every example in the documentation runs, and says what it prints.

The conventions (also in docs/development.md):

- a ```` ```pycon ```` block is a doctest; a page's blocks run in order, sharing one namespace;
- a ```` ```console ```` block's lines that start with ``$ `` are commands, run from a fresh
  temporary folder in which ``worlds/`` and ``scripts/`` are the repository's; ``apf-robot``
  is ``python -m apf_robot`` and ``python`` this interpreter. Each must exit 0, and each line
  shown under a command (its expected output) must appear in what it prints. ``pip install``
  lines are set-up, which the test environment has already done;
- a block preceded by ``<!-- not run: REASON -->`` is left out (long benchmarks and figure
  regenerations, whose reason names the time they take).
"""

from __future__ import annotations

import doctest
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = sorted(
    p for p in (ROOT / "docs").rglob("*.md") if "generated" not in p.relative_to(ROOT).parts
) + [ROOT / "README.md"]
FENCE = re.compile(
    r"(<!-- not run:[^\n]*-->\s*\n)?^```(pycon|console)[^\n]*\n(.*?)^```", re.S | re.M
)


def blocks(page: Path, kind: str) -> list[str]:
    """The ``kind`` blocks of ``page`` that are to run, in order."""
    return [
        body
        for skip, k, body in FENCE.findall(page.read_text(encoding="utf-8"))
        if k == kind and not skip
    ]


def name(page: Path) -> str:
    return str(page.relative_to(ROOT))


@pytest.mark.parametrize("page", [p for p in PAGES if blocks(p, "pycon")], ids=name)
def test_python_examples_print_what_the_page_says(page: Path) -> None:
    text = "\n".join(blocks(page, "pycon"))
    test = doctest.DocTestParser().get_doctest(text, {}, name(page), str(page), 0)
    assert test.examples
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    runner.run(test)
    assert runner.failures == 0, f"{runner.failures} example(s) of {name(page)} failed"


def console_cases() -> list[tuple[Path, int, str]]:
    return [
        (page, i, body)
        for page in PAGES
        for i, body in enumerate(blocks(page, "console"))
        if any(line.startswith("$ ") for line in body.splitlines())
    ]


def commands(body: str) -> list[tuple[str, list[str]]]:
    """``(command, expected output lines)`` for each ``$ `` line of a console block."""
    out: list[tuple[str, list[str]]] = []
    for line in body.splitlines():
        if line.startswith("$ "):
            out.append((line[2:].strip(), []))
        elif out and line.strip():
            out[-1][1].append(line.strip())
    return out


def argv(command: str) -> list[str]:
    words = shlex.split(command, comments=True)
    if words[0] == "apf-robot":
        return [sys.executable, "-m", "apf_robot", *words[1:]]
    if words[0] == "python":
        return [sys.executable, *words[1:]]
    return words


@pytest.mark.slow
@pytest.mark.parametrize(
    "page,index,body",
    console_cases(),
    ids=[f"{name(p)}#{i}" for p, i, _ in console_cases()],
)
def test_shell_examples_run_and_print_what_the_page_says(
    page: Path, index: int, body: str, tmp_path: Path
) -> None:
    for folder in ("worlds", "scripts"):
        (tmp_path / folder).symlink_to(ROOT / folder)
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    for command, expected in commands(body):
        if command.startswith("pip install"):
            continue
        r = subprocess.run(
            argv(command), cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300
        )
        assert r.returncode == 0, f"{name(page)}: `{command}` exited {r.returncode}: {r.stderr}"
        for line in expected:
            assert line in r.stdout, f"{name(page)}: `{command}` did not print {line!r}"


def test_the_conventions_find_the_examples() -> None:
    """The collector itself: a page with each kind of block, and a skipped one."""
    page = ROOT / "docs" / "python-api.md"
    assert len(blocks(page, "pycon")) >= 2
    sample = "```console\n$ apf-robot info u_trap\nu_trap\n```\n"
    assert commands(FENCE.findall(sample)[0][2]) == [("apf-robot info u_trap", ["u_trap"])]
    skipped = "<!-- not run: 20 minutes -->\n```console\n$ apf-robot study key_door\n```\n"
    assert FENCE.findall(skipped)[0][0]


def test_the_recordings_page_lists_the_entities_the_code_lists(tmp_path: Path) -> None:
    """docs/recordings.md's entity table is `apf_robot.files.entities`' own, and the
    regeneration command rewrites a stale one to it."""
    from apf_robot.files.entities import entities_table_markdown, main

    page = (ROOT / "docs" / "recordings.md").read_text()
    block = re.findall(r"<!-- entities -->\n(.*?)\n<!-- /entities -->", page, re.S)
    assert block == [entities_table_markdown()]
    assert "| `world/robot/particles` |" in block[0] and "| `stats/speed_clips` |" in block[0]
    stale = tmp_path / "recordings.md"
    stale.write_text(page.replace("| `world/heading` |", "| `world/old_heading` |"))
    assert main(["--write", str(stale)]) == 0
    assert stale.read_text() == page
    bare = tmp_path / "bare.md"
    bare.write_text("# no block\n")
    assert main(["--write", str(bare)]) == 2
