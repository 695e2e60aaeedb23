"""MiniGrid's own MDP (``from_minigrid(env, actions="minigrid")``): its transitions are
MiniGrid's (checked against stepping real envs), and the method's settled replay takes
MiniGrid's breadth-first optimum, found here by stepping MiniGrid itself."""

from collections import deque

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("minigrid")

from apf_robot import run_grid  # noqa: E402
from apf_robot.gym.minigrid import from_minigrid, minigrid_replay  # noqa: E402

# MiniGrid's actions but done (which does nothing): left, right, forward, pickup, drop, toggle
ALL_ACTIONS = (0, 1, 2, 3, 4, 5)


class Snapshots:
    """A MiniGrid env whose state can be read and written: the agent's cell, direction and
    load, every door's flags and every key's and ball's cell. Its transitions are MiniGrid's
    own ``step``; only the observation it renders after each step is skipped (it does not
    change the state)."""

    def __init__(self, env_id: str, seed: int):
        self.env = gymnasium.make(env_id)
        self.env.reset(seed=seed)
        u = self.u = self.env.unwrapped
        u.gen_obs = lambda: None
        grid = [(x, y, u.grid.get(x, y)) for x in range(u.width) for y in range(u.height)]
        self.doors = [o for _, _, o in grid if o is not None and o.type == "door"]
        self.items = [o for _, _, o in grid if o is not None and o.type in ("key", "ball")]

    def read(self):
        u = self.u
        where = {}
        for x in range(u.width):
            for y in range(u.height):
                o = u.grid.get(x, y)
                if o is not None:
                    where[id(o)] = (x, y)
        items = tuple(
            None if o is u.carrying else where[id(o)] for o in self.items
        )  # None: carried
        doors = tuple((d.is_open, d.is_locked) for d in self.doors)
        return (tuple(int(v) for v in u.agent_pos), int(u.agent_dir), items, doors)

    def write(self, state):
        u = self.u
        pos, d, items, doors = state
        for o in self.items:
            if o is not u.carrying:
                x, y = self.read_cell(o)
                u.grid.set(x, y, None)
        u.carrying = None
        for o, cell in zip(self.items, items, strict=True):
            if cell is None:
                u.carrying = o
            else:
                u.grid.set(cell[0], cell[1], o)
        for door, (is_open, is_locked) in zip(self.doors, doors, strict=True):
            door.is_open, door.is_locked = is_open, is_locked
        u.agent_pos, u.agent_dir, u.step_count = pos, d, 0

    def read_cell(self, obj):
        u = self.u
        for x in range(u.width):
            for y in range(u.height):
                if u.grid.get(x, y) is obj:
                    return x, y
        raise AssertionError("object not on the grid")

    def step(self, state, action):
        self.write(state)
        _, reward, terminated, _, _ = self.u.step(action)  # the unwrapped env: no checker
        return self.read(), float(reward), bool(terminated)


def minigrid_optimum(env_id: str, seed: int) -> int:
    """Fewest MiniGrid actions to a positive reward, breadth-first over MiniGrid's state,
    every transition a step of MiniGrid itself (every action but done)."""
    env = Snapshots(env_id, seed)
    start = env.read()
    seen = {start}
    frontier = [start]
    depth = 0
    while frontier:
        depth += 1
        found = []
        for s in frontier:
            for a in ALL_ACTIONS:
                t, reward, terminated = env.step(s, a)
                if terminated:
                    if reward > 0:
                        return depth
                    continue  # lava: the episode is over
                if t not in seen:
                    seen.add(t)
                    found.append(t)
        frontier = found
    raise AssertionError("the goal cannot be reached")


def as_sets(u, pos, d, items, doors):
    """A MiniGrid state in a form both sides can be compared in, whatever their orders:
    ``(pos, dir, {(kind, color, cell or None)}, {(x, y, open, locked)})``."""
    return (tuple(pos), d, frozenset(items), frozenset(doors))


def env_state(u):
    items, doors = [], []
    for x in range(u.width):
        for y in range(u.height):
            o = u.grid.get(x, y)
            if o is not None and o.type in ("key", "ball"):
                items.append((o.type, o.color, (x, y)))
            if o is not None and o.type == "door":
                doors.append((x, y, o.is_open, o.is_locked))
    if u.carrying is not None:
        items.append((u.carrying.type, u.carrying.color, None))
    return as_sets(u, (int(u.agent_pos[0]), int(u.agent_pos[1])), int(u.agent_dir), items, doors)


def model_state(lay, s):
    x, y, d, cells, doors = s
    items = [
        (kind, color, None if c == -1 else (c % lay.width, c // lay.width))
        for (kind, color), c in zip(lay.items, cells, strict=True)
    ]
    flags = [
        (dx, dy, v == 0, v == 2) for (dx, dy, _), v in zip(lay.doors, doors, strict=True)
    ]  # MiniGrid's door encoding: 0 open, 1 closed, 2 locked
    return as_sets(None, (x, y), d, items, flags)


NAMES = {0: "left", 1: "right", 2: "forward", 3: "pickup", 4: "drop", 5: "toggle"}


@pytest.mark.parametrize(
    "env_id",
    [
        "MiniGrid-DoorKey-5x5-v0",
        "MiniGrid-KeyCorridorS3R1-v0",
        "MiniGrid-Unlock-v0",
        "MiniGrid-LavaGapS5-v0",
        "MiniGrid-MultiRoom-N2-S4-v0",
    ],
)
def test_the_transitions_are_minigrids_on_random_action_sequences(env_id):
    from apf_robot.gym.minigrid_mdp import TERMINAL, read_layout, step

    rng = np.random.default_rng(0)
    changed = {a: 0 for a in ("pickup", "drop", "toggle")}
    ends = 0
    for seed in range(4):
        env = gymnasium.make(env_id)
        env.reset(seed=seed)
        lay = read_layout(env)
        s = lay.start
        u = env.unwrapped
        assert model_state(lay, s) == env_state(u)
        for _ in range(400):
            # a walk biased to do things: pickups, drops and toggles as often as turns
            a = int(rng.choice(ALL_ACTIONS, p=[0.15, 0.15, 0.25, 0.15, 0.15, 0.15]))
            t = step(lay, s, NAMES[a])
            _, reward, terminated, truncated, _ = env.step(a)
            if terminated:
                ends += 1
                pos = (int(u.agent_pos[0]), int(u.agent_pos[1]))
                if reward > 0:
                    assert t == TERMINAL
                else:  # lava
                    assert t == -2 - (pos[1] * lay.width + pos[0])
                break
            assert isinstance(t, tuple), (a, t)
            assert model_state(lay, t) == env_state(u), (NAMES[a], s, t)
            if NAMES[a] in changed and t != s:
                changed[NAMES[a]] += 1
            s = t
            if truncated:
                break
    # the walks did exercise what they check
    need = {
        "DoorKey": ("pickup", "drop", "toggle"),
        "KeyCorridor": ("pickup", "drop", "toggle"),
        "Unlock": ("pickup", "drop"),  # its door's toggle ends the episode (counted in ends)
        "LavaGap": (),
        "MultiRoom": ("toggle",),
    }[env_id.split("-")[1].rstrip("0123456789S").split("S")[0]]
    assert all(changed[a] > 0 for a in need), changed
    if "Lava" in env_id:
        assert ends > 0
    # and the end: a shortest path of the model's, played in MiniGrid, state by state
    env = gymnasium.make(env_id)
    env.reset(seed=0)
    lay = read_layout(env)
    model = from_minigrid(env, actions="minigrid")
    path = shortest_path(model)
    for here, there in zip(path[:-1], path[1:], strict=True):
        a = int(np.flatnonzero(model.next_state[here] == there)[0])
        _, reward, terminated, _, _ = env.step(model.minigrid_actions[a])
        if model.terminal[there]:
            assert terminated and reward > 0
        else:
            assert not terminated
            assert model_state(lay, model.states[there]) == env_state(env.unwrapped)


def shortest_path(model):
    """A shortest path of states from the start to a terminal state, breadth-first over the
    model's table."""
    parent = {model.start: None}
    queue = deque([model.start])
    while queue:
        s = queue.popleft()
        if model.terminal[s]:
            path = [s]
            while parent[path[-1]] is not None:
                path.append(parent[path[-1]])
            return path[::-1]
        for t in model.next_state[s][~model.blocked[s]].tolist():
            if t not in parent and not model.failure[t]:
                parent[t] = s
                queue.append(t)
    raise AssertionError("no path")


DONE_WHEN = [
    ("MiniGrid-Empty-8x8-v0", 30),
    ("MiniGrid-DoorKey-5x5-v0", 30),
    ("MiniGrid-DoorKey-8x8-v0", 30),
    ("MiniGrid-KeyCorridorS3R3-v0", 200),
    # the -v0 id is deprecated (a warning) and makes 6 rooms; -v1 is MultiRoom with 4
    ("MiniGrid-MultiRoom-N4-S5-v1", 30),
]


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize(("env_id", "trials"), DONE_WHEN)
def test_the_settled_replay_takes_minigrids_breadth_first_optimum(env_id, trials, seed):
    env = gymnasium.make(env_id)
    env.reset(seed=seed)
    model = from_minigrid(env, actions="minigrid")
    run = run_grid(model, trials=trials, seed=seed, record_paths=True)
    assert run.converged_trial() is not None  # the method settled
    optimum = minigrid_optimum(env_id, seed)
    fresh = gymnasium.make(env_id)
    fresh.reset(seed=seed)
    rep = minigrid_replay(fresh, run)
    u = fresh.unwrapped
    assert rep.success and rep.outcome == "reached"
    assert rep.env_steps == u.step_count == optimum
    assert rep.reward == pytest.approx(1 - 0.9 * optimum / u.max_steps)


def test_the_goal_potential_is_eq_5_of_the_action_distance():
    """Empty-8x8 has no doors, keys or lava: the relaxed MDP is MiniGrid's, so the distance
    at the start is MiniGrid's optimum (11 actions, stepped above) plus tie-breaks below one
    action, and U = 1/2 * 10 * rho^2 (eq. 5, the goal reward 10)."""
    from apf_robot.method.field import potential

    env = gymnasium.make("MiniGrid-Empty-8x8-v0")
    env.reset(seed=0)
    model = from_minigrid(env, actions="minigrid")
    u = potential(model)
    rho = np.sqrt(u[model.start] / (0.5 * 10))
    assert minigrid_optimum("MiniGrid-Empty-8x8-v0", 0) == 11
    assert 11 <= rho < 12
    assert u[model.terminal].tolist() == [0.0]
    # each turn or move that a shortest path takes lowers the potential
    path = shortest_path(model)
    assert all(u[a] > u[b] for a, b in zip(path[:-1], path[1:], strict=True))


def test_lava_is_a_failure_state_of_infinite_potential():
    from apf_robot.method.field import potential

    env = gymnasium.make("MiniGrid-LavaGapS5-v0")
    env.reset(seed=0)
    model = from_minigrid(env, actions="minigrid")
    lava = int(sum(o is not None and o.type == "lava" for o in env.unwrapped.grid.grid))
    assert int(model.failure.sum()) <= lava and model.failure.any()
    assert np.isinf(potential(model)[model.failure]).all()


def test_a_layout_above_the_state_budget_is_refused_in_one_line(monkeypatch):
    from apf_robot import params as P
    from apf_robot.errors import InputError, MinigridError

    env = gymnasium.make("MiniGrid-DoorKey-8x8-v0")
    env.reset(seed=0)
    monkeypatch.setattr(P, "MINIGRID_STATES", 100)  # DoorKey-8x8 seed 0 has 425
    with pytest.raises(MinigridError, match="more than 100 reachable states") as err:
        from_minigrid(env, actions="minigrid")
    assert "\n" not in str(err.value) and isinstance(err.value, InputError)
    with pytest.raises(MinigridError, match="'cells' or 'minigrid'"):
        from_minigrid(env, actions="turns")


def test_a_replay_in_another_layout_is_refused():
    from apf_robot.errors import MinigridError

    env = gymnasium.make("MiniGrid-DoorKey-5x5-v0")
    env.reset(seed=0)
    run = run_grid(from_minigrid(env, actions="minigrid"), trials=2, seed=0, record_paths=True)
    other = gymnasium.make("MiniGrid-DoorKey-5x5-v0")
    other.reset(seed=1)
    with pytest.raises(MinigridError, match="not the env the model was read from"):
        minigrid_replay(other, run)


def test_a_source_distance_of_the_wrong_shape_is_refused():
    from apf_robot.errors import ArgumentError
    from apf_robot.method.model import TabularModel

    nxt = np.array([[1], [1]])
    kw = dict(
        coords=np.zeros((2, 1)), next_state=nxt, blocked=nxt == 0, reward=np.array([0.0, 1.0]),
        obstacle=np.zeros(2, bool), terminal=np.array([False, True]), start=0,
        action_names=("go",), coord_names=("x",),
    )  # fmt: skip
    assert TabularModel(**kw, source_distance=np.array([[1.0, 0.0]])).n_states == 2
    with pytest.raises(ArgumentError, match=r"shape \(1, 2\)"):
        TabularModel(**kw, source_distance=np.zeros((2, 2)))
    with pytest.raises(ArgumentError, match="finite and >= 0"):
        TabularModel(**kw, source_distance=np.array([[-1.0, 0.0]]))


def test_the_minigrid_command_takes_minigrid_actions(tmp_path, capsys):
    import json

    from apf_robot.cli import main

    out = tmp_path / "t.json"
    argv = ["minigrid", "MiniGrid-DoorKey-5x5-v0", "--seeds", "1", "--trials", "5"]
    assert main([*argv, "--actions", "minigrid", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["actions"] == "minigrid"
    assert [r["learner"] for r in doc["rows"]] == ["waterflow", "q_learning"]
    method = doc["rows"][0]
    # the issue's case: seed 1's optimum is 7 MiniGrid actions (stepped here), the cell
    # model's replay took 11
    assert method["optimal_moves"] == minigrid_optimum("MiniGrid-DoorKey-5x5-v0", 1) == 7
    assert method["success"] and method["env_steps"] == 7
    assert "| MiniGrid-DoorKey-5x5-v0 | 1 | waterflow | yes | 0.975 | 7 |" in text
    assert "LRTA* is left out with --actions minigrid" in text  # said, not silently dropped
    assert main([*argv, "--actions", "turns"]) == 2
    assert "invalid choice: 'turns'" in capsys.readouterr().err


def test_the_method_counted_in_minigrid_actions():
    from apf_robot.gym.minigrid import minigrid_actions_to_optimum

    got = minigrid_actions_to_optimum("MiniGrid-DoorKey-5x5-v0", 1, trials=5)
    assert got.optimal_actions == minigrid_optimum("MiniGrid-DoorKey-5x5-v0", 1) == 7
    assert got.replay.success and got.replay.env_steps == 7
    first, settled = got.first_optimal_trial, got.settled_trial
    assert first is not None and settled is not None and 1 <= first <= settled <= 5
    # every trial before the first optimal one took more than 7 actions, that one 7
    assert got.actions_to_first_optimal >= 7 * first
    assert got.actions_to_settle >= 7 * settled
    assert got.learning_actions == got.actions_to_settle + 7 * (5 - settled)


def test_a_refused_seed_is_one_row_of_the_table(monkeypatch):
    from apf_robot import params as P
    from apf_robot.errors import MinigridError
    from apf_robot.gym.minigrid import minigrid_table, summary_markdown, table_markdown

    monkeypatch.setattr(P, "MINIGRID_STATES", 50)  # DoorKey-5x5 seed 0 has 61 states
    doc = minigrid_table("MiniGrid-DoorKey-5x5-v0", [0], trials=2, actions="minigrid")
    assert [set(r) for r in doc["rows"]] == [{"env", "seed", "refused"}]
    assert "| MiniGrid-DoorKey-5x5-v0 | 0 | refused: " in table_markdown(doc)
    assert summary_markdown([doc]).count("\n") == 1  # the header alone: no learner row
    with pytest.raises(MinigridError, match="leave map out"):
        minigrid_table("MiniGrid-DoorKey-5x5-v0", [0], trials=2, actions="minigrid", map="unknown")


def test_the_minigrid_command_exits_2_when_every_seed_is_refused(monkeypatch, tmp_path, capsys):
    from apf_robot import params as P
    from apf_robot.cli import main

    monkeypatch.setattr(P, "MINIGRID_STATES", 50)  # DoorKey-5x5 seed 0 has 61 states
    out = tmp_path / "t.json"
    argv = ["minigrid", "MiniGrid-DoorKey-5x5-v0", "--seeds", "0", "--trials", "2"]
    assert main([*argv, "--actions", "minigrid", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert "every seed was refused; seed 0: " in err and "more than 50 reachable states" in err
    assert "\n" not in err and not out.exists()  # one line, nothing written
