"""Ask the service which skills fit a task, download them, and act with the decision's blend
locally in the simulator; report the episode's flocking metrics (order, distance metric,
|d − d_ref|, averaged over steps).

    skillgraph serve &        # or any deployment
    python examples/skill_in_the_loop.py --server http://127.0.0.1:8080 --task 1,0,0.45,3
"""

from __future__ import annotations

import argparse

from skillgraph import skills
from skillgraph.client import Client
from skillgraph.env import parallel_env


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--server", default="http://127.0.0.1:8080")
    p.add_argument("--token", default=None)
    p.add_argument("--env", default="fixed,6", help="boundary,L")
    p.add_argument("--task", default="1,0,0.45,3", help="flocking v_max,v_min,d_ref,r_perc")
    p.add_argument("--agents", type=int, default=50)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    client = Client(args.server, token=args.token)
    answer = client.query(args.env, "flocking", args.task)
    decision = answer.decision
    print(f"decision: {decision.kind} "
          + ", ".join(f"{m.skill}×{m.weight:.3f}" for m in decision.skills)
          + f" (model {answer.model_version})")
    members = [(skills.Skill.from_bytes(client.weights(m.skill), m.skill), m.weight)
               for m in decision.skills]

    env = parallel_env("flocking", args.env, args.task, n_agents=args.agents, max_steps=args.steps)
    env.reset(seed=args.seed)
    sums = {"order": 0.0, "distance_metric": 0.0, "distance_error": 0.0}
    steps = 0
    while env.agents:
        actions = skills.blend(members, env.sim.obs())
        env.step({a: actions[env.rows[a]] for a in env.agents})
        green = env.step_info["green"]
        for key in sums:
            sums[key] += green[key] or 0.0
        steps += 1
    print(f"{steps} steps: " + ", ".join(f"{k} {v / steps:.3f}" for k, v in sums.items()))


if __name__ == "__main__":
    main()
