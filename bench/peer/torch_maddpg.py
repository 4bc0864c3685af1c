#!/usr/bin/env python3
"""PyTorch peer of `skillgraph bench marl`: the same local-MADDPG update as the Rust learner
(crates/marl/src/maddpg.rs `LocalMaddpg::update`), on random data of the same shapes, timed on
the CPU.

One update on a minibatch of B transitions (docs/training.md#local-maddpg): the TD target
y = r + gamma Q'(o', mu'(o')) (1 - d) without gradients; one Adam step on the critic's
L_Q = mean (Q(o, a) - y)^2; one Adam step on the actor's L_mu = -mean Q(o, mu(o)) through the
just-updated critic, frozen (no critic weight gradients, as the Rust learner); the soft target
update theta' <- (1 - tau) theta' + tau theta of both targets. Actor obs -> hidden x layers -> act
with Leaky-ReLU hidden layers and tanh at the output; critic [obs, act] -> hidden x layers -> 1
with nothing at the output; PyTorch's default init; Adam lr 1e-4 (actor) and 1e-3 (critic).

`--nets 128x2,256x3` lists the hidden width x hidden layers of each network pair. The shapes the
peer builds come from `layer_shapes`, which needs no torch: `--shapes-only` prints them and exits
(the Rust test compares them with the learner's). `--expect NAME=SHAPES` (repeatable) makes the
peer check its torch networks against shapes given by the caller before timing.

Output on stdout: one `name value unit` line per figure (shape lines carry the shapes as their
value); the torch version goes to stderr.
"""

import argparse
import statistics
import sys
import time

GAMMA = 0.99
TAU = 0.01
LR_ACTOR = 1e-4
LR_CRITIC = 1e-3
LEAKY_SLOPE = 0.01


def parse_net(spec: str) -> tuple[int, int]:
    """`256x3` -> (256, 3)."""
    hidden, layers = spec.split("x")
    return int(hidden), int(layers)


def layer_shapes(inp: int, hidden: int, layers: int, out: int) -> list[tuple[int, int]]:
    """(out, in) of each linear layer's weight, fc1 first (mlp.rs `MlpSpec::layer_dims`)."""
    shapes, fan_in = [], inp
    for _ in range(layers):
        shapes.append((hidden, fan_in))
        fan_in = hidden
    shapes.append((out, fan_in))
    return shapes


def shapes_text(shapes: list[tuple[int, int]]) -> str:
    """Weight and bias shapes in parameter order: `256x30,256,256x256,256,...`."""
    return ",".join(f"{o}x{i},{o}" for o, i in shapes)


def net_shapes(obs: int, act: int, hidden: int, layers: int) -> dict[str, str]:
    return {
        "actor": shapes_text(layer_shapes(obs, hidden, layers, act)),
        "critic": shapes_text(layer_shapes(obs + act, hidden, layers, 1)),
    }


def build(shapes: list[tuple[int, int]], output_tanh: bool):
    import torch
    from torch import nn

    modules = []
    for k, (o, i) in enumerate(shapes):
        modules.append(nn.Linear(i, o))
        if k + 1 < len(shapes):
            modules.append(nn.LeakyReLU(LEAKY_SLOPE))
    if output_tanh:
        modules.append(nn.Tanh())
    return torch.nn.Sequential(*modules)


def torch_shapes(net) -> str:
    return ",".join("x".join(str(d) for d in p.shape) for p in net.parameters())


class Learner:
    def __init__(self, obs: int, act: int, hidden: int, layers: int):
        import copy

        import torch

        self.actor = build(layer_shapes(obs, hidden, layers, act), output_tanh=True)
        self.critic = build(layer_shapes(obs + act, hidden, layers, 1), output_tanh=False)
        self.target_actor = copy.deepcopy(self.actor)
        self.target_critic = copy.deepcopy(self.critic)
        for p in list(self.target_actor.parameters()) + list(self.target_critic.parameters()):
            p.requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=LR_ACTOR)
        self.critic_opt = torch.optim.Adam(self.critic.parameters(), lr=LR_CRITIC)
        self.pairs = [
            (list(self.target_actor.parameters()), list(self.actor.parameters())),
            (list(self.target_critic.parameters()), list(self.critic.parameters())),
        ]

    def update(self, o, a, r, o2, d) -> tuple[float, float]:
        import torch

        with torch.no_grad():
            a2 = self.target_actor(o2)
            y = r + GAMMA * self.target_critic(torch.cat([o2, a2], 1)) * (1.0 - d)
        q = self.critic(torch.cat([o, a], 1))
        critic_loss = (q - y).square().mean()
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()

        for p in self.critic.parameters():
            p.requires_grad_(False)
        actor_loss = -self.critic(torch.cat([o, self.actor(o)], 1)).mean()
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        for p in self.critic.parameters():
            p.requires_grad_(True)

        with torch.no_grad():
            for target, source in self.pairs:
                torch._foreach_lerp_(target, source, TAU)
        return critic_loss.item(), actor_loss.detach().item()


def time_updates(learner: Learner, a: argparse.Namespace) -> float:
    """Median over `repeats` runs of the mean update time (ms) of `updates` updates."""
    import torch

    b = a.batch
    batch = (torch.rand(b, a.obs) * 2 - 1, torch.rand(b, a.act) * 2 - 1, torch.randn(b, 1),
             torch.rand(b, a.obs) * 2 - 1, (torch.rand(b, 1) < 0.05).float())
    for _ in range(a.warmup):
        learner.update(*batch)
    runs = []
    for _ in range(a.repeats):
        start = time.perf_counter()
        for _ in range(a.updates):
            losses = learner.update(*batch)
        runs.append((time.perf_counter() - start) / a.updates)
        if not all(map(lambda x: x == x and abs(x) != float("inf"), losses)):
            raise SystemExit(f"losses became {losses}")
    return statistics.median(runs) * 1e3


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--obs", type=int, required=True, help="observation width of one agent")
    p.add_argument("--act", type=int, required=True, help="action width of one agent")
    p.add_argument("--batch", type=int, default=512)
    p.add_argument("--nets", default="128x2,256x3", help="hidden width x layers, comma-separated")
    p.add_argument("--updates", type=int, default=50, help="updates per timed run")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--warmup", type=int, default=10)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--shapes-only", action="store_true", help="print the shapes, need no torch")
    p.add_argument("--expect", action="append", default=[], metavar="NAME=SHAPES",
                   help="fail unless shape line NAME carries SHAPES")
    a = p.parse_args()
    for name in ("obs", "act", "batch", "updates", "repeats", "threads"):
        if getattr(a, name) < 1:
            p.error(f"--{name} must be at least 1")
    nets = [parse_net(s) for s in a.nets.split(",") if s]
    declared = {}
    for hidden, layers in nets:
        for role, text in net_shapes(a.obs, a.act, hidden, layers).items():
            declared[f"torch_maddpg_{role}_shapes_h{hidden}x{layers}"] = text
    expected = dict(e.split("=", 1) for e in a.expect)
    for name, text in expected.items():
        if declared.get(name) != text:
            raise SystemExit(f"shape mismatch for {name}: ours {text}, peer {declared.get(name)}")
    if a.shapes_only:
        for name, text in declared.items():
            print(f"{name} {text} shapes")
        return

    import torch

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads", file=sys.stderr)
    for hidden, layers in nets:
        learner = Learner(a.obs, a.act, hidden, layers)
        suffix = f"h{hidden}x{layers}"
        for role, net in (("actor", learner.actor), ("critic", learner.critic)):
            name = f"torch_maddpg_{role}_shapes_{suffix}"
            if torch_shapes(net) != declared[name]:
                raise SystemExit(f"{name}: torch built {torch_shapes(net)}, not {declared[name]}")
            print(f"{name} {declared[name]} shapes")
        print(f"torch_maddpg_update_ms_{suffix} {time_updates(learner, a):.3f} ms")
    print(f"torch_maddpg_batch {a.batch} rows")
    print(f"torch_threads {torch.get_num_threads()} threads")


if __name__ == "__main__":
    main()
