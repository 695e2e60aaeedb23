"""Text renderings of result documents: terminal summaries, Markdown tables, maze pictures.

Every function takes plain values (a result document, a world) and returns a string; the
command line prints them, and scripts write them into ``docs/``.
"""

from __future__ import annotations

import math
import os
import sys
import threading
import time

import numpy as np

from apf_robot.errors import InputError
from apf_robot.maze.world import World
from apf_robot.messages import cut
from apf_robot.method.space import StateSpace
from apf_robot.outcomes import REACHED


def info_text(f: dict) -> str:
    """``apf-robot info``: a world's figures (from
    [`apf_robot.maze.model.figures`][apf_robot.maze.model.figures])."""
    lines = [f"{f['world']}: {f['description']}" if f["description"] else f["world"]]
    lines.append(f"  file            {f['world_file']}")
    lines.append(
        f"  size            {f['rows']} rows x {f['cols']} columns, {f['states']} "
        "states" + (" (row, col, has_key)" if f["has_key"] else " (row, col)")
    )
    lines.append(
        f"  sources         {f['attractive_sources']} attractive, "
        f"{f['repulsive_sources']} repulsive"
        + (
            f" ({f['repulsive_sources_by_key']['1']} with the key, "
            f"{f['repulsive_sources_by_key']['0']} without)"
            if f["has_key"]
            else ""
        )
    )
    lines.append(f"  optimal path    {f['optimal_steps']} steps (breadth-first search)")
    p = f["parameters"]
    lines.append(
        f"  parameters      rho0 {p['field']['rho0']}, d "
        f"{p['field']['quadratic_radius']}, fill speed {p['planner']['fill_speed']}, "
        f"rewards {p['rewards']['goal']} / {p['rewards']['obstacle']}"
    )
    return "\n".join(lines)


SETTLED_TRIALS = 5
"""How many optimal trials in a row, up to the last, a run needs before a summary calls it
settled: a last trial alone that takes the optimal steps is not convergence."""


def settled_text(conv: int | None, n: int, optimal) -> str:
    """A run's convergence in words: settled only when the last `SETTLED_TRIALS`
    trials (or more) all take the optimal ``optimal`` steps (``conv``: the first trial of
    that run of optimal trials, or None; ``n``: the number of trials)."""
    if conv is None:
        return f"not settled within {n} trials"
    run = n - conv + 1
    if run >= SETTLED_TRIALS:
        return f"every trial from {conv} on takes the optimal {optimal} steps ({run} trials)"
    return (
        f"not settled: only the last {run} trial(s) take the optimal {optimal} steps; "
        f"settled needs {SETTLED_TRIALS} in a row"
    )


def run_summary(doc: dict) -> str:
    """A run document (grid or robot, one simulation) in five lines, and a sixth with the
    cells discovered when the map was unknown."""
    trials = doc["trials"]
    steps = [t["steps"] for t in trials]
    longest = int(np.argmax(steps))
    reached = sum(t["outcome"] == "reached" for t in trials)
    conv = doc["converged_trial"]
    # a map the agent did not know: say so, and what it found
    knowledge = doc.get("parameters", {}).get("knowledge", {})
    unknown = knowledge.get("map") == "unknown" and "discovered" in trials[0]
    found = (
        [
            f"  map learned     {sum(t['discovered'] for t in trials)} cells discovered "
            f"({sensed_by(doc)}), {sum(t['obstacles_discovered'] for t in trials)} of them "
            "obstacles"
            + (
                f", {sum(t['false_obstacles'] for t in trials)} false"
                if "false_obstacles" in trials[0] and doc.get("parameters", {}).get("lidar")
                else ""
            )
        ]
        if unknown
        else []
    )
    # a world that changed: the optimum is the last version's, and trial 1 ran in the first
    applied = any(e.get("applied_before_trial") for e in doc.get("events", []))
    return "\n".join(
        [
            f"{doc['world']} ({doc['mode']}, seed {doc['seed']}"
            + (", map unknown" if unknown else "")
            + (f", robot 1 of {len(doc['robots'])}" if doc.get("team") else "")
            + f"): {len(trials)} trials, "
            f"{reached} reached the goal; optimal path {doc['optimal_steps']} steps"
            + (" (after the last event)" if applied else ""),
            f"  trial 1         {steps[0]} steps ({trials[0]['outcome']})",
            f"  longest         trial {longest + 1}, {steps[longest]} steps",
            f"  last            trial {len(trials)}, {steps[-1]} steps ({trials[-1]['outcome']})",
            "  converged       "
            + (
                settled_text(conv, len(trials), doc["optimal_steps"])
                if conv
                else f"robot 1 took {steps[-1]} steps in the last trial, {doc['optimal_steps']} "
                "alone: a team's robot is not held to its lone optimum (the team's waits and "
                "yields); the team's settling is below"
                if doc.get("team") and steps[-1] != doc["optimal_steps"]
                else f"not settled within {len(trials)} trials: the last took {steps[-1]} "
                f"steps (optimal {doc['optimal_steps']})"
                if steps[-1] != doc["optimal_steps"]
                else f"not settled within {len(trials)} trials: an earlier trial after the "
                "first optimal one was longer"
            ),
            *found,
            *events_lines(doc),
            *movers_lines(doc),
            *team_lines(doc),
        ]
    )


def sensed_by(doc: dict) -> str:
    """What sensed a run's discovered cells on an unknown map, for its summary: the counts
    are not alike (docs/unknown-worlds.md#what-a-discovery-counts). A robot with a lidar
    (its document's ``parameters.lidar``) counts the cells its occupancy map made
    obstacles, and the free cells it sees are not counted (the free-space assumption
    already believes them free); the grid, and a robot without a lidar, count every cell
    within ``[knowledge] sense_radius`` that became known, free ones too."""
    params = doc.get("parameters", {})
    lidar = params.get("lidar")
    if doc.get("mode") != "grid" and lidar:
        return f"lidar, range {lidar['range_max_m']:g} m: the cells its map made obstacles"
    radius = params.get("knowledge", {}).get("sense_radius")
    return f"sense radius {radius}: the cells that became known, free ones too"


def team_lines(doc: dict) -> list[str]:
    """A team's run (a world with ``[[robots]]``) in a run summary: the lines above are the
    map's own robot's, these the team's (none without a team)."""
    team = doc.get("team")
    if not team:
        return []
    n = len(team)
    robot = "makespan_s" in team[0]  # the robot team's makespan is in seconds
    key, unit = ("makespan_s", " s") if robot else ("makespan", " steps")
    return [
        f"  team            {len(doc['robots'])} robots; all reached their goals in "
        f"{sum(t['all_reached'] for t in team)} of {n} trials; makespan trial 1 "
        f"{team[0][key]:g}{unit}, trial {n} {team[-1][key]:g}{unit}",
        f"  team settled    {team_settled_text(doc)}",
        f"  team contacts   {sum(t['robot_contacts'] for t in team)} robot-robot; "
        + deadlocks_text(
            sum(t["deadlocks"] for t in team), sum(t["unresolved_deadlocks"] for t in team)
        ),
        *(
            [  # the robot team: its discs' wall contacts, its recoveries, its speed
                f"  team robots     {sum(t['wall_contacts'] for t in team)} wall contact(s); "
                f"{sum(t.get('recoveries', 0) for t in team)} recoveries; "
                f"{doc['real_time_factor']:.0f}x real time ({doc['wall_time_s']:.1f} s)"
            ]
            if robot
            else []
        ),
    ]


def team_settled_trial(doc: dict) -> int | None:
    """The trial from which a team's run repeats itself up to the last: in each of those
    trials every robot reached its goal, and each robot took the same steps as in the last
    (lockstep steps on the grid, cell changes on the robot). None when the last trial does
    not have every robot reach. A team has no breadth-first optimum to settle on (its
    robots' lone optima are lower bounds the waits and yields may keep it above), so the
    team settles when it stops changing (docs/changing-worlds.md#teams).

    Args:
        doc: a run document with ``robots`` and ``team``.

    Returns:
        The 1-based first trial of the repeating run, or None.
    """
    per_trial = list(
        zip(
            *([(t["steps"], t["outcome"]) for t in r["trials"]] for r in doc["robots"]), strict=True
        )
    )
    last = per_trial[-1]
    if not all(o == REACHED for _, o in last):
        return None
    first = len(per_trial)
    while first > 1 and per_trial[first - 2] == last:
        first -= 1
    return first


def team_settled_text(doc: dict) -> str:
    """A team's settling in words (`team_settled_trial`): settled when the last
    `SETTLED_TRIALS` trials (or more) repeat."""
    n = len(doc["team"])
    first = team_settled_trial(doc)
    if first is None:
        return f"not settled: not every robot reached its goal in trial {n}"
    run = n - first + 1
    if run < SETTLED_TRIALS:
        return (
            f"not settled: only the last {run} trial(s) repeat (every robot reaching its goal "
            f"in the same steps); settled needs {SETTLED_TRIALS} in a row"
        )
    steps = ", ".join(str(r["trials"][-1]["steps"]) for r in doc["robots"])
    return (
        f"every trial from {first} on repeats ({run} trials): every robot reaches its goal, "
        f"each in the same steps ({steps})"
    )


def deadlocks_text(found: int, unresolved: int) -> str:
    """A team's deadlocks in words: how many were detected and how the yielding rule
    (docs/teams.md, rule 4) ended them. A standoff is one deadlock however long it lasts."""
    if not found:
        return "no deadlock"
    if not unresolved:
        return f"deadlocks {found} detected, each resolved by a robot yielding"
    return (
        f"deadlocks {found} detected, {found - unresolved} resolved by a robot yielding, "
        f"{unresolved} unresolved (neither robot could yield: both waited)"
    )


def events_lines(doc: dict) -> list[str]:
    """A changing world's events in a run summary, one line each (none without events):
    when each was applied and what it left, and how many trials could not reach the goal."""
    out = []
    for e in doc.get("events", []):
        what = next(k for k in ("block", "free", "door") if k in e)
        detail = e[what] if what == "door" else f"{len(e[what])} cell(s)"
        at = e["applied_before_trial"]
        if "applied_in_trials" in e:  # a robot's at_time_s: within every trial
            when = (
                f"at {e['at_time_s']:g} s within each trial, applied in "
                f"{e['applied_in_trials']} of {len(doc['trials'])} trial(s) "
                f"({e['waited_in_trials']} waited for the robot to leave its cells)"
            )
        elif at is None:
            when = "not applied (after the last trial, or a robot's at_time_s)"
        elif e["goal_reachable_after"]:
            when = f"before trial {at}; optimal path then {e['optimal_steps_after']} steps"
        else:
            when = f"before trial {at}; the goal cannot be reached then"
        out.append(f"  event {e['event']}         {what} {detail}, {when}")
    cut = sum(bool(t.get("goal_unreachable")) for t in doc.get("trials", []))
    if cut:
        out.append(f"  goal unreachable in {cut} trial(s) (the world's events cut it off)")
    return out


def movers_lines(doc: dict) -> list[str]:
    """A world with ``[[movers]]`` in a run summary (none without): what the trial records
    hold of them, summed over the run, and the trials they touched. On the grid,
    ``mover_waits`` (moves held while a mover covered the cell chosen: the agent stays, a
    step of its trial) and ``mover_contacts`` (the agent's cell newly covered); on the
    robot, ``mover_contacts`` (new touches of its disc and a mover's, from pymunk)."""
    trials = doc.get("trials", [])
    if not trials or "mover_contacts" not in trials[0]:
        return []
    contacts = sum(t["mover_contacts"] for t in trials)
    touched = sum(bool(t["mover_contacts"]) for t in trials)
    said = f"{contacts} contact(s) with a mover, in {touched} of {len(trials)} trial(s)"
    if "mover_waits" not in trials[0]:
        return [f"  movers          {said}"]
    waits = sum(t["mover_waits"] for t in trials)
    return [
        f"  movers          {waits} wait(s) (moves held while a mover covered the cell "
        f"chosen: counted in the steps above); {said}"
    ]


def robot_speed(doc: dict) -> str:
    """The real-time factor line of a robot run document."""
    return (
        f"  robot           {doc['real_time_factor']:.0f}x real time "
        f"({sum(t['sim_time_s'] for t in doc['trials']):.0f} s simulated in "
        f"{doc['wall_time_s']:.1f} s)"
    )


def robot_events(doc: dict) -> str:
    """The robot's wall contacts, deepest penetration and localisation failures over a run
    document's trials, the trials that had any contact, and (when the robot estimates its
    pose) its mean and largest localisation error, in one line."""
    trials = doc["trials"]
    contacts = sum(t["collisions"] for t in trials)
    deepest = max((t["max_penetration_m"] for t in trials), default=0.0)
    lost = sum(t["localization_failures"] for t in trials)
    touched = [t["trial"] for t in trials if t["collisions"]]
    where = ""
    if touched:
        shown = ", ".join(str(t) for t in touched[:8]) + (", ..." if len(touched) > 8 else "")
        where = f" in {len(touched)} trial(s): {shown}"
    errors = [t.get("localization_error_mean_m", 0.0) for t in trials]
    error = ""
    if any(errors):  # an estimate, not the true pose (pose noise or the lidar's filter)
        worst = max(t.get("localization_error_max_m", 0.0) for t in trials)
        error = (
            f"; localisation error {100 * sum(errors) / len(errors):.1f} cm mean, "
            f"{100 * worst:.1f} cm largest"
        )
    return (
        f"  walls           {contacts} contact(s){where}; deepest penetration "
        f"{1000 * deepest:.1f} mm; {lost} localisation failure(s){error}"
    )


def compare_text(doc: dict) -> str:
    """A ``compare`` document: the trials side by side, agreement, transfer (a team's:
    `team_compare_text`)."""
    if "not_compared" in doc:
        return team_compare_text(doc)
    cell = doc["continuous"]["parameters"]["continuous"]["cell_size"]
    lines = [
        f"{doc['world']}, seed {doc['seed']}: grid against robot (cell {cell} m), "
        f"optimal {doc['grid']['optimal_steps']} steps",
        noise_text(doc["continuous"]["parameters"]),
        f"{'trial':>5} | {'grid steps':>10} {'outcome':<10} | {'robot steps':>11} "
        f"{'outcome':<10} {'path m':>8} {'steps x cell':>12} {'hits':>4} {'dev':>4} "
        f"{'sim s':>8}",
    ]
    for g, c in zip(doc["grid"]["trials"], doc["continuous"]["trials"], strict=True):
        lines.append(
            f"{g['trial']:>5} | {g['steps']:>10} {g['outcome']:<10} | {c['steps']:>11} "
            f"{c['outcome']:<10} {c['path_length_m']:>8.1f} {c['steps'] * cell:>12.1f} "
            f"{c['collisions']:>4} {c['deviations']:>4} {c['sim_time_s']:>8.0f}"
        )
    lines += events_lines(doc["grid"])  # a world that changed: both ran its at_trial events
    grid_trials, robot_trials = doc["grid"]["trials"], doc["continuous"]["trials"]
    if "mover_waits" in grid_trials[0]:  # a world with [[movers]]
        lines.append(
            f"movers: grid {sum(t['mover_waits'] for t in grid_trials)} waits, "
            f"{sum(t['mover_contacts'] for t in grid_trials)} contacts; robot "
            f"{sum(t.get('mover_contacts', 0) for t in robot_trials)} contacts "
            "(decisions compared with the grid's waits left out)"
        )
    a = doc["agreement"]
    n = len(doc["grid"]["trials"])

    def settled(t):
        if t is not None and n - t + 1 >= SETTLED_TRIALS:
            return f"trial {t}"
        if t is not None:
            return f"not settled (only the last {n - t + 1} of {n} trials optimal)"
        return f"never within {n} trials"

    lines.append(
        f"converged: grid {settled(doc['grid']['converged_trial'])}, robot "
        f"{settled(doc['continuous']['converged_trial'])}"
    )
    lines.append(
        f"same planner decisions: {a['same']} of {a['decisions_compared']} "
        f"({100 * a['fraction']:.1f} %)"
    )
    if a["first_divergence"]:
        f = a["first_divergence"]
        lines.append(
            f"first divergence: trial {f['trial']}, step {f['step']}, robot at "
            f"{f['robot_state']}: {f['reason']}"
        )
    t = doc["transfer"]
    lines.append(
        f"transfer: the grid-learned field on the robot: {t['steps']} steps "
        f"({t['outcome']}), {t['path_length_m']:.1f} m, {t['collisions']} hits, "
        f"{t['sim_time_s']:.0f} s"
    )
    return "\n".join(lines)


def noise_text(params: dict) -> str:
    """The robot's noise in a ``compare`` report, from its run's ``parameters``: the level
    ``--noise`` named, or the world's own ``[noise]`` table (its nonzero keys). The grid
    has no noise."""
    level = params.get("noise_level")
    if level is not None:
        return f"robot noise: level {level} (the grid has none)"
    nonzero = {k: v for k, v in params.get("noise", {}).items() if v}
    if not nonzero:
        return "robot noise: none (the world's [noise] table is all 0; the grid has none)"
    keys = ", ".join(f"{k} {v:g}" for k, v in nonzero.items())
    return f"robot noise: the world's [noise] table, {keys} (the grid has none)"


def team_compare_text(doc: dict) -> str:
    """A team's ``compare`` document: each robot's trials and the team's, grid against
    robot, then the transfer, and what was not compared."""
    g, c = doc["grid"], doc["continuous"]
    lines = [
        f"{doc['world']}, seed {doc['seed']}: grid team against robot team, "
        f"{len(g['robots'])} robots",
        noise_text(c["parameters"]),
        f"{'trial':>5} | {'grid makespan':>13} {'all':>4} {'contacts':>8} | "
        f"{'robot makespan s':>16} {'all':>4} {'contacts':>8} {'walls':>5}",
    ]
    for gt, ct in zip(g["team"], c["team"], strict=True):
        lines.append(
            f"{gt['trial']:>5} | {gt['makespan']:>13} {'yes' if gt['all_reached'] else 'no':>4} "
            f"{gt['robot_contacts']:>8} | {ct['makespan_s']:>16.1f} "
            f"{'yes' if ct['all_reached'] else 'no':>4} {ct['robot_contacts']:>8} "
            f"{ct['wall_contacts']:>5}"
        )
    for gr, cr in zip(g["robots"], c["robots"], strict=True):
        steps = ", ".join(  # the grid's steps less its waits: cell changes, as the robot's
            f"{a['steps'] - a['waits']}/{b['steps']}"
            for a, b in zip(gr["trials"], cr["trials"], strict=True)
        )
        reached = (
            sum(t["outcome"] == "reached" for t in gr["trials"]),
            sum(t["outcome"] == "reached" for t in cr["trials"]),
        )
        lines.append(
            f"  {gr['name']}: cell moves grid/robot per trial {steps}; reached {reached[0]} and "
            f"{reached[1]} of {len(gr['trials'])}"
        )
    t = doc["transfer"]["team"]
    lines.append(
        f"transfer: the grid team's fields on the robot team: all reached "
        f"{'yes' if t['all_reached'] else 'no'}, makespan {t['makespan_s']:.1f} s, "
        f"{t['robot_contacts']} robot contacts, {t['wall_contacts']} wall contacts"
    )
    for what, why in doc["not_compared"].items():
        lines.append(f"not compared: {what}: {why}")
    return "\n".join(lines)


def table1_markdown(rows: list[dict]) -> str:
    """Table 1 as Markdown; published rows are marked as such."""

    def num(x):
        if x is None:
            return "n/a"
        return f"{x:.0f}" if float(x).is_integer() or abs(x) >= 100 else f"{x:.1f}"

    lines = [
        "| Method | Step limit | L1 | P1 (%) | L2 | P2 (%) | Source |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        src = "published in the paper" if r["published"] else "computed here"
        lines.append(
            f"| {r['method']} | {r['step_limit']} | {num(r['L1'])} | {num(r['P1'])} "
            f"| {num(r['L2'])} | {num(r['P2'])} | {src} |"
        )
    return "\n".join(lines)


def draw_path(world: World, space: StateSpace, path: np.ndarray) -> str:
    """The maze as text with a path drawn on it: ``o`` without the key, ``*`` with it,
    ``+`` on cells walked both ways (out to the key and back)."""
    pic = world.cells.copy()
    r, c, k = space.cell(np.asarray(path))
    for rr, cc, kk in zip(r, c, k, strict=True):
        mark = "*" if kk else "o"
        if pic[rr, cc] == ".":
            pic[rr, cc] = mark
        elif pic[rr, cc] in "o*" and pic[rr, cc] != mark:
            pic[rr, cc] = "+"
    return "\n".join("".join(row) for row in pic)


def parameter_table_markdown(tables: tuple[str, ...] | None = None) -> str:
    """Every world-file key (of ``tables``, default all) with its default, unit and range,
    from [`apf_robot.params`][apf_robot.params].

    The docs carry this table between ``<!-- parameters [TABLE ...] -->`` markers; a test
    keeps the two equal, so the documentation cannot drift from the code.
    """
    from apf_robot import params as P

    lines = ["| table | key | default | unit | allowed | meaning |", "|---|---|---:|---|---|---|"]
    for table, cls in P.TABLES.items():
        if tables is not None and table not in tables:
            continue
        for key, (default, s) in P.settings(cls).items():
            if isinstance(default, str):
                shown = f'"{default}"'
            else:
                shown = "inf" if default == float("inf") else f"{default:g}"
            lines.append(f"| `[{table}]` | `{key}` | {shown} | {s.unit} | {s.rule} | {s.doc} |")
    return "\n".join(lines)


def study_text(doc: dict) -> str:
    """The noise study per level: learning on the robot and transfer of the grid's field."""
    opt = doc["optimal_steps"]
    lines = [
        f"{doc['world']}, seed {doc['seed']}: {doc['simulations']} simulations, "
        f"{doc['trials']} learning trials, {doc['transfer_trials']} transfer trials; optimal "
        f"{opt} steps" + (" (after the last event)" if doc.get("events") else ""),
        *events_lines({"events": doc.get("events", [])}),
        f"{'level':<7} {'run':<9} {'reached':>8} {'extra':>6} {'10% at':>6} {'dev/tr':>7} "
        f"{'mis/tr':>7} {'hit/tr':>7} {'rec/tr':>7} {'push/tr':>7} {'same':>6}",
    ]
    for lv in doc["levels"]:
        for kind in ("learning", "transfer"):
            k = lv[kind]
            per = k["per_trial"]
            extra = k.get("mean_extra_steps")
            at = k.get("median_within_10pct_from_trial") if kind == "learning" else None
            lines.append(
                f"{lv['level']:<7} {kind:<9} {100 * k['success_rate']:>7.1f}% "
                f"{'n/a' if extra is None else f'{extra:.1f}':>6} "
                f"{'' if kind == 'transfer' else ('never' if at is None else at):>6} "
                f"{per['deviations']:>7.2f} {per['misreports']:>7.2f} {per['collisions']:>7.2f} "
                f"{per['recoveries']:>7.2f} {per['pushes']:>7.2f} "
                f"{100 * k['agreement']['fraction']:>5.1f}%"
            )
    lines.extend(study_movers_lines(doc))
    lines.append(
        "extra: mean steps above the optimum of the trials that reached the goal; "
        "10% at: the trial from which the median trial stays within 10 % of the "
        "optimum; same: planner decisions equal to the grid's with the same seed"
    )
    return "\n".join(lines)


def study_movers_lines(doc: dict) -> list[str]:
    """A study's mover contacts per trial (a world with ``[[movers]]``), per level the
    robot's, then the grid's contacts and waits; nothing without movers."""
    movers = doc["grid"].get("movers")
    if movers is None:
        return []
    out = [
        f"{lv['level']:<7} mover contacts per trial: learning "
        f"{lv['learning']['per_trial']['mover_contacts']:.2f}, transfer "
        f"{lv['transfer']['per_trial']['mover_contacts']:.2f}"
        for lv in doc["levels"]
    ]
    for kind in ("learning", "transfer"):
        m = movers[kind]
        out.append(
            f"grid    {kind}: mover contacts per trial {m['mover_contacts_per_trial']:.2f}, "
            f"waits per trial {m['mover_waits_per_trial']:.2f}"
        )
    return out


def baselines_markdown(doc: dict) -> str:
    """An ``apf-robot baselines`` document's ``methods`` as a Markdown table.

    Steps are medians over simulations; "settles" is the trial by which half the
    simulations take the optimal path in every later trial ("never" if fewer than half do
    within the run); "settled" is the share of simulations that do. "Reached" is the share
    of all trials (every simulation's) that reached the goal, and the outcome of most of the
    others: a short "first trial" that reached nothing (plain descent stopping at a local
    minimum) is not read as a fast one.
    """

    def steps(x):
        if x is None:
            return "n/a"
        return f"{x:,.0f}" if float(x).is_integer() else f"{x:,.1f}"

    def rate(x):
        return "n/a" if x is None else f"{x / 1e6:.2f} M"

    def reached(outcomes):
        if not outcomes or not sum(outcomes.values()):
            return "n/a"
        total, hit = sum(outcomes.values()), outcomes.get("reached", 0)
        # rounded down to 0.1 %: a share short of all never shows as 100 %, nor one above
        # none as 0 %
        share = math.floor(1000 * hit / total) / 10
        text = "100 %" if hit == total else f"{share:g} %" if share or not hit else "<0.1 %"
        others = {k: v for k, v in outcomes.items() if k != "reached" and v}
        if others:
            text += f" (rest: {max(others, key=others.__getitem__).replace('_', ' ')})"
        return text

    at = list(doc["methods"][0]["steps_at"]) if doc["methods"] else []
    lines = [
        "| Method | First trial | Reached | Settles (median simulation) | "
        + " | ".join(f"Trial {t}" for t in at)
        + " | Settled | Decisions/s |",
        "|---|---:|---:|---:|" + "---:|" * len(at) + "---:|---:|",
    ]
    for m in doc["methods"]:
        settles = "never" if m["settled_trial"] is None else f"trial {m['settled_trial']}"
        lines.append(
            f"| {m['method']} | {steps(m['first_trial_steps'])} | "
            f"{reached(m.get('outcomes'))} | {settles} | "
            + " | ".join(steps(m["steps_at"][t]) for t in at)
            + f" | {100 * m['settled_share']:.0f} % | {rate(m['decisions_per_s'])} |"
        )
    return "\n".join(lines)


def baselines_events_lines(doc: dict) -> list[str]:
    """A ``baselines`` document's events (a world that changes), one line each as a run
    summary prints them (`events_lines`), and the trials of each simulation whose world
    leaves the goal unreachable."""
    out = events_lines({"events": doc.get("events", [])})  # its trials are a count here
    rows = doc["methods"][-1].get("phases", []) if doc["methods"] else []
    cut = sum(p["trials"] for p in rows if p["optimal_steps"] is None)
    if cut:
        out.append(f"  goal unreachable in {cut} trial(s) (the world's events cut it off)")
    return out


def baselines_movers_markdown(doc: dict) -> str:
    """A ``baselines`` document's counts among movers (a world with ``[[movers]]``): per
    method the mean contacts and waits per trial (`apf_robot.grid.movers_learners`)."""
    methods = [m for m in doc["methods"] if "mover_contacts" in m]
    if not methods:
        return ""
    lines = ["| Method | Mover contacts per trial | Mover waits per trial |", "|---|---:|---:|"]
    for m in methods:
        n = sum(len(t) for t in m["mover_contacts"]["per_trial"])
        c, w = m["mover_contacts"]["total"] / n, m["mover_waits"]["total"] / n
        lines.append(f"| {m['method']} | {c:.2f} | {w:.2f} |")
    return "\n".join(lines)


def baselines_phases_markdown(doc: dict) -> str:
    """A ``baselines`` document's rows phase by phase (a world that changes): per method and
    phase, the share of the phase's trials that reached the goal and the trial by which the
    median simulation settled on that phase's own optimum."""
    methods = [m for m in doc["methods"] if m.get("phases")]
    if not methods:
        return ""
    heads = []
    for p in methods[0]["phases"]:
        last = p["first_trial"] + p["trials"] - 1
        opt = "goal cut off" if p["optimal_steps"] is None else f"optimal {p['optimal_steps']}"
        heads.append(f"Trials {p['first_trial']}-{last} ({opt})")
    lines = [
        "| Method | " + " | ".join(heads) + " |",
        "|---|" + "---:|" * len(heads),
    ]
    for m in methods:
        cells = []
        for p in m["phases"]:
            total = sum(p["outcomes"].values())
            hit = p["outcomes"]["reached"]
            share = "100 %" if hit == total else f"{math.floor(1000 * hit / total) / 10:g} %"
            settles = "never" if p["settled_trial"] is None else f"trial {p['settled_trial']}"
            cells.append(f"reached {share}, settles {settles}")
        lines.append(f"| {m['method']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


PROGRESS_S = 10.0  # seconds between progress lines when stderr is not a terminal


def progress_period() -> float:
    """Seconds between progress lines: ``APF_ROBOT_PROGRESS_S`` (default
    `PROGRESS_S`), a finite number > 0."""
    text = os.environ.get("APF_ROBOT_PROGRESS_S")
    if text is None:
        return PROGRESS_S
    from apf_robot.params import plain_number

    value = plain_number(text)  # plain ASCII decimals only
    if not (math.isfinite(value) and 0 < value <= 86400):
        raise InputError(
            f"APF_ROBOT_PROGRESS_S={cut(text, 40)}: must be a number of seconds in (0, 86400]"
        )
    return value


class ProgressLines:
    """Progress for a stderr that is not a terminal (a log file, a pipe, a CI job): one
    line every `progress_period` seconds, at a steady pace whether or not anything
    finished meanwhile, and one at the end. ``update(n)`` counts ``n`` more units done;
    use as a context manager."""

    disable = False

    def __init__(self, total: int, desc: str, unit: str = "trial", stream=None):
        self.total, self.desc, self.unit = total, desc, unit
        self.stream = stream or sys.stderr
        self.period = progress_period()
        self.n = 0
        self.t0 = time.monotonic()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def line(self) -> str:
        pct = 100 * self.n / self.total if self.total else 100.0
        return (
            f"{self.desc}: {self.n:,}/{self.total:,} {self.unit}s ({pct:.0f} %), "
            f"{time.monotonic() - self.t0:.0f} s"
        )

    def _run(self) -> None:
        while not self._stop.wait(self.period):
            print(self.line(), file=self.stream, flush=True)

    def update(self, n: int = 1) -> None:
        self.n += n

    def close(self, final: bool = True) -> None:
        """Stop the lines; with ``final``, print the last one (the count at the end)."""
        if not self._stop.is_set():
            self._stop.set()
            self._thread.join()
            if final:
                print(self.line(), file=self.stream, flush=True)

    def __enter__(self) -> ProgressLines:
        return self

    def __exit__(self, exc_type, *exc) -> None:
        self.close(final=exc_type is None)  # a failed run ends on its one-line error
