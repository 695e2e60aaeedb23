"""The robot team with noise, estimates and the recovery ladder (issue 26, docs/teams.md):
each robot is the lone robot's Body on its disc in the team's one pymunk space."""

from __future__ import annotations

import dataclasses
import hashlib

import numpy as np
import pytest

pytest.importorskip("pymunk")

from apf_robot import params as P  # noqa: E402
from apf_robot.maze.world import load_world, parse_world  # noqa: E402
from apf_robot.robot.team import run_team_robot  # noqa: E402


def _with(world, **tables):
    """``world`` with the tables' keys replaced (``noise=`` a level name or a dict)."""
    params = {t: dict(v) for t, v in world.params.items()}
    for table, keys in tables.items():
        if isinstance(keys, str):
            keys = dataclasses.asdict(P.noise_level(keys))
        params[table] = {**params[table], **keys}
    return dataclasses.replace(world, params=params)


def _digest(run) -> str:
    h = hashlib.sha256()
    c = run.counts
    for a in (c.steps, c.reached, c.raised, c.waits, c.deadlocks, c.unresolved, *c.fields,
              run.time_s, run.makespan_s, run.robot_contacts, run.wall_contacts, run.moves,
              run.recoveries, run.pushes, run.localization_failures, run.deviations):  # fmt: skip
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def corridor(bay: int) -> str:
    """The one-cell corridor of tests/test_team.py with its bay above column ``bay``."""
    top = ["#"] * 13
    top[bay] = "."
    return (
        f'map = """\n#############\n{"".join(top)}\n#S.........G#\n#############\n"""\n'
        "[[robots]]\nstart = [2, 11]\ngoal = [2, 1]\n"
    )


@pytest.mark.parametrize("level", ["low", "medium"])
def test_four_noisy_robots_swap_the_room_corners(level):
    world = _with(load_world("worlds/teams/room_corners.toml"), noise=level)
    run = run_team_robot(world, trials=2, seed=0, time_limit_s=600)
    assert run.counts.reached.all()
    assert not run.stuck.any()
    assert run.robot_contacts.shape == (2,) and (run.robot_contacts >= 0).all()
    assert (run.counts.unresolved == 0).all()
    # no robot arrives sooner than its 13 breadth-first cells of 0.5 m at 0.22 m/s
    assert (run.time_s >= 13 * 0.5 / 0.22).all()
    if level == "medium":  # medium pushes (0.5 a minute): some robot was pushed
        assert run.pushes.sum() > 0


def test_a_robot_acts_on_its_estimate():
    """Pose noise alone (the wheels turn as commanded): a robot (a team of one) drives east
    along a one-cell corridor, where on its true pose its heading error is 0 and it never
    leaves row 1's centre line. Acting on its estimate, it wanders off the line; the
    corridor keeps it within 0.25 - 0.105 m of it (it touches no wall)."""
    from apf_robot.robot.geometry import build

    base = parse_world('map = """\n#############\n#S.........G#\n#############\n"""\n')
    line = build(base, 0.5).frame.centre(1, 1)[1]
    pose_only = {"pose": 0.01, "heading": 0.0087}
    wheels_only = {"wheel_speed": 0.02, "wheel_bias": 0.002}  # low's wheels
    y_off = {}
    for name, noise in (("none", {}), ("pose", pose_only), ("wheels", wheels_only)):
        run = run_team_robot(_with(base, noise=noise), trials=1, seed=0, time_limit_s=600,
                             record_poses=True)  # fmt: skip
        assert run.counts.reached.all()
        poses = run.poses[0][:, 0, :]  # the robot's true poses
        poses = poses[~np.isnan(poses[:, 0])]
        y_off[name] = float(np.abs(poses[:, 1] - line).max())
        assert (run.wall_contacts == 0).all()
    assert y_off["none"] < 1e-9
    assert 5e-4 < y_off["pose"] < 0.25 - 0.105
    # the wheels alone (the robot sees its true pose): they turn it off the line too
    assert 1e-4 < y_off["wheels"] < 0.25 - 0.105


def test_the_same_seed_gives_the_same_noisy_run():
    world = _with(parse_world(corridor(6)), noise="low")
    a, b, c = (run_team_robot(world, trials=1, seed=s, time_limit_s=600) for s in (0, 0, 1))
    assert _digest(a) == _digest(b)
    assert _digest(a) != _digest(c)  # the noise is the seed's


@pytest.mark.parametrize("level", ["none", "low"])
def test_the_corridor_swap_deadlock_is_resolved_on_the_robot(level):
    """Both robots meet in the corridor: a deadlock, resolved by the yielding rule, in each
    trial; with the bay in the middle and at both ends (the other robot yields there:
    tests/test_team.py's two branches). scripts/team_corridor_robot.py runs 20 seeds."""
    for bay, seeds in ((6, (0, 1)), (2, (0,)), (10, (0,))):
        world = _with(parse_world(corridor(bay)), noise=level)
        for seed in seeds:
            run = run_team_robot(world, trials=1, seed=seed, time_limit_s=600)
            assert run.counts.reached.all(), (bay, seed)
            assert (run.counts.deadlocks >= 1).all() and (run.counts.unresolved == 0).all()
            assert (run.robot_contacts == 0).all()


def test_the_recovery_ladder_runs_in_the_team_and_every_robot_still_arrives():
    """With ``[recovery] after_s = 1`` s, shorter than a cell change that starts with a half
    turn (pi / 2.84 rad/s = 1.1 s, then 0.3 m at most 0.22 m/s: 1.4 s more), the ladder runs
    during the robots' moves (its waits and back-ups cost time), and the reservation still
    keeps the discs apart."""
    world = _with(parse_world(corridor(6)), recovery={"after_s": 1.0})
    run = run_team_robot(world, trials=1, seed=0, time_limit_s=600)
    assert (run.recoveries[:, 0] > 0).all()
    assert run.counts.reached.all() and not run.stuck.any()
    assert (run.robot_contacts == 0).all()
    assert (run.counts.unresolved == 0).all()
    plain = run_team_robot(parse_world(corridor(6)), trials=1, seed=0, time_limit_s=600)
    assert plain.recoveries.sum() == 0
    assert run.makespan_s[0] > plain.makespan_s[0]


def test_a_robot_pressed_against_another_starts_the_ladder_after_contact_s():
    from apf_robot.grid.team import _Robot
    from apf_robot.maze.model import maze_model
    from apf_robot.robot.discretize import FreeSpace
    from apf_robot.robot.geometry import build
    from apf_robot.robot.noise import Noise
    from apf_robot.robot.recovery import WAITING
    from apf_robot.robot.team import _recover, _Space
    from apf_robot.robot.team_member import Member

    world = load_world("worlds/teams/room_corners.toml")
    cw = build(world, 0.5)
    free = FreeSpace(cw.frame, world.walls, world.door_mask)
    grid = maze_model(world).grid_space
    # robot 1 at cell (3, 3)'s centre (1.75, 1.75), robot 2 0.15 m east of it: the discs
    # (radius 0.105) overlap; robot 3 alone at (6, 6)
    space = _Space(cw, world.table("robot"), [(1.75, 1.75), (1.9, 1.75), (3.25, 3.25)])
    members = [
        Member(i, Noise(world.table("noise"), 0, i), space, cw, world, grid, free, cell)
        for i, cell in enumerate([(3, 3), (3, 3), (6, 6)])
    ]
    space.space.step(1 / 60)
    bots = [_Robot((3, 3)), _Robot((3, 4)), _Robot((6, 6))]
    held = {(3, 3): 0, (3, 4): 1, (6, 6): 2}
    transit: list = [None, None, None]
    contact_s = world.param("recovery", "contact_s")
    for t in (0.05, 0.05 + contact_s - 0.1, 0.1 + contact_s):
        for i, m in enumerate(members):
            m.sense(t)
            _recover(bots, i, m, held, transit, t)
        pressed = [m.rec.active for m in members]
        assert pressed == ([True, True, False] if t > 0.05 + contact_s else [False] * 3)
    assert members[0].rec.phase == WAITING and members[0].rec.count == 1
    # apart again: the press ends
    space.bodies[1].position = (3.0, 1.75)
    space.space.reindex_shapes_for_body(space.bodies[1])
    space.space.step(1 / 60)
    assert space.touching_robots == [0, 0, 0]


def test_the_ladders_re_plan_gives_up_a_cell_the_robot_has_not_entered():
    """Robot 1 was sent from (3, 3) to (3, 4) and is still in (3, 3) when its ladder reaches
    its fourth rung: the re-plan frees (3, 4) and robot 1 decides again from (3, 3). Robot 2,
    sent on from (5, 5) to (5, 6) and already reported in (5, 6), goes on."""
    from apf_robot.grid.team import _Robot
    from apf_robot.maze.model import maze_model
    from apf_robot.robot.discretize import FreeSpace
    from apf_robot.robot.geometry import build
    from apf_robot.robot.noise import Noise
    from apf_robot.robot.team import _recover, _Space
    from apf_robot.robot.team_member import Member

    world = load_world("worlds/teams/room_corners.toml")
    cw = build(world, 0.5)
    free = FreeSpace(cw.frame, world.walls, world.door_mask)
    grid = maze_model(world).grid_space
    starts = [cw.frame.centre(3, 3), cw.frame.centre(5, 6)]
    space = _Space(cw, world.table("robot"), starts)
    members = [
        Member(i, Noise(world.table("noise"), 0, i), space, cw, world, grid, free, cell)
        for i, cell in enumerate([(3, 3), (5, 6)])
    ]
    bots = [_Robot((3, 4)), _Robot((5, 6))]
    held = {(3, 3): 0, (3, 4): 0, (5, 5): 1, (5, 6): 1}
    transit: list = [(3, 3), (5, 5)]
    after = world.param("recovery", "after_s")
    for m in members:
        m.rec.rung = 3  # wait, back up and rotate have run
    for i, m in enumerate(members):
        _recover(bots, i, m, held, transit, after)
    assert [m.replans for m in members] == [1, 1]
    assert [m.gave_up for m in members] == [1, 0]
    assert bots[0].cell == (3, 3) and transit[0] is None
    assert held == {(3, 3): 0, (5, 5): 1, (5, 6): 1}
    assert bots[1].cell == (5, 6) and transit[1] == (5, 5)


def test_each_robot_draws_its_own_noise():
    """Two robots drive east along two one-cell corridors alike (rows 1 and 3), side by side
    and in step. At noise none their paths are the same, each on its row's centre line; at
    low noise each robot's wheels and measurements are its own draws, so their paths part."""
    from apf_robot.robot.geometry import build

    text = (
        'map = """\n#############\n#S.........G#\n#############\n#...........#\n'
        '#############\n"""\n[[robots]]\nstart = [3, 1]\ngoal = [3, 11]\n'
    )
    base = parse_world(text)
    frame = build(base, 0.5).frame
    lines = np.array([frame.centre(1, 1)[1], frame.centre(3, 1)[1]])
    apart = {}
    for level in ("none", "low"):
        run = run_team_robot(_with(base, noise=level), trials=1, seed=0, time_limit_s=600,
                             record_poses=True)  # fmt: skip
        assert run.counts.reached.all()
        poses = run.poses[0]
        both = ~np.isnan(poses[:, :, 0]).any(axis=1)  # both robots still on their way
        off = poses[both, :, 1] - lines  # each robot's distance off its line (m)
        apart[level] = float(np.abs(off[:, 0] - off[:, 1]).max())
    assert apart["none"] < 1e-9
    assert apart["low"] > 1e-4


def test_orca_drives_noisy_wheels():
    """With ORCA on at noise medium, the commands ORCA changes go through each robot's noisy
    wheels (`Member.command_motion`), and every robot still arrives without contact."""
    pytest.importorskip("pyrvo")
    world = _with(load_world("worlds/teams/room_corners.toml"), noise="medium", team={"orca": "on"})
    run = run_team_robot(world, trials=1, seed=0, time_limit_s=600)
    assert run.orca_changes.sum() > 0
    assert run.counts.reached.all() and (run.robot_contacts == 0).all()


def test_a_deviation_to_a_free_cell_moves_the_reservation_there():
    """Robot 1 was sent from (3, 3) to (3, 4), and its reported cell becomes (4, 3), a free
    cell it was not sent to: it is sent on to (4, 3), (3, 4) is freed and (3, 3) stays held
    until it arrives. Robot 2, whose reported cell becomes (5, 6), held by robot 3, reserves
    nothing and keeps its cell."""
    from apf_robot.grid.team import _Robot, _Team
    from apf_robot.maze.model import maze_model
    from apf_robot.maze.team import team_of
    from apf_robot.robot.discretize import FreeSpace
    from apf_robot.robot.geometry import build
    from apf_robot.robot.noise import Noise
    from apf_robot.robot.team import _reported, _Space
    from apf_robot.robot.team_member import Member

    world = load_world("worlds/teams/room_corners.toml")
    cw = build(world, 0.5)
    free = FreeSpace(cw.frame, world.walls, world.door_mask)
    grid = maze_model(world).grid_space
    cells = [(4, 3), (5, 6), (5, 6)]  # where each robot's estimate is now
    space = _Space(
        cw, world.table("robot"), [cw.frame.centre(*c) for c in [(3, 3), (5, 5), (1, 1)]]
    )
    members = [
        Member(i, Noise(world.table("noise"), 0, i), space, cw, world, grid, free, c)
        for i, c in enumerate(cells)
    ]
    bots = [_Robot((3, 4)), _Robot((5, 5)), _Robot((5, 6))]
    held = {(3, 3): 0, (3, 4): 0, (5, 5): 1, (5, 6): 2}
    transit: list = [(3, 3), None, None]
    team = _Team(world, team_of(world), "private")
    for i in (0, 1):
        _reported(team, bots, i, members[i], 0, held, transit)
    assert [m.deviations for m in members[:2]] == [1, 1]
    assert bots[0].cell == (4, 3) and transit[0] == (3, 3)
    assert bots[1].cell == (5, 5) and transit[1] is None
    assert held == {(3, 3): 0, (4, 3): 0, (5, 5): 1, (5, 6): 2}


def test_a_robot_waiting_at_its_cell_is_not_stalled():
    """A robot waiting at its cell's centre by the team's rules (not sent anywhere, not
    pressed) for ten times ``after_s`` runs no recovery and has no stalled time; one on its
    way to a cell for as long starts the ladder once ``after_s`` has passed."""
    from apf_robot.grid.team import _Robot
    from apf_robot.maze.model import maze_model
    from apf_robot.robot.discretize import FreeSpace
    from apf_robot.robot.geometry import build
    from apf_robot.robot.noise import Noise
    from apf_robot.robot.team import _recover, _Space
    from apf_robot.robot.team_member import Member

    world = load_world("worlds/teams/room_corners.toml")
    cw = build(world, 0.5)
    free = FreeSpace(cw.frame, world.walls, world.door_mask)
    grid = maze_model(world).grid_space
    space = _Space(cw, world.table("robot"), [cw.frame.centre(3, 3), cw.frame.centre(6, 6)])
    members = [
        Member(i, Noise(world.table("noise"), 0, i), space, cw, world, grid, free, c)
        for i, c in enumerate([(3, 3), (6, 6)])
    ]
    bots = [_Robot((3, 3)), _Robot((6, 7))]
    held = {(3, 3): 0, (6, 6): 1, (6, 7): 1}
    transit: list = [None, (6, 6)]  # robot 1 waits; robot 2 is on its way to (6, 7)
    after = world.param("recovery", "after_s")
    started = None
    for k in range(1, 201):
        t = k * after / 20  # to ten times after_s
        for i, m in enumerate(members):
            _recover(bots, i, m, held, transit, t)
        if started is None and members[1].rec.count:
            started = t
        assert not members[0].rec.active and members[0].rec.stalled(t) == 0
    assert members[0].rec.count == 0
    assert started is not None and after <= started < after + after / 20 + 1e-9


def test_violent_pushes_never_fling_a_team_robot_through_the_walls():
    """At high*8 (pushes of 12 N s, 16 a minute) every disc stays inside the map's frame,
    its bounds written here from the map's size: the team's physics steps are split as a
    lone robot's are. Unsplit, robots of this run left the map by metres (x -15 m)."""
    import dataclasses

    from apf_robot.maze.world import load_world
    from apf_robot.params import noise_level
    from apf_robot.robot.team import run_team_robot

    world = load_world("worlds/teams/corridor_swap.toml")
    world = world.with_params(noise=dataclasses.asdict(noise_level("high*8")))
    s = world.param("continuous", "cell_size")
    rows, cols = world.shape
    run = run_team_robot(world, trials=1, seed=0, time_limit_s=120.0, record_poses=True)
    x, y = run.poses[0][:, :, 0], run.poses[0][:, :, 1]
    seen = ~np.isnan(x)
    assert seen.sum() > 500 and run.counts.robots and run.pushes.sum() > 20
    assert ((x[seen] > 0) & (x[seen] < cols * s) & (y[seen] > 0) & (y[seen] < rows * s)).all()
