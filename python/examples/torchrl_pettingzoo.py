"""A TorchRL rollout of the skillgraph simulator through TorchRL's ``PettingZooWrapper``.

    python examples/torchrl_pettingzoo.py --family adversarial --env fixed,3 --task 1,0,1,3,0.5 --agents 6 --steps 100

Needs torch and torchrl. Prints the group map, checks the wrapper's specs against a short
rollout (``check_env_specs``), then rolls out one episode with random actions and prints every
key of the rollout's tensordict with its shape and dtype, and how many agents played and died.
"""

from __future__ import annotations

import argparse

import torch
from torchrl.envs.libs.pettingzoo import PettingZooWrapper
from torchrl.envs.utils import check_env_specs

from skillgraph.env import parallel_env


def make_env(
    family: str, environment: str, task: str | None, agents: int, steps: int, seed: int
) -> PettingZooWrapper:
    return PettingZooWrapper(
        env=parallel_env(family, environment, task, n_agents=agents, max_steps=steps),
        # Adversarial agents die: their slots stay in the group's tensors, masked out.
        use_mask=True,
        # The episode ends when every agent is done, not at the first death.
        done_on_any=False,
        seed=seed,
    )


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--family", default="adversarial")
    p.add_argument("--env", default="fixed,6", help="boundary,L")
    p.add_argument("--task", default=None, help="the family's features (default: nominal)")
    p.add_argument("--agents", type=int, default=10)
    p.add_argument("--steps", type=int, default=60, help="episode length")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    torch.manual_seed(args.seed)
    env = make_env(args.family, args.env, args.task, args.agents, args.steps, args.seed)
    print("groups:", {group: len(agents) for group, agents in env.group_map.items()})
    check_env_specs(env, seed=args.seed)
    rollout = env.rollout(args.steps)
    print(f"rollout: batch {tuple(rollout.batch_size)}")
    for key in sorted(rollout.keys(True, True), key=str):
        value = rollout.get(key)
        print(f"  {key}: {tuple(value.shape)} {value.dtype}")
    # An agent's slot is masked out from the step after the one that reports it done.
    playing = rollout.get(("agent", "mask")).sum(-1).tolist()
    died = rollout.get(("next", "agent", "terminated")).any(0).sum()
    print(f"{len(playing)} steps, agents playing per step {playing[0]} ... {playing[-1]}, "
          f"terminated {int(died)} of {len(env.group_map['agent'])}")


if __name__ == "__main__":
    main()
