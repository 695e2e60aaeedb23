"""MiniGrid both ways: an environment as a [`World`][apf_robot.maze.world.World], and a learned
path played back in MiniGrid itself (the ``minigrid`` extra; imported only when called).

**In** ([`from_minigrid`][apf_robot.gym.minigrid.from_minigrid]), after ``env.reset(seed=...)``.
What maps, cell by cell (MiniGrid's ``(x, y)`` is our ``(col, row)``):

- ``Wall`` -> wall; ``Goal`` -> the goal; the agent's position -> the start;
- one ``Key`` with the one locked ``Door`` it opens -> the key and a door cell;
- closed or open unlocked doors -> free cells (MiniGrid opens them with one ``toggle``);
- ``Lava`` -> a punishing terminal state: a repulsive source with the obstacle reward, as
  walls are, but moves into it are not blocked; a trial that enters it ends with outcome
  ``failed`` (`TabularModel.failure`).
  The cells are kept in ``World.lava`` (``World.cells`` keeps them as walls, for pictures
  and the robot, which must not drive over lava). The method never enters lava (its
  potential is ``+inf``), LRTA* never does (it treats the move as blocked), Q-learning does
  while it learns. A replay that enters lava ends as ``failed`` (MiniGrid ends the episode,
  reward 0).
- Unlock: the goal is the locked door (the mission is to open it); KeyCorridor: the goal is
  the ball behind the locked door (the mission is to pick it up).

Anything else (boxes, balls that are not the mission's object, several keys, a locked door
without its key, a mission without a goal square) is refused with one line naming it.

**Out** ([`minigrid_replay`][apf_robot.gym.minigrid.minigrid_replay]): a path of cells becomes
MiniGrid actions: turns (left, right) to face the next cell, ``pickup`` for the key, ``toggle`` for
a closed door, then ``forward``; KeyCorridor's last step is ``pickup`` of the ball (after a ``drop``
of the key on a free neighbouring cell, as MiniGrid's agent carries one object), Unlock's a
``toggle``. The reward and step count are MiniGrid's own."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal, overload

import numpy as np

from apf_robot import engine as E
from apf_robot import params as P
from apf_robot.errors import ArgumentError, MinigridError
from apf_robot.gym.minigrid_mdp import (
    FAMILIES,
    MinigridModel,
    check_same_env,
    from_minigrid_mdp,
    learned_actions,
)
from apf_robot.gym.minigrid_mdp import env_name as _env_name
from apf_robot.maze.world import DOOR, FREE, GOAL, KEY, START, WALL, World
from apf_robot.outcomes import FAILED, REACHED, STEP_LIMIT, converged_trial
from apf_robot.params import TRIAL_STEPS

# MiniGrid's action numbers (minigrid.core.actions.Actions) and directions (0 = +x, 1 = +y)
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE = 0, 1, 2, 3, 4, 5
DIRECTION = {(0, 1): 0, (1, 0): 1, (0, -1): 2, (-1, 0): 3}  # (drow, dcol) -> agent_dir
STEP = {d: rc for rc, d in DIRECTION.items()}


def family(env_id: str) -> str | None:
    """The MiniGrid family of an env id (``MiniGrid-LavaCrossingS9N1-v0``: ``LavaCrossing``),
    or None for an id that is not ``MiniGrid-...``."""
    import re

    m = re.fullmatch(r"MiniGrid-([A-Za-z]+?)(?:S\d+[A-Za-z0-9]*)?(?:-.*)?", env_id)
    return m.group(1) if m else None


def check_env_id(env_id: Any) -> str:
    """``env_id`` if it names a registered MiniGrid env of a supported family (`FAMILIES`);
    else a [`MinigridError`][apf_robot.errors.MinigridError] listing the families, before
    Gymnasium is asked to make it (an id of another package, CarRacing say, would import
    what may be missing)."""
    import gymnasium
    import minigrid  # noqa: F401  (registers the MiniGrid ids)

    from apf_robot.messages import closest, cut, suggest

    supported = f"families: {','.join(FAMILIES)}"
    if not isinstance(env_id, str):
        raise MinigridError(f"env_id must be a MiniGrid env id (str), not {type(env_id).__name__}")
    shown = cut(env_id) if len(env_id) <= 30 else f"an env id of {len(env_id):,} characters"
    ids = [i for i in gymnasium.registry if family(i) in FAMILIES]
    fam = family(env_id)
    if fam not in FAMILIES:
        typo = fam is not None and closest(fam, FAMILIES) is not None  # DoorKy, not GoToDoor
        hint = suggest(env_id, ids, supported) if typo else supported
        raise MinigridError(f"{shown}: not a supported MiniGrid family; {hint}")
    if env_id not in gymnasium.registry:
        raise MinigridError(f"{shown}: no such environment; {suggest(env_id, ids, supported)}")
    return env_id


@dataclass(frozen=True)
class MinigridReplay:
    """A path played in MiniGrid.

    Attributes:
        success: the episode ended with a positive reward.
        reward: MiniGrid's summed reward of the episode.
        env_steps: MiniGrid actions taken (turns, moves, pick-ups, toggles).
        outcome: ``reached``, ``failed`` (lava), ``step_limit`` (MiniGrid truncated the
            episode) or ``incomplete`` (the path ended first).
    """

    success: bool
    reward: float
    env_steps: int
    outcome: str


@dataclass(frozen=True)
class Layout:
    """What the action planner needs of a MiniGrid env at its reset state."""

    start_dir: int
    occupied: np.ndarray  # (rows, cols) bool: a cell holding an object (wall, door, key, ...)
    closed_doors: frozenset[tuple[int, int]]
    key: tuple[int, int] | None
    goal: tuple[int, int]
    goal_kind: str  # "square", "ball" (pick it up) or "door" (open it)
    lava: frozenset[tuple[int, int]]


def _read(env: Any) -> tuple[World, Layout]:
    u = getattr(env, "unwrapped", env)
    name = _env_name(env)
    if not hasattr(u, "agent_dir") or not hasattr(u, "put_obj"):  # MiniGridEnv's own
        raise MinigridError(
            f"{name}: is not a MiniGrid environment (no MiniGrid grid and agent); give a "
            "MiniGrid env id such as MiniGrid-DoorKey-8x8-v0"
        )
    if getattr(u, "grid", None) is None or getattr(u, "agent_pos", None) is None:
        raise MinigridError(f"{name}: the env has no grid yet; call env.reset(seed=...) first")
    if getattr(u, "step_count", 0) != 0:
        raise MinigridError(f"{name}: the env has taken steps; call env.reset(seed=...) first")
    cls = type(u).__name__
    rows, cols = u.height, u.width
    cells = np.full((rows, cols), FREE, dtype="<U1")
    occupied = np.zeros((rows, cols), dtype=bool)
    goals, keys, locked, closed, lava, balls, other = [], [], [], set(), [], [], []
    for x in range(cols):
        for y in range(rows):
            obj = u.grid.get(x, y)
            if obj is None:
                continue
            rc = (y, x)
            occupied[rc] = True  # MiniGrid drops only onto an empty cell
            kind = obj.type
            if kind == "wall":
                cells[rc] = WALL
            elif kind == "goal":
                goals.append(rc)
            elif kind == "key":
                keys.append((rc, obj.color))
            elif kind == "door":
                if obj.is_locked:
                    locked.append((rc, obj.color))
                elif not obj.is_open:
                    closed.add(rc)
            elif kind == "lava":
                lava.append(rc)
                cells[rc] = WALL
            elif kind == "ball":
                balls.append(rc)
            else:
                other.append(f"a {kind} at column {x}, row {y}")
    target = getattr(u, "obj", None) if cls == "KeyCorridorEnv" else None
    missing = list(other)
    if target is not None:
        ball = (int(target.cur_pos[1]), int(target.cur_pos[0]))
        balls = [b for b in balls if b != ball]
    for y, x in balls:
        missing.append(f"a ball at column {x}, row {y} (only KeyCorridor's ball is a goal)")
    if len(keys) > 1:
        missing.append(f"{len(keys)} keys (one is supported)")
    if len(locked) > 1:
        missing.append(f"{len(locked)} locked doors (one is supported)")
    if locked and not keys:
        missing.append("no key for the locked door")
    if keys and locked and keys[0][1] != locked[0][1]:
        missing.append(f"no {locked[0][1]} key for the {locked[0][1]} door")
    if cls == "UnlockEnv":
        if not locked:
            missing.append("no locked door to open")
        goal_kind = "door"
    elif target is not None:
        goal_kind = "ball"
    else:
        goal_kind = "square"
        if len(goals) != 1:
            missing.append(f"it needs one goal square, found {len(goals)}")
    if missing:
        raise MinigridError(
            f"{name}: from_minigrid cannot map it: {'; '.join(missing)}; supported families: "
            f"{', '.join(FAMILIES)}"
        )
    ax, ay = (int(v) for v in u.agent_pos)
    start = (ay, ax)
    key = keys[0][0] if keys else None
    doors: tuple[tuple[int, int], ...] = ()
    if goal_kind == "door":
        goal = locked[0][0]
        doors = (goal,)
    elif goal_kind == "ball":
        goal = ball
        doors = (locked[0][0],) if locked else ()
    else:
        goal = goals[0]
        doors = (locked[0][0],) if locked else ()
    if start == goal:  # Empty with size=3: the agent is put on the goal, nothing to learn
        raise MinigridError(
            f"{name}: the agent starts on the goal (column {ax}, row {ay}); use a larger size "
            "(Empty needs size >= 4)"
        )
    if key is None:
        doors = ()
    for d in doors:
        cells[d] = DOOR
    if key is not None:
        cells[key] = KEY
    cells[start], cells[goal] = START, GOAL
    from apf_robot import params as P
    from apf_robot.maze.world import check_world

    params = {t: P.defaults(t) for t in P.TABLES}
    world = World(
        name=name,
        description=f"MiniGrid {name}: {getattr(u, 'mission', '')}",
        cells=cells,
        start=start,
        goal=goal,
        key=key,
        doors=doors,
        params=params,
        source=f"minigrid:{name}",
        lava=tuple(lava),
    )
    check_world(world)
    layout = Layout(
        int(u.agent_dir),
        occupied,
        frozenset(closed | {d for d, _ in locked}),
        key,
        goal,
        goal_kind,
        frozenset(lava),
    )
    return world, layout


@overload
def from_minigrid(env: Any, actions: Literal["cells"] = "cells") -> World: ...
@overload
def from_minigrid(env: Any, actions: Literal["minigrid"]) -> MinigridModel: ...
def from_minigrid(env: Any, actions: str = "cells") -> World | MinigridModel:
    """A MiniGrid environment, after ``env.reset(seed=...)``, as a world (see the module
    docstring), or as MiniGrid's own MDP.

    Args:
        env: a MiniGrid env (``gymnasium.make("MiniGrid-...")``, wrappers looked through),
            reset and not stepped.
        actions: ``"cells"``, a world whose moves are between cells (its path is turned
            into MiniGrid actions on replay); ``"minigrid"``, a
            [`MinigridModel`][apf_robot.gym.minigrid_mdp.MinigridModel] whose states and
            actions are MiniGrid's own (`apf_robot.gym.minigrid_mdp`).

    Returns:
        The [`World`][apf_robot.maze.world.World]: MiniGrid's ``(x, y)`` as ``(row, col) =
        (y, x)``, lava as wall cells listed in ``lava``; or, with ``actions="minigrid"``,
        the model (a [`TabularModel`][apf_robot.method.model.TabularModel], for ``run_grid``).

    Raises:
        MinigridError: (one line) an env that is not reset, has taken steps, or holds what a
            world (or the model) cannot express; a model above ``params.MINIGRID_STATES``
            states; an ``actions`` other than the two.
    """
    if actions == "minigrid":
        return from_minigrid_mdp(env)
    if actions != "cells":
        raise MinigridError(f"actions={actions!r}: must be 'cells' or 'minigrid'")
    return _read(env)[0]


def plan_actions(layout: Layout, path: Sequence[tuple[int, int]]) -> list[int]:
    """MiniGrid actions that walk ``path`` (a sequence of ``(row, col)`` cells from the
    start; a repeated cell, a blocked move, takes no action) from the reset state."""
    acts: list[int] = []
    facing = layout.start_dir
    occupied = layout.occupied.copy()
    closed = set(layout.closed_doors)
    carrying = False

    def face(d: int) -> None:
        nonlocal facing
        turn = (d - facing) % 4
        acts.extend({0: [], 1: [RIGHT], 2: [RIGHT, RIGHT], 3: [LEFT]}[turn])
        facing = d

    cells = [tuple(int(v) for v in c[:2]) for c in path]
    for here, there in zip(cells[:-1], cells[1:], strict=True):
        if here == there:
            continue
        delta = (there[0] - here[0], there[1] - here[1])
        if delta not in DIRECTION:
            raise ArgumentError(f"the path jumps from {here} to {there}; not one move")
        face(DIRECTION[delta])
        if there == layout.goal and layout.goal_kind == "door":
            acts.append(TOGGLE)
            break
        if there == layout.goal and layout.goal_kind == "ball":
            if carrying:  # one object at a time: put the key down on a free neighbour
                for d in (facing, (facing + 1) % 4, (facing + 3) % 4, (facing + 2) % 4):
                    dr, dc = STEP[d]
                    n = (here[0] + dr, here[1] + dc)
                    if n != there and not occupied[n]:
                        face(d)
                        acts.append(DROP)
                        occupied[n] = True
                        carrying = False
                        break
                face(DIRECTION[delta])
            acts.append(PICKUP)
            break
        if there == layout.key and not carrying:
            acts.append(PICKUP)
            occupied[there] = False
            carrying = True
        if there in closed:
            acts.append(TOGGLE)
            closed.discard(there)
        acts.append(FORWARD)
        if there == layout.goal or there in layout.lava:
            break
    return acts


def _cells_of(run: Any) -> list[tuple[int, int]]:
    paths = getattr(getattr(run, "result", None), "paths", None)
    if hasattr(run, "result"):
        if paths is None:
            raise ArgumentError("the run has no recorded paths; run_grid(..., record_paths=True)")
        r, c, _ = run.model.space.cell(np.asarray(paths[0][-1]))
        return list(zip(r.tolist(), c.tolist(), strict=True))
    return [(int(cell[0]), int(cell[1])) for cell in run]


def minigrid_replay(env: Any, run: Any) -> MinigridReplay:
    """Play the path of ``run``'s last trial (of its first simulation) in ``env``, which must be
    at its reset state (the one [`from_minigrid`][apf_robot.gym.minigrid.from_minigrid] read).

    A run on ``from_minigrid(env, actions="minigrid")``'s model learned MiniGrid's own
    actions: its last trial's actions are played as they are, in ``env`` (a fresh
    ``gymnasium.make(env_id)`` reset with the same seed; another layout is refused).

    Args:
        env: the MiniGrid env, at its reset state; it is stepped.
        run: a [`run_grid`][apf_robot.runs.run_grid] result with ``record_paths=True``, or a
            sequence of ``(row, col)`` cells.

    Returns:
        The [`MinigridReplay`][apf_robot.gym.minigrid.MinigridReplay]: MiniGrid's reward,
        steps and the episode's outcome.

    Raises:
        MinigridError: an env that is not at its reset state (or, for a MiniGrid-actions
            run, not the env its model was read from).
        ArgumentError: a run without recorded paths, or a path that jumps (not one move).
    """
    model = getattr(run, "model", None)
    if isinstance(model, MinigridModel):
        check_same_env(model, env)
        paths = getattr(run.result, "paths", None)
        if paths is None:
            raise ArgumentError("the run has no recorded paths; run_grid(..., record_paths=True)")
        acts = learned_actions(model, np.asarray(paths[0][-1]).tolist())
        assert model.layout is not None
        lava = {(int(y), int(x)) for y, x in np.argwhere(model.layout.lava)}
    else:
        _, layout = _read(env)
        acts = plan_actions(layout, _cells_of(run))
        lava = set(layout.lava)
    return play(env, acts, lava)


def play(env: Any, acts: Sequence[int], lava: set[tuple[int, int]]) -> MinigridReplay:
    """Step ``env`` with MiniGrid actions ``acts`` until the episode ends or they run out;
    ``lava``: the ``(row, col)`` lava cells (an end there is ``failed``)."""
    total, steps, outcome = 0.0, 0, "incomplete"
    u = env.unwrapped
    for a in acts:
        _, reward, terminated, truncated, _ = env.step(a)
        total += float(reward)
        steps += 1
        if terminated:
            pos = (int(u.agent_pos[1]), int(u.agent_pos[0]))
            outcome = REACHED if total > 0 and pos not in lava else FAILED
            break
        if truncated:
            outcome = STEP_LIMIT
            break
    return MinigridReplay(outcome == "reached", total, steps, outcome)


def learning_env_steps(layout: Layout, space: Any, paths: Sequence[np.ndarray]) -> int:
    """MiniGrid actions that the trials' state paths translate to (turns, pickups, toggles and
    moves; each trial an episode from the reset state, not cut at MiniGrid's ``max_steps``).

    A blocked move (a learner bumping into a wall: Q-learning does, the method and LRTA* do
    not) repeats the state; the path does not say which way it bumped, so it counts one
    action, the ``forward`` into the wall, without the turns before it: for a learner that
    bumps, the figure is a lower bound.
    """
    total = 0
    for states in paths:
        states = np.asarray(states)
        r, c, _ = space.cell(states)
        total += len(plan_actions(layout, list(zip(r.tolist(), c.tolist(), strict=True))))
        total += int((states[1:] == states[:-1]).sum())
    return total


LEARNERS = ("waterflow", "lrta_star_manhattan", "q_learning")


@E.takes_engine
def minigrid_table(
    env_id: str,
    seeds: Sequence[int],
    *,
    trials: int = 100,
    max_steps: int = TRIAL_STEPS,
    engine: E.Engine = "auto",
    map: str | None = None,
    actions: str = "cells",
) -> dict[str, Any]:
    """The ``apf-robot minigrid`` document: for each seed, the method and the LRTA* (Manhattan
    heuristic) and Q-learning baselines learn ``trials`` trials on ``from_minigrid`` of
    ``env_id`` reset with that seed (one simulation, the same run seed); each learner's last
    trial is then played in a fresh MiniGrid env reset with the same seed.

    Rows: ``env``, ``seed``, ``learner``, ``success``, ``reward``, ``env_steps`` (of the
    replay), ``outcome``, ``trials_to_settle`` (the first trial from which every trial took
    the optimal number of moves, None if never), ``learning_env_steps`` (MiniGrid actions of
    all the trials, see [`learning_env_steps`][apf_robot.gym.minigrid.learning_env_steps]),
    ``failed_trials`` (learning trials that ended in lava, outcome ``failed``: Q-learning's, which
    learns where lava is by entering it; the method and LRTA* never enter lava), ``optimal_moves``.
    ``engine``: the kernels' copy of every learner (`apf_robot.engine`). ``map``:
    ``"unknown"`` has the learners start from the free-space assumption (docs/unknown-worlds.md:
    the method senses as it goes; LRTA*'s Manhattan heuristic is the same on the believed map,
    and Q-learning never reads the map); ``"known"`` or None, the whole map. ``actions``:
    ``"cells"`` (the world's cell moves), or ``"minigrid"``, MiniGrid's own MDP
    ([`minigrid_actions_table`][apf_robot.gym.minigrid.minigrid_actions_table])."""
    import gymnasium
    import minigrid  # noqa: F401  (registers the MiniGrid ids)

    from apf_robot.grid.baselines import run_lrta_star, run_q_learning
    from apf_robot.maze.model import maze_model, maze_space
    from apf_robot.runs import run_grid

    if actions == "minigrid":
        if map not in (None, "known"):
            raise MinigridError("actions='minigrid' learns the known map; leave map out")
        return minigrid_actions_table(
            env_id, seeds, trials=trials, max_steps=max_steps, engine=engine
        )
    if actions != "cells":
        raise MinigridError(f"actions={actions!r}: must be 'cells' or 'minigrid'")
    check_env_id(env_id)
    rows = []
    for seed in seeds:
        env = gymnasium.make(env_id)
        env.reset(seed=seed)
        world, layout = _read(env)
        if map is not None:
            world = world.with_params(knowledge={"map": map})
        model = maze_model(world)
        optimal = model.optimal_steps
        grid = run_grid(
            world, trials=trials, seed=seed, max_steps=max_steps, record_paths=True, model=model,
            engine=engine,
        )  # fmt: skip
        space = maze_space(world)
        results = {
            "waterflow": grid.result,
            "lrta_star_manhattan": run_lrta_star(
                model,
                heuristic="manhattan",
                simulations=1,
                trials=trials,
                max_steps=max_steps,
                seed=seed,
                record_paths=True,
                engine=engine,
            ),
            "q_learning": run_q_learning(
                model,
                simulations=1,
                trials=trials,
                max_steps=max_steps,
                seed=seed,
                record_paths=True,
                engine=engine,
            ),
        }
        for learner, res in results.items():
            assert res.paths is not None
            states = res.paths[0][-1]
            r, c, _ = space.cell(np.asarray(states))
            replay_env = gymnasium.make(env_id)
            replay_env.reset(seed=seed)
            rep = minigrid_replay(replay_env, list(zip(r.tolist(), c.tolist(), strict=True)))
            learned = learning_env_steps(layout, space, res.paths[0])
            rows.append(_table_row(env_id, seed, learner, rep, res, optimal, learned))
    return {
        "env": env_id, "seeds": [int(s) for s in seeds], "trials": trials, "rows": rows,
        "actions": "cells",
    }  # fmt: skip


def _table_row(
    env_id: str, seed: int, learner: str, rep: Any, res: Any, optimal: Any, learned: int
) -> dict[str, Any]:
    """One row of a MiniGrid table: a learner's last path replayed in MiniGrid (``rep``),
    its batch result ``res`` (one simulation) and the MiniGrid actions it took learning."""
    return {
        "env": env_id,
        "seed": int(seed),
        "learner": learner,
        "success": rep.success,
        "reward": round(rep.reward, 4),
        "env_steps": rep.env_steps,
        "outcome": rep.outcome,
        "trials_to_settle": converged_trial(res.steps[0], res.reached[0], optimal),
        "learning_env_steps": learned,
        "failed_trials": int(res.failed[0].sum()) if res.failed is not None else 0,
        "optimal_moves": optimal,
    }


def table_markdown(doc: dict[str, Any]) -> str:
    """The document as a markdown table, the three learners side by side per seed."""
    lines = [
        "| env | seed | learner | success | reward | env steps | settled at trial "
        "| env steps learning | failed trials |",
        "|---|---:|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in doc["rows"]:
        if "refused" in r:  # actions="minigrid": a layout above the state budget
            lines.append(f"| {r['env']} | {r['seed']} | refused: {r['refused']} |")
            continue
        settle = r["trials_to_settle"] if r["trials_to_settle"] is not None else "never"
        lines.append(
            f"| {r['env']} | {r['seed']} | {r['learner']} | "
            f"{'yes' if r['success'] else 'no (' + r['outcome'] + ')'} | {r['reward']:.3f} | "
            f"{r['env_steps']} | {settle} | {r['learning_env_steps']:,} | "
            f"{r.get('failed_trials', 0)} |"
        )
    return "\n".join(lines)


def summary_markdown(docs: Sequence[dict[str, Any]]) -> str:
    """One row per env and learner: successes, median reward, median trials to settle (over the
    seeds that settled), how many settled, median env steps while learning, and the learning
    trials that ended in lava (``failed``), summed over the seeds."""
    lines = [
        "| env | learner | success in MiniGrid | median reward | settled | median trial settled "
        "| median env steps learning | failed trials |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for doc in docs:
        for learner in LEARNERS:
            rows = [r for r in doc["rows"] if r.get("learner") == learner]  # not refused
            if not rows:
                continue
            settled = [r["trials_to_settle"] for r in rows if r["trials_to_settle"] is not None]
            med = f"{np.median(settled):g}" if settled else "n/a"
            lines.append(
                f"| {doc['env']} | {learner} | {sum(r['success'] for r in rows)}/{len(rows)} | "
                f"{np.median([r['reward'] for r in rows]):.3f} | {len(settled)}/{len(rows)} | "
                f"{med} | {np.median([r['learning_env_steps'] for r in rows]):,.0f} | "
                f"{sum(r.get('failed_trials', 0) for r in rows)} |"
            )
    return "\n".join(lines)


@dataclass(frozen=True)
class MinigridLearning:
    """The method on MiniGrid's own MDP: what it cost in MiniGrid actions
    ([`minigrid_actions_to_optimum`][apf_robot.gym.minigrid.minigrid_actions_to_optimum]).

    Every decision of a trial is one MiniGrid action (the method never takes a blocked one),
    and every trial is an episode from the reset state.

    Attributes:
        env_id, seed: the env and the seed of its reset (and of the run).
        states: the model's states.
        optimal_actions: the breadth-first optimum over the model (fewest MiniGrid actions).
        trials: trials learned.
        first_optimal_trial: the first trial (1-based) that took ``optimal_actions``, or None.
        actions_to_first_optimal: MiniGrid actions of trials 1 to ``first_optimal_trial``,
            or None.
        settled_trial: the first trial from which every trial took ``optimal_actions``, or
            None.
        actions_to_settle: MiniGrid actions of trials 1 to ``settled_trial``, or None.
        learning_actions: MiniGrid actions of all the trials.
        replay: the last trial played in a fresh ``gymnasium.make(env_id)`` env reset with
            ``seed``.
    """

    env_id: str
    seed: int
    states: int
    optimal_actions: int | None
    trials: int
    first_optimal_trial: int | None
    actions_to_first_optimal: int | None
    settled_trial: int | None
    actions_to_settle: int | None
    learning_actions: int
    replay: Any


def minigrid_actions_to_optimum(
    env_id: str,
    seed: int,
    *,
    trials: int = 100,
    max_steps: int = P.TRIAL_STEPS,
    engine: str = "auto",
) -> MinigridLearning:
    """The method on ``from_minigrid(env, actions="minigrid")`` of ``env_id`` reset with
    ``seed``: ``trials`` trials of one simulation (run seed ``seed``), counted in MiniGrid
    actions, its last trial replayed in a fresh env.

    Args:
        env_id: a MiniGrid env id of a supported family.
        seed: the reset seed (the layout) and the run's seed.
        trials: trials to learn.
        max_steps: a trial's step limit (decisions, each one MiniGrid action).
        engine: the kernels' copy (`apf_robot.engine`).

    Returns:
        The [`MinigridLearning`][apf_robot.gym.minigrid.MinigridLearning].

    Raises:
        MinigridError: an id of an unsupported family, or a layout the model cannot express
            or above ``params.MINIGRID_STATES`` states.
        InputError: a bad count, seed or engine.
    """
    import gymnasium

    from apf_robot.runs import run_grid

    check_env_id(env_id)
    env = gymnasium.make(env_id)
    env.reset(seed=seed)
    model = from_minigrid_mdp(env)
    run = run_grid(
        model, trials=trials, seed=seed, max_steps=max_steps, record_paths=True,
        engine=engine,  # type: ignore[arg-type]
    )  # fmt: skip
    steps = np.asarray(run.result.steps[0])
    reached = np.asarray(run.result.reached[0], dtype=bool)
    optimal = model.optimal_steps
    good = np.flatnonzero(reached & (steps == optimal))
    first = int(good[0]) + 1 if good.size else None
    settled = converged_trial(steps, reached, optimal)
    fresh = gymnasium.make(env_id)
    fresh.reset(seed=seed)
    return MinigridLearning(
        env_id,
        int(seed),
        model.n_states,
        optimal,
        trials,
        first,
        int(steps[:first].sum()) if first is not None else None,
        settled,
        int(steps[:settled].sum()) if settled is not None else None,
        int(steps.sum()),
        minigrid_replay(fresh, run),
    )


def replay_states(env: Any, model: MinigridModel, states: Sequence[int]) -> Any:
    """A path of the model's states played in ``env`` (at its reset state, the env the model
    was read from) as the MiniGrid actions that lead along it
    ([`learned_actions`][apf_robot.gym.minigrid_mdp.learned_actions]).

    Returns:
        The [`MinigridReplay`][apf_robot.gym.minigrid.MinigridReplay].
    """
    check_same_env(model, env)
    assert model.layout is not None
    lava = {(int(y), int(x)) for y, x in np.argwhere(model.layout.lava)}
    return play(env, learned_actions(model, states), lava)


# the learners of the MiniGrid-actions table: LRTA* (Manhattan) needs cells on a grid
ACTION_LEARNERS = ("waterflow", "q_learning")


def minigrid_actions_table(
    env_id: str,
    seeds: Sequence[int],
    *,
    trials: int = 100,
    max_steps: int = P.TRIAL_STEPS,
    engine: Any = "auto",
) -> dict[str, Any]:
    """``minigrid_table(..., actions="minigrid")``: for each seed, the method and Q-learning
    learn ``trials`` trials on MiniGrid's own MDP of ``env_id`` reset with that seed, and
    each one's last trial is played in a fresh env reset with the same seed.

    Rows as [`minigrid_table`][apf_robot.gym.minigrid.minigrid_table]'s, where a step is one
    MiniGrid action: ``learning_env_steps`` counts every action of every trial (a bump
    into a wall too, which Q-learning takes and the method never does), ``optimal_moves`` is
    the optimum in MiniGrid actions. A seed whose layout is above ``params.MINIGRID_STATES``
    states gives one row with ``refused`` (the message) and no learner.
    """
    import gymnasium

    from apf_robot.grid.baselines import run_q_learning
    from apf_robot.runs import run_grid

    check_env_id(env_id)
    rows: list[dict[str, Any]] = []
    for seed in seeds:
        env = gymnasium.make(env_id)
        env.reset(seed=seed)
        try:
            model = from_minigrid_mdp(env)
        except MinigridError as err:
            if "reachable states" not in str(err):
                raise
            rows.append({"env": env_id, "seed": int(seed), "refused": str(err)})
            continue
        optimal = model.optimal_steps
        common = dict(trials=trials, max_steps=max_steps, seed=seed, record_paths=True)
        results = {
            "waterflow": run_grid(model, engine=engine, **common).result,  # type: ignore[arg-type]
            "q_learning": run_q_learning(model, simulations=1, engine=engine, **common),  # type: ignore[arg-type]
        }
        for learner, res in results.items():
            assert res.paths is not None
            fresh = gymnasium.make(env_id)
            fresh.reset(seed=seed)
            rep = replay_states(fresh, model, np.asarray(res.paths[0][-1]).tolist())
            learned = int(np.asarray(res.steps[0]).sum())  # one decision, one MiniGrid action
            row = _table_row(env_id, seed, learner, rep, res, optimal, learned)
            rows.append({**row, "states": model.n_states})
    return {
        "env": env_id, "seeds": [int(s) for s in seeds], "trials": trials, "rows": rows,
        "actions": "minigrid",
    }  # fmt: skip


def comparison_markdown(cells: Sequence[dict[str, Any]], minigrid: Sequence[dict[str, Any]]) -> str:
    """The method with cell moves beside the method with MiniGrid's actions, one row per env
    (medians over the seeds; a refused seed is left out and counted): the replay's MiniGrid
    actions, the optimum in MiniGrid actions, the seeds whose replay took it, the trial the
    method settled at, and the MiniGrid actions spent learning."""
    lines = [
        "| env | optimum (MiniGrid actions) | cells: replay actions | minigrid: replay actions "
        "| replays at the optimum, cells / minigrid | cells: settled at trial | minigrid: settled "
        "at trial | cells: actions learning | minigrid: actions learning |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]

    def med(values: list[Any]) -> str:
        vals = [v for v in values if v is not None]
        if not vals:
            return "n/a"
        m = float(np.median(vals))
        return f"{m:,.0f}" if m == int(m) else f"{m:,.1f}"

    by_env = {d["env"]: d for d in minigrid}
    for doc in cells:
        mg = by_env.get(doc["env"])
        if mg is None:
            continue
        c = [r for r in doc["rows"] if r["learner"] == "waterflow"]
        m = [r for r in mg["rows"] if r.get("learner") == "waterflow"]
        refused = sum("refused" in r for r in mg["rows"])
        if not m:
            lines.append(f"| {doc['env']} | refused: above the state budget on {refused} seeds |")
            continue
        best = {r["seed"]: r["optimal_moves"] for r in m}
        at_c = sum(r["env_steps"] == best[r["seed"]] for r in c if r["seed"] in best)
        at_m = sum(r["env_steps"] == r["optimal_moves"] for r in m)
        settled_c = [r["trials_to_settle"] for r in c]
        settled_m = [r["trials_to_settle"] for r in m]
        note = f" ({refused} seeds refused)" if refused else ""
        lines.append(
            f"| {doc['env']}{note} | {med(list(best.values()))} "
            f"| {med([r['env_steps'] for r in c])} | {med([r['env_steps'] for r in m])} "
            f"| {at_c}/{len(m)} / {at_m}/{len(m)} "
            f"| {med(settled_c)} ({sum(v is not None for v in settled_c)}/{len(c)}) "
            f"| {med(settled_m)} ({sum(v is not None for v in settled_m)}/{len(m)}) "
            f"| {med([r['learning_env_steps'] for r in c])} "
            f"| {med([r['learning_env_steps'] for r in m])} |"
        )
    return "\n".join(lines)
