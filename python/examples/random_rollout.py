"""A PettingZoo loop over the skillgraph simulator with random actions.

    python examples/random_rollout.py --family flocking --env fixed,6 --task 1,0,0.4,3
"""

from __future__ import annotations

import argparse

import numpy as np

from skillgraph.env import parallel_env


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--family", default="flocking")
    p.add_argument("--env", default="fixed,6", help="boundary,L")
    p.add_argument("--task", default=None, help="the family's features (default: nominal)")
    p.add_argument("--agents", type=int, default=50)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--episodes", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    env = parallel_env(args.family, args.env, args.task, n_agents=args.agents, max_steps=args.steps)
    for episode in range(args.episodes):
        observations, infos = env.reset(seed=args.seed + episode)
        for agent in env.possible_agents:
            env.action_space(agent).seed(args.seed + episode)
        total, steps = 0.0, 0
        while env.agents:
            actions = {a: env.action_space(a).sample() for a in env.agents}
            observations, rewards, terminations, truncations, infos = env.step(actions)
            total += float(np.mean(list(rewards.values())))
            steps += 1
        green = env.step_info["green"]
        print(
            f"episode {episode}: {steps} steps, mean reward {total / steps:.4f}, "
            f"order {green['order']:.3f}, green alive {green['alive']}, "
            f"outcome {env.step_info['outcome'] or 'length limit'}"
        )


if __name__ == "__main__":
    main()
