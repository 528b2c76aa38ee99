"""PPO of this library on a MuJoCo task through the Python package, as the README's MuJoCo table
measures it: `python scripts/mujoco_ppo.py HalfCheetah-v5 --seed 0 --steps 1000000 --out DIR`.

Trains `a2c.PPO(ENV, preset="ppo-mujoco")` (CleanRL's settings), writes the run folder DIR
(config.toml, checkpoint, scores.csv: the learning curve) and prints one line: wall time, steps
per second, the mean of the last 10 training episodes, and the deterministic evaluation of the
final policy over `--eval-episodes` episodes (mean +- standard error). Needs
`pip install ./python "gymnasium[mujoco]"`.
"""

import argparse
import time

import a2c


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("env")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=1_000_000)
    parser.add_argument("--preset", default="ppo-mujoco")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    model = a2c.PPO(args.env, preset=args.preset, seed=args.seed)
    start = time.perf_counter()
    model.learn(args.steps)
    wall = time.perf_counter() - start
    model.save(args.out)
    last = [score for _, score in model.episode_returns[-10:]]
    # Evaluation episodes are seeded apart from training's (which uses the run's seed).
    result = a2c.evaluate(model, args.env, n_episodes=args.eval_episodes, seed=10_000 + args.seed)
    print(
        f"{args.env} seed {args.seed}: {model.num_timesteps} steps in {wall:.0f} s "
        f"({model.num_timesteps / wall:.0f} steps/s); last 10 training episodes "
        f"{sum(last) / len(last):.1f}; evaluation {result}"
    )


if __name__ == "__main__":
    main()
