"""Gymnasium both ways: toy-text environments as models, our worlds as environments.

Optima come from a breadth-first search written here over the environment's own ``P`` (or
over the map picture), independent of the package's model; the 6, 14 and 13 steps are also
the figures the issue states for FrozenLake 4x4, 8x8 and CliffWalking.
"""

import re
import subprocess
import sys
import warnings
from collections import deque

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

from gymnasium.utils.env_checker import check_env  # noqa: E402
from helpers import world_from  # noqa: E402

import apf_robot  # noqa: E402
from apf_robot import WaterFlowPlanner, from_gymnasium, run_grid  # noqa: E402
from apf_robot.gym import MAZE_ID, ROBOT_ID, register  # noqa: E402
from apf_robot.robot.control import wheel_speeds  # noqa: E402

# the only warning check_env gives for any wrapped environment, ours or gymnasium's own
WRAPPED = r".*is different from the unwrapped version"


def frozen(map_name="8x8", **kw):
    return gym.make("FrozenLake-v1", map_name=map_name, is_slippery=False, **kw)


def bfs_over_P(env) -> int:
    """Fewest actions from the start to a successful end, over ``env.unwrapped.P`` alone.

    A success is an episode-ending transition with the largest reward among those that end
    an episode (FrozenLake's goal pays 1, a hole 0; CliffWalking has only the goal). An
    episode ends at any terminated transition, so nothing is expanded beyond one.
    """
    u = env.unwrapped
    P = u.P
    ending = [r for s in P for a in P[s] for p, s2, r, d in P[s][a] if d]
    best = max(ending)
    start = int(np.flatnonzero(u.initial_state_distrib)[0])
    dist = {start: 0}
    queue = deque([start])
    while queue:
        s = queue.popleft()
        for a in P[s]:
            ((_, s2, r, done),) = P[s][a]
            if done:
                if r == best:
                    return dist[s] + 1
                continue
            if s2 not in dist:
                dist[s2] = dist[s] + 1
                queue.append(s2)
    raise AssertionError("no path")


# ------------------------------------------------------------ Gymnasium -> the method


@pytest.mark.parametrize(
    ("make", "optimum"),
    [
        (lambda: frozen("4x4"), 6),
        (lambda: frozen("8x8"), 14),
        (lambda: gym.make("CliffWalking-v1"), 13),
    ],
    ids=["FrozenLake4x4", "FrozenLake8x8", "CliffWalking"],
)
def test_toy_text_settles_on_the_shortest_path(make, optimum):
    env = make()
    assert bfs_over_P(env) == optimum
    model = from_gymnasium(env)
    run = run_grid(model, trials=30, seed=0)  # the paper's rho0 = 3
    assert run.optimal_steps == optimum
    conv = run.converged_trial()
    assert conv is not None
    assert (run.steps[0, conv - 1 :] == optimum).all()
    assert run.result.reached[0].all()


@pytest.mark.parametrize("rho0", [1.0, 3.0])
def test_cliff_walking_settles_on_13_across_simulations(rho0):
    """Not only seed 0: every one of 20 simulations ends on the 13-step edge path."""
    model = from_gymnasium(gym.make("CliffWalking-v1"))
    run = run_grid(model, trials=30, simulations=20, seed=0, rho0=rho0)
    assert all(run.converged_trial(i) is not None for i in range(20))
    assert (run.steps[:, -1] == 13).all()


def test_model_moves_agree_with_the_environment():
    """Every open move of the model goes where the environment's P sends the agent, in the
    environment's own action order; names follow each environment's documentation."""
    for env, names in (
        (frozen("8x8"), ("left", "down", "right", "up")),
        (gym.make("CliffWalking-v1"), ("up", "right", "down", "left")),
    ):
        model = from_gymnasium(env)
        assert model.action_names == names
        assert model.name == env.spec.id
        assert model.space.rows * model.space.cols == model.n_states
        P = env.unwrapped.P
        live = ~model.terminal & ~model.obstacle  # P self-loops where an episode has ended
        for s, a in zip(*np.nonzero(~model.blocked & live[:, None]), strict=True):
            ((_, s2, _, _),) = P[int(s)][int(a)]
            assert model.next_state[s, a] == s2
        assert model.start == int(np.flatnonzero(env.unwrapped.initial_state_distrib)[0])


def test_coordinates_come_from_the_layout():
    env = frozen("8x8")
    model = from_gymnasium(env)
    desc = env.unwrapped.desc
    goal = np.argwhere(desc == b"G")[0]
    s = int(np.flatnonzero(model.terminal)[0])
    assert tuple(model.coords[s]) == tuple(goal)
    assert tuple(model.coords[model.start]) == tuple(np.argwhere(desc == b"S")[0])
    assert model.coord_names == ("row", "col")


def test_frozen_lake_holes_are_never_entered():
    env = frozen("8x8")
    model = from_gymnasium(env)
    holes = (env.unwrapped.desc == b"H").ravel()
    assert holes.sum() == 10
    assert (model.obstacle == holes).all()
    assert (model.reward[holes] == -1).all()  # minus the goal's gain, 1
    assert model.reward[~holes & ~model.terminal].tolist() == [0.0] * (64 - 10 - 1)
    assert model.reward[model.terminal].tolist() == [1.0]
    assert not holes[model.next_state[~model.blocked]].any()
    # every move the environment would let end in a hole is blocked
    P = env.unwrapped.P
    into = [(s, a) for s in P for a in P[s] if holes[P[s][a][0][1]] and not holes[s]]
    assert into and all(model.blocked[s, a] for s, a in into)


def test_cliff_cells_are_blocked_obstacles_with_their_reward():
    env = gym.make("CliffWalking-v1")
    model = from_gymnasium(env)
    cliff = env.unwrapped._cliff.ravel()
    assert cliff.sum() == 10
    assert (model.obstacle == cliff).all()
    assert (model.reward[cliff] == -99).all()  # -100 minus the step reward -1
    assert model.reward[model.terminal].tolist() == [1.0]  # |step reward|
    assert (model.reward[~cliff & ~model.terminal] == 0).all()
    assert not cliff[model.next_state[~model.blocked]].any()
    # the start's move right (into the cliff) is blocked, not a self-loop the planner takes
    assert model.blocked[model.start, model.action_names.index("right")]


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: gym.make("FrozenLake-v1", is_slippery=True), "deterministic transitions"),
        (lambda: gym.make("CliffWalkingSlippery-v1"), "deterministic transitions"),
        (lambda: gym.make("Taxi-v4"), "not grid cells; supported are"),
        (lambda: gym.make("CartPole-v1"), "no transition table"),
    ],
    ids=["slippery", "slippery-cliff", "taxi", "cartpole"],
)
def test_unsupported_environments_are_refused(make, message):
    with pytest.raises(ValueError, match=re.escape(message)) as info:
        from_gymnasium(make())
    assert "\n" not in str(info.value)


def test_move_dependent_rewards_and_random_starts_are_refused():
    env = frozen("4x4")
    env.unwrapped.P[0][2] = [(1.0, 1, 5.0, False)]  # entering state 1 pays 5 from the left only
    with pytest.raises(ValueError, match="depend only on the state entered"):
        from_gymnasium(env)
    env = frozen("4x4")
    env.unwrapped.initial_state_distrib = np.full(16, 1 / 16)
    with pytest.raises(ValueError, match="no single start state"):
        from_gymnasium(env)


def test_without_gymnasium_the_package_imports_and_says_what_to_install():
    code = (
        "import sys; sys.modules['gymnasium'] = None\n"
        "import apf_robot\n"
        "try:\n"
        "    apf_robot.from_gymnasium(None)\n"
        "except ImportError as e:\n"
        "    print(e)\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True
    ).stdout
    assert "pip install 'apf-robot[gym]'" in out


def test_registration_is_idempotent():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        register()
        register()
    assert MAZE_ID in gym.registry and ROBOT_ID in gym.registry
    assert gym.spec(MAZE_ID).max_episode_steps == 10_000
    assert gym.spec(ROBOT_ID).max_episode_steps == 20_000
    assert "from_gymnasium" in apf_robot.__all__


# ------------------------------------------------------------ the method -> Gymnasium


@pytest.mark.parametrize("env_id", [MAZE_ID, ROBOT_ID])
def test_check_env_passes_without_warnings(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(gym.make(env_id).unwrapped)
        warnings.filterwarnings("ignore", message=WRAPPED)
        check_env(gym.make(env_id))


@pytest.mark.parametrize("env_id", [MAZE_ID, ROBOT_ID])
def test_same_seed_same_rollout(env_id):
    def rollout(seed):
        env = gym.make(env_id)
        env.action_space.seed(seed)
        obs, _ = env.reset(seed=seed)
        out = [np.append(np.asarray(obs, dtype=float), [0.0, False, False])]
        for _ in range(300):
            obs, rew, term, trunc, _ = env.step(env.action_space.sample())
            out.append(np.append(np.asarray(obs, dtype=float), [rew, term, trunc]))
            if term or trunc:
                break
        return np.array(out)

    a, b = rollout(7), rollout(7)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, rollout(8))  # the actions differ, so the rollout does


def test_maze_replays_the_learned_key_door_path_in_83_steps():
    """The planner's decisions on the field learned in 70 trials, turned into the env's
    actions by geometry (the paper's order: down, up, right, left) and played in the env."""
    run = run_grid("key_door", trials=70, seed=0)
    assert run.steps[0, -1] == 83
    model = run.model
    rows, cols = model.space.rows, model.space.cols

    def decode(s):  # the numbering the env documents: has_key * rows * cols + r * cols + c
        key, rc = divmod(int(s), rows * cols)
        return divmod(rc, cols) + (key,)

    action_of = {(1, 0): 0, (-1, 0): 1, (0, 1): 2, (0, -1): 3}
    planner = WaterFlowPlanner.from_model(model, run.parameters["fill_speed"])
    field = run.fields[0].copy()[None, :]
    rng = np.random.default_rng(0)
    env = gym.make(MAZE_ID, world="key_door")
    obs, info = env.reset(seed=0)
    assert decode(obs) == (*info["cell"], 0)
    total, steps = 0.0, 0
    while True:
        d = planner.decide(field, np.zeros(1, np.int64), np.array([obs]), rng.random(1))
        (r, c, _), (r2, c2, _) = decode(obs), decode(d.next_state[0])
        obs, reward, terminated, truncated, info = env.step(action_of[(r2 - r, c2 - c)])
        assert obs == d.next_state[0]
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert (steps, terminated, truncated, reward, total) == (83, True, False, 10.0, 10.0)
    assert info["has_key"]


TINY = """
#####
#S.G#
#####
"""


def test_maze_rewards_and_the_terminated_truncated_split():
    env = gym.make(MAZE_ID, world=world_from(TINY), max_episode_steps=4)
    obs, _ = env.reset(seed=0)
    assert obs == 1 * 5 + 1  # row 1, col 1 of a 3x5 map, no key plane
    # up: a wall; the agent stays and earns the obstacle reward
    assert env.step(1)[:4] == (6, -1.0, False, False)
    assert env.step(2)[:4] == (7, 0.0, False, False)  # right
    assert env.step(2)[:4] == (8, 10.0, True, False)  # right, onto the goal
    env.reset()
    for k in range(4):  # bump into the wall until the time limit cuts the episode
        obs, reward, terminated, truncated, _ = env.step(0)
        assert (obs, reward, terminated) == (6, -1.0, False)
        assert truncated == (k == 3)


def test_maze_accepts_a_world_file_path(make_world):
    path = make_world(TINY)
    env = gym.make(MAZE_ID, world=str(path))
    assert env.observation_space.n == 15 and env.action_space.n == 4


def test_maze_render_shows_the_agent():
    env = gym.make(MAZE_ID, world=world_from(TINY), render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (3 * 16, 5 * 16, 3) and img.dtype == np.uint8
    agent = tuple(img[24, 24])  # the centre of cell (1, 1)
    env.step(2)
    img2 = env.render()
    assert tuple(img2[24, 40]) == agent  # it moved to (1, 2)
    assert tuple(img2[24, 24]) != agent


KEYED = """
#######
#S.D.G#
#K#####
#######
"""


def bfs_cells(cells: np.ndarray) -> list[tuple[int, int]]:
    """The shortest S -> K -> G cell sequence, doors open only with the key."""
    start = tuple(int(v) for v in np.argwhere(cells == "S")[0])
    queue = deque([(start, 0)])
    parent = {(start, 0): None}
    while queue:
        (r, c), k = node = queue.popleft()
        if cells[r, c] == "G" and k:
            path = []
            while node is not None:
                path.append(node[0])
                node = parent[node]
            return path[::-1]
        for dr, dc in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            nr, nc = r + dr, c + dc
            if cells[nr, nc] == "#" or (cells[nr, nc] == "D" and not k):
                continue
            nxt = ((nr, nc), k or cells[nr, nc] == "K")
            if nxt not in parent:
                parent[nxt] = node
                queue.append(nxt)
    raise AssertionError("no path")


def test_robot_follows_a_bfs_path_through_the_door_to_the_goal():
    world = world_from(KEYED)
    path = bfs_cells(world.cells)
    assert path == [(1, 1), (2, 1), (1, 1), (1, 2), (1, 3), (1, 4), (1, 5)]
    env = gym.make(ROBOT_ID, world=world)
    robot, ctl = world.table("robot"), world.table("controller")
    s = world.table("continuous").cell_size
    obs, info = env.reset(seed=0)
    assert np.allclose(obs, [1.5 * s, 1.5 * s, 0.0, 0.0])
    i, rewards = 1, []
    for _ in range(2000):
        r, c = path[i]
        left, right = wheel_speeds(
            tuple(map(float, obs[:3])), ((c + 0.5) * s, (r + 0.5) * s), robot, ctl
        )
        obs, reward, terminated, truncated, info = env.step(np.array([left, right], np.float32))
        rewards.append(reward)
        if info["cell"] == path[i] and i < len(path) - 1:
            i += 1
        if terminated or truncated:
            break
    assert terminated and not truncated
    assert rewards[-1] == 10.0 and sum(rewards) == 10.0  # the goal, and no wall contact
    assert info["cell"] == (1, 5) and info["has_key"] and obs[3] == 1.0


def test_robot_wall_contact_earns_the_obstacle_reward_once():
    """Full speed ahead from the start, heading +x, into the closed door at column 3: the
    disc (radius 0.105 m) touches it when its centre reaches 3 * 0.5 - 0.105 = 1.395 m,
    after (1.395 - 0.75) / 0.22 = 2.93 s, i.e. on control step 59 (0.05 s each)."""
    env = gym.make(ROBOT_ID, world=world_from(KEYED))
    env.reset(seed=0)
    hits = []
    for k in range(200):
        obs, reward, terminated, truncated, info = env.step(np.array([0.22, 0.22], np.float32))
        if reward:
            hits.append((k + 1, reward, float(obs[0])))
    assert len(hits) == 1  # pushing on does not count again
    step, reward, x = hits[0]
    assert reward == -1.0 and abs(step - 59) <= 1 and abs(x - 1.395) < 0.01
    assert info["collisions"] == 1 and not terminated


def test_robot_truncates_by_the_time_limit_only():
    env = gym.make(ROBOT_ID, world=world_from(KEYED), max_episode_steps=10)
    env.reset(seed=0)
    flags = [env.step(np.zeros(2, np.float32))[2:4] for _ in range(10)]
    assert flags == [(False, False)] * 9 + [(False, True)]


def test_robot_render():
    env = gym.make(ROBOT_ID, world=world_from(KEYED), render_mode="rgb_array")
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (4 * 24, 7 * 24, 3) and img.dtype == np.uint8
    assert tuple(img[38, 36]) == (215, 40, 40)  # the robot, at cell (1, 1)'s centre


def test_robot_env_under_noise_observes_its_estimate_and_is_reproducible():
    from apf_robot.params import NOISE_LEVELS

    env = gym.make("apf_robot/Robot-v0", world="u_trap", noise="high")
    assert env.unwrapped.noise_params == NOISE_LEVELS["high"]
    rollouts = []
    for _ in range(2):
        obs, _ = env.reset(seed=11)
        seen = []
        for _ in range(200):
            obs, _, _, _, info = env.step(np.array([0.2, 0.2], dtype=np.float32))
            seen.append((*obs[:2], *info["true_pose"][:2]))
        rollouts.append(np.array(seen))
    assert np.array_equal(rollouts[0], rollouts[1])  # same seed, same noisy rollout
    gap = np.hypot(*(rollouts[0][:, :2] - rollouts[0][:, 2:]).T)
    assert 0.0005 < np.median(gap) < 0.1  # the observation is the EKF's estimate, not the truth
    other, _ = env.reset(seed=12)
    for _ in range(200):
        other, *_ = env.step(np.array([0.2, 0.2], dtype=np.float32))
    assert not np.allclose(other[:2], rollouts[0][-1, :2])
    quiet = gym.make("apf_robot/Robot-v0", world="u_trap")
    quiet.reset(seed=11)
    for _ in range(5):
        obs, _, _, _, info = quiet.step(np.array([0.2, 0.2], dtype=np.float32))
    assert tuple(obs[:2]) == pytest.approx(info["true_pose"][:2], abs=1e-6)


ROOM = """
#######
#S....#
#....G#
#######
"""


def test_robot_env_uses_the_worlds_estimator_table():
    # the constant-gain filter with gain 1 trusts each measurement alone: standing still,
    # the observation is the pose measurement itself, so its gap from the true pose has the
    # world's [noise] pose std (0.05 m) per axis. The default estimator, the EKF, starts
    # certain of its pose and, standing still, grows no uncertainty: it stays on the truth
    world = world_from(
        ROOM, '[noise]\npose = 0.05\n[estimator]\nkind = "constant_gain"\ngain = 1.0\n'
    )
    env = gym.make(ROBOT_ID, world=world)
    env.reset(seed=3)
    gaps = []
    for _ in range(800):
        obs, _, _, _, info = env.step(np.zeros(2, np.float32))
        gaps.append(obs[:2] - np.array(info["true_pose"][:2]))
    std = np.std(gaps, axis=0)
    assert std == pytest.approx([0.05, 0.05], rel=0.1), std


def test_robot_env_reports_a_cell_only_while_the_ekf_is_confident():
    # [estimator] confidence_m = 1 mm: the EKF's position std (about the 0.05 m pose noise,
    # shrinking only as fast as 0.05 / sqrt(measurements)) never gets there while the robot
    # drives, so no cell change is reported although the robot crosses two cells
    gated = "[noise]\npose = 0.05\n[estimator]\nconfidence_m = 0.001\n"
    cells = {}
    for name, extra in (("gated", gated), ("free", "[noise]\npose = 0.05\n")):
        env = gym.make(ROBOT_ID, world=world_from(ROOM, extra))
        env.reset(seed=0)
        for _ in range(100):  # 5 s at 0.2 m/s: 1 m along the row, from x = 0.75 m
            _, _, _, _, info = env.step(np.array([0.2, 0.2], np.float32))
        cells[name] = info["cell"]
        assert 1.5 < info["true_pose"][0] < 2.0  # truly in column 3 (0.5 m cells)
    assert cells == {"gated": (1, 1), "free": (1, 3)}


def test_robot_env_puts_an_estimate_outside_the_free_space_back_into_its_cell():
    # a constant-gain filter with gain 1 reports each pose measurement alone; with a 1 m
    # pose std in a 0.5 m-cell room most measurements lie in a wall or off the map. As in
    # the robot loop, such an estimate is put back into the reported cell and counted once
    # per excursion: the observation and the reported cell are always free cells
    world = world_from(
        ROOM, '[noise]\npose = 1.0\n[estimator]\nkind = "constant_gain"\ngain = 1.0\n'
    )
    env = gym.make(ROBOT_ID, world=world)
    env.reset(seed=5)
    body = env.unwrapped.body
    moved, now = [], [0]  # the steps at which the estimate was put back; the step
    relocate = body.relocate
    body.relocate = lambda x, y: moved.append(now[0]) or relocate(x, y)
    s = env.unwrapped.params.cell_size
    free = ~env.unwrapped.world.walls
    rows, cols = free.shape
    for now[0] in range(300):
        obs, _, _, _, info = env.step(np.array([0.1, 0.1], np.float32))
        r, c = int(np.floor(obs[1] / s)), int(np.floor(obs[0] / s))
        assert 0 <= r < rows and 0 <= c < cols and free[r, c], (obs, info)
        assert free[info["cell"]]
    excursions = sum(1 for i, k in enumerate(moved) if i == 0 or moved[i - 1] != k - 1)
    assert 20 < excursions < len(moved)  # many, and some last several steps
    assert info["localization_failures"] == excursions


def test_robot_env_without_pose_noise_puts_a_believed_pose_in_a_wall_back_as_the_loop_does():
    # noiseless sensing has no estimator: the believed pose is the true one, outside the
    # free space only if the disc tunnelled into a wall (here forced, at steps 5-7). The
    # robot loop then drives and discretizes from the put-back point; so must Robot-v0
    world = world_from(ROOM, "[continuous]\ncell_size = 0.5\nhysteresis = 0.05\n")
    env = gym.make(ROBOT_ID, world=world)
    env.reset(seed=0)
    body = env.unwrapped.body
    assert body.estimate is None
    tick, steps = body.tick, [0]

    def tunnelled(*args):
        pushes = tick(*args)
        steps[0] += 1
        if 5 <= steps[0] <= 7:
            body.true = body.seen = (0.2, 0.75, 0.0)  # inside the wall left of the start
        return pushes

    body.tick = tunnelled
    for k in range(1, 10):
        obs, _, _, _, info = env.step(np.array([0.0, 0.0], np.float32))
        if 5 <= k <= 7:  # the start cell (1, 1) is x 0.5-1.0 m: put back 0.05 m inside
            assert obs[:2].tolist() == pytest.approx([0.55, 0.75]), k
        assert info["cell"] == (1, 1)
    assert info["localization_failures"] == 1
