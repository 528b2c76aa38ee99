#!/usr/bin/env python3
"""PyTorch CPU reference timing for one A2C training step of the LSTM network.

Mirrors the Rust `a2c bench --only lstm_train` case so the two can be compared
in the same session:

  input  x: (1, 100, N), random normal * 0.02 (fixed seed), batch 1, float32
  trunk   : LSTM(N -> 120, full sequence) -> LSTM(120 -> 100), last step (1, 100)
  actor   : Linear(100,100)+relu -> mean = tanh(Linear(100,N)),
            var = softplus(Linear(100,N)) + 1e-4
  critic  : Linear(100,30)+relu -> Linear(30,1)
  loss    : actor  = -(logN(a; mean, var) * adv + 0.01 * entropy).sum()
            critic = (value - 0.5)^2 mean;  total = actor + critic
  optim   : one Adam over all parameters, lr=1e-4, eps=1e-7
  step    : zero_grad, forward, backward, optimizer.step

Single-threaded (torch.set_num_threads(1)). Prints one JSON line per result:
  {"name": "pytorch_lstm_train_step_n100_b1", "median_us": ...}
"""

import argparse
import json
import math
import statistics
import time
import warnings

# torch warns at import time when numpy is missing; it is not needed here.
warnings.filterwarnings("ignore", message="Failed to initialize NumPy")

import torch  # noqa: E402
from torch import nn  # noqa: E402
import torch.nn.functional as F  # noqa: E402

SEQ_LEN = 100
HIDDEN1 = 120
HIDDEN2 = 100
ACTOR_HIDDEN = 100
CRITIC_HIDDEN = 30
ACTION = 0.1
ADVANTAGE = 0.3
TARGET_VALUE = 0.5
ENTROPY_BETA = 0.01
LOG_2PI = math.log(2.0 * math.pi)


class Net(nn.Module):
    """Two stacked LSTMs feeding a Gaussian actor head and a value critic head."""

    def __init__(self, n_stocks: int):
        super().__init__()
        self.lstm1 = nn.LSTM(n_stocks, HIDDEN1, batch_first=True)
        self.lstm2 = nn.LSTM(HIDDEN1, HIDDEN2, batch_first=True)
        self.actor_hidden = nn.Linear(HIDDEN2, ACTOR_HIDDEN)
        self.actor_mean = nn.Linear(ACTOR_HIDDEN, n_stocks)
        self.actor_var = nn.Linear(ACTOR_HIDDEN, n_stocks)
        self.critic_hidden = nn.Linear(HIDDEN2, CRITIC_HIDDEN)
        self.critic_out = nn.Linear(CRITIC_HIDDEN, 1)

    def forward(self, x):
        seq, _ = self.lstm1(x)          # (1, T, 120), full sequence
        out, _ = self.lstm2(seq)        # (1, T, 100)
        h = out[:, -1, :]               # last step: (1, 100)
        a = F.relu(self.actor_hidden(h))
        mean = torch.tanh(self.actor_mean(a))
        var = F.softplus(self.actor_var(a)) + 1e-4
        c = F.relu(self.critic_hidden(h))
        value = self.critic_out(c)
        return mean, var, value


def make_optimizer(params):
    """Adam with the fastest CPU implementation available: fused, foreach, plain."""
    for kwargs, label in (({"fused": True}, "fused"), ({"foreach": True}, "foreach"), ({}, "default")):
        try:
            opt = torch.optim.Adam(params, lr=1e-4, eps=1e-7, **kwargs)
            return opt, label
        except (RuntimeError, TypeError, ValueError):
            continue
    raise RuntimeError("could not construct Adam")


def build(n_stocks: int):
    torch.manual_seed(0)
    net = Net(n_stocks)
    x = torch.randn(1, SEQ_LEN, n_stocks) * 0.02
    action = torch.full((1, n_stocks), ACTION)
    params = list(net.parameters())
    opt, label = make_optimizer(params)

    def step():
        opt.zero_grad(set_to_none=True)
        mean, var, value = net(x)
        log_term = torch.log(var) + LOG_2PI            # log(2*pi*var)
        log_prob = -0.5 * log_term - (action - mean) ** 2 / (2.0 * var)
        entropy = 0.5 * (log_term + 1.0)
        actor_loss = -(log_prob * ADVANTAGE + ENTROPY_BETA * entropy).sum()
        critic_loss = ((value - TARGET_VALUE) ** 2).mean()
        (actor_loss + critic_loss).backward()
        opt.step()

    # Verify the fused/foreach optimizer actually runs; fall back if not.
    try:
        step()
    except RuntimeError:
        opt, label = torch.optim.Adam(params, lr=1e-4, eps=1e-7), "default(fallback)"
        step()
    return step, label


def time_step(step, repeats: int, calls: int, warmup: int) -> float:
    """Median over `repeats` batches of the mean per-step time, in microseconds."""
    for _ in range(warmup):
        step()
    samples = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(calls):
            step()
        samples.append((time.perf_counter() - t0) / calls * 1e6)
    return statistics.median(samples)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--stocks", type=int, default=100, help="number of stocks N (input/action width)")
    ap.add_argument("--repeats", type=int, default=15, help="number of timed batches")
    ap.add_argument("--calls", type=int, default=10, help="steps per timed batch")
    ap.add_argument("--warmup", type=int, default=10, help="untimed warm-up steps")
    args = ap.parse_args()

    torch.set_num_threads(1)
    torch.set_default_dtype(torch.float32)

    step, opt_label = build(args.stocks)
    print(json.dumps({
        "torch": torch.__version__,
        "mkldnn_available": torch.backends.mkldnn.is_available(),
        "mkldnn_enabled": torch.backends.mkldnn.enabled,
        "threads": torch.get_num_threads(),
        "adam": opt_label,
    }))
    median_us = time_step(step, args.repeats, args.calls, args.warmup)
    print(json.dumps({"name": f"pytorch_lstm_train_step_n{args.stocks}_b1",
                      "median_us": round(median_us, 1)}))


if __name__ == "__main__":
    main()
