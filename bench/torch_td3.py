#!/usr/bin/env python3
"""The learner's peer: one TD3 update of needlerl's shapes in PyTorch, timed on one thread.

The same update `needlerl bench learner` times (learner/td3.cc Td3::Update): NeedleReach's
actor (20 -> 3 x 256 ReLU -> 5, tanh scaled to the bound 0.5) and twin critics (25 -> 3 x 256
ReLU -> 1), their target copies, Adam for each; every update steps both critics on the clipped
double-Q target with target policy smoothing (sigma 0.2, clip 0.5 of the bound), and every
second update (policy delay 2) steps the actor (-Q1 plus the action L2 term) and Polyak-averages
the targets (tau 0.05). Batches are drawn from a fixed random buffer by index, as a replay
buffer would give them (the sampling cost is small beside the update, as in needlerl's).

Written for Debian's python3-torch (1.13, CPU); its float32 products go through the system
BLAS (OpenBLAS), so OPENBLAS_CORETYPE picks its kernels as it does needlerl's, and
OPENBLAS_NUM_THREADS must equal --threads: OpenBLAS runs its own threads whatever
torch.set_num_threads says (left unset it takes every core, which is not "one thread"), and reads
the variable once, when it loads, so a process times one thread count. --precision bf16 runs the
forward passes under torch.autocast(bfloat16): PyTorch's own bf16 (oneDNN's kernels, native
where the CPU has AVX512_BF16 or AMX).

  OPENBLAS_NUM_THREADS=1 python3 bench/torch_td3.py --threads 1 [--batch 256 2048]
      [--seconds 3] [--precision fp32|bf16]
prints one JSON object: {"torch", "openblas_coretype", "precision", "cases": [{"batch",
"threads", "updates_per_s", "updates_timed"}], "bf16_gemm_gflops" (with bf16: a 256³ bf16
matmul on one thread, oneDNN's, as an independent yardstick)}.
"""
import argparse
import json
import os
import time

import torch
from torch import nn

OBS, GOAL, ACT, HIDDEN, LAYERS = 17, 3, 5, 256, 3
BOUND, GAMMA, TAU, DELAY = 0.5, 0.98, 0.05, 2
NOISE, NOISE_CLIP, ACTION_L2, LR = 0.2, 0.5, 1.0, 1e-3


def mlp(inputs, outputs):
    layers, width = [], inputs
    for _ in range(LAYERS):
        layers += [nn.Linear(width, HIDDEN), nn.ReLU()]
        width = HIDDEN
    layers.append(nn.Linear(width, outputs))
    return nn.Sequential(*layers)


class Actor(nn.Module):
    def __init__(self):
        super().__init__()
        self.net = mlp(OBS + GOAL, ACT)

    def forward(self, s):
        return BOUND * torch.tanh(self.net(s))


class Td3:
    def __init__(self):
        self.actor, self.actor_target = Actor(), Actor()
        self.critics = nn.ModuleList([mlp(OBS + GOAL + ACT, 1) for _ in range(2)])
        self.critics_target = nn.ModuleList([mlp(OBS + GOAL + ACT, 1) for _ in range(2)])
        self.actor_target.load_state_dict(self.actor.state_dict())
        self.critics_target.load_state_dict(self.critics.state_dict())
        for p in list(self.actor_target.parameters()) + list(self.critics_target.parameters()):
            p.requires_grad_(False)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=LR)
        self.critic_opt = torch.optim.Adam(self.critics.parameters(), lr=LR)
        self.updates = 0

    def update(self, s, a, r, s_next, done, bf16=False):
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=bf16):
            self._update(s, a, r, s_next, done)

    def _update(self, s, a, r, s_next, done):
        with torch.no_grad():
            clipped_noise = (torch.randn_like(a) * NOISE * BOUND).clamp(-NOISE_CLIP * BOUND,
                                                                        NOISE_CLIP * BOUND)
            a_next = (self.actor_target(s_next) + clipped_noise).clamp(-BOUND, BOUND)
            sa_next = torch.cat([s_next, a_next / BOUND], 1)
            min_q_next_target = torch.min(self.critics_target[0](sa_next),
                                          self.critics_target[1](sa_next))
            target = (r + GAMMA * (1 - done) * min_q_next_target).clamp(-1 / (1 - GAMMA), 0)
        sa = torch.cat([s, a / BOUND], 1)
        critic_loss = sum(((q(sa).float() - target.float()) ** 2).mean() for q in self.critics)
        self.critic_opt.zero_grad(set_to_none=True)
        critic_loss.backward()
        self.critic_opt.step()
        self.updates += 1
        if self.updates % DELAY:
            return
        pi = self.actor(s)
        actor_loss = (-self.critics[0](torch.cat([s, pi / BOUND], 1)).mean() +
                      ACTION_L2 * ((pi / BOUND) ** 2).mean())
        self.actor_opt.zero_grad(set_to_none=True)
        actor_loss.backward()
        self.actor_opt.step()
        with torch.no_grad():
            for net, target_net in ((self.actor, self.actor_target),
                                    (self.critics, self.critics_target)):
                for p, tp in zip(net.parameters(), target_net.parameters()):
                    tp.mul_(1 - TAU).add_(p, alpha=TAU)


def time_case(batch, threads, seconds, bf16):
    torch.set_num_threads(threads)
    torch.manual_seed(1)
    size = 100_000
    buffer = {
        "s": torch.randn(size, OBS + GOAL), "s_next": torch.randn(size, OBS + GOAL),
        "a": torch.rand(size, ACT) - 0.5, "r": -(torch.rand(size, 1) < 0.9).float(),
        "done": torch.zeros(size, 1),
    }
    agent = Td3()

    def step():
        idx = torch.randint(0, size, (batch,))
        agent.update(buffer["s"][idx], buffer["a"][idx], buffer["r"][idx], buffer["s_next"][idx],
                     buffer["done"][idx], bf16)

    for _ in range(8):  # warm-up: allocator, Adam state
        step()
    done, start = 0, time.perf_counter()
    while True:
        for _ in range(DELAY * 4):
            step()
        done += DELAY * 4
        elapsed = time.perf_counter() - start
        if elapsed >= seconds:
            return {"batch": batch, "threads": threads, "updates_per_s": done / elapsed,
                    "updates_timed": done}


def bf16_gemm_gflops(seconds=1.0):
    """A 256³ matmul in bfloat16 on one thread: oneDNN's bf16 GEMM."""
    torch.set_num_threads(1)
    a = torch.randn(256, 256, dtype=torch.bfloat16)
    b = torch.randn(256, 256, dtype=torch.bfloat16)
    for _ in range(4):
        a @ b
    done, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for _ in range(16):
            a @ b
        done += 16
    return done * 2 * 256 ** 3 / (time.perf_counter() - start) / 1e9


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--batch", type=int, nargs="+", default=[256, 2048])
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--seconds", type=float, default=3.0)
    parser.add_argument("--precision", choices=["fp32", "bf16"], default="fp32")
    args = parser.parse_args()
    if os.environ.get("OPENBLAS_NUM_THREADS") != str(args.threads):
        raise SystemExit("torch_td3.py: set OPENBLAS_NUM_THREADS=%d, as --threads" % args.threads)
    bf16 = args.precision == "bf16"
    cases = [time_case(b, args.threads, args.seconds, bf16) for b in args.batch]
    result = {"torch": torch.__version__,
              "openblas_coretype": os.environ.get("OPENBLAS_CORETYPE", ""),
              "precision": args.precision, "cases": cases}
    if bf16:
        result["bf16_gemm_gflops"] = bf16_gemm_gflops()
    print(json.dumps(result))


if __name__ == "__main__":
    main()
