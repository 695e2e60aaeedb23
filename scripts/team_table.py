"""The team table of docs/teams.md ("Measured"): several robots on the grid, in lockstep.

    python scripts/team_table.py   # about 1-2 min on 2 cores (plain Python)

writes docs/generated/team_table.md and docs/generated/team_noise_table.md (and prints
them). Rows:

- ``key_door`` with 2, 4 and 8 robots, all bound for key_door's own goal ``G``: robot 1 on
  the map's ``S``, the others on free cells spread over the map (every k-th free cell in
  reading order, the key, the doors and the goal left out), each under private and shared
  memory;
- the corridor swap (worlds/teams/corridor_swap.toml), private and shared (their goals
  differ, so shared shares nothing and the rows must agree);
- 4 robots swapping an open room's corners (worlds/teams/room_corners.toml);
- 4 robots on the office map (worlds/teams/office_team.toml), from the open-plan area to
  the west room behind the door, private and shared.

Figures per row, over ``--seeds`` seeds of ``--trials`` trials each (a team is one
simulation): the share of trials in which every robot reached its goal; the makespan
(lockstep steps until the last robot reached) of trial 1 and of the last trial, median over
the seeds; robot-robot contacts (read off the positions: two robots in one cell, or a swap),
summed; deadlocks detected and those unresolved, summed. Each figure holds for its world
alone.

Then the robot team (`apf_robot.robot.team`, one pymunk space, noise none): the corridor
swap and the room corners from the world's own field, key_door_team from the field its grid
team learned; success, makespan in simulated seconds, robot-robot and wall contacts
(pymunk's), deadlocks, each row with ORCA off and on (``[team] orca``; the on rows need
pyrvo, the ``orca`` extra, and are left out without it), and with ORCA on, the robot-ticks
whose command ORCA changed. A row's off and on runs start from the same learned fields.

Then the robot team with noise (`apf_robot.robot.team_member`: each robot the lone robot's
Body, acting on its own EKF estimate, with the recovery ladder), ORCA off, at noise none,
low, medium and high, on the corridor swap and the room corners from the world's own field:
success, makespans, robot-robot and wall contacts, the recovery ladder's phases, pushes,
localisation failures, deadlocks and unresolved deadlocks, robots stuck. It is written to
docs/generated/team_noise_table.md; ``--part noise`` runs and writes this table alone.
"""

from __future__ import annotations

import argparse
import dataclasses
import statistics
import time
from pathlib import Path

from apf_robot.grid.team import run_team_grid
from apf_robot.maze.team import TeamRobot
from apf_robot.maze.world import World, load_world
from apf_robot.params import ORCA_TIME_HORIZON_S, noise_level
from apf_robot.robot.team import run_team_robot

ROOT = Path(__file__).resolve().parent.parent


def spread(world: World, n: int) -> World:
    """``world`` with ``n - 1`` more robots bound for its goal, on every k-th free cell."""
    cells = [
        (r, c)
        for r in range(world.shape[0])
        for c in range(world.shape[1])
        if not world.walls[r, c] and not world.door_mask[r, c]
        and (r, c) not in (world.start, world.goal, world.key)
    ]  # fmt: skip
    k = len(cells) // n
    starts = [cells[k // 2 + j * k] for j in range(n - 1)]
    robots = tuple(TeamRobot(f"robot {j + 2}", s, world.goal) for j, s in enumerate(starts))
    return dataclasses.replace(world, robots=robots)


def with_memory(world: World, memory: str) -> World:
    params = {t: dict(v) for t, v in world.params.items()}
    params["team"]["memory"] = memory
    return dataclasses.replace(world, params=params)


def row(label: str, world: World, trials: int, seeds: int, max_steps: int) -> dict:
    runs = [run_team_grid(world, trials=trials, max_steps=max_steps, seed=s) for s in range(seeds)]
    return {
        "row": label,
        "robots": len(runs[0].robots),
        "memory": world.param("team", "memory"),
        "success": sum(int(r.reached.all(axis=0).sum()) for r in runs) / (seeds * trials),
        "first": statistics.median(int(r.makespan[0]) for r in runs),
        "last": statistics.median(int(r.makespan[-1]) for r in runs),
        "contacts": sum(int(r.robot_contacts.sum()) for r in runs),
        "deadlocks": sum(int(r.deadlocks.sum()) for r in runs),
        "unresolved": sum(int(r.unresolved.sum()) for r in runs),
    }


def with_orca(world: World, orca: str) -> World:
    params = {t: dict(v) for t, v in world.params.items()}
    params.setdefault("team", {})["orca"] = orca
    return dataclasses.replace(world, params=params)


def robot_rows(label: str, world: World, learn: int, trials: int, seeds: int) -> list[dict]:
    """The robot team (`apf_robot.robot.team`) from the field its grid team learned in
    ``learn`` trials (the world's own field when 0), ORCA off and (with pyrvo) on."""
    learned = [
        run_team_grid(world, trials=learn, max_steps=5000, seed=s) if learn else None
        for s in range(seeds)
    ]
    try:
        import pyrvo  # noqa: F401
    except ImportError:
        modes = ["off"]
    else:
        modes = ["off", "on"]
    out = []
    for orca in modes:
        w = with_orca(world, orca)
        runs = [run_team_robot(w, trials=trials, seed=s, learned=learned[s]) for s in range(seeds)]
        out.append(_robot_row(label, orca, learn, runs, seeds, trials))
    return out


def _robot_row(label: str, orca: str, learn: int, runs: list, seeds: int, trials: int) -> dict:
    return {
        "row": label,
        "orca": orca,
        "changes": sum(int(r.orca_changes.sum()) for r in runs),
        "robots": len(runs[0].counts.robots),
        "learn": learn,
        "success": sum(int(r.counts.reached.all(axis=0).sum()) for r in runs) / (seeds * trials),
        "first": statistics.median(float(r.makespan_s[0]) for r in runs),
        "last": statistics.median(float(r.makespan_s[-1]) for r in runs),
        "contacts": sum(int(r.robot_contacts.sum()) for r in runs),
        "walls": sum(int(r.wall_contacts.sum()) for r in runs),
        "deadlocks": sum(int(r.counts.deadlocks.sum()) for r in runs),
    }


def with_noise(world: World, level: str) -> World:
    params = {t: dict(v) for t, v in world.params.items()}
    params["noise"] = dataclasses.asdict(noise_level(level))
    return dataclasses.replace(world, params=params)


def noise_rows(label: str, world: World, trials: int, seeds: int) -> list[dict]:
    """The robot team (ORCA off) at noise none, low, medium and high, from the world's field."""
    out = []
    for level in ("none", "low", "medium", "high"):
        w = with_noise(world, level)
        began = time.process_time()
        runs = [run_team_robot(w, trials=trials, seed=s) for s in range(seeds)]
        r = _robot_row(label, "off", 0, runs, seeds, trials)
        r.update(
            level=level,
            recoveries=sum(int(x.recoveries.sum()) for x in runs),
            pushes=sum(int(x.pushes.sum()) for x in runs),
            lost=sum(int(x.localization_failures.sum()) for x in runs),
            unresolved=sum(int(x.counts.unresolved.sum()) for x in runs),
            stuck=sum(int(x.stuck.sum()) for x in runs),
            cpu=time.process_time() - began,
        )
        out.append(r)
    return out


def noise_table(corridor: World, room: World, trials: int, seeds: int) -> str:
    """The markdown of the robot team with noise (docs/generated/team_noise_table.md)."""
    t0 = time.process_time()
    rows = [
        *noise_rows("corridor swap", corridor, trials, seeds),
        *noise_rows("room corners", room, trials, seeds),
    ]
    head = (
        "| on the robot | robots | noise | all reached | makespan trial 1 (s) "
        "| makespan last trial (s) | robot contacts | wall contacts | recoveries | pushes "
        "| localisation failures | deadlocks | unresolved | stuck | CPU (s) |\n"
        "|---|---:|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    body = "".join(
        f"| {r['row']} | {r['robots']} | {r['level']} | {100 * r['success']:.0f} % | "
        f"{r['first']:.1f} | {r['last']:.1f} | {r['contacts']} | {r['walls']} | "
        f"{r['recoveries']} | {r['pushes']} | {r['lost']} | {r['deadlocks']} | "
        f"{r['unresolved']} | {r['stuck']} | {r['cpu']:.0f} |\n"
        for r in rows
    )
    note = (
        f"\nWith noise: {seeds} seeds x {trials} trials per row, ORCA off, no lidar, the "
        "world's own field, the EKF; makespans are medians over the seeds, counts sums. "
        f"CPU time of this table {time.process_time() - t0:.0f} s.\n"
    )
    return head + body + note


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--trials", type=int, default=20)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--max-steps", type=int, default=5000)
    ap.add_argument("--robot-trials", type=int, default=3)
    ap.add_argument("--robot-seeds", type=int, default=2)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "generated" / "team_table.md")
    ap.add_argument("--noise-seeds", type=int, default=3)
    ap.add_argument("--noise-trials", type=int, default=3)
    ap.add_argument(
        "--noise-out", type=Path, default=ROOT / "docs" / "generated" / "team_noise_table.md"
    )
    ap.add_argument("--part", choices=("all", "noise"), default="all")
    a = ap.parse_args()
    t0 = time.process_time()
    corridor = load_world(ROOT / "worlds" / "teams" / "corridor_swap.toml")
    room = load_world(ROOT / "worlds" / "teams" / "room_corners.toml")
    noisy = noise_table(corridor, room, a.noise_trials, a.noise_seeds)
    a.noise_out.parent.mkdir(parents=True, exist_ok=True)
    a.noise_out.write_text(noisy)
    print(noisy)
    if a.part == "noise":
        return 0
    key_door = load_world("key_door")
    rows = []
    for n in (2, 4, 8):
        for memory in ("private", "shared"):
            w = with_memory(spread(key_door, n), memory)
            rows.append(row(f"key_door, {n} robots to G", w, a.trials, a.seeds, a.max_steps))
    for memory in ("private", "shared"):
        w = with_memory(corridor, memory)
        rows.append(row("corridor swap", w, a.trials, a.seeds, a.max_steps))
    rows.append(row("room corners", room, a.trials, a.seeds, a.max_steps))
    office = load_world(ROOT / "worlds" / "teams" / "office_team.toml")
    for memory in ("private", "shared"):
        w = with_memory(office, memory)
        rows.append(row("office map, 4 robots", w, a.trials, a.seeds, a.max_steps))
    head = (
        "| world | robots | memory | all reached | makespan trial 1 | makespan last trial "
        "| robot contacts | deadlocks | unresolved |\n"
        "|---|---:|---|---:|---:|---:|---:|---:|---:|\n"
    )
    body = "".join(
        f"| {r['row']} | {r['robots']} | {r['memory']} | {100 * r['success']:.0f} % | "
        f"{r['first']:g} | {r['last']:g} | {r['contacts']} | {r['deadlocks']} | "
        f"{r['unresolved']} |\n"
        for r in rows
    )
    note = (
        f"\nOn the grid: {a.seeds} seeds x {a.trials} trials per row, step limit "
        f"{a.max_steps}; makespans are medians over the seeds; counts are sums.\n"
    )
    robot = [
        *robot_rows("corridor swap", corridor, 0, a.robot_trials, a.robot_seeds),
        *robot_rows("room corners", room, 0, a.robot_trials, a.robot_seeds),
        *robot_rows("key_door_team (4 robots)", load_world(ROOT / "worlds" / "teams" /
                    "key_door_team.toml"), a.trials, a.robot_trials, a.robot_seeds),
        *robot_rows("office map, 4 robots", office, a.trials, a.robot_trials, a.robot_seeds),
    ]  # fmt: skip
    robot_head = (
        "\n| on the robot | robots | grid trials first | ORCA | all reached "
        "| makespan trial 1 (s) | makespan last trial (s) | robot contacts | wall contacts "
        "| deadlocks | commands ORCA changed |\n"
        "|---|---:|---:|---|---:|---:|---:|---:|---:|---:|---:|\n"
    )
    robot_body = "".join(
        f"| {r['row']} | {r['robots']} | {r['learn']} | {r['orca']} | "
        f"{100 * r['success']:.0f} % | {r['first']:.1f} | {r['last']:.1f} | {r['contacts']} | "
        f"{r['walls']} | {r['deadlocks']} | {r['changes'] if r['orca'] == 'on' else ''} |\n"
        for r in robot
    )
    robot_note = (
        f"\nOn the robot: {a.robot_seeds} seeds x {a.robot_trials} trials per row, noise "
        "none, no lidar; ORCA's time horizon "
        f"{ORCA_TIME_HORIZON_S:g} s; key_door_team and the office map start from the fields "
        f"their grid teams learned in {a.trials} trials (the same fields with ORCA off and "
        "on); commands ORCA changed are robot-ticks (20 Hz) summed over the row. CPU time of "
        f"the whole script {time.process_time() - t0:.0f} s.\n"
    )
    text = head + body + note + robot_head + robot_body + robot_note
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
