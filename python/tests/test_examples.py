"""The examples run (small budgets)."""

from __future__ import annotations

import importlib.util
import re
import subprocess
import sys

import pytest
from conftest import ROOT

EXAMPLES = ROOT / "python" / "examples"


def run(script: str, *args: str) -> str:
    return subprocess.run(
        [sys.executable, str(EXAMPLES / script), *args], check=True, capture_output=True, text=True
    ).stdout


def test_random_rollout() -> None:
    out = run("random_rollout.py", "--agents", "10", "--steps", "30", "--episodes", "2")
    assert out.count("episode") == 2 and "30 steps" in out
    out = run("random_rollout.py", "--family", "adversarial", "--agents", "6", "--steps", "30",
              "--episodes", "1")
    assert "green alive" in out


def test_skill_in_the_loop(server) -> None:
    out = run("skill_in_the_loop.py", "--server", server.base, "--agents", "20", "--steps", "40")
    assert out.startswith("decision: ") and "40 steps: order" in out


def needs(*modules: str) -> None:
    missing = [m for m in modules if importlib.util.find_spec(m) is None]
    if missing:
        pytest.skip(f"{', '.join(missing)} not installed (bench/peer/setup.sh makes a venv with torch)")


def test_torchrl_pettingzoo() -> None:
    needs("torch", "torchrl")
    # Strong red in a small arena: green agents die within the episode.
    out = run("torchrl_pettingzoo.py", "--family", "adversarial", "--env", "fixed,3",
              "--task", "1,0,1,3,0.5", "--agents", "6", "--steps", "100")
    assert "groups: {'agent': 6}" in out
    steps = int(re.search(r"rollout: batch \((\d+),\)", out).group(1))
    assert 0 < steps <= 100
    for key, shape in [("('agent', 'observation')", f"({steps}, 6, 28) torch.float32"),
                       ("('agent', 'action')", f"({steps}, 6, 2) torch.float32"),
                       ("('next', 'agent', 'reward')", f"({steps}, 6, 1) torch.float32"),
                       ("('next', 'agent', 'mask')", f"({steps}, 6) torch.bool")]:
        assert f"{key}: {shape}" in out, key
    first, last, died = map(int, re.search(
        r"agents playing per step (\d+) \.\.\. (\d+), terminated (\d+) of 6", out).groups())
    # The dead keep their slots, masked out.
    assert first == 6 and died >= 1 and last < first


def test_benchmarl_task() -> None:
    needs("torch", "torchrl", "benchmarl")
    out = run("benchmarl_task.py", "--agents", "6", "--steps", "20", "--envs", "2", "--iters", "2")
    assert "groups: {'agent': 5} max_steps: 20" in out
    assert "2 iterations, 80 frames" in out
    assert out.count("evaluation: 20 steps, mean agent return") == 2
