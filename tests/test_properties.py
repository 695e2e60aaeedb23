"""Property tests (hypothesis): the world loader refuses every bad input with its one
documented error, and the planner keeps its invariants on random small mazes.

Settings come from the profiles registered in ``conftest.py``: ``ci`` (the default:
derandomized, no example database, so every run tries the same examples) and ``explore``
(``pytest --hypothesis-profile explore tests/test_properties.py``: many more, fresh
examples; use it to hunt for new failures).

The loader bugs these properties found (deep nesting, huge integers, line breaks in keys,
a byte-order mark) have tests of their own at the end of the loader section, and the
general properties now reach those inputs too.
"""

from __future__ import annotations

import json
import math
import tempfile
from collections import deque
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, event, given, settings
from hypothesis import strategies as st

from apf_robot import params as P
from apf_robot.errors import WorldError
from apf_robot.grid.baselines import run_random_walk
from apf_robot.grid.runner import run_waterflow
from apf_robot.maze.model import maze_model
from apf_robot.maze.world import load_world, parse_world
from apf_robot.method.field import potential
from apf_robot.runs import run_grid

# scale every test's example count with the loaded profile (ci: 100)
BASE = settings().max_examples
FAST = settings(max_examples=max(20, 2 * BASE), suppress_health_check=[HealthCheck.too_slow])
SLOW = settings(max_examples=max(10, BASE * 6 // 10), suppress_health_check=[HealthCheck.too_slow])

SOURCE = "w.toml"

# ------------------------------------------------------------------ TOML from values

# Inputs that once broke the loader (issue 11: deep nesting raised RecursionError, integers
# of more than 4300 digits a bare ValueError, a line break in a key split the message), now
# inside the general properties:
# Deeper values and longer integers are tested as text at the end of the loader section:
# hypothesis itself cannot print a generated value nested hundreds deep, and Python cannot
# turn an integer of more than 4300 digits into text for the generated document.
MAX_NESTING = 60
MAX_INT_DIGITS = 4300
LINE_BREAKS = "\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029"  # str.splitlines() splits on these
SAFE_KEY = st.text(st.characters(codec="utf-8"), min_size=1, max_size=12)


def toml_string(s: str) -> str:
    # a TOML basic string; json escapes quotes, backslashes and control characters (\uXXXX),
    # all of which TOML reads the same way
    return json.dumps(s, ensure_ascii=False)


def toml_key(k: str) -> str:
    bare = k and all(ch.isascii() and (ch.isalnum() or ch in "_-") for ch in k)
    return k if bare else toml_string(k)


def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return toml_string(v)
    if isinstance(v, Raw):
        return v.text
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{toml_key(k)} = {toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


class Raw:
    """TOML text written as is (dates, times, odd literals)."""

    def __init__(self, text: str):
        self.text = text

    def __repr__(self):
        return f"Raw({self.text!r})"


def huge_ints(max_digits: int = MAX_INT_DIGITS):
    return st.tuples(
        st.integers(1, 9),
        st.text("0123456789", min_size=15, max_size=max_digits - 1),
        st.booleans(),
    ).map(lambda t: (-1 if t[2] else 1) * int(str(t[0]) + t[1]))


scalars = st.one_of(
    st.integers(-(10**6), 10**6),
    st.integers(),
    huge_ints(),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0.0, -0.0, 1e308, -1e308, 5e-324, math.nan, math.inf, -math.inf]),
    st.booleans(),
    st.text(max_size=20),
    st.sampled_from(
        [Raw("1979-05-27"), Raw("1979-05-27T07:32:00Z"), Raw("07:32:00"), Raw("0x1F"), Raw("1_000")]
    ),
)
values = st.recursive(
    scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=4), st.dictionaries(SAFE_KEY, inner, max_size=3)
    ),
    max_leaves=12,
)


@st.composite
def deep(draw, max_depth: int = MAX_NESTING):
    """An array or inline table nested up to ``max_depth`` levels, the rest of the
    document kept valid."""
    depth = draw(st.integers(1, max_depth))
    leaf = draw(scalars)
    v = leaf
    for _ in range(depth):
        v = [v] if draw(st.booleans()) else {"a": v}
    return v


MAPS = (
    "#####\n#S.G#\n#####",
    "S.G",
    "#######\n#S.K..#\n###D###\n#....G#\n#######",
    "S....\n.###.\n....G",
)


def document(top: dict, tables: dict[str, dict]) -> str:
    lines = [f"{toml_key(k)} = {toml_value(v)}" for k, v in top.items()]
    for name, body in tables.items():
        lines.append(f"[{toml_key(name)}]")
        lines += [f"{toml_key(k)} = {toml_value(v)}" for k, v in body.items()]
    return "\n".join(lines) + "\n"


def assert_documented_error(err: WorldError, source: str = SOURCE) -> None:
    msg = str(err)
    assert msg.startswith(f"{source}: "), msg
    assert len(msg.splitlines()) == 1, msg  # one line
    assert len(msg) > len(source) + 5


def load_text(text: str, source: str = SOURCE):
    """``parse_world``; anything raised other than WorldError fails the test."""
    try:
        return parse_world(text, source=source)
    except WorldError as err:
        assert_documented_error(err, source)
        return None


# ------------------------------------------------------- an independent rule for values


def admissible(value, rule: P.Setting) -> bool:
    """Whether a world-file value is allowed, written from the README's rules (not from
    ``Setting.admits``): a number, not a bool; finite (``+inf`` only where the range is
    open to infinity and allows it); whole where the key wants a whole number; in range.
    A word-valued key (``[estimator] kind``) takes exactly one of its words."""
    if rule.choices:
        return isinstance(value, str) and value in rule.choices
    if isinstance(value, bool) or not isinstance(value, int | float):
        return False
    if isinstance(value, int) and abs(value) > 10**308:
        return False  # beyond any float: out of every (finite-bounded) range
    x = float(value)
    if math.isnan(x):
        return False
    if math.isinf(x):
        return rule.allow_inf and x > 0 and rule.hi == math.inf
    if rule.integer and x != math.floor(x):
        return False
    above = x > rule.lo if rule.lo_open else x >= rule.lo
    below = x < rule.hi if rule.hi_open else x <= rule.hi
    return above and below


def value_for(rule: P.Setting, clean: bool):
    """Values for a key: inside its range when ``clean``, else mostly near or inside it,
    and some of anything."""
    if rule.choices:
        words = st.sampled_from(rule.choices)
        return words if clean else st.one_of(words, edge_values(rule), values)
    lo, hi = rule.lo, rule.hi
    inside = (
        st.integers(math.ceil(lo), math.floor(min(hi, 1e6)))
        if rule.integer
        else st.floats(
            lo,
            min(hi, 1e300),
            exclude_min=rule.lo_open,
            exclude_max=rule.hi_open and hi < 1e300,
        )
    )
    if clean:
        return inside
    return st.one_of(inside, edge_values(rule), st.integers(-3, 1000), values)


def edge_values(rule: P.Setting):
    """The ends of a key's range and their nearest neighbours on either side."""
    if rule.choices:
        return st.sampled_from([*rule.choices, "", rule.choices[0].upper(), 0.0])
    lo, hi = rule.lo, rule.hi
    near = [lo, hi, -lo, 2 * hi, math.inf, -math.inf]
    for x in (lo, hi):
        near += [math.nextafter(x, -math.inf), math.nextafter(x, math.inf)]
    if rule.integer:
        near += [int(lo), int(hi), int(lo) - 1, int(hi) + 1, lo + 0.5, float(int(hi))]
    return st.sampled_from([x for x in near if not math.isnan(x)])


@st.composite
def parameter_tables(draw):
    """``(tables, expect_ok)``: random known tables with known and unknown keys, and
    whether every table and value is admissible by :func:`admissible`."""
    tables: dict[str, dict] = {}
    ok = True
    mode = draw(st.sampled_from(["clean", "one edge", "mixed"]))
    clean = mode != "mixed"
    for name in draw(st.lists(st.sampled_from(list(P.TABLES)), unique=True, max_size=4)):
        schema = P.settings(P.TABLES[name])
        keys = draw(st.lists(st.sampled_from(list(schema)), unique=True, max_size=4))
        body = {k: draw(value_for(schema[k][1], clean)) for k in keys}
        ok &= all(admissible(v, schema[k][1]) for k, v in body.items())
        if not clean and draw(st.integers(0, 4)) == 0:  # an unknown key: a typo or anything
            typo = draw(
                st.one_of(
                    st.sampled_from([k[:-1] or "x" for k in schema] + [k.upper() for k in schema]),
                    SAFE_KEY,
                )
            )
            if typo not in schema:
                body[typo] = draw(values)
                ok = False
        tables[name] = body
    if mode == "one edge":  # one key at or just beyond an end of its range, the rest fine
        name = draw(st.sampled_from(list(P.TABLES)))
        key, (_, rule) = draw(st.sampled_from(list(P.settings(P.TABLES[name]).items())))
        value = draw(edge_values(rule))
        tables.setdefault(name, {})[key] = value
        ok = all(
            admissible(v, P.settings(P.TABLES[t])[k][1])
            for t, b in tables.items()
            for k, v in b.items()
        )
    # the robot must fit in a cell, and stop deep enough in one for its state to change
    # (the cross-table rules of the README's world-file section)
    cont = {**P.defaults("continuous"), **tables.get("continuous", {})}
    rob = {**P.defaults("robot"), **tables.get("robot", {})}
    ctl = {**P.defaults("controller"), **tables.get("controller", {})}
    if ok:
        half = float(cont["cell_size"]) / 2
        hyst = float(cont["hysteresis"])
        ok = float(rob["radius"]) < half and hyst < half and hyst + float(ctl["tolerance"]) < half
    # the lidar's range is an interval; the estimator's kind and measurement go together
    lid = {**P.defaults("lidar"), **tables.get("lidar", {})}
    est = {**P.defaults("estimator"), **tables.get("estimator", {})}
    if ok:
        ok = float(lid["range_min_m"]) < float(lid["range_max_m"])
        ok = ok and P.estimator_problem(est["kind"], est["measurement"], "lidar" in tables) is None
    # an occupancy threshold outside the clamp could never be crossed
    know = {**P.defaults("knowledge"), **tables.get("knowledge", {})}
    if ok:
        ok = float(know["clamp_min"]) < float(know["occupied_thresh"]) < float(know["clamp_max"])
    # [team] sets how a team runs: these worlds have no [[robots]], so it is refused, not
    # ignored (maze/world.py)
    if "team" in tables:
        ok = False
    return tables, ok


# ---------------------------------------------------------------- loader properties


@FAST
@given(parameter_tables(), st.sampled_from(MAPS))
def test_parameter_tables_are_accepted_exactly_when_every_value_is_in_range(tabled, picture):
    tables, expect_ok = tabled
    text = document({"map": picture}, tables)
    world = load_text(text)
    event("accepted" if expect_ok else "refused")
    assert (world is not None) == expect_ok, text
    if world is not None:
        for name, body in tables.items():
            for key, value in body.items():
                given = value if isinstance(value, str) else float(value)
                assert world.params[name][key] == given  # read back as given


@FAST
@given(
    st.dictionaries(
        st.one_of(st.sampled_from(["name", "description", "map", *P.TABLES]), SAFE_KEY),
        st.one_of(values, deep(), st.sampled_from(MAPS)),
        max_size=5,
    ),
    st.dictionaries(
        st.one_of(st.sampled_from(list(P.TABLES)), SAFE_KEY),
        st.dictionaries(
            st.one_of(
                st.sampled_from([k for c in P.TABLES.values() for k in P.settings(c)]),
                SAFE_KEY,
            ),
            st.one_of(values, deep()),
            max_size=4,
        ),
        max_size=4,
    ),
)
def test_any_structured_world_loads_or_raises_one_world_error(top, tables):
    top.setdefault("map", MAPS[0])
    tables = {k: v for k, v in tables.items() if k not in top}  # no key defined twice
    load_text(document(top, tables))


@FAST
@given(st.text(max_size=300))
def test_any_text_loads_or_raises_one_world_error(text):
    load_text(text)


@FAST
@given(
    st.sampled_from([document({"map": m}, {"field": {"rho0": 2.5}}) for m in MAPS]),
    st.lists(
        st.tuples(
            st.integers(0, 10**6),
            st.integers(0, 3),
            st.text(st.characters(codec="utf-8", exclude_characters=LINE_BREAKS[1:]), max_size=3),
        ),
        min_size=1,
        max_size=4,
    ),
)
def test_a_valid_world_with_random_edits_loads_or_raises_one_world_error(text, edits):
    # insert / overwrite a few characters anywhere: control characters, NULs, quotes, ...
    for pos, cut, insert in edits:
        pos %= len(text) + 1
        text = text[:pos] + insert + text[pos + cut :]
    load_text(text)


@FAST
@given(
    st.sampled_from([b"", b"\xef\xbb\xbf", b"\xff\xfe", b"\x00"]),
    st.one_of(
        st.binary(max_size=200),
        st.sampled_from([m.encode() for m in MAPS]).map(lambda b: b'map = """\n' + b + b'\n"""\n'),
    ),
    st.binary(max_size=8),
)
def test_any_bytes_in_a_file_load_or_raise_one_world_error(prefix, body, suffix):
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "w.toml"
        path.write_bytes(prefix + body + suffix)
        try:
            load_world(path)
        except WorldError as err:
            assert_documented_error(err, str(path))


def test_the_loader_properties_see_valid_worlds_too():
    # the generators are not all refusals: the clean documents load
    for m in MAPS:
        assert load_text(document({"map": m}, {"field": {"rho0": 2.5}})) is not None


# -------------------------------- loader bugs found by these properties (issue 11), fixed

MAP = document({"map": MAPS[0]}, {})


@pytest.mark.parametrize("where", ["top", "table"])
@pytest.mark.parametrize("kind", ["array", "inline table"])
def test_nesting_1000_deep_raises_one_world_error(kind, where):
    v = "[" * 1000 + "]" * 1000 if kind == "array" else "{a=" * 1000 + "1" + "}" * 1000
    text = MAP + (f"x = {v}\n" if where == "top" else f"[field]\nrho0 = {v}\n")
    load_text(text)


@pytest.mark.parametrize("where", ["name", "[field] rho0", "[recovery] enabled"])
def test_an_integer_of_5000_digits_raises_one_world_error(where):
    big = "9" * 5000
    text = {
        "name": f"name = {big}\n" + MAP,
        "[field] rho0": MAP + f"[field]\nrho0 = {big}\n",
        "[recovery] enabled": MAP + f"[recovery]\nenabled = {big}\n",
    }[where]
    load_text(text)


@pytest.mark.parametrize(
    "text",
    [
        MAP + '"a\\nb" = 1\n',
        MAP + '[field]\n"rho\\n0" = 1\n',
        MAP + '["x\\ry"]\n',
        MAP + '[noise]\n"a\\u2028b" = 1\n',
    ],
    ids=["top-level key", "key in a table", "table name", "unicode line separator"],
)
def test_a_key_with_a_line_break_gives_a_one_line_message(text):
    load_text(text)


def test_a_byte_order_mark_is_named_in_the_message(tmp_path):
    path = tmp_path / "w.toml"
    path.write_bytes(b"\xef\xbb\xbf" + MAP.encode())
    try:
        load_world(path)  # reading past the mark would fix it too
    except WorldError as err:
        assert_documented_error(err, str(path))
        msg = str(err)[len(str(path)) :].lower()
        assert "bom" in msg or "byte order mark" in msg or "byte-order mark" in msg


# ================================================================ planner invariants


def bfs_reachable(passable: np.ndarray, origin: tuple[int, int]) -> set[tuple[int, int]]:
    rows, cols = passable.shape
    seen, queue = {origin}, deque([origin])
    while queue:
        r, c = queue.popleft()
        for nr, nc in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if 0 <= nr < rows and 0 <= nc < cols and passable[nr, nc] and (nr, nc) not in seen:
                seen.add((nr, nc))
                queue.append((nr, nc))
    return seen


MOVES = ((1, 0), (-1, 0), (0, 1), (0, -1))


def step(cell, goal, move, rows, cols):
    """One cell on from ``cell``: along ``move`` (staying put at the map's edge), or
    towards ``goal`` along the axis with the larger gap when ``move`` is None."""
    r, c = cell
    if move is None:
        dr, dc = goal[0] - r, goal[1] - c
        move = (int(np.sign(dr)), 0) if abs(dr) >= abs(dc) else (0, int(np.sign(dc)))
    nr, nc = r + move[0], c + move[1]
    return (nr, nc) if 0 <= nr < rows and 0 <= nc < cols else cell


@st.composite
def mazes(draw):
    """A map up to 12x12 with S and G, and sometimes K and doors, reachable by
    construction: a wandering path from S to G is carved through random walls, K is a
    cell on the way; doors go on walls and on the path after K (never on the way from S
    to K)."""
    rows, cols = draw(st.integers(1, 12)), draw(st.integers(1, 12))
    assume(rows * cols >= 3)
    density = draw(st.sampled_from([0, 30, 45, 60, 75]))
    cells = np.array(
        draw(st.lists(st.integers(0, 99), min_size=rows * cols, max_size=rows * cols))
    ).reshape(rows, cols)
    grid = np.where(cells < density, "#", ".").astype("<U1")
    start = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    goal = (draw(st.integers(0, rows - 1)), draw(st.integers(0, cols - 1)))
    assume(goal != start)
    # a path from S to G: each intention (i, n) takes n steps towards G (i < 5) or a
    # detour of n steps in one direction (i >= 5); when they run out it goes straight to G
    walk = [start]
    for i, n in draw(st.lists(st.tuples(st.integers(0, 9), st.integers(1, 6)), max_size=25)):
        for _ in range(n):
            walk.append(step(walk[-1], goal, MOVES[i % 4] if i >= 5 else None, rows, cols))
    while walk[-1] != goal:
        walk.append(step(walk[-1], goal, None, rows, cols))
    # dead-end spurs off the path: the pockets where water has to fill
    for k, move, n in draw(
        st.lists(
            st.tuples(st.integers(0, 10**6), st.sampled_from(MOVES), st.integers(1, 4)), max_size=4
        )
    ):
        cell = walk[k % len(walk)]
        for _ in range(n):
            cell = step(cell, goal, move, rows, cols)
            grid[cell] = "."
    j = len(walk) - 1
    key = None
    on_the_way = [i for i in range(1, j) if walk[i] not in (start, goal)]
    if on_the_way and draw(st.booleans()):
        key = walk[draw(st.sampled_from(on_the_way))]
    for cell in walk:
        grid[cell] = "."
    if key is not None:
        before_key = set(walk[: walk.index(key) + 1])
        doorable = [(r, c) for r in range(rows) for c in range(cols) if grid[r, c] == "#"]
        doorable += [x for x in walk if x not in before_key and x != goal]
        for cell in doorable:
            if draw(st.integers(0, 3)) == 0:
                grid[cell] = "D"
        grid[key] = "K"
    grid[start], grid[goal] = "S", "G"
    return "\n".join("".join(row) for row in grid), draw(planner_tables())


@st.composite
def cups(draw):
    """An open room with a cup of walls between S (left) and G (right), opening towards
    S: the agent walks in and must fill the cup to get out (the u_trap world, at random
    sizes). Sometimes a key lies anywhere, and some of the cup's back wall is a door."""
    rows, cols = draw(st.integers(5, 12)), draw(st.integers(6, 12))
    grid = np.full((rows, cols), ".", dtype="<U1")
    back = draw(st.integers(2, cols - 2))
    arm = draw(st.integers(1, back - 1))
    top = draw(st.integers(1, rows - 4))
    bottom = draw(st.integers(top + 2, rows - 2))
    grid[top : bottom + 1, back] = "#"
    grid[top, back - arm : back + 1] = grid[bottom, back - arm : back + 1] = "#"
    # both facing the cup's mouth, so that the way straight to G leads into it
    start = (draw(st.integers(top + 1, bottom - 1)), 0)
    goal = (draw(st.integers(top + 1, bottom - 1)), cols - 1)
    grid[start], grid[goal] = "S", "G"
    if draw(st.booleans()):
        free = [tuple(int(x) for x in rc) for rc in np.argwhere(grid == ".")]
        grid[draw(st.sampled_from(free))] = "K"
        for r in range(top + 1, bottom):
            if draw(st.booleans()):
                grid[r, back] = "D"
    return "\n".join("".join(row) for row in grid), draw(planner_tables())


@st.composite
def planner_tables(draw):
    return {
        "field": {"rho0": draw(st.sampled_from([0.5, 1.0, 2.0, 3.0, 4.5]))},
        "planner": {"fill_speed": draw(st.sampled_from([1.1, 1.5, 2.0, 3.0, 7.5]))},
        "rewards": {
            "goal": draw(st.sampled_from([0.5, 10.0, 250.0])),
            "obstacle": draw(st.sampled_from([-0.2, -1.0, -30.0])),
        },
    }


def decode(state: int, rows: int, cols: int) -> tuple[int, int, int]:
    """``(row, col, has_key)`` of a state, from the README's numbering."""
    plane, rc = divmod(int(state), rows * cols)
    return rc // cols, rc % cols, plane


class FieldWatch:
    """An observer that checks, decision by decision, that the field only rises (it is
    told the runner's Potentials: these fields stay within float64, so compared as floats)."""

    def __init__(self, field: np.ndarray):
        self.last = field.copy()
        self.decisions = self.raised = 0

    def decision(self, state, planned, raised, old, new, field):
        field = field.to_float()
        self.decisions += 1
        changed = np.flatnonzero(field != self.last)
        if raised:
            self.raised += 1
            assert new > old and field[state] == new
            assert changed.tolist() == [state]
        else:
            assert new == old and changed.size == 0
        assert (field >= self.last).all()
        self.last = field.copy()

    def trial_end(self, steps, outcome, collisions, raised, field):
        assert np.array_equal(field.to_float(), self.last)


@SLOW
@given(
    st.one_of(mazes(), cups()),
    st.integers(1, 3),
    st.integers(1, 400),
    st.integers(0, 2**32 - 1),
)
def test_random_mazes_keep_the_planners_invariants(maze, trials, max_steps, seed):
    picture, tables = maze
    world = load_text(document({"map": picture}, tables))
    assert world is not None, picture  # reachable by construction: the loader agrees
    grid = np.array([list(row) for row in picture.split("\n")])
    rows, cols = grid.shape
    has_key = "K" in picture
    goal_rc = tuple(int(x) for x in np.argwhere(grid == "G")[0])
    passable = grid != "#"
    assert goal_rc in bfs_reachable(passable, tuple(np.argwhere(grid == "S")[0]))

    model = maze_model(world)
    u = potential(model, tables["field"]["rho0"])
    v = tables["planner"]["fill_speed"]
    assert v > 1
    watch = FieldWatch(u)
    kw = dict(simulations=1, trials=trials, max_steps=max_steps, seed=seed, fill_speed=v)
    res = run_waterflow(model, u, record_paths=True, observer=watch, **kw)
    event(f"key: {has_key}; trials reaching the goal: {int(res.reached.sum())} of {trials}")
    event(f"local minima raised: {'some' if res.raised.sum() else 'none'}")

    # a raised potential never goes down (checked per decision by the observer)
    assert watch.decisions == res.decisions == res.steps.sum()
    assert watch.raised == res.raised.sum()
    assert (res.fields[0] >= u).all()
    assert (res.fields[0] > u).sum() <= res.raised.sum()

    # every trial ends within its step limit, at the goal or at the limit
    assert (res.steps >= 1).all() and (res.steps <= max_steps).all()
    assert (res.steps[~res.reached] == max_steps).all()
    for t, path in enumerate(res.paths[0]):
        assert len(path) == res.steps[0, t] + 1
        cells = [decode(s, rows, cols) for s in path]
        at_goal = [(r, c) == goal_rc and k == int(has_key) for r, c, k in cells]
        assert at_goal[-1] == res.reached[0, t] and not any(at_goal[:-1])
        # the agent never enters an obstacle, moves one cell at a time, holds the key from
        # the moment it enters the key cell and never loses it
        for (r0, c0, k0), (r1, c1, k1) in zip(cells[:-1], cells[1:], strict=True):
            assert abs(r1 - r0) + abs(c1 - c0) == 1
            assert grid[r1, c1] != "#"
            assert grid[r1, c1] != "D" or k1 == 1
            assert k1 == int(k0 == 1 or grid[r1, c1] == "K")
        assert cells[0][:2] == tuple(np.argwhere(grid == "S")[0]) and cells[0][2] == 0
    assert (res.collisions == 0).all()

    # the same seed gives the same run, through the public API as through the runner,
    # and in a batch as alone
    for again in (
        run_grid(world, trials=trials, seed=seed, max_steps=max_steps, record_paths=True).result,
        run_waterflow(model, u, record_paths=True, **kw),
        run_waterflow(model, u, record_paths=True, **{**kw, "simulations": 3}),
    ):
        for name in ("steps", "reached", "raised", "collisions"):
            assert np.array_equal(getattr(again, name)[:1], getattr(res, name)), name
        assert np.array_equal(again.fields[:1], res.fields)
        for p, q in zip(again.paths[0], res.paths[0], strict=True):
            assert np.array_equal(p, q)


@SLOW
@given(st.one_of(mazes(), cups()), st.integers(1, 300), st.integers(0, 2**32 - 1))
def test_random_walks_stay_on_free_cells_within_their_limit(maze, max_steps, seed):
    picture, tables = maze
    world = load_text(document({"map": picture}, tables))
    grid = np.array([list(row) for row in picture.split("\n")])
    rows, cols = grid.shape
    model = maze_model(world)
    a, b = (
        run_random_walk(
            model, simulations=2, trials=2, max_steps=max_steps, seed=seed, record_paths=True
        )
        for _ in range(2)
    )
    assert np.array_equal(a.steps, b.steps) and np.array_equal(a.collisions, b.collisions)
    assert (a.steps <= max_steps).all() and (a.steps[~a.reached] == max_steps).all()
    for sim in range(2):
        for t, path in enumerate(a.paths[sim]):
            assert np.array_equal(path, b.paths[sim][t])
            cells = [decode(s, rows, cols) for s in path]
            stays = 0
            for (r0, c0, k0), (r1, c1, k1) in zip(cells[:-1], cells[1:], strict=True):
                assert abs(r1 - r0) + abs(c1 - c0) <= 1
                assert grid[r1, c1] != "#" and (grid[r1, c1] != "D" or k1 == 1)
                assert k1 == int(k0 == 1 or grid[r1, c1] == "K")
                stays += (r0, c0) == (r1, c1)
            assert stays == a.collisions[sim, t]  # a blocked move stays put and is a hit
