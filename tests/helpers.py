"""Small helpers shared by the tests."""

import os
import stat
import textwrap
from pathlib import Path

from apf_robot.maze.world import parse_world


def world_from(picture: str, extra: str = ""):
    body = textwrap.dedent(picture).strip("\n")
    return parse_world(f'map = """\n{body}\n"""\n{textwrap.dedent(extra)}', source="test")


# the smallest valid world file (S beside G), for tests that need any world
OK = '''map = """
#####
#S.G#
#####
"""
'''


def listing(folder: Path) -> dict:
    """Every entry under ``folder`` with its kind, size and modification time: compared
    before and after a refused command, it shows nothing was written or touched."""
    out = {}
    for p in sorted(folder.rglob("*")):
        st = os.lstat(p)
        out[str(p.relative_to(folder))] = (stat.S_IFMT(st.st_mode), st.st_size, st.st_mtime_ns)
    return out
