"""The built-in Pendulum trained from Python against the same training from the command line.

Each round times `a2c train pendulum --preset ppo --seed K` (a process of its own, its files
and evaluations included) and, in this process, `a2c.PPO("pendulum", seed=K).learn(102400)`
(the same preset, its evaluations included, nothing saved), alternating which goes first.
Printed: each round's times and ratio, and the medians.

Usage (with the package installed: pip install ./python):
    python scripts/builtin_vs_cli.py [--a2c target/release/a2c] [--rounds 5]
"""

import argparse
import os
import statistics
import subprocess
import tempfile
import time

import a2c

STEPS = 102_400


def command_line(binary: str, seed: int) -> float:
    with tempfile.TemporaryDirectory() as out:
        command = [binary, "train", "pendulum", "--preset", "ppo", "--seed", str(seed)]
        command += ["--out", os.path.join(out, "run")]
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - start


def python(seed: int) -> float:
    start = time.perf_counter()
    a2c.PPO("pendulum", seed=seed, progress_bar=False).learn(STEPS)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--a2c", default="target/release/a2c", help="the a2c binary")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    args = parser.parse_args()
    rows = []
    for k in range(args.rounds):
        if k % 2 == 0:
            c, p = command_line(args.a2c, k), python(k)
        else:
            p, c = python(k), command_line(args.a2c, k)
        rows.append((c, p))
        print(f"round {k + 1}: command line {c:.2f} s, Python {p:.2f} s, ratio {p / c:.3f}", flush=True)
    ratios = [p / c for c, p in rows]
    print(
        f"median: command line {statistics.median(c for c, _ in rows):.2f} s, "
        f"Python {statistics.median(p for _, p in rows):.2f} s, "
        f"ratio Python / command line {statistics.median(ratios):.3f} "
        f"(from {min(ratios):.3f} to {max(ratios):.3f}; {args.rounds} rounds)"
    )


if __name__ == "__main__":
    main()
