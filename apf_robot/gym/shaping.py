"""The learned field as a potential for reward shaping (Ng, Harada and Russell 1999).

[`PotentialShaping`][apf_robot.gym.shaping.PotentialShaping] wraps an environment and adds

    F(s, s') = gamma * Phi(s') - Phi(s)

to every reward, with ``Phi(s') = 0`` when the step *terminates* the episode (Ng et al.'s
condition for the shaped MDP to keep the optimal policies of the original; a truncation by a
time limit is no terminal state, so ``Phi(s')`` stays). Over an episode of ``T`` steps the
terms sum, discounted, to ``sum_t gamma^t F_t = gamma^T Phi(s_T) - Phi(s_0)``.

**Phi from a learned field** ``U`` (the method's potential, eqs. 5-8: low near the goal, high
near obstacles and wherever the water-flow rule raised it):

    Phi(s) = -U(s) / M,   M = max |U(s)| over the states where U is finite,

so ``Phi`` lies in ``[-1, 1]`` (``[-1, 0]`` for the method's fields, which are never
negative), and a state of ``U = +inf`` (an obstacle state, a repulsive source) gets
``Phi = INF_PHI = -1``, the least any finite state can have. Every shaping term is then
bounded: ``|F| <= 1 + gamma``. ``M = 0`` (a field that is zero wherever it is finite) gives
``Phi = 0`` there. The ratio is taken on the overflow-free form
(`Potentials` (`apf_robot.method.potentials`)), so a field beyond float64 normalises
as well (values far below ``M`` become 0).

**The agent's true state** is read from the unwrapped environment, never from the
observation (a 7x7 view, say):

- ``apf_robot/Maze-v0`` (`MazeEnv`): its state index, the
  planner's own numbering;
- MiniGrid: the field is over the cell model of
  [`from_minigrid`][apf_robot.gym.minigrid.from_minigrid] (``actions="cells"``): the state is
  ``(row, col, has_key) = (agent_pos[1], agent_pos[0], key taken)``, where *key taken* is
  "the agent carries a key, or the world's locked door is open" (the cell model's key plane:
  the key taken, the door passable). Direction is not part of that state. The field was
  learned on one layout: at every reset the wrapper reads the layout and refuses
  ([`ArgumentError`][apf_robot.errors.ArgumentError]) one that is not the field's (train on
  a fixed layout: [`FixedLayout`][apf_robot.gym.layout.FixedLayout]);
- anything else, or a field over other states: pass ``state=``, a function of the unwrapped
  env returning the field's state index.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium
import numpy as np

from apf_robot.errors import ArgumentError
from apf_robot.gym.minigrid_mdp import env_name as _name  # one home
from apf_robot.method.potentials import WINDOW, Potentials

INF_PHI = -1.0  # Phi of a state whose potential is +inf: the least a finite state can have


def shaping_potential(field: np.ndarray | Potentials) -> np.ndarray:
    """``Phi = -U / M`` of a field (see the module docstring), float64 ``(n,)``.

    Args:
        field: the potential ``U``, ``(n,)``: float values or
            `Potentials` (`apf_robot.method.potentials`).

    Returns:
        ``Phi`` ``(n,)`` in ``[-1, 1]``; ``INF_PHI`` where ``U = +inf``.

    Raises:
        ArgumentError: a field that is not one-dimensional, is empty, or holds a NaN or
            ``-inf``.
    """
    if isinstance(field, Potentials):
        m = np.asarray(field.mantissa, dtype=np.float64)
        e = np.asarray(field.exponent, dtype=np.int64)
    else:
        try:
            values = np.asarray(field, dtype=np.float64)
        except (TypeError, ValueError):
            raise ArgumentError(
                f"field: must be a potential field (n_states,) of numbers, not "
                f"{type(field).__name__}"
            ) from None
        pots = Potentials.from_float(values)
        m, e = pots.mantissa, pots.exponent
    if m.ndim != 1 or m.size == 0:
        raise ArgumentError(f"field: must be one field (n_states,), got shape {m.shape}")
    if np.isnan(m).any():
        raise ArgumentError(f"field: has a NaN at state {int(np.flatnonzero(np.isnan(m))[0])}")
    if (m == -np.inf).any():
        raise ArgumentError(f"field: has -inf at state {int(np.flatnonzero(m == -np.inf)[0])}")
    finite = np.isfinite(m)
    phi = np.full(m.shape, INF_PHI)
    if not finite.any():
        return phi
    # the largest magnitude: the largest exponent first, then the largest |mantissa| (canonical)
    top = int(e[finite].max())
    at_top = finite & (e == top)
    big = float(np.abs(m[at_top]).max())
    if big == 0.0:
        phi[finite] = 0.0
        return phi
    # |U| / M = (|m| / big) * 2^(WINDOW (e - top)); far below M it underflows to 0
    shift = np.clip(e[finite] - top, -8, 0) * WINDOW
    phi[finite] = -np.ldexp(m[finite] / big, shift.astype(np.int64))
    return phi


def _field_of(field: Any) -> tuple[np.ndarray | Potentials, Any]:
    """The potential and, when known, the model it was learned on, of ``field``."""
    from apf_robot.runs import GridRun, RobotRun

    if isinstance(field, GridRun):
        pots = field.result.learned()
        if pots.shape[0] != 1:
            raise ArgumentError(
                f"field: the run has {pots.shape[0]} simulations; give one simulation's field, "
                "run.result.learned()[i]"
            )
        return pots[0], field.model
    if isinstance(field, RobotRun):
        return field.potentials, None
    return field, None


def _maze_state(u: Any) -> int:
    return int(u.state)


class _MinigridState:
    """The cell-model state of a MiniGrid env (see the module docstring), with the layout
    check at reset."""

    def __init__(self, n: int, model: Any) -> None:
        self.n = n
        self.model = model  # the field's model, when known, to check the layout against
        self.layouts: dict[str, bool] = {}  # world identity -> the field's layout
        self.space: Any = None
        self.doors: tuple[tuple[int, int], ...] = ()

    def reset(self, u: Any) -> None:
        from apf_robot.files.fields import world_identity
        from apf_robot.gym.minigrid import from_minigrid
        from apf_robot.maze.model import maze_model, maze_space

        world = from_minigrid(u)
        identity = world_identity(world.cells)
        if identity not in self.layouts:
            space = maze_space(world)
            ok = space.n == self.n
            if ok and self.model is not None:
                built = maze_model(world)
                ok = bool(
                    np.array_equal(built.obstacle, self.model.obstacle)
                    and np.array_equal(built.terminal, self.model.terminal)
                )
            self.layouts[identity] = ok
        if not self.layouts[identity]:
            raise ArgumentError(
                f"PotentialShaping: {world.name} was reset to a layout that is not the "
                f"field's ({self.n} states); learn the field on this layout, keep the "
                "layout fixed (apf_robot.gym.layout.FixedLayout(env, seed)), or, for a field "
                "over MiniGrid's own states (actions='minigrid'), pass state="
            )
        self.space = maze_space(world)
        self.doors = world.doors

    def __call__(self, u: Any) -> int:
        x, y = (int(v) for v in u.agent_pos)
        carrying = getattr(u, "carrying", None)
        key = carrying is not None and carrying.type == "key"
        for r, c in self.doors:
            door = u.grid.get(c, r)
            key = key or (door is not None and door.type == "door" and bool(door.is_open))
        if self.space.planes == 1:
            key = False
        return int(self.space.index(y, x, int(key)))


class PotentialShaping(
    gymnasium.Wrapper,
    gymnasium.utils.RecordConstructorArgs,
):
    """``reward + gamma * Phi(s') - Phi(s)``, ``Phi`` from a learned field (module docstring).

    ``info["shaping"]`` holds each step's term ``F`` and ``info["phi"]`` the ``Phi(s')`` it
    used (0 on a terminating step); the observation, termination and truncation are the
    env's own.

    Args:
        env: ``apf_robot/Maze-v0``, a MiniGrid env (any wrappers, ``ImgObsWrapper`` say), or
            any env with ``state=``.
        field: the learned field: a [`GridRun`][apf_robot.runs.GridRun] of one simulation
            (its model is checked against the env's layout) or a
            [`RobotRun`][apf_robot.runs.RobotRun], or the potential itself, ``(n_states,)``
            floats or `Potentials` (`apf_robot.method.potentials`).
        gamma: the discount of the shaping term, in ``(0, 1]``; use the learner's own.
        state: a function of the unwrapped env returning the field's state index; by
            default read as the module docstring says for Maze-v0 and MiniGrid.

    Raises:
        ArgumentError: (one line) a bad ``gamma`` or ``field``, a field whose size or model is
            not the env's, an env whose state cannot be read without ``state=``.
    """

    def __init__(
        self,
        env: gymnasium.Env[Any, Any],
        field: Any,
        gamma: float = 0.99,
        *,
        state: Callable[[Any], int] | None = None,
    ) -> None:
        if not isinstance(env, gymnasium.Env):
            raise ArgumentError(f"env: must be a gymnasium.Env, not {type(env).__name__}")
        if isinstance(gamma, bool) or not isinstance(
            gamma, int | float | np.floating | np.integer
        ):  # numpy's
            raise ArgumentError(f"gamma: must be a number in (0, 1], not {gamma!r}")
        if not 0.0 < float(gamma) <= 1.0:
            raise ArgumentError(f"gamma: must be in (0, 1], got {gamma}")
        if state is not None and not callable(state):
            raise ArgumentError(f"state: must be a function of the unwrapped env, not {state!r}")
        pots, model = _field_of(field)
        self.phi = shaping_potential(pots)
        self.gamma = float(gamma)
        n = self.phi.shape[0]
        u = env.unwrapped
        self._minigrid: _MinigridState | None = None
        if state is not None:
            self._state: Callable[[Any], int] = state
        elif hasattr(u, "model") and hasattr(u, "state") and hasattr(u.model, "n_states"):
            if u.model.n_states != n:
                raise ArgumentError(
                    f"field: has {n} states and {_name(env)} has {u.model.n_states}; learn the "
                    "field on the env's world"
                )
            if model is not None and not np.array_equal(model.obstacle, u.model.obstacle):
                raise ArgumentError(f"field: was learned on another world than {_name(env)}'s")
            self._state = _maze_state
        elif hasattr(u, "agent_pos") and hasattr(u, "put_obj"):  # MiniGridEnv's own
            self._minigrid = _MinigridState(n, model)
            self._state = self._minigrid
        else:
            raise ArgumentError(
                f"env: PotentialShaping cannot read {_name(env)}'s state; give state=, a "
                "function of the unwrapped env returning the field's state index"
            )
        # the spec records the arguments, so that gymnasium can make the wrapped env again
        gymnasium.utils.RecordConstructorArgs.__init__(self, field=field, gamma=gamma, state=state)
        gymnasium.Wrapper.__init__(self, env)
        self._phi_s = 0.0

    def _phi(self) -> float:
        s: Any = self._state(self.env.unwrapped)  # the user's function: checked
        if isinstance(s, bool) or not isinstance(s, int | np.integer):  # numpy's ints too
            raise ArgumentError(
                f"state: must return a state index (a whole number), returned {str(s)[:30]}"
            )
        if not 0 <= int(s) < self.phi.shape[0]:
            raise ArgumentError(f"state: gave {s}, outside the field's {self.phi.shape[0]} states")
        return float(self.phi[s])

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(seed=seed, options=options)
        if self._minigrid is not None:
            self._minigrid.reset(self.env.unwrapped)
        self._phi_s = self._phi()
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        phi_next = 0.0 if terminated else self._phi()
        shaping = self.gamma * phi_next - self._phi_s
        self._phi_s = phi_next
        info = dict(info)
        info["shaping"] = shaping
        info["phi"] = phi_next
        return obs, float(reward) + shaping, terminated, truncated, info
