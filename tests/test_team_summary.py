"""What a team's run summary says (issue 26, docs/changing-worlds.md#teams): its deadlocks
counted once per standoff and said with how they ended, and the team's settling rule (the
team repeats itself), not robot 1 against its lone optimum."""

from pathlib import Path

import numpy as np

from apf_robot.cli import main
from apf_robot.grid.team import run_team_grid
from apf_robot.maze.world import parse_world
from apf_robot.report import SETTLED_TRIALS, team_settled_text, team_settled_trial
from apf_robot.robot.team import run_team_robot
from tests.test_team_lidar import CORRIDOR

SWAP = Path(__file__).resolve().parent.parent / "worlds" / "teams" / "corridor_swap.toml"


def test_a_standoff_no_robot_can_yield_in_is_one_deadlock_grid_and_robot():
    """Two robots face each other in a one-cell corridor with no bay (nothing else moves):
    one standoff a trial, however long they wait. It was counted again every `patience`
    waits (18 a trial on the grid in 30 steps; 266,580 on the robot in its 20,000 s)."""
    world = parse_world(CORRIDOR)
    grid = run_team_grid(world, trials=2, max_steps=30, seed=0, record=True)
    for pos in grid.positions:  # the standoff read off the positions: stopped a cell apart
        last = pos[-1]
        assert abs(last[0, 1] - last[1, 1]) == 1 and (pos[-10:] == last).all()
    assert grid.deadlocks.tolist() == [1, 1] and grid.unresolved.tolist() == [1, 1]
    robot = run_team_robot(world, trials=1, seed=0, time_limit_s=12.0)
    assert not robot.counts.reached.any()
    assert robot.counts.deadlocks.tolist() == [1] and robot.counts.unresolved.tolist() == [1]


def test_the_corridor_swap_summary_says_its_deadlocks_were_resolved_and_the_team_settled(capsys):
    """The corridor swap meets once a trial in the corridor and one robot yields into the
    bay (cell (1, 6), the only cell off row 2): the bay entries counted from the positions
    are the deadlocks the summary says were detected and resolved; every trial repeats, so
    the team is settled, though robot 1 is above its lone 10-step optimum."""
    world = parse_world(SWAP.read_text())
    trials = SETTLED_TRIALS + 1
    run = run_team_grid(world, trials=trials, max_steps=200, seed=0, record=True)
    bay = sum(int(np.sum((pos[1:, :, 0] == 1) & (pos[:-1, :, 0] == 2))) for pos in run.positions)
    assert bay == trials
    assert main(["run", str(SWAP), "--trials", str(trials)]) == 0
    text = capsys.readouterr().out
    assert f"deadlocks {bay} detected, each resolved by a robot yielding" in text
    assert f"every trial from 1 on repeats ({trials} trials)" in text
    assert "not settled" not in text
    assert "robot 1 took 15 steps in the last trial, 10 alone" in text


def _doc(steps: list[tuple[int, int]], reached: list[bool] | None = None) -> dict:
    """A two-robot team document: per trial, each robot's steps."""
    ok = reached or [True] * len(steps)
    robots = [
        {
            "name": f"robot {i + 1}",
            "trials": [
                {"trial": t + 1, "steps": s[i], "outcome": "reached" if ok[t] else "step_limit"}
                for t, s in enumerate(steps)
            ],
        }
        for i in range(2)
    ]
    return {"robots": robots, "team": [{"trial": t + 1} for t in range(len(steps))]}


def test_the_team_settles_when_its_trials_repeat():
    """Hand-made runs: trials 3-7 repeat (5 in a row: settled from 3); a change in one
    robot's steps breaks the run; a last trial in which a robot did not reach is not
    settled; fewer than `SETTLED_TRIALS` repeats is not settled."""
    assert SETTLED_TRIALS == 5
    doc = _doc([(30, 20), (18, 12), *[(15, 12)] * 5])
    assert team_settled_trial(doc) == 3
    assert team_settled_text(doc).startswith("every trial from 3 on repeats (5 trials)")
    assert "(15, 12)" in team_settled_text(doc)
    doc = _doc([*[(15, 12)] * 4, (15, 13), (15, 12)])
    assert team_settled_trial(doc) == 6
    assert "only the last 1 trial(s) repeat" in team_settled_text(doc)
    doc = _doc([(15, 12)] * 6, reached=[True] * 5 + [False])
    assert team_settled_trial(doc) is None
    assert team_settled_text(doc) == "not settled: not every robot reached its goal in trial 6"


def test_a_standoff_resolved_on_a_later_try_is_one_deadlock_none_unresolved(monkeypatch):
    """Rule 4 by hand: a standoff no robot can yield in at its first try (no bay), still
    none at its second, then a bay at its third, is one deadlock, resolved (the yield found
    on a later try ends it: ``unresolved`` counts the standoffs no yield ended). A bay is
    stood in for `_bay`, so that the counting alone is under test."""
    from types import SimpleNamespace

    from apf_robot.grid import team as T

    bays = iter([None, None, None, None, [(2, 2)]])  # two tries a call find no bay, then one
    monkeypatch.setattr(T, "_bay", lambda *a: next(bays))
    bots = [T._Robot((1, 1)), T._Robot((1, 2))]
    out = SimpleNamespace(deadlocks=np.zeros(1, dtype=int), unresolved=np.zeros(1, dtype=int))
    T._deadlock(None, bots, 0, 1, 0, {}, out, 0)
    assert (out.deadlocks[0], out.unresolved[0]) == (1, 1)  # tried once: unresolved
    T._deadlock(None, bots, 1, 0, 0, {}, out, 0)
    assert (out.deadlocks[0], out.unresolved[0]) == (1, 1)  # the same standoff, once
    T._deadlock(None, bots, 0, 1, 0, {}, out, 0)
    assert (out.deadlocks[0], out.unresolved[0]) == (1, 0)  # the third try's bay ended it
    assert bots[0].stuck_with == bots[1].stuck_with == -1
    assert bots[1].path == [(2, 2)] and bots[1].yields_to == 0  # the higher index yields


def test_a_team_is_settled_only_on_settled_trials_repeats_reached_each_time():
    """The boundary by hand: 4 repeats of 5 needed is not settled; a trial with the same
    steps in which a robot did not reach (its step limit) is no repeat of a reached one."""
    doc = _doc([(30, 20), *[(15, 12)] * 4])
    assert team_settled_trial(doc) == 2
    assert "only the last 4 trial(s) repeat" in team_settled_text(doc)
    doc = _doc([(15, 12)] * 6, reached=[True, False, True, True, True, True])
    assert team_settled_trial(doc) == 3
    assert "only the last 4 trial(s) repeat" in team_settled_text(doc)
