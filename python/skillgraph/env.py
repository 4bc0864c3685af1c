"""The swarm simulator from Python.

:func:`parallel_env` is a PettingZoo ``ParallelEnv`` of one simulator: only the learning team
are agents (the scripted red team and the flocking leaders are part of the world), an agent that
dies leaves ``agents`` after the step that reports it terminated, and ``reset(seed=s)`` starts
exactly the episode the Rust ``Env::reset(s)`` starts. :class:`BatchEnv` steps many simulators
in Rust with the GIL released, numpy arrays in and out."""

from __future__ import annotations

import os
from typing import Any, Optional

import numpy as np
import numpy.typing as npt
from gymnasium import spaces
from pettingzoo import ParallelEnv

from . import _native
from .features import Features, environment_values, numbers, ordered

#: Task features used when none are given: the paper's nominal flocking and adversarial tasks.
DEFAULT_TASKS: dict[str, tuple[float, ...]] = {
    "flocking": (1.0, 0.0, 0.4, 3.0),
    "adversarial": (1.0, 0.0, 0.2, 1.0, 0.3),
}

Obs = npt.NDArray[np.float32]
Action = npt.NDArray[np.float32]


def _config_args(
    family: str, environment: Features, task: Optional[Features]
) -> tuple[str, list[float | str], list[float]]:
    env_names, task_names = _native.feature_names(family)
    env_values = environment_values(ordered(environment, env_names, "environment"))
    if task is None:
        task = DEFAULT_TASKS[family.strip()]
    task_values = numbers(ordered(task, task_names, "task"), task_names, "task")
    return family.strip(), env_values, task_values


def _random_seed() -> int:
    return int(np.random.default_rng().integers(0, 2**63))


class SwarmParallelEnv(ParallelEnv[str, Obs, Action]):
    """One simulator as a PettingZoo ``ParallelEnv``; build it with :func:`parallel_env`."""

    metadata = {
        "name": "skillgraph_swarm_v0",
        "render_modes": ["rgb_array", "human"],
        "render_fps": 10,
        "is_parallelizable": True,
    }

    def __init__(
        self,
        family: str = "flocking",
        environment: Features = ("fixed", 6.0),
        task: Optional[Features] = None,
        n_agents: int = 50,
        max_steps: Optional[int] = None,
        red: Optional[str] = None,
        render_mode: Optional[str] = None,
        observe_health: bool = False,
    ) -> None:
        if render_mode not in (None, "rgb_array", "human"):
            raise ValueError(
                f"render_mode: expected None, 'rgb_array' or 'human', got {render_mode!r}"
            )
        if render_mode == "human" and not (
            os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")
        ):
            raise ValueError(
                "render_mode: 'human' needs a display (DISPLAY or WAYLAND_DISPLAY is not set); "
                "use render_mode='rgb_array' and save or show the frames yourself"
            )
        self.render_mode = render_mode
        family, env_values, task_values = _config_args(family, environment, task)
        self.sim = _native.Env(
            family, env_values, task_values, n_agents, max_steps, red, observe_health
        )
        first = self.sim.n_leaders
        count = self.sim.n_green - first
        self.possible_agents = [f"agent_{i}" for i in range(count)]
        self.rows = {a: first + i for i, a in enumerate(self.possible_agents)}
        # The learning team's rows are contiguous: while all of it plays, its buffers are one
        # slice of the simulator's.
        self._team = slice(first, first + count)
        self.agents = []
        obs_space = spaces.Box(-np.inf, np.inf, (self.sim.obs_dim,), np.float32)
        act_space = spaces.Box(-1.0, 1.0, (self.sim.act_dim,), np.float32)
        self.observation_spaces = {a: obs_space for a in self.possible_agents}
        self.action_spaces = {a: act_space for a in self.possible_agents}
        self._actions = np.zeros((self.sim.n_rows, self.sim.act_dim), np.float32)
        self._figure: Any = None
        #: The simulator's report of the last reset or step (team figures, outcome).
        self.step_info: dict[str, Any] = {}

    def observation_space(self, agent: str) -> spaces.Space[Any]:
        return self.observation_spaces[agent]

    def action_space(self, agent: str) -> spaces.Space[Any]:
        return self.action_spaces[agent]

    def reset(
        self, seed: Optional[int] = None, options: Optional[dict[str, Any]] = None
    ) -> tuple[dict[str, Obs], dict[str, dict[str, Any]]]:
        self.sim.reset(_random_seed() if seed is None else int(seed))
        self.agents = list(self.possible_agents)
        self.step_info = self.sim.info()
        return dict(zip(self.agents, self.sim.obs()[self._team])), {a: {} for a in self.agents}

    def step(self, actions: dict[str, Action]) -> tuple[
        dict[str, Obs],
        dict[str, float],
        dict[str, bool],
        dict[str, bool],
        dict[str, dict[str, Any]],
    ]:
        buf = self._actions
        buf.fill(0.0)
        if actions:
            values = np.asarray(list(actions.values()), dtype=np.float32).reshape(len(actions), -1)
            if list(actions) == self.possible_agents:
                buf[self._team] = values
            else:
                buf[[self.rows[a] for a in actions]] = values
        self.sim.step(buf)
        info = self.step_info = self.sim.info()
        live = self.agents
        team = self._team if len(live) == len(self.possible_agents) else [self.rows[a] for a in live]
        obs, rewards = self.sim.obs()[team], self.sim.rewards()[team].tolist()
        alive = self.sim.alive()[team].tolist()
        done = info["done"]
        # Flocking ends at the length limit (a truncation); adversarial at an elimination
        # (terminal for everyone) or at the length limit. An agent plays on while it is alive
        # and the episode is not done.
        timeout = done and info["outcome"] in (None, "timeout")
        if done and not timeout:
            term = dict.fromkeys(live, True)
        else:
            term = dict(zip(live, [not a for a in alive]))
        trunc = dict(zip(live, alive)) if timeout else dict.fromkeys(live, False)
        self.agents = [] if done else [a for a, playing in zip(live, alive) if playing]
        return dict(zip(live, obs)), dict(zip(live, rewards)), term, trunc, {a: {} for a in live}

    def render(self) -> Optional[npt.NDArray[np.uint8]]:
        if self.render_mode is None:
            return None
        frame = self.sim.render()
        if self.render_mode == "rgb_array":
            return frame
        self._show(frame)
        return None

    def _show(self, frame: npt.NDArray[np.uint8]) -> None:
        try:
            import matplotlib.pyplot as plt
        except ImportError as err:
            raise RuntimeError("render_mode 'human' draws with matplotlib, which is not installed") from err
        if self._figure is None:
            plt.ion()
            self._figure = plt.imshow(frame)
            plt.axis("off")
        else:
            self._figure.set_data(frame)
        plt.pause(1.0 / self.metadata["render_fps"])

    def close(self) -> None:
        if self._figure is not None:
            import matplotlib.pyplot as plt

            plt.close(self._figure.figure)
            self._figure = None


def parallel_env(
    family: str = "flocking",
    environment: Features = ("fixed", 6.0),
    task: Optional[Features] = None,
    n_agents: int = 50,
    max_steps: Optional[int] = None,
    red: Optional[str] = None,
    render_mode: Optional[str] = None,
    observe_health: bool = False,
) -> SwarmParallelEnv:
    """A PettingZoo ``ParallelEnv`` of the simulator.

    ``environment`` is ``(boundary, L)`` (``"fixed"``/``"periodic"`` or 1/0), ``task`` the family's
    features (flocking ``v_max, v_min, d_ref, r_perc``; adversarial ``v_max, v_min, delta_h, n_o,
    r_atta``), each positional, by name or as the command line's text; ``n_agents`` is N
    (flocking) or each team's size (adversarial), ``max_steps`` the episode length (default 200),
    ``red`` the scripted red rule (``paper`` or ``reference``), ``observe_health`` adds each
    adversarial agent's health to its observation (32 values instead of 28: the library's fight
    skills are trained so). Bad values raise ``ValueError`` naming the field."""
    return SwarmParallelEnv(
        family, environment, task, n_agents, max_steps, red, render_mode, observe_health
    )


class BatchEnv:
    """``n_envs`` simulators stepped together in Rust (the GIL released). Arrays are
    ``(n_envs, n_agents, …)`` over the learning team; an env whose episode ends restarts at once
    with the next seed (``auto_reset``), its ``done`` flag set for that step."""

    def __init__(
        self,
        n_envs: int,
        family: str = "flocking",
        environment: Features = ("fixed", 6.0),
        task: Optional[Features] = None,
        n_agents: int = 50,
        max_steps: Optional[int] = None,
        red: Optional[str] = None,
        auto_reset: bool = True,
        observe_health: bool = False,
    ) -> None:
        family, env_values, task_values = _config_args(family, environment, task)
        self.native = _native.BatchEnv(
            n_envs,
            family,
            env_values,
            task_values,
            n_agents,
            max_steps,
            red,
            auto_reset,
            observe_health,
        )
        self.n_envs = self.native.n_envs
        self.n_agents = self.native.n_agents
        self.obs_dim = self.native.obs_dim
        self.act_dim = _native.ACT_DIM

    def reset(self, seed: int = 0) -> Obs:
        """Env ``k`` starts from ``seed + k``; returns ``(n_envs, n_agents, obs_dim)`` float32."""
        return self.native.reset(seed)

    def step(
        self, actions: npt.ArrayLike
    ) -> tuple[Obs, npt.NDArray[np.float32], npt.NDArray[np.bool_], npt.NDArray[np.bool_]]:
        """``actions`` ``(n_envs, n_agents, 2)``; returns ``(obs, rewards, done, alive)``."""
        return self.native.step(np.ascontiguousarray(actions, dtype=np.float32))
