import textwrap
from pathlib import Path

import pytest


@pytest.fixture
def make_world(tmp_path: Path):
    """Write a world file from a map picture (and extra TOML) and return its path."""

    def make(picture: str, extra: str = "", name: str = "w") -> Path:
        path = tmp_path / f"{name}.toml"
        body = textwrap.dedent(picture).strip("\n")
        path.write_text(f'map = """\n{body}\n"""\n{textwrap.dedent(extra)}')
        return path

    return make
