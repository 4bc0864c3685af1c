"""The PettingZoo environment: the API test, seeding against the Rust simulator (directly and
through `skillgraph sim run`), agents leaving on death, feature forms and bad values, frames."""

from __future__ import annotations

import json
import subprocess

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from skillgraph import _native, skills
from skillgraph.env import BatchEnv, parallel_env

from conftest import SKILLS

FLOCKING = dict(family="flocking", environment=("fixed", 6), task=(1, 0, 0.4, 3), n_agents=12)
ADVERSARIAL = dict(
    family="adversarial", environment=[1, 6], task=[1, 0, 0.2, 1, 0.3], n_agents=10
)


@pytest.mark.parametrize("kwargs", [FLOCKING, ADVERSARIAL], ids=["flocking", "adversarial"])
def test_pettingzoo_parallel_api(kwargs: dict) -> None:
    parallel_api_test(parallel_env(max_steps=60, **kwargs), num_cycles=100)


def test_pettingzoo_seed_test() -> None:
    parallel_seed_test(lambda: parallel_env(max_steps=30, **FLOCKING), num_cycles=40)


def test_only_the_learning_team_are_agents() -> None:
    env = parallel_env(**FLOCKING)
    # One flocking leader (row 0) is part of the world.
    assert len(env.possible_agents) == 11
    assert env.rows["agent_0"] == 1
    adv = parallel_env(**ADVERSARIAL)
    assert len(adv.possible_agents) == 10  # green only; red is scripted
    obs, _ = adv.reset(seed=1)
    assert obs["agent_0"].shape == (28,) and obs["agent_0"].dtype == np.float32


def rollout(env, seed: int, steps: int, act) -> list[tuple[bytes, bytes]]:
    obs, _ = env.reset(seed=seed)
    trace = []
    for _ in range(steps):
        if not env.agents:
            break
        obs, rew, term, trunc, _ = env.step({a: act(a, obs[a]) for a in env.agents})
        trace.append((np.stack(list(obs.values())).tobytes(), np.array(list(rew.values())).tobytes()))
    return trace


def test_seed_reproduces_the_rust_episode_step_for_step() -> None:
    rng = np.random.default_rng(0)
    pool = rng.uniform(-1, 1, (200, 11, 2)).astype(np.float32)
    env = parallel_env(max_steps=50, **FLOCKING)
    step = {"k": 0}

    def act(agent: str, _obs: np.ndarray) -> np.ndarray:
        return pool[step["k"] % 200, int(agent.split("_")[1])]

    env.reset(seed=7)
    sim = _native.Env("flocking", ["fixed", 6.0], [1, 0, 0.4, 3], 12, 50)
    sim.reset(7)
    np.testing.assert_array_equal(env.sim.obs(), sim.obs())
    for k in range(50):
        step["k"] = k
        actions = {a: act(a, None) for a in env.agents}
        obs, rew, *_ = env.step(actions)
        full = np.zeros((12, 2), np.float32)
        full[1:] = pool[k % 200]
        sim.step(full)
        want = sim.obs()
        for a, o in obs.items():
            assert o.tobytes() == want[env.rows[a]].tobytes()
            assert rew[a] == float(sim.rewards()[env.rows[a]])
    again = parallel_env(max_steps=50, **FLOCKING)
    assert rollout(again, 7, 20, lambda a, o: pool[0, 0]) == rollout(again, 7, 20, lambda a, o: pool[0, 0])
    assert rollout(again, 7, 5, lambda a, o: pool[0, 0]) != rollout(again, 8, 5, lambda a, o: pool[0, 0])


def run_cli(binary, *args: str) -> dict:
    out = subprocess.run(
        [str(binary), "sim", "run", *args, "--episodes", "1", "--json"],
        check=True, capture_output=True, text=True,
    ).stdout
    return json.loads(out.splitlines()[0])["metrics"]


def test_seeded_episode_equals_skillgraph_sim_run(binary) -> None:
    """A skill acting through the PettingZoo loop gives exactly `sim run`'s episode metrics."""
    path = SKILLS / "floc_3_fixed.safetensors"
    skill = skills.load(path)
    env_vec, task_vec = skill.meta["env"], skill.meta["task"]
    env = parallel_env("flocking", env_vec, task_vec, n_agents=20, max_steps=80)
    obs, _ = env.reset(seed=11)
    distance = error = order = reward = 0.0
    k = 0
    while env.agents:
        actions = skill.act_native(env.sim.obs())
        obs, rew, *_ = env.step({a: actions[env.rows[a]] for a in env.agents})
        g = env.step_info["green"]
        mix = lambda old, new: (old * k + new) / (k + 1.0)  # noqa: E731 - as FlockingEpisode
        distance = mix(distance, g["distance_metric"] or 0.0)
        error = mix(error, g["distance_error"] or 0.0)
        order = mix(order, g["order"])
        reward = mix(reward, sum(rew.values()) / len(rew))
        k += 1
    cli = run_cli(
        binary,
        "--env", ",".join(str(v) for v in env_vec),
        "--family", "flocking",
        "--task", ",".join(str(v) for v in task_vec),
        "--policy", str(path), "--agents", "20", "--steps", "80", "--seed", "11",
    )
    assert cli["steps"] == k == 80
    assert (cli["distance"], cli["distance_error"], cli["order"], cli["mean_reward"]) == (
        distance, error, order, reward,
    )


def test_adversarial_episode_equals_skillgraph_sim_run(binary) -> None:
    path = SKILLS / "adve_1_fixed.safetensors"
    skill = skills.load(path)
    env_vec, task_vec = skill.meta["env"], skill.meta["task"]
    # The shipped fight skills observe health; `sim run` matches it to the skill as well.
    env = parallel_env(
        "adversarial", env_vec, task_vec, n_agents=10, max_steps=150, observe_health=True
    )
    assert env.sim.obs_dim == skill.obs_dim
    env.reset(seed=3)
    while env.agents:
        actions = skill.act_native(env.sim.obs())
        env.step({a: actions[env.rows[a]] for a in env.agents})
    info = env.step_info
    cli = run_cli(
        binary,
        "--env", ",".join(str(v) for v in env_vec),
        "--family", "adversarial",
        "--task", ",".join(str(v) for v in task_vec),
        "--policy", str(path), "--agents", "10", "--steps", "150", "--seed", "3",
    )
    assert (cli["steps"], cli["time"]) == (info["step"], info["time"])
    assert (cli["green_alive"], cli["red_alive"], cli["kills"]) == (
        info["green"]["alive"], info["red"]["alive"], info["green"]["kills"],
    )
    assert (cli["green_damage"], cli["red_damage"]) == (
        info["green"]["damage_taken"], info["red"]["damage_taken"],
    )


def test_agents_that_die_leave_agents() -> None:
    # Strong red, idle green: green agents die during the episode.
    env = parallel_env("adversarial", ("fixed", 3), (1, 0, 0.5, 1, 0.5), n_agents=8, max_steps=400)
    env.reset(seed=0)
    seen_death = False
    while env.agents:
        before = list(env.agents)
        obs, rew, term, trunc, info = env.step({a: np.zeros(2, np.float32) for a in before})
        assert set(obs) == set(rew) == set(term) == set(trunc) == set(info) == set(before)
        dead = [a for a in before if term[a]]
        for a in dead:
            assert a not in env.agents
            assert not env.sim.alive()[env.rows[a]]
        if dead and env.agents:
            seen_death = True
            assert set(env.agents) == set(before) - set(dead)
    assert seen_death, "no green agent died before the episode ended"
    assert env.step_info["outcome"] in ("red_wins", "green_wins", "both_eliminated", "timeout")


def test_flocking_ends_in_truncation() -> None:
    env = parallel_env(max_steps=5, **FLOCKING)
    env.reset(seed=0)
    for _ in range(5):
        _, _, term, trunc, _ = env.step({a: np.zeros(2, np.float32) for a in env.agents})
    assert env.agents == []
    assert all(trunc.values()) and not any(term.values())


def test_features_by_position_by_name_and_as_text() -> None:
    forms = [
        dict(environment=("fixed", 6), task=(1, 0, 0.4, 3)),
        dict(environment=[1, 6], task=[1.0, 0.0, 0.4, 3.0]),
        dict(environment={"boundary": "fixed", "length": 6},
             task={"r_perc": 3, "d_ref": 0.4, "v_min": 0, "v_max": 1}),
        dict(environment="fixed,6", task="v_max=1,v_min=0,d_ref=0.4,r_perc=3"),
        dict(environment="boundary=1,length=6", task="1,0,0.4,3"),
    ]
    traces = [rollout(parallel_env("flocking", n_agents=6, max_steps=5, **f), 4, 5,
                      lambda a, o: np.full(2, 0.3, np.float32)) for f in forms]
    assert all(t == traces[0] for t in traces)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(task=(1, 0, 0.4, -3)), "task.r_perc"),
        (dict(task=(0, 0, 0.4, 3)), "task.v_max"),
        (dict(task=(1, 2, 0.4, 3)), "task.v_min"),
        (dict(task=(1, 0, 0.4)), "task:"),
        (dict(task={"v_max": 1, "v_min": 0, "d_ref": 0.4}), "task.r_perc"),
        (dict(task={"v_max": 1, "v_min": 0, "d_ref": 0.4, "r_perc": 3, "speed": 2}), "task.speed"),
        (dict(task=(1, 0, "far", 3)), "task.d_ref"),
        (dict(environment=("round", 6)), "environment.boundary"),
        (dict(environment=(1, -6)), "environment.length"),
        (dict(environment=(1, 6, 2)), "environment:"),
        (dict(family="herding"), "family"),
        (dict(n_agents=0), "n_agents"),
        (dict(max_steps=0), "max_steps"),
        (dict(family="adversarial", task=(1, 0, 0.2, 1, 0.3), red="blue"), "red"),
        (dict(render_mode="ascii"), "render_mode"),
        (dict(observe_health=True), "observe_health"),
    ],
)
def test_bad_values_raise_value_error_naming_the_field(kwargs: dict, field: str) -> None:
    args = dict(family="flocking", environment=("fixed", 6), task=(1, 0, 0.4, 3))
    args.update(kwargs)
    with pytest.raises(ValueError) as err:
        parallel_env(**args)
    assert str(err.value).startswith(field), str(err.value)


def test_rgb_array_frames_and_human_without_display(monkeypatch: pytest.MonkeyPatch) -> None:
    env = parallel_env(render_mode="rgb_array", **FLOCKING)
    env.reset(seed=0)
    frame = env.render()
    assert frame is not None and frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.min() < 100 and frame.max() == 255  # white background and drawn agents
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(ValueError, match="needs a display"):
        parallel_env(render_mode="human", **FLOCKING)


def test_batch_env_equals_single_envs() -> None:
    batch = BatchEnv(3, max_steps=30, **FLOCKING)
    assert (batch.n_envs, batch.n_agents, batch.obs_dim) == (3, 11, 28)
    obs = batch.reset(seed=5)
    assert obs.shape == (3, 11, 28) and obs.dtype == np.float32
    singles = [parallel_env(max_steps=30, **FLOCKING) for _ in range(3)]
    for k, env in enumerate(singles):
        first, _ = env.reset(seed=5 + k)
        np.testing.assert_array_equal(obs[k], np.stack(list(first.values())))
    rng = np.random.default_rng(1)
    for t in range(30):
        actions = rng.uniform(-1, 1, (3, 11, 2)).astype(np.float32)
        obs, rew, done, alive = batch.step(actions)
        for k, env in enumerate(singles):
            o, r, *_ = env.step({a: actions[k, i] for i, a in enumerate(env.possible_agents)})
            np.testing.assert_array_equal(rew[k], np.array(list(r.values()), np.float32))
            if t < 29:
                np.testing.assert_array_equal(obs[k], np.stack(list(o.values())))
        assert done.tolist() == [t == 29] * 3
        assert alive.all()
    # Auto-reset: the envs restarted from the next seeds (5 + 3 + k).
    fresh = parallel_env(max_steps=30, **FLOCKING)
    first, _ = fresh.reset(seed=8)
    np.testing.assert_array_equal(obs[0], np.stack(list(first.values())))
    with pytest.raises(ValueError, match="actions: expected shape"):
        batch.step(np.zeros((3, 10, 2), np.float32))
