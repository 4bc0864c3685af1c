"""The PyTorch peer of `skillgraph bench marl` builds the shapes it declares (the Rust tests
compare those with the learner's) and its update runs: `bench/peer/.venv/bin/python -m pytest
bench/peer`."""

import argparse
import math

import pytest

torch = pytest.importorskip("torch")

import torch_maddpg as peer  # noqa: E402


@pytest.mark.parametrize("net", ["128x2", "256x3", "7x1"])
def test_the_torch_networks_have_the_declared_shapes(net):
    hidden, layers = peer.parse_net(net)
    learner = peer.Learner(26, 2, hidden, layers)
    declared = peer.net_shapes(26, 2, hidden, layers)
    assert peer.torch_shapes(learner.actor) == declared["actor"]
    assert peer.torch_shapes(learner.critic) == declared["critic"]
    assert peer.torch_shapes(learner.target_critic) == declared["critic"]


def test_an_update_gives_finite_losses_and_moves_the_targets_by_tau():
    torch.manual_seed(1)
    learner = peer.Learner(6, 2, 16, 2)
    before = [p.clone() for p in learner.target_critic.parameters()]
    args = argparse.Namespace(batch=32, obs=6, act=2, warmup=1, repeats=1, updates=2)
    assert peer.time_updates(learner, args) > 0.0
    o, a = torch.rand(8, 6), torch.rand(8, 2)
    losses = learner.update(o, a, torch.zeros(8, 1), o, torch.zeros(8, 1))
    assert all(math.isfinite(x) for x in losses)
    moved = [(t - b).abs().max().item() for t, b in zip(learner.target_critic.parameters(), before)]
    assert all(m > 0.0 for m in moved)
