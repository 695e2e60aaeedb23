"""MiniGrid both ways, on environments no one here wrote: the learned path must succeed in
MiniGrid itself, with MiniGrid's own reward, and never step into lava."""

import json
import subprocess
import sys
from collections import deque

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")
pytest.importorskip("minigrid")

from apf_robot import from_minigrid, minigrid_replay, run_grid  # noqa: E402
from apf_robot.cli import main  # noqa: E402
from apf_robot.errors import MinigridError  # noqa: E402
from apf_robot.gym.minigrid import MinigridReplay  # noqa: E402
from apf_robot.maze.model import maze_model  # noqa: E402

ONE_PER_FAMILY = [
    "MiniGrid-Empty-8x8-v0",
    "MiniGrid-FourRooms-v0",
    "MiniGrid-DoorKey-5x5-v0",
    "MiniGrid-DoorKey-16x16-v0",
    "MiniGrid-MultiRoom-N6-v0",
    "MiniGrid-SimpleCrossingS9N2-v0",
    "MiniGrid-LavaCrossingS9N2-v0",
    "MiniGrid-LavaGapS7-v0",
    "MiniGrid-Unlock-v0",
    "MiniGrid-KeyCorridorS4R3-v0",
]


def env_at(env_id: str, seed: int):
    env = gymnasium.make(env_id)
    env.reset(seed=seed)
    return env


def objects(env, kind: str) -> set[tuple[int, int]]:
    """(row, col) of every object of a type, read from MiniGrid's grid directly."""
    u = env.unwrapped
    return {
        (y, x)
        for x in range(u.width)
        for y in range(u.height)
        if (o := u.grid.get(x, y)) is not None and o.type == kind
    }


@pytest.mark.parametrize("env_id", ONE_PER_FAMILY)
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_the_learned_path_succeeds_in_minigrid_and_never_enters_lava(env_id, seed):
    env = env_at(env_id, seed)
    lava = objects(env, "lava")
    world = from_minigrid(env)
    # the world is MiniGrid's grid: walls where MiniGrid has walls, lava as walls
    assert {tuple(rc) for rc in np.argwhere(world.walls)} == objects(env, "wall") | lava
    assert world.start == (int(env.unwrapped.agent_pos[1]), int(env.unwrapped.agent_pos[0]))
    run = run_grid(world, trials=100, seed=seed, record_paths=True)
    path = run.result.paths[0][-1]
    cells = {tuple(c[:2]) for c in zip(*run.model.space.cell(np.asarray(path)), strict=True)}
    assert not cells & lava
    rep = minigrid_replay(env, run)
    assert isinstance(rep, MinigridReplay)
    assert rep.success and rep.outcome == "reached"
    u = env.unwrapped
    assert rep.env_steps == u.step_count  # MiniGrid's own count
    # MiniGrid's reward for success: 1 - 0.9 * step_count / max_steps
    assert rep.reward == pytest.approx(1 - 0.9 * u.step_count / u.max_steps)
    if env_id.startswith("MiniGrid-KeyCorridor"):
        assert u.carrying is u.obj  # the ball behind the locked door
    if env_id.startswith("MiniGrid-Unlock"):
        assert u.door.is_open


def bfs_moves(env) -> int:
    """Moves from the agent to the goal square over MiniGrid cells an agent can pass
    (open or closed unlocked doors included), no key world."""
    u = env.unwrapped
    start = (int(u.agent_pos[0]), int(u.agent_pos[1]))
    seen, todo = {start: 0}, deque([start])
    while todo:
        x, y = todo.popleft()
        o = u.grid.get(x, y)
        if o is not None and o.type == "goal":
            return seen[(x, y)]
        for dx, dy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (x + dx, y + dy)
            o = u.grid.get(*n)
            if o is None or o.type == "goal" or (o.type == "door" and not o.is_locked):
                if n not in seen:
                    seen[n] = seen[(x, y)] + 1
                    todo.append(n)
    raise AssertionError("no path")


@pytest.mark.parametrize(
    "env_id", ["MiniGrid-FourRooms-v0", "MiniGrid-MultiRoom-N6-v0", "MiniGrid-LavaCrossingS9N2-v0"]
)
def test_the_model_optimum_is_a_breadth_first_search_on_minigrids_grid(env_id):
    env = env_at(env_id, 3)
    assert maze_model(from_minigrid(env)).optimal_steps == bfs_moves(env)


def test_a_path_into_lava_ends_failed_with_minigrids_zero_reward():
    env = env_at("MiniGrid-LavaGapS5-v0", 0)
    lava = sorted(objects(env, "lava"))
    start = (int(env.unwrapped.agent_pos[1]), int(env.unwrapped.agent_pos[0]))
    # LavaGapS5: the agent at (1, 1), a lava column at col 2 (rows 1-2)
    assert start == (1, 1) and (1, 2) in lava
    rep = minigrid_replay(env, [start, (1, 2)])
    assert rep == MinigridReplay(False, 0.0, 1, "failed")


def test_a_replay_that_stops_short_is_incomplete():
    env = env_at("MiniGrid-Empty-5x5-v0", 0)
    rep = minigrid_replay(env, [(1, 1), (2, 1)])
    assert not rep.success and rep.outcome == "incomplete" and rep.reward == 0


@pytest.mark.parametrize(
    "env_id, words",
    [
        ("MiniGrid-GoToDoor-5x5-v0", "it needs one goal square, found 0"),
        ("MiniGrid-Dynamic-Obstacles-5x5-v0", "a ball at column"),
        ("MiniGrid-BlockedUnlockPickup-v0", "a box at column"),
        ("MiniGrid-Fetch-5x5-N2-v0", "a ball at column"),
    ],
)
def test_what_cannot_be_mapped_is_refused_in_one_line_naming_it(env_id, words):
    env = env_at(env_id, 0)
    with pytest.raises(MinigridError) as err:
        from_minigrid(env)
    msg = str(err.value)
    assert "\n" not in msg and env_id in msg and words in msg
    assert "supported families: Empty, FourRooms" in msg


def test_an_env_not_reset_or_already_stepped_is_refused():
    env = gymnasium.make("MiniGrid-Empty-5x5-v0")
    with pytest.raises(MinigridError, match="reset"):
        from_minigrid(env)
    env.reset(seed=0)
    env.step(2)
    with pytest.raises(MinigridError, match="has taken steps"):
        from_minigrid(env)


def test_import_apf_robot_loads_neither_minigrid_nor_the_map_readers():
    code = (
        "import sys, apf_robot; "
        "print([m for m in ('minigrid', 'PIL', 'yaml', 'irsim') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_the_minigrid_command_prints_and_writes_the_table(tmp_path, capsys):
    out = tmp_path / "t.json"
    code = main(
        [
            "minigrid",
            "MiniGrid-DoorKey-5x5-v0",
            "--seeds",
            "0-1",
            "--trials",
            "30",
            "--out",
            str(out),
        ]
    )
    text = capsys.readouterr().out
    assert code == 0
    doc = json.loads(out.read_text())
    assert [(r["seed"], r["learner"]) for r in doc["rows"]] == [
        (s, m) for s in (0, 1) for m in ("waterflow", "lrta_star_manhattan", "q_learning")
    ]
    for r in doc["rows"]:
        assert r["learning_env_steps"] >= 30 * r["optimal_moves"]  # every trial moves at least that
        assert r["trials_to_settle"] is None or 1 <= r["trials_to_settle"] <= 30
    method = [r for r in doc["rows"] if r["learner"] == "waterflow"]
    assert all(r["success"] for r in method)
    assert "| MiniGrid-DoorKey-5x5-v0 | 0 | waterflow | yes |" in text


@pytest.mark.parametrize(
    "argv, words",
    [
        (["minigrid", "MiniGrid-DoorKy-5x5-v0"], "did you mean 'MiniGrid-DoorKey-5x5-v0'?"),
        (["minigrid", "MiniGrid-Empty-5x5-v0", "--seeds", "5-2"], "a seed range runs low-high"),
        (["minigrid", "MiniGrid-GoToDoor-5x5-v0"], "not a supported MiniGrid family; families:"),
    ],
)
def test_minigrid_command_bad_input_exits_2(capsys, argv, words):
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2 and words in err and err.count("\n") == 1


def test_unlocks_goal_is_its_door_and_needs_the_key():
    env = env_at("MiniGrid-Unlock-v0", 0)
    world = from_minigrid(env)
    u = env.unwrapped
    door = (int(u.door.cur_pos[1]), int(u.door.cur_pos[0]))
    assert world.goal == door and world.doors == (door,)
    model = maze_model(world)
    space = model.space
    assert model.obstacle[space.index(*door, 0)]  # not enterable without the key
    assert model.terminal[space.index(*door, 1)]


def test_learning_env_steps_count_turns_toggles_and_a_bump_as_minigrid_actions():
    from apf_robot.gym.minigrid import _read, learning_env_steps
    from apf_robot.maze.model import maze_space

    env = env_at("MiniGrid-Empty-5x5-v0", 0)
    world, layout = _read(env)
    assert env.unwrapped.agent_dir == 0  # facing +x (right)
    space = maze_space(world)
    # right (forward: 1), a bump (1), down (turn right + forward: 2)
    path = [space.index(1, 1), space.index(1, 2), space.index(1, 2), space.index(2, 2)]
    assert learning_env_steps(layout, space, [np.array(path)]) == 4
