"""A team's run in a rerun recording: every robot with its own colour and trajectory
(issue 26, docs/teams.md).

A team run has no observer: it is logged after it has run, into the recording that
`apf_robot.files.recording.Recorder` opened (the world, the meta data, the map's own
robot's starting field). Each robot has its subtree ``world/robots/{robot}/`` (its name,
escaped as a rerun path part), as Rerun's own examples keep one entity per object:

- ``start`` and ``goal``: its cells, in its colour (static);
- ``position``: its place at each lockstep step (grid, timeline ``step``: the team's
  steps across the run) or its true position every ``ContinuousParams.pose_period_s`` (robot,
  timeline ``sim_time``: the simulated seconds across the run); its colour, radius and
  label are logged once, static, and the positions are sent bare (``send_columns``);
- ``trajectory``: its path in each trial, one line strip logged at the trial's end;
- ``scan`` (a world with ``[lidar]``): its kept scans (one per simulated second), cast
  against the walls and the other robots, as world-frame points.

The colour is the robot's place in the team in `PALETTE` (16 fixed colours, one per
robot a world may hold: `apf_robot.maze.team.MAX_ROBOTS`). Per trial, ``stats/team/``
holds the makespan, the robot-robot contacts and the deadlocks, and ``events`` a line.
The field shown (``field/``) is the map's own robot's: at the start and, learned, at the
end of the last trial. The paths are listed in `apf_robot.files.entities`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import rerun as rr

from apf_robot.files import entities as E
from apf_robot.maze.team import MAX_ROBOTS

if TYPE_CHECKING:
    from apf_robot.files.recording import Recorder
    from apf_robot.grid.team import TeamTrials
    from apf_robot.robot.team import TeamRobotTrials

# tab10, then six more far from it and from each other: one colour per robot, by its place
PALETTE: tuple[tuple[int, int, int], ...] = (
    (31, 119, 180),
    (255, 127, 14),
    (44, 160, 44),
    (214, 39, 40),
    (148, 103, 189),
    (140, 86, 75),
    (227, 119, 194),
    (127, 127, 127),
    (188, 189, 34),
    (23, 190, 207),
    (0, 0, 128),
    (128, 0, 0),
    (0, 128, 128),
    (255, 215, 0),
    (0, 0, 0),
    (170, 255, 195),
)
assert len(PALETTE) == MAX_ROBOTS  # a robot without a colour would share another's


def robot_path(entity: E.Entity, name: str) -> str:
    """The path of ``entity`` (one of a robot's, ``world/robots/{robot}/...``) for the robot
    ``name``, escaped as rerun escapes one path part (a ``/`` in a name stays in it)."""
    return entity.path.replace(E.ROBOT, rr.escape_entity_path_part(name))


def _static(rec: Recorder, robots: Any, scans: bool = False) -> None:
    """Each robot's start, goal and the look of its position and trajectory, once."""
    s = rec.frame.cell_size
    for i, r in enumerate(robots):
        colour = PALETTE[i]
        for entity, cell, fill in ((E.ROBOT_START, r.start, True), (E.ROBOT_GOAL, r.goal, False)):
            rec.rec.log(
                robot_path(entity, r.name),
                rr.Boxes2D(
                    mins=[[cell[1] * s + 0.2 * s, cell[0] * s + 0.2 * s]],
                    sizes=[[0.6 * s, 0.6 * s]],
                    colors=[colour],
                    labels=[r.name] if fill else None,
                    radii=0.04 * s,
                ),
                static=True,
            )
        rec.rec.log(
            robot_path(E.ROBOT_POSITION, r.name),
            rr.Points2D.from_fields(colors=[colour], radii=0.3 * s, labels=[r.name]),
            static=True,
        )
        rec.rec.log(
            robot_path(E.ROBOT_TRAJECTORY, r.name),
            rr.LineStrips2D.from_fields(colors=[colour], radii=0.03 * s),
            static=True,
        )
        if scans:
            rec.rec.log(
                robot_path(E.ROBOT_SCAN, r.name),
                rr.Points2D.from_fields(colors=[colour], radii=0.02),
                static=True,
            )


def _trial_end(
    rec: Recorder, t: int, robots: Any, strips: list[np.ndarray], team: dict[str, Any]
) -> None:
    """Trial ``t``'s (0-based) strips, series and event, at the timelines' current time."""
    for r, strip in zip(robots, strips, strict=True):
        if len(strip):
            rec.rec.log(robot_path(E.ROBOT_TRAJECTORY, r.name), rr.LineStrips2D([strip]))
    for name in ("makespan", "robot_contacts", "deadlocks"):
        rec.rec.log(E.stats_entity(f"team/{name}").path, rr.Scalars(float(team[name])))
    reached = sum(team["reached"])
    rec.event(
        f"trial {t + 1}: {reached} of {len(robots)} robots reached their goals, makespan "
        f"{team['makespan']:g}{team['unit']}, {team['robot_contacts']} robot-robot contacts, "
        f"{team['deadlocks']} deadlocks",
        "INFO" if reached == len(robots) else "WARN",
    )


def record_team_grid(
    rec: Recorder, team: TeamTrials, field: Any, trials: int | None = None
) -> None:
    """A grid team run (`apf_robot.grid.team.run_team_grid` with ``record=True``) into
    ``rec``, a grid recording of the team's world.

    Args:
        rec: the open recorder (cells as units).
        team: the run, with its positions.
        field: the map's own robot's learned field, logged at the end.
        trials: the first trials to record (a run that failed partway), or None: all.

    Raises:
        ValueError: the run kept no positions (a run without ``record=True``).
    """
    trials = team.makespan.size if trials is None else trials
    if len(team.positions) < trials:
        raise ValueError("record_team_grid: the run kept no positions; run it with record=True")
    _static(rec, team.robots)
    base = 0
    for t, pos in enumerate(team.positions[:trials]):
        strips = []
        for i, r in enumerate(team.robots):
            # the steps it was on the map, and the one it arrived on its goal (flag 0 there)
            on = pos[:, i, 2] == 1
            last = int(np.flatnonzero(on)[-1]) + 1 if on.any() else 0
            k = np.arange(min(last + 1, len(pos)))
            xy = np.stack([pos[k, i, 1] + 0.5, pos[k, i, 0] + 0.5], 1) * rec.frame.cell_size
            _positions(rec, r.name, t, rr.TimeColumn("step", sequence=base + k), xy)
            strips.append(xy)
        base += int(team.makespan[t])
        rec.rec.set_time("trial", sequence=t + 1)
        rec.rec.set_time("step", sequence=base)
        _trial_end(
            rec, t, team.robots, strips,
            {"makespan": int(team.makespan[t]), "robot_contacts": int(team.robot_contacts[t]),
             "deadlocks": int(team.deadlocks[t]), "reached": team.reached[:, t], "unit": " steps"},
        )  # fmt: skip
    rec.log_field(field)


def record_team_robot(
    rec: Recorder, run: TeamRobotTrials, field: Any, trials: int | None = None
) -> None:
    """A robot team run (`apf_robot.robot.team.run_team_robot` with ``record_poses=True``)
    into ``rec``, a continuous recording of the team's world.

    Args:
        rec: the open recorder (metres).
        run: the run, with its poses.
        field: the map's own robot's learned field, logged at the end.
        trials: the first trials to record (a run that failed partway), or None: all.

    Raises:
        ValueError: the run kept no poses (a run without ``record_poses=True``).
    """
    counts = run.counts
    trials = run.makespan_s.size if trials is None else trials
    if len(run.poses) < trials:
        raise ValueError("record_team_robot: the run kept no poses; run it with record_poses=True")
    _static(rec, counts.robots, any(run.scans))
    offset = 0.0
    for t in range(trials):
        times, poses = run.pose_times[t], run.poses[t]
        for i, r in enumerate(counts.robots):
            kept = [k for k in run.scans[t] if k.robot == i]
            if kept:
                points = [k.scan.points(*k.poses[i]).astype(np.float32) for k in kept]
                rec.rec.send_columns(
                    robot_path(E.ROBOT_SCAN, r.name),
                    indexes=[
                        rr.TimeColumn("trial", sequence=np.full(len(kept), t + 1)),
                        rr.TimeColumn("sim_time", duration=[offset + k.scan.t for k in kept]),
                    ],
                    columns=rr.Points2D.columns(
                        positions=np.concatenate(points).reshape(-1, 2)
                    ).partition([len(p) for p in points]),
                )
        strips = []
        for i, r in enumerate(counts.robots):
            on = ~np.isnan(poses[:, i, 0])
            xy = poses[on, i, :2]
            _positions(rec, r.name, t, rr.TimeColumn("sim_time", duration=offset + times[on]), xy)
            strips.append(xy)
        offset += float(run.makespan_s[t])
        rec.rec.set_time("trial", sequence=t + 1)
        rec.rec.set_time("sim_time", duration=offset)
        _trial_end(
            rec, t, counts.robots, strips,
            {"makespan": round(float(run.makespan_s[t]), 2),
             "robot_contacts": int(run.robot_contacts[t]), "deadlocks": int(counts.deadlocks[t]),
             "reached": counts.reached[:, t], "unit": " s"},
        )  # fmt: skip
    rec.log_field(field)


def _positions(rec: Recorder, name: str, t: int, when: Any, xy: np.ndarray) -> None:
    """Robot ``name``'s positions ``xy`` (m, ``(n, 2)``) in trial ``t`` (0-based), on the
    trial timeline and ``when`` (the grid's ``step`` or the robot's ``sim_time`` column)."""
    rec.rec.send_columns(
        robot_path(E.ROBOT_POSITION, name),
        indexes=[rr.TimeColumn("trial", sequence=np.full(len(xy), t + 1)), when],
        columns=rr.Points2D.columns(positions=xy),
    )


def record_partial_team(rec: Recorder, out: TeamTrials | TeamRobotTrials) -> int:
    """The trials that finished of a team run that failed partway (an error, Ctrl-C) into
    ``rec``, as a lone robot's recording keeps what ran: ``out`` is what the team runner
    handed its ``partial`` list (`apf_robot.grid.team.run_team_grid`,
    `apf_robot.robot.team.run_team_robot`), run with its positions or poses kept. Each
    finished trial is logged as `record_team` logs it; the trial that failed is not (its
    positions are kept at its end), and an event says so. The field logged is the map's
    own robot's as the run left it, the failed trial's raises included.

    Returns:
        The number of trials recorded.
    """
    from apf_robot.robot.team import TeamRobotTrials

    if isinstance(out, TeamRobotTrials):
        done = len(out.poses)
        record_team_robot(rec, out, out.counts.potentials(0), trials=done)
    else:
        done = len(out.positions)
        record_team_grid(rec, out, out.potentials(0), trials=done)
    rec.event(
        f"the team's run failed in trial {done + 1}: its {done} finished trial(s) are "
        "recorded, that trial is not",
        "ERROR",
    )
    return done


def record_team(rec: Recorder, run: Any) -> None:
    """A team run of ``run`` (the CLI's: a `apf_robot.runs.GridRun` with a team, or a
    `apf_robot.robot.team_run.TeamRobotRun`) into ``rec``."""
    from apf_robot.robot.team_run import TeamRobotRun

    if isinstance(run, TeamRobotRun):
        record_team_robot(rec, run.team, run.team.counts.potentials(0))
    else:
        record_team_grid(rec, run.team, run.team.potentials(0))
