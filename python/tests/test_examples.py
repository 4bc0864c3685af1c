"""The examples run (small budgets)."""

from __future__ import annotations

import subprocess
import sys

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
