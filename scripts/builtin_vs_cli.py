"""The built-in Pendulum trained from Python against the same training from the command line.

Each round times `a2c train pendulum --preset ppo --seed K` (a process of its own, its files
and evaluations included) and, in this process, `a2c.PPO("pendulum", seed=K).learn(102400)`
(the same preset, its evaluations included, nothing saved), alternating which goes first.
Printed: each round's times and ratio, and the medians.

Usage (with the package installed: pip install ./python):
    python scripts/builtin_vs_cli.py [--a2c target/release/a2c] [--rounds 5]
"""

import argparse
import time

import a2c
from interleaved import rounds, train_ppo

STEPS = 102_400


def python(seed: int) -> float:
    start = time.perf_counter()
    a2c.PPO("pendulum", seed=seed, progress_bar=False).learn(STEPS)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--a2c", default="target/release/a2c", help="the a2c binary")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    args = parser.parse_args()

    def command_line(seed: int) -> float:
        return train_ppo(args.a2c, seed)

    rounds(args.rounds, ("Python", python), ("command line", command_line))
    print()


if __name__ == "__main__":
    main()
