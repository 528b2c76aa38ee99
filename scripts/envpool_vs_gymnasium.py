"""PPO through EnvPool against PPO through Gymnasium's vector environment, on the same task and
settings, in interleaved rounds (which goes first alternates):
`python scripts/envpool_vs_gymnasium.py HalfCheetah-v5 --envs 8 --steps 40960 --rounds 3`.

Each round trains `a2c.PPO(..., preset="ppo-mujoco", n_envs=N)` once with
`envpool.make(TASK, env_type="gymnasium", num_envs=N, num_threads=1)` (EnvPool's C++ batch,
one thread) and once with `gymnasium.vector.SyncVectorEnv` of `gymnasium.make(TASK)` (one
Python environment after another), and prints both rates and their ratio; the median ratio
comes last. Needs `pip install ./python envpool "gymnasium[mujoco]"`.
"""

import argparse
import statistics
import time

import envpool
import gymnasium as gym
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import a2c


def rate(make_envs, steps: int, envs: int) -> float:
    """Environment steps per second of one PPO training of `steps` steps."""
    model = a2c.PPO(make_envs(), preset="ppo-mujoco", n_envs=envs, n_steps=512, seed=0, progress_bar=False)
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=40_960)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    makers = {
        "envpool": lambda: envpool.make(args.task, env_type="gymnasium", num_envs=args.envs, num_threads=1, seed=0),
        "gymnasium": lambda: SyncVectorEnv([lambda: gym.make(args.task)] * args.envs, autoreset_mode=AutoresetMode.SAME_STEP),
    }
    ratios = []
    for round_ in range(args.rounds):
        order = ["envpool", "gymnasium"] if round_ % 2 == 0 else ["gymnasium", "envpool"]
        rates = {name: rate(makers[name], args.steps, args.envs) for name in order}
        ratios.append(rates["envpool"] / rates["gymnasium"])
        print(f"round {round_ + 1}: envpool {rates['envpool']:.0f} steps/s, gymnasium {rates['gymnasium']:.0f} steps/s, ratio {ratios[-1]:.2f}", flush=True)
    print(f"median ratio envpool / gymnasium: {statistics.median(ratios):.2f} ({args.rounds} rounds, {args.task}, {args.envs} envs)")


if __name__ == "__main__":
    main()
