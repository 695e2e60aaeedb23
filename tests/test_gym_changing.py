"""Maze-v0 and Robot-v0 in worlds that change (``at_trial`` events) and hold movers.

The references are written here: a breadth-first search over the map picture with the
event's cells made walls, the movers' centres back and forth along their paths by hand and
the cells they cover by shapely's distance from each cell's square, and the robot's
clearance from a blocked cell or a disc by shapely.
"""

import math
import warnings
from collections import deque

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import shapely  # noqa: E402
from gymnasium.utils.env_checker import check_env  # noqa: E402
from helpers import world_from  # noqa: E402

from apf_robot.errors import ArgumentError, WorldError  # noqa: E402
from apf_robot.gym import MAZE_ID, ROBOT_ID  # noqa: E402
from apf_robot.gym.envs import MazeEnv, RobotEnv  # noqa: E402

# two routes round a block of wall, 10 and 12 steps (worlds/changing/two_routes.toml); the
# event closes the top one before trial 2
ROUTES = """
#########
#.......#
#.#####.#
#S#####G#
#.#####.#
#.#####.#
#.......#
#########
"""
BLOCK = "[[events]]\nat_trial = 2\nblock = [[1, 4]]\n"
DELTAS = ((1, 0), (-1, 0), (0, 1), (0, -1))  # the paper's order: down, up, right, left

# an open room of 0.5 m cells; a disc of 0.2 m goes along row 2 (y = 1.25 m) and back
ROOM = """
#######
#S....#
#.....#
#....G#
#######
"""
MOVER = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.2\npath = [[0.75, 1.25], [3.25, 1.25]]\n"
CORRIDOR = """
#########
#S.....G#
#########
"""


def bfs_actions(cells: np.ndarray) -> list[int]:
    """The actions of a shortest path from S to G over the cells that are not '#'."""
    start = tuple(int(v) for v in np.argwhere(cells == "S")[0])
    back: dict = {start: None}
    queue = deque([start])
    while queue:
        rc = queue.popleft()
        if cells[rc] == "G":
            out = []
            while back[rc] is not None:
                rc, a = back[rc]
                out.append(a)
            return out[::-1]
        for a, (dr, dc) in enumerate(DELTAS):
            nxt = (rc[0] + dr, rc[1] + dc)
            if cells[nxt] != "#" and nxt not in back:
                back[nxt] = (rc, a)
                queue.append(nxt)
    raise AssertionError("no path")


def picture(text: str) -> np.ndarray:
    return np.array([list(row) for row in text.strip("\n").splitlines()])


def walk(env, actions):
    """Step ``actions``; the (cell, reward, terminated, blocked) of each step."""
    out = []
    for a in actions:
        _, reward, term, trunc, info = env.step(a)
        out.append((info["cell"], reward, term, info["blocked"]))
        if term:
            break
    return out


def test_maze_applies_an_at_trial_event_before_its_episode():
    """Episode 1 runs the world as drawn, episode 2 the world with [1, 4] a wall: the BFS
    paths of the two pictures, written here, reach the goal in 10 and 12 steps; the old
    path is blocked at (1, 3) in episode 2. A seeded reset begins at trial 1 again."""
    drawn = picture(ROUTES)
    changed = drawn.copy()
    changed[1, 4] = "#"
    short, long = bfs_actions(drawn), bfs_actions(changed)
    assert (len(short), len(long)) == (10, 12)
    env = MazeEnv(world_from(ROUTES, BLOCK))
    _, info = env.reset()
    assert (info["trial"], info["events"]) == (1, [])
    steps = walk(env, short)
    assert len(steps) == 10 and steps[-1][2] and steps[-1][1] == 10.0
    assert math.copysign(1.0, steps[0][1]) == 1.0  # a free move pays 0.0, not -0.0

    _, info = env.reset()  # trial 2: the event applied just before it
    assert (info["trial"], info["events"]) == (2, [1])
    steps = walk(env, short)
    # up twice to (1, 1), right twice to (1, 3), then right into the new wall: stays
    assert steps[4] == ((1, 3), -1.0, False, True)
    assert not any(s[2] for s in steps)
    env.reset()
    steps = walk(env, long)
    assert len(steps) == 12 and steps[-1][2]
    assert all(not blocked for *_, blocked in steps)

    _, info = env.reset(seed=3)  # a new run: trial 1, the world as drawn
    assert info["trial"] == 1 and len(walk(env, short)) == 10
    _, info = env.reset(options={"trial": 7})
    assert info["trial"] == 7 and walk(env, short)[4][3]
    assert env.unwrapped.world.cells[1, 4] == "#"


def test_maze_events_in_file_order_and_a_door_that_shuts_and_opens():
    """A door shut before trial 2 and opened before trial 3: the key_door-like world's BFS
    (key then door) is the drawn one in trials 1 and 3, and the goal cannot be reached in
    trial 2 (every move into the door blocked)."""
    pic = """
    #######
    #S.K#.#
    #...D.#
    #####G#
    #######
    """
    extra = '[[events]]\nat_trial = 2\ndoor = "shut"\n[[events]]\nat_trial = 3\ndoor = "open"\n'
    env = MazeEnv(world_from(pic, extra))
    # by hand: right twice to the key, down, right into the door (2, 4), right, down
    path = [2, 2, 0, 2, 2, 0]
    env.reset()
    assert len(walk(env, path)) == 6
    env.reset()
    steps = walk(env, path)
    assert steps[3] == ((2, 3), -1.0, False, True) and not any(s[2] for s in steps)
    assert env.unwrapped.world.cells[2, 4] == "#"
    _, info = env.reset()
    assert info["events"] == [2] and walk(env, path)[-1][2]


def by_hand(t: float, a=(0.75, 1.25), b=(3.25, 1.25), v=0.2) -> tuple[float, float]:
    """The disc's centre at ``t`` s: out along a-b at ``v`` and back, again."""
    length = math.dist(a, b)
    s = (v * t) % (2 * length)
    s = 2 * length - s if s > length else s
    return a[0] + s / length * (b[0] - a[0]), a[1] + s / length * (b[1] - a[1])


def covered_by_shapely(t: float, shape, cell=0.5, radius=0.2) -> set:
    x, y = by_hand(t)
    disc_centre = shapely.Point(x, y)
    rows, cols = shape
    return {
        (r, c)
        for r in range(rows)
        for c in range(cols)
        if shapely.box(c * cell, r * cell, (c + 1) * cell, (r + 1) * cell).distance(disc_centre)
        < radius
    }


def test_maze_movers_replay_the_grid_rules_with_shapely():
    """300 random steps in the room with a disc going along row 2: every step's cell,
    reward, blocked, waits, contacts and covered cells against a replay written here (a
    move into a covered cell not taken; a contact when the agent's cell becomes covered
    while it was not), with step k at k * 0.5 m / 0.22 m/s."""
    cells = picture(ROOM)
    env = MazeEnv(world_from(ROOM, MOVER))
    dt = 0.5 / 0.22  # cell_size / max_speed
    rng = np.random.default_rng(5)
    _, info = env.reset(seed=0)
    here = (1, 1)
    cov = covered_by_shapely(0.0, cells.shape)
    assert set(info["mover_cells"]) == cov and info["mover_contacts"] == int(here in cov)
    waits, contacts, j = 0, info["mover_contacts"], 0  # j: the episode's steps so far
    seen = [0, 0]  # waits and contacts over every episode
    for k in range(300):
        a = int(rng.integers(4))
        there = (here[0] + DELTAS[a][0], here[1] + DELTAS[a][1])
        blocked = cells[there] == "#"
        if blocked:
            there = here
        elif there in cov:
            there, blocked = here, True
            waits += 1
        j += 1
        new_cov = covered_by_shapely(j * dt, cells.shape)
        contact = here not in cov and there in new_cov
        contacts += contact
        goal = cells[there] == "G"
        want = 10.0 if goal else -1.0 * (int(blocked) + int(contact)) or 0.0
        _, reward, term, _, info = env.step(a)
        got = (info["cell"], reward, term, info["blocked"], info["mover_waits"])
        assert got == (there, want, goal, blocked, waits), k
        assert math.copysign(1.0, reward) == math.copysign(1.0, want), k  # no -0.0
        assert info["mover_contacts"] == contacts and set(info["mover_cells"]) == new_cov, k
        here, cov = there, new_cov
        if term:
            seen = [seen[0] + waits, seen[1] + contacts]
            _, info = env.reset()
            here, cov, waits, j = (1, 1), covered_by_shapely(0.0, cells.shape), 0, 0
            contacts = int(here in cov)
    seen = [seen[0] + waits, seen[1] + contacts]
    assert seen[0] >= 3 and seen[1] >= 3, seen  # the rules were exercised


def test_maze_mover_blocks_the_corridor_and_counts():
    """A disc across a one-cell corridor at column 3 (x 1.75 m), barely moving: the agent
    walking right is held at (1, 2), every move a wait paying `obstacle`, 5 waits in 5
    steps, and no contact (its cell is never covered)."""
    mover = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.001\npath = [[1.75, 0.75], [1.75, 0.8]]\n"
    env = MazeEnv(world_from(CORRIDOR, mover))
    env.reset()
    walk(env, [2])  # to (1, 2)
    steps = walk(env, [2] * 5)
    assert steps == [((1, 2), -1.0, False, True)] * 5
    _, _, _, _, info = env.step(3)
    assert (info["mover_waits"], info["mover_contacts"]) == (5, 0)


def test_maze_takes_movers_and_events_together():
    """The corridor's disc holds the agent at (1, 2) in trial 1; before trial 2 the event
    walls (1, 2) itself, so the same first move is a wall's block (no wait counted)."""
    mover = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.001\npath = [[1.75, 0.75], [1.75, 0.8]]\n"
    env = MazeEnv(world_from(CORRIDOR, mover + "[[events]]\nat_trial = 2\nblock = [[1, 2]]\n"))
    env.reset(seed=0)
    assert walk(env, [2, 2]) == [((1, 2), 0.0, False, False), ((1, 2), -1.0, False, True)]
    _, _, _, _, info = env.step(3)
    assert info["mover_waits"] == 1
    env.reset()
    assert walk(env, [2]) == [((1, 1), -1.0, False, True)]
    _, _, _, _, info = env.step(3)
    assert (info["mover_waits"], info["trial"], info["events"]) == (0, 2, [1])


def test_robot_applies_an_at_trial_event_to_its_walls():
    """Both wheels at 0.2 m/s for 15 s down the corridor: in episode 1 the robot passes
    column 4 (x beyond 2.5 m), in episode 2 (column 4 blocked before trial 2) it stops short
    of the cell's square, its disc's clearance from it (shapely) at least the radius less
    1 cm, with a wall contact paid."""
    env = RobotEnv(world_from(CORRIDOR, "[[events]]\nat_trial = 2\nblock = [[1, 4]]\n"))
    radius = env.robot.radius
    square = shapely.box(2.0, 0.5, 2.5, 1.0)
    env.reset(seed=0)
    xs = [env.step([0.2, 0.2])[4]["true_pose"][0] for _ in range(300)]
    assert max(xs) > 2.5
    env.reset()
    paid, closest = 0.0, math.inf
    for _ in range(300):
        _, reward, _, _, info = env.step([0.2, 0.2])
        paid += reward
        x, y, _ = info["true_pose"]
        closest = min(closest, square.distance(shapely.Point(x, y)))
    assert info["trial"] == 2 and info["events"] == [1]
    assert radius - 0.01 <= closest < radius + 0.01
    assert info["collisions"] >= 1 and paid == -1.0 * info["collisions"]


def test_robot_applies_an_at_time_s_event_within_every_episode():
    """Column 4 blocked at 2 s of every episode: the robot (at x about 1.15 m then) stops
    short of the square as if the wall had been drawn, the event applied at the first step
    ending at or after 2 s, and the next episode begins in the world as drawn."""
    env = RobotEnv(world_from(CORRIDOR, "[[events]]\nat_time_s = 2\nblock = [[1, 4]]\n"))
    radius = env.robot.radius
    square = shapely.box(2.0, 0.5, 2.5, 1.0)
    for episode in range(2):
        _, info = env.reset(seed=0) if episode == 0 else env.reset()
        assert info["time_events"] == () and env.unwrapped.world.cells[1, 4] == "."
        closest = math.inf
        for _ in range(300):
            _, _, _, _, info = env.step([0.2, 0.2])
            x, y, _ = info["true_pose"]
            closest = min(closest, square.distance(shapely.Point(x, y)))
        ((index, t),) = info["time_events"]
        assert index == 1 and 2.0 <= t < 2.0 + 0.05 + 1e-9
        assert radius - 0.01 <= closest < radius + 0.01 and info["collisions"] >= 1


def test_robot_lidar_sees_a_time_event_wall():
    """With a noiseless lidar, beam 0 (along the heading, +x) ranges to the east wall
    (x 4.0 m) before the 2 s block of column 4 and to its face (x 2.0 m) after: the range
    against 4.0 - x and 2.0 - x of the true pose, by hand."""
    env = RobotEnv(
        world_from(
            CORRIDOR, "[[events]]\nat_time_s = 2\nblock = [[1, 4]]\n[lidar]\nrange_noise = 0\n"
        )
    )
    env.reset(seed=0)
    seen = []
    for _ in range(60):  # 3 s
        _, _, _, _, info = env.step([0.2, 0.2])
        scan = env.unwrapped.body.scan
        if scan is not None:
            # a scan is taken in the step, before a change due at its end
            done = info["time_events"] and scan.t > info["time_events"][0][1]
            seen.append((done, info["true_pose"][0], scan.ranges[0]))
    before = [(x, r) for after, x, r in seen if not after]
    after = [(x, r) for after, x, r in seen if after]
    assert before and after
    assert all(abs(r - (4.0 - x)) < 0.02 for x, r in before)
    assert all(abs(r - (2.0 - x)) < 0.02 for x, r in after)


def test_robot_time_event_waits_until_the_disc_is_clear():
    """Column 2 (x 1.0-1.5 m) blocked at 3 s, when the robot is on it (x about 1.35 m): the
    change waits until the disc has left the square, at about (1.5 + radius - 0.75) / 0.2 s
    by hand, and the wall then stands behind it (no contact)."""
    env = RobotEnv(world_from(CORRIDOR, "[[events]]\nat_time_s = 3\nblock = [[1, 2]]\n"))
    radius = env.robot.radius
    env.reset(seed=0)
    for _ in range(120):  # 6 s
        _, _, _, _, info = env.step([0.2, 0.2])
    ((_, t),) = info["time_events"]
    clear = (1.5 + radius - 0.75) / 0.2
    assert clear - 0.1 <= t <= clear + 0.1 and info["collisions"] == 0
    assert env.unwrapped.world.cells[1, 2] == "#"


def test_robot_meets_a_mover_in_its_physics():
    """A disc of 0.15 m at x 2.25 m in the corridor, barely moving: the robot driving at it
    comes no nearer than the two radii less 1 cm to the disc's centre, and a new contact
    with it (`mover_contacts`, apart from the walls' `collisions`) pays `obstacle`."""
    mover = "[[movers]]\nradius_m = 0.15\nspeed_mps = 0.001\npath = [[2.25, 0.75], [2.25, 0.8]]\n"
    env = RobotEnv(world_from(CORRIDOR, mover))
    radius = env.robot.radius
    env.reset(seed=0)
    paid, closest = 0.0, math.inf
    for _ in range(300):
        _, reward, _, _, info = env.step([0.2, 0.2])
        paid += reward
        (mx, my, _), x, y = env.physics.mover_discs()[0], *info["true_pose"][:2]
        closest = min(closest, math.dist((x, y), (mx, my)))
    # it slides round the disc into the wall: one contact of each, each paid
    assert (info["mover_contacts"], info["collisions"]) == (1, 1) and paid == -2.0
    assert 0.15 + radius - 0.01 <= closest <= 0.15 + radius + 0.01


@pytest.mark.parametrize(
    ("env_id", "picture_", "extra"),
    [
        (MAZE_ID, ROUTES, BLOCK),
        (MAZE_ID, ROOM, MOVER),
        (MAZE_ID, ROOM, MOVER + "[[events]]\nat_trial = 2\nblock = [[3, 1]]\n"),
        (ROBOT_ID, CORRIDOR, "[[events]]\nat_trial = 2\nblock = [[1, 4]]\n"),
        (ROBOT_ID, ROOM, MOVER),
        (ROBOT_ID, CORRIDOR, "[[events]]\nat_time_s = 0.5\nblock = [[1, 4]]\n"),
    ],
    ids=["maze-events", "maze-movers", "maze-both", "robot-events", "robot-movers", "robot-timed"],
)
def test_check_env_passes_on_changing_worlds(env_id, picture_, extra):
    """Gymnasium's checker with warnings as errors (as tests/test_gym.py runs it)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id, world=world_from(picture_, extra)).unwrapped)


def test_what_the_envs_still_refuse():
    """``at_time_s`` events (Maze-v0), a mover faster than max_speed (Maze-v0), a team
    (both), and a bad ``options["trial"]``: one line each."""
    timed = world_from(CORRIDOR, "[[events]]\nat_time_s = 5\nblock = [[1, 4]]\n")
    with pytest.raises(WorldError, match="at_trial events .* only") as e:
        MazeEnv(timed)
    assert "\n" not in str(e.value)
    RobotEnv(timed)  # applies them within an episode
    fast = MOVER.replace("speed_mps = 0.2", "speed_mps = 0.5")
    with pytest.raises(WorldError, match="would jump over cells") as e:
        MazeEnv(world_from(ROOM, fast))
    assert "\n" not in str(e.value)
    RobotEnv(world_from(ROOM, fast))  # the robot's physics moves it every physics step
    team = world_from(ROOM, "[[robots]]\nstart = [2, 1]\ngoal = [2, 5]\n")
    for make in (MazeEnv, RobotEnv):  # never run as its first robot alone
        # two robots: the map's own and one [[robots]] entry
        with pytest.raises(WorldError, match=r"the world has 2 \(the map.s and 1 \[\[robots") as e:
            make(team)
        assert "\n" not in str(e.value)
    env = MazeEnv(world_from(ROUTES, BLOCK))
    for bad in (0, 1.5, True, "2"):
        with pytest.raises(ArgumentError, match="options\\['trial'\\]"):
            env.reset(options={"trial": bad})
    # a misspelt key would silently run the next trial; options that are no dict, a TypeError
    for make in (MazeEnv, RobotEnv):
        env = make(world_from(CORRIDOR, "[[events]]\nat_trial = 2\nblock = [[1, 4]]\n"))
        for bad, words in (({"trail": 2}, "takes 'trial' only"), (["trial"], "must be a dict")):
            with pytest.raises(ArgumentError, match=words) as e:
                env.reset(options=bad)
            assert "\n" not in str(e.value)
        _, info = env.reset(options={})
        assert info["trial"] == 1


def test_robot_event_on_an_occupancy_map_walls_its_rectangle(tmp_path):
    """An occupancy room (tests/test_robot_map_events.py) with a block rectangle across its
    middle before trial 2: driving east from the start at 0.2 m/s for 12 s, episode 1 passes
    the rectangle's west side (internal x 2.2 m), episode 2 stops short of it, its clearance
    from the rectangle written here with shapely at least the radius less 1 cm."""
    pytest.importorskip("PIL")
    pytest.importorskip("yaml")
    from tests.test_robot_map_events import RECT, rect_internal, room_world

    env = RobotEnv(room_world(tmp_path, f"[[events]]\nat_trial = 2\nblock = [{RECT}]\n"))
    radius = env.robot.radius
    env.reset(seed=0)
    xs = [env.step([0.2, 0.2])[4]["true_pose"][0] for _ in range(240)]
    assert max(xs) > 2.2 + radius
    env.reset()
    closest = math.inf
    for _ in range(240):
        _, _, _, _, info = env.step([0.2, 0.2])
        x, y, _ = info["true_pose"]
        closest = min(closest, rect_internal().distance(shapely.Point(x, y)))
    assert info["events"] == [1] and info["collisions"] >= 1
    assert radius - 0.01 <= closest < radius + 0.01


def test_pictures_show_the_movers_where_they_are():
    """The disc's centre at the episode's step, by hand, is drawn in the mover's colour on
    both pictures (16 and 24 pixels a 0.5 m cell)."""
    from apf_robot.gym.render import MOVER as COLOUR

    maze = MazeEnv(world_from(ROOM, MOVER), render_mode="rgb_array")
    maze.reset(seed=0)
    for _ in range(3):
        maze.step(0)
    x, y = by_hand(3 * 0.5 / 0.22)
    assert tuple(maze.render()[int(y * 32), int(x * 32)]) == COLOUR
    robot = RobotEnv(world_from(ROOM, MOVER), render_mode="rgb_array")
    robot.reset(seed=0)
    assert tuple(robot.render()[int(1.25 * 48), int(0.75 * 48)]) == COLOUR


def test_maze_start_covered_at_reset_is_a_contact():
    """A disc of 0.2 m parked on the start cell's centre (0.75, 0.75) m: the start is covered
    at time 0, which the grid run counts as one contact (`apf_robot.grid.movers`); a reset
    reports it, and the agent's move out of the covered cell is no new contact."""
    mover = "[[movers]]\nradius_m = 0.2\nspeed_mps = 0.001\npath = [[0.75, 0.75], [0.75, 0.8]]\n"
    env = MazeEnv(world_from(CORRIDOR, mover))
    _, info = env.reset(seed=0)
    assert (1, 1) in info["mover_cells"] and info["mover_contacts"] == 1
    _, _, _, _, info = env.step(2)  # to (1, 2), not covered
    assert info["cell"] == (1, 2) and info["mover_contacts"] == 1


def test_robot_time_event_moves_the_filter_and_the_put_back_to_the_new_walls():
    """A robot localising from its lidar, column 4 (x 2.0-2.5 m) blocked at 1 s: after the
    change the particle filter's likelihood field scores an end point on the new wall's
    face (2.0, 0.75) as a hit (log(z_hit + z_rand / range_max) within the raster's
    half-diagonal, by hand), where before it was 0.25 m from any wall; and an estimate put
    at the blocked cell's centre is off the free space and put back (the relocaliser's)."""
    extra = (
        "[[events]]\nat_time_s = 1\nblock = [[1, 4]]\n[lidar]\n"
        '[estimator]\nkind = "particle"\nmeasurement = "lidar"\n'
    )
    env = RobotEnv(world_from(CORRIDOR, extra))
    est = env.unwrapped.estimator
    range_max = env.unwrapped.world.lidar.range_max_m

    def log_p(d):  # table 6.3's factor, Nav2's unnormalised Gaussian, by hand
        return math.log(
            est.z_hit * math.exp(-(d * d) / (2 * est.sigma_hit**2)) + est.z_rand / range_max
        )

    def at(x, y):
        f = env.unwrapped.body.filter.field
        return f.log_p[0][int((y - f.y0) // f.res), int((x - f.x0) // f.res)]

    env.reset(seed=0)
    assert at(2.0, 0.75) < log_p(0.2)  # 0.25 m from the corridor's walls
    for _ in range(25):  # 1.25 s
        _, _, _, _, info = env.step([0.0, 0.0])
    ((index, t),) = info["time_events"]
    assert index == 1 and 1.0 <= t < 1.0 + 0.05 + 1e-9
    assert at(2.0, 0.75) > log_p(0.025 * math.sqrt(2) / 2 + 1e-9)
    body = env.unwrapped.body
    body.relocate(2.25, 0.75)  # the blocked cell's centre
    fix = env.unwrapped.relocaliser.check(body, env.unwrapped.discretizer.cell, False)
    assert fix is not None and fix[2]  # put back, a localisation failure
    assert 0.5 <= fix[0] <= 1.0 and 0.5 <= fix[1] <= 1.0  # into the reported cell, [1, 1]
