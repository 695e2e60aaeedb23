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
from typing import TYPE_CHECKING, Any, Literal, overload

import numpy as np

from apf_robot import engine as E
from apf_robot.errors import ArgumentError, MinigridError
from apf_robot.maze.world import DOOR, FREE, GOAL, KEY, START, WALL, World
from apf_robot.outcomes import FAILED, REACHED, STEP_LIMIT
from apf_robot.params import TRIAL_STEPS

if TYPE_CHECKING:
    from apf_robot.gym.minigrid_mdp import MinigridModel

# MiniGrid's action numbers (minigrid.core.actions.Actions) and directions (0 = +x, 1 = +y)
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE = 0, 1, 2, 3, 4, 5
DIRECTION = {(0, 1): 0, (1, 0): 1, (0, -1): 2, (-1, 0): 3}  # (drow, dcol) -> agent_dir
STEP = {d: rc for rc, d in DIRECTION.items()}
FAMILIES = (
    "Empty",
    "FourRooms",
    "DoorKey",
    "MultiRoom",
    "SimpleCrossing",
    "LavaCrossing",
    "LavaGap",
    "Unlock",
    "KeyCorridor",
    "LockedRoom",
)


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


def _env_name(env: Any) -> str:
    spec = getattr(env, "spec", None)
    return getattr(spec, "id", None) or type(getattr(env, "unwrapped", env)).__name__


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
        from apf_robot.gym.minigrid_mdp import from_minigrid_mdp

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
    from apf_robot.gym.minigrid_mdp import MinigridModel, check_same_env, learned_actions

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
    ([`minigrid_actions_table`][apf_robot.gym.minigrid_mdp.minigrid_actions_table])."""
    import gymnasium
    import minigrid  # noqa: F401  (registers the MiniGrid ids)

    from apf_robot.grid.baselines import run_lrta_star, run_q_learning
    from apf_robot.maze.model import maze_model, maze_space
    from apf_robot.outcomes import converged_trial
    from apf_robot.runs import run_grid

    if actions == "minigrid":
        if map not in (None, "known"):
            raise MinigridError("actions='minigrid' learns the known map; leave map out")
        from apf_robot.gym.minigrid_mdp import minigrid_actions_table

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
            rows.append(
                {
                    "env": env_id,
                    "seed": int(seed),
                    "learner": learner,
                    "success": rep.success,
                    "reward": round(rep.reward, 4),
                    "env_steps": rep.env_steps,
                    "outcome": rep.outcome,
                    "trials_to_settle": converged_trial(res.steps[0], res.reached[0], optimal),
                    "learning_env_steps": learning_env_steps(layout, space, res.paths[0]),
                    "failed_trials": int(res.failed[0].sum()) if res.failed is not None else 0,
                    "optimal_moves": optimal,
                }
            )
    return {
        "env": env_id, "seeds": [int(s) for s in seeds], "trials": trials, "rows": rows,
        "actions": "cells",
    }  # fmt: skip


def table_markdown(doc: dict[str, Any]) -> str:
    """The document as a markdown table, the three learners side by side per seed."""
    lines = [
        "| env | seed | learner | success | reward | env steps | settled at trial "
        "| env steps learning | failed trials |",
        "|---|---:|---|---|---:|---:|---:|---:|---:|",
    ]
    for r in doc["rows"]:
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
            rows = [r for r in doc["rows"] if r["learner"] == learner]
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
