#!/usr/bin/env python3
"""PyTorch peer of `skillgraph bench graph`: the same training step and the same single query as
the Rust engine (crates/graph), on random data of the same shapes, timed on the CPU.

The training step (crates/graph/src/step.rs `loss_and_grad`, samples.rs `step_batch`, the
`calibrated` loss preset): B rows of each of the eight row kinds (env_pos, task_pos, env_soft,
task_soft, env_wrong_rel, task_wrong_rel, env_e2e, task_e2e); every distinct entity of the step is
encoded once and the rows gather from the encoded block; the TransH score
S = exp(-3 ||(h - t) - ((h - t).w^) w^ + d||), w^ = w / ||w||; the loss
1.5 ranking + 1.5 (score + calibration) + 20 select + 0.5 (entity + orthogonality); autograd;
AdamW (lr 1e-3, weight decay 0.01). Each timed step includes drawing its batch.

The query (crates/graph/src/query.rs): encode one env and one task vector, score every skill for
both relations, S = S_e S_t, top-k, under torch.inference_mode().

Output on stdout: one `name value unit` line per figure; the torch version goes to stderr.
"""

import argparse
import statistics
import sys
import time

import torch
from torch import nn

LAMBDA = 3.0
SQRT_EPS = 1e-12
SELECT_TARGET = 0.995
# The `calibrated` preset (crates/graph/src/train.rs).
W_RANKING, W_SCORE, W_REGULAR, W_SELECT = 1.5, 1.5, 0.5, 20.0
ORTH_EPSILON = 1e-4
KINDS = 8


def encoder(in_dim: int, hidden: list[int], dim: int) -> nn.Sequential:
    """An MLP with tanh after every layer, the output one included (encoder.rs)."""
    layers: list[nn.Module] = []
    for width in hidden + [dim]:
        layers += [nn.Linear(in_dim, width), nn.Tanh()]
        in_dim = width
    return nn.Sequential(*layers)


def unit_rows(w: torch.Tensor) -> torch.Tensor:
    return w / (w.square().sum(-1, keepdim=True) + SQRT_EPS).sqrt()


def score_rows(h: torch.Tensor, w: torch.Tensor, d: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
    """Row-wise TransH score (transh.rs `score_rows`)."""
    w_hat = unit_rows(w)
    u = h - t
    along = (u * w_hat).sum(-1, keepdim=True)
    v = u - along * w_hat + d
    dist = (v.square().sum(-1) + SQRT_EPS).sqrt()
    return torch.exp(-LAMBDA * dist)


class Graph(nn.Module):
    def __init__(self, env_dim: int, task_dim: int, hidden: list[int], dim: int, n_skills: int):
        super().__init__()
        self.env = encoder(env_dim, hidden, dim)
        self.task = encoder(task_dim, hidden, dim)

        def table() -> nn.Parameter:
            return nn.Parameter(unit_rows(torch.randn(n_skills, dim)))

        self.skills, self.w_env, self.d_env, self.w_task, self.d_task = (table() for _ in range(5))


class Batch:
    """One step's rows, drawn like samples.rs `step_batch` (all soft rows virtual, as in the
    `calibrated` preset). Entities index [env rows | task rows | skills], relations
    [env relations | task relations]."""

    def __init__(self, e_rows: int, t_rows: int, env_dim: int, task_dim: int, n: int, b: int):
        ri = torch.randint
        self.env_x = torch.rand(e_rows, env_dim)
        self.task_x = torch.rand(t_rows, task_dim)
        env_h = ri(0, e_rows, (b,))
        task_h = ri(0, t_rows, (b,)) + e_rows
        env_s = ri(0, n, (b,))
        task_s = ri(0, n, (b,))
        skill = e_rows + t_rows
        head = [env_h, task_h, ri(0, e_rows, (b,)), ri(0, t_rows, (b,)) + e_rows, env_h, task_h,
                ri(0, e_rows, (b,)), ri(0, t_rows, (b,)) + e_rows]
        tail = [env_s + skill, task_s + skill, env_s + skill, task_s + skill, env_s + skill,
                task_s + skill, ri(0, e_rows, (b,)), ri(0, t_rows, (b,)) + e_rows]
        rel_w = [env_s, task_s + n, env_s, task_s + n, env_s + n, task_s, ri(0, n, (b,)),
                 ri(0, n, (b,)) + n]
        rel_d = rel_w[:6] + [ri(0, n, (b,)), ri(0, n, (b,)) + n]
        self.head, self.tail = torch.cat(head), torch.cat(tail)
        self.rel_w, self.rel_d = torch.cat(rel_w), torch.cat(rel_d)
        # δ of the virtual soft points: a quarter inside their skill's class (δ = 0).
        self.soft_margin = (torch.rand(2 * b) * 1.33 - 0.33).clamp(min=0.0)
        self.soft_virtual = torch.ones(2 * b)


def step_loss(g: Graph, bt: Batch, b: int) -> torch.Tensor:
    """The loss of one step (train.rs's reference `step_loss`, step.rs `loss_and_grad`)."""
    env_enc = g.env(bt.env_x)
    task_enc = g.task(bt.task_x)
    entities = torch.cat([env_enc, task_enc, g.skills])
    w_all = torch.cat([g.w_env, g.w_task])
    d_all = torch.cat([g.d_env, g.d_task])
    s = score_rows(entities[bt.head], w_all[bt.rel_w], d_all[bt.rel_d], entities[bt.tail])
    pos, soft, neg = s[: 2 * b], s[2 * b: 4 * b], s[4 * b:]
    score = (pos - 1.0).square().mean() + neg.square().mean()
    virt = bt.soft_virtual
    n_virt = float(virt.sum())
    n_real = max(2.0 * b - n_virt, 1.0)
    gap = soft - (1.0 - bt.soft_margin)
    ranking = (gap.relu() * (1.0 - virt)).sum() / n_real
    calibration = (gap.square() * virt).sum() / max(n_virt, 1.0)
    in_class = ((virt != 0) & (bt.soft_margin == 0)).to(s.dtype)
    n_in = 2.0 * b + float(in_class.sum())

    def short(x: torch.Tensor) -> torch.Tensor:
        return (SELECT_TARGET - x).relu().square()

    select = (short(pos).sum() + (short(soft) * in_class).sum()) / n_in

    def ent(x: torch.Tensor) -> torch.Tensor:
        return ((x.square().sum(-1) + SQRT_EPS).sqrt() - 1.0).relu().mean()

    entity = ent(env_enc) + ent(task_enc) + ent(g.skills)
    orth = ((unit_rows(w_all) * unit_rows(d_all)).sum(-1).square() - ORTH_EPSILON**2).relu().mean()
    return (W_RANKING * ranking + W_SCORE * (score + calibration) + W_SELECT * select
            + W_REGULAR * (entity + orth))


def time_steps(g: Graph, a: argparse.Namespace) -> float:
    opt = torch.optim.AdamW(g.parameters(), lr=1e-3, weight_decay=0.01)
    times = []
    for i in range(a.warmup + a.steps):
        start = time.perf_counter()
        bt = Batch(a.env_rows, a.task_rows, a.env_dim, a.task_dim, a.n_skills, a.batch)
        opt.zero_grad(set_to_none=True)
        loss = step_loss(g, bt, a.batch)
        loss.backward()
        opt.step()
        elapsed = time.perf_counter() - start
        if not torch.isfinite(loss):
            raise SystemExit(f"loss became {loss.item()} at step {i}")
        if i >= a.warmup:
            times.append(elapsed)
    return statistics.median(times) * 1e3


def time_queries(g: Graph, a: argparse.Namespace) -> float:
    k = min(a.top_k, a.n_skills)
    times = []
    with torch.inference_mode():
        # Fixed per model, as in the engine's score index.
        wh_env, wh_task = unit_rows(g.w_env), unit_rows(g.w_task)

        def relation(h: torch.Tensor, w_hat: torch.Tensor, d: torch.Tensor) -> torch.Tensor:
            u = h - g.skills
            v = u - (u * w_hat).sum(-1, keepdim=True) * w_hat + d
            return torch.exp(-LAMBDA * (v.square().sum(-1) + SQRT_EPS).sqrt())

        envs = torch.rand(64, 1, a.env_dim)
        tasks = torch.rand(64, 1, a.task_dim)
        for i in range(a.query_warmup + a.queries):
            env_x, task_x = envs[i % 64], tasks[i % 64]
            start = time.perf_counter()
            s_env = relation(g.env(env_x), wh_env, g.d_env)
            s = s_env * relation(g.task(task_x), wh_task, g.d_task)
            top = torch.topk(s, k)
            top.indices.tolist()
            elapsed = time.perf_counter() - start
            if i >= a.query_warmup:
                times.append(elapsed)
    return statistics.median(times) * 1e6


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--n-skills", type=int, default=32)
    p.add_argument("--batch", type=int, default=256, help="rows per row kind (8 kinds)")
    p.add_argument("--env-rows", type=int, default=220, help="distinct env entities per step")
    p.add_argument("--task-rows", type=int, default=220, help="distinct task entities per step")
    p.add_argument("--env-dim", type=int, default=2)
    p.add_argument("--task-dim", type=int, default=9,
                   help="family one-hot + union of family features (9 for the shipped library)")
    p.add_argument("--hidden", default="256,256,256")
    p.add_argument("--dim", type=int, default=96)
    p.add_argument("--steps", type=int, default=200)
    p.add_argument("--warmup", type=int, default=20)
    p.add_argument("--queries", type=int, default=5000)
    p.add_argument("--query-warmup", type=int, default=200)
    p.add_argument("--top-k", type=int, default=32)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--seed", type=int, default=0)
    a = p.parse_args()
    positive = ("n_skills", "batch", "env_rows", "task_rows", "env_dim", "task_dim", "dim",
                "steps", "queries", "top_k", "threads")
    for name in positive:
        if getattr(a, name) < 1:
            p.error(f"--{name.replace('_', '-')} must be at least 1")
    hidden = [int(x) for x in a.hidden.split(",") if x]

    torch.set_num_threads(a.threads)
    torch.manual_seed(a.seed)
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads", file=sys.stderr)
    g = Graph(a.env_dim, a.task_dim, hidden, a.dim, a.n_skills)
    print(f"torch_graph_step_ms {time_steps(g, a):.2f} ms")
    print(f"torch_graph_rows_per_step {KINDS * a.batch} rows")
    print(f"torch_graph_distinct_entities_per_step {a.env_rows + a.task_rows} entities")
    print(f"torch_query_us_p50 {time_queries(g, a):.1f} us")
    print(f"torch_threads {torch.get_num_threads()} threads")


if __name__ == "__main__":
    main()
