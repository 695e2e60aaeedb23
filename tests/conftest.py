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


try:  # hypothesis profiles for tests/test_properties.py (hypothesis is in the test extra)
    from hypothesis import settings
except ImportError:  # pragma: no cover
    pass
else:
    # ci: the same examples on every run and machine (no database, derandomized), no
    # deadline (the machine is shared and noisy); explore: many fresh examples, by hand:
    #   pytest --hypothesis-profile explore tests/test_properties.py
    settings.register_profile(
        "ci", max_examples=100, derandomize=True, database=None, deadline=None, print_blob=True
    )
    settings.register_profile("explore", max_examples=2000, deadline=None, print_blob=True)
    settings.load_profile("ci")
