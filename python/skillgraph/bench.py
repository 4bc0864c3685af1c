"""``python -m skillgraph.bench``: simulator steps/s from Python beside the native figures of
``skillgraph bench sim`` measured in the same run, one ``name value unit`` line each.

- ``py_pettingzoo_flocking50_steps_per_s``: the single-env PettingZoo loop (dict in, dicts out)
  with zero actions, and ``…_random_…`` with random actions drawn before timing;
- ``py_batch64_flocking50_steps_per_s``: :class:`skillgraph.env.BatchEnv` with 64 envs
  (env-steps/s; ``…_agent_steps_per_s`` counts the 50 rows of each);
- ``native_…``: the same figures of ``skillgraph bench sim`` (``--skillgraph`` or
  ``$SKILLGRAPH_BIN``), and the ratios Python / native;
- ``vmas_flocking_batch64_steps_per_s``: VMAS's ``flocking`` scenario (another task with its
  own dynamics, obstacles and lidar) with the same envs × agents, zero actions, on the CPU, when
  ``vmas`` and torch are installed; ``--vmas-steps`` timed steps, best of ``--vmas-repeats``.

Both sides run the flocking task ``(1, 0, 0.6, 3)`` in the periodic 6 m arena with 50 agents,
reset whenever an episode ends, each figure the best of ``--repeats`` timed runs."""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable, Optional

import numpy as np

from .env import BatchEnv, parallel_env

SCENARIO = dict(family="flocking", environment=("periodic", 6.0), task=(1.0, 0.0, 0.6, 3.0))
POOL = 64


def best_of(repeats: int, rate: Callable[[], float]) -> float:
    return max(rate() for _ in range(max(repeats, 1)))


def pettingzoo_loop(agents: int, steps: int, warmup: int, repeats: int, random: bool) -> float:
    env = parallel_env(n_agents=agents, **SCENARIO)
    env.reset(seed=0)
    rng = np.random.default_rng(7)
    pool = [
        {a: (rng.uniform(-1, 1, 2) if random else np.zeros(2)).astype(np.float32)
         for a in env.possible_agents}
        for _ in range(POOL if random else 1)
    ]
    seed = [0]

    def run(count: int) -> None:
        for k in range(count):
            if not env.agents:
                seed[0] += 1
                env.reset(seed=seed[0])
            env.step(pool[k % len(pool)])

    run(warmup)

    def rate() -> float:
        start = time.perf_counter()
        run(steps)
        return steps / (time.perf_counter() - start)

    return best_of(repeats, rate)


def batch(n_envs: int, agents: int, steps: int, warmup: int, repeats: int) -> float:
    envs = BatchEnv(n_envs, n_agents=agents, **SCENARIO)
    envs.reset(seed=0)
    rng = np.random.default_rng(11)
    pool = rng.uniform(-1, 1, (POOL, n_envs, envs.n_agents, 2)).astype(np.float32)

    def run(count: int) -> None:
        for k in range(count):
            envs.step(pool[k % POOL])

    run(warmup)

    def rate() -> float:
        start = time.perf_counter()
        run(steps)
        return n_envs * steps / (time.perf_counter() - start)

    return best_of(repeats, rate)


def native(binary: Path, n_envs: int, steps: int, warmup: int, repeats: int) -> dict[str, float]:
    """``skillgraph bench sim`` figures by name (only N = 50)."""
    out = subprocess.run(
        [str(binary), "bench", "sim", "--batch", str(n_envs), "--max-agents", "50",
         "--steps", str(steps), "--warmup", str(warmup), "--repeats", str(repeats)],
        check=True, capture_output=True, text=True,
    ).stdout
    figures = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3:
            try:
                figures[parts[0]] = float(parts[1])
            except ValueError:
                pass
    return figures


def vmas_flocking(n_envs: int, agents: int, steps: int, repeats: int) -> Optional[float]:
    """VMAS's ``flocking`` scenario (its own dynamics, obstacles and lidar: a different task
    than ours, timed for scale) with ``n_agents`` agents, zero actions, on the CPU."""
    try:
        import torch
        import vmas
    except ImportError:
        return None
    env = vmas.make_env("flocking", num_envs=n_envs, device="cpu", continuous_actions=True,
                        n_agents=agents)
    env.reset()
    zero = [torch.zeros(n_envs, 2) for _ in range(agents)]
    env.step(zero)

    def rate() -> float:
        start = time.perf_counter()
        for _ in range(steps):
            env.step(zero)
        return n_envs * steps / (time.perf_counter() - start)

    return best_of(repeats, rate)


def find_binary(given: Optional[str]) -> Optional[Path]:
    if given or os.environ.get("SKILLGRAPH_BIN"):
        return Path(given or os.environ["SKILLGRAPH_BIN"])
    root = Path(__file__).resolve().parents[2] / "target"
    for profile in ("release", "debug"):
        if (root / profile / "skillgraph").is_file():
            return root / profile / "skillgraph"
    return None


def main(argv: Optional[list[str]] = None) -> None:
    p = argparse.ArgumentParser(prog="python -m skillgraph.bench", description=__doc__.split("\n")[0])
    p.add_argument("--steps", type=int, default=2000, help="timed steps of the single-env loop")
    p.add_argument("--warmup", type=int, default=200)
    p.add_argument("--envs", type=int, default=64, help="envs in the batch figures")
    p.add_argument("--agents", type=int, default=50)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--vmas-steps", type=int, default=5,
                   help="timed steps of VMAS (a step of 64 envs x 50 agents takes seconds on a CPU)")
    p.add_argument("--vmas-repeats", type=int, default=1)
    p.add_argument("--skillgraph", help="the skillgraph binary for the native figures")
    args = p.parse_args(argv)

    def line(name: str, value: float, unit: str) -> None:
        print(f"{name} {value:.0f} {unit}" if unit != "ratio" else f"{name} {value:.3f} {unit}",
              flush=True)

    n, e = args.agents, args.envs
    batch_steps, batch_warmup = max(args.steps // 4, 50), max(args.warmup // 4, 10)
    zero = pettingzoo_loop(n, args.steps, args.warmup, args.repeats, random=False)
    line(f"py_pettingzoo_flocking{n}_steps_per_s", zero, "steps/s")
    random = pettingzoo_loop(n, args.steps, args.warmup, args.repeats, random=True)
    line(f"py_pettingzoo_flocking{n}_random_steps_per_s", random, "steps/s")
    batched = batch(e, n, batch_steps, batch_warmup, args.repeats)
    line(f"py_batch{e}_flocking{n}_steps_per_s", batched, "env_steps/s")
    line(f"py_batch{e}_flocking{n}_agent_steps_per_s", batched * n, "agent_steps/s")

    binary = find_binary(args.skillgraph)
    if binary is None or n != 50:
        print("no native figures: pass --skillgraph BIN (and --agents 50)", file=sys.stderr)
    else:
        figures = native(binary, e, args.steps, args.warmup, args.repeats)
        single = figures["sim_flocking50_steps_per_s"]
        many = figures[f"sim_flocking50_batch{e}_steps_per_s"]
        line("native_flocking50_steps_per_s", single, "steps/s")
        line(f"native_batch{e}_flocking50_steps_per_s", many, "env_steps/s")
        line(f"native_batch{e}_flocking50_agent_steps_per_s", many * 50, "agent_steps/s")
        line("py_pettingzoo_vs_native_ratio", zero / single, "ratio")
        line(f"py_batch{e}_vs_native_ratio", batched / many, "ratio")

    vmas = vmas_flocking(e, n, args.vmas_steps, args.vmas_repeats)
    if vmas is None:
        print("no VMAS figure: vmas and torch are not installed", file=sys.stderr)
    else:
        line(f"vmas_flocking_batch{e}_steps_per_s", vmas, "env_steps/s")


if __name__ == "__main__":
    main()
