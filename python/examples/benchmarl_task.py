"""The skillgraph simulator as a BenchMARL custom task, and a tiny MAPPO experiment on it.

    python examples/benchmarl_task.py --agents 10 --steps 50 --iters 2

Needs torch, torchrl and benchmarl. ``SkillgraphTask.FLOCKING`` (or ``.ADVERSARIAL``) with
``get_task(config=...)``, the config being :func:`skillgraph.env.parallel_env`'s keyword
arguments, is a task like BenchMARL's own: each env is ``parallel_env`` in TorchRL's
``PettingZooWrapper``, and BenchMARL runs ``n_envs_per_worker`` of them in a ``SerialEnv``. The
experiment runs on the CPU with small batches and no loggers, evaluates (and renders) one
episode after the first and the last iteration, and prints what it collected.
"""

from __future__ import annotations

import argparse
import tempfile
from typing import Callable, Dict, List, Optional

from benchmarl.algorithms import MappoConfig
from benchmarl.environments import Task, TaskClass
from benchmarl.experiment import Callback, Experiment, ExperimentConfig
from benchmarl.models import MlpConfig
from tensordict import TensorDictBase
from torchrl.data import Composite
from torchrl.envs import EnvBase
from torchrl.envs.libs.pettingzoo import PettingZooWrapper

from skillgraph.env import parallel_env


class SkillgraphTaskClass(TaskClass):
    """A BenchMARL task over :func:`skillgraph.env.parallel_env`; ``config`` is its keyword
    arguments, ``max_steps`` included (the evaluation rollouts' length); ``family`` is the
    task's name, lower case, and ``render_mode`` ``"rgb_array"`` (for BenchMARL's evaluation
    videos), when the config leaves them out."""

    def env_kwargs(self) -> dict:
        return {"family": self.name.lower(), "render_mode": "rgb_array", **self.config}

    def get_env_fun(
        self, num_envs: int, continuous_actions: bool, seed: Optional[int], device
    ) -> Callable[[], EnvBase]:
        kwargs = self.env_kwargs()
        return lambda: PettingZooWrapper(
            env=parallel_env(**kwargs),
            use_mask=True,
            categorical_actions=False,
            done_on_any=False,
            seed=seed,
            device=device,
        )

    def supports_continuous_actions(self) -> bool:
        return True

    def supports_discrete_actions(self) -> bool:
        return False

    def has_render(self, env: EnvBase) -> bool:
        return True

    def max_steps(self, env: EnvBase) -> int:
        return self.config["max_steps"]

    def group_map(self, env: EnvBase) -> Dict[str, List[str]]:
        return env.group_map

    def observation_spec(self, env: EnvBase) -> Composite:
        spec = env.observation_spec.clone()
        for group in self.group_map(env):
            for key in list(spec[group].keys()):
                if key != "observation":
                    del spec[group][key]
        return spec

    def info_spec(self, env: EnvBase) -> Optional[Composite]:
        return None

    def state_spec(self, env: EnvBase) -> Optional[Composite]:
        return None

    def action_spec(self, env: EnvBase) -> Composite:
        return env.full_action_spec

    def action_mask_spec(self, env: EnvBase) -> Optional[Composite]:
        return None

    @staticmethod
    def env_name() -> str:
        return "skillgraph"


class SkillgraphTask(Task):
    """The simulator's families as BenchMARL tasks."""

    FLOCKING = None
    ADVERSARIAL = None

    @staticmethod
    def associated_class():
        return SkillgraphTaskClass


class PrintEvaluation(Callback):
    def on_evaluation_end(self, rollouts: List[TensorDictBase]) -> None:
        for rollout in rollouts:
            reward = rollout.get(("next", "agent", "reward")).sum(0).mean()
            print(f"evaluation: {rollout.batch_size[0]} steps, mean agent return {float(reward):.4f}")


def experiment_config(envs: int, steps: int, iters: int, folder: str) -> ExperimentConfig:
    config = ExperimentConfig.get_from_yaml()
    config.sampling_device = config.train_device = config.buffer_device = "cpu"
    config.max_n_iters, config.max_n_frames = iters, None
    config.on_policy_n_envs_per_worker = envs
    config.on_policy_collected_frames_per_batch = envs * steps
    config.on_policy_n_minibatch_iters = 1
    config.on_policy_minibatch_size = steps
    # One evaluation episode, rendered, after the first and the last iteration (BenchMARL
    # evaluates only with a logger or its json file: the json goes to the temporary folder).
    config.evaluation, config.render, config.evaluation_episodes = True, True, 1
    config.evaluation_interval = iters * envs * steps
    config.loggers, config.create_json = [], True
    config.save_folder, config.checkpoint_interval, config.checkpoint_at_end = folder, 0, False
    return config


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--family", default="flocking", choices=["flocking", "adversarial"])
    p.add_argument("--env", default="fixed,6", help="boundary,L")
    p.add_argument("--task", default=None, help="the family's features (default: nominal)")
    p.add_argument("--agents", type=int, default=10)
    p.add_argument("--steps", type=int, default=50, help="episode length")
    p.add_argument("--envs", type=int, default=2, help="envs per collection batch")
    p.add_argument("--iters", type=int, default=2, help="training iterations")
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args()

    task = SkillgraphTask[args.family.upper()].get_task(
        config={"environment": args.env, "task": args.task, "n_agents": args.agents,
                "max_steps": args.steps}
    )
    with tempfile.TemporaryDirectory() as folder:
        experiment = Experiment(
            task=task,
            algorithm_config=MappoConfig.get_from_yaml(),
            model_config=MlpConfig.get_from_yaml(),
            seed=args.seed,
            config=experiment_config(args.envs, args.steps, args.iters, folder),
            callbacks=[PrintEvaluation()],
        )
        print("groups:", {g: len(a) for g, a in experiment.group_map.items()},
              "max_steps:", experiment.max_steps)
        experiment.run()
        print(f"{experiment.n_iters_performed} iterations, {experiment.total_frames} frames, "
              f"mean return {experiment.mean_return:.4f}")


if __name__ == "__main__":
    main()
