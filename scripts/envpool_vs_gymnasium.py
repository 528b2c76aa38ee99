"""PPO through EnvPool against PPO through Gymnasium's vector environment, and optionally against
Stable-Baselines3's PPO, on the same task and settings, in interleaved rounds (the order of the
sides rotates from round to round):
`python scripts/envpool_vs_gymnasium.py HalfCheetah-v5 --envs 8 --steps 40960 --rounds 3 [--sb3]`.

Each round trains `a2c.PPO(..., preset="ppo-mujoco", n_envs=N, n_steps=512)` once with
`envpool.make(TASK, env_type="gymnasium", num_envs=N, num_threads=1)` (EnvPool's C++ batch,
one thread) and once with `gymnasium.vector.SyncVectorEnv` of `gymnasium.make(TASK)` (one
Python environment after another). With `--sb3` it also trains Stable-Baselines3's PPO with
the preset's settings (rollouts of 512 steps per environment, 10 epochs of minibatches of 64,
learning rate 3e-4 annealed linearly, gamma 0.99, GAE 0.95, clip 0.2, [64, 64] ReLU networks,
observation and reward normalisation by VecNormalize) on SB3's `DummyVecEnv` of the same
environments, with torch on one thread. It prints each side's rate per round and the median
ratios last. Needs `pip install ./python envpool "gymnasium[mujoco]"` (and `stable-baselines3`
for `--sb3`).
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")

import argparse
import statistics
import time

import envpool
import gymnasium as gym
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from interleaved import sb3_ppo_rate

import a2c


def ours(make_envs, steps: int, envs: int) -> float:
    """Environment steps per second of one `a2c.PPO` training of `steps` steps."""
    model = a2c.PPO(make_envs(), preset="ppo-mujoco", n_envs=envs, n_steps=512, seed=0, progress_bar=False)
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def sb3(task: str, steps: int, envs: int) -> float:
    """Environment steps per second of one Stable-Baselines3 PPO training of `steps` steps with
    the `ppo-mujoco` preset's settings."""
    import torch

    return sb3_ppo_rate(
        task, envs, 0.99, steps, 0, n_steps=512, batch_size=64, n_epochs=10,
        learning_rate=lambda remaining: 3e-4 * remaining, gae_lambda=0.95, clip_range=0.2, ent_coef=0.0,
        vf_coef=0.5, max_grad_norm=0.5,
        policy_kwargs=dict(net_arch=dict(pi=[64, 64], vf=[64, 64]), activation_fn=torch.nn.ReLU),
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("task")
    parser.add_argument("--envs", type=int, default=8)
    parser.add_argument("--steps", type=int, default=40_960)
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--sb3", action="store_true", help="time Stable-Baselines3's PPO too")
    args = parser.parse_args()
    sides = {
        "envpool": lambda: ours(
            lambda: envpool.make(args.task, env_type="gymnasium", num_envs=args.envs, num_threads=1, seed=0),
            args.steps,
            args.envs,
        ),
        "gymnasium": lambda: ours(
            lambda: SyncVectorEnv([lambda: gym.make(args.task)] * args.envs, autoreset_mode=AutoresetMode.SAME_STEP),
            args.steps,
            args.envs,
        ),
    }
    if args.sb3:
        sides["sb3"] = lambda: sb3(args.task, args.steps, args.envs)
    names = list(sides)
    ratios: "dict[str, list[float]]" = {}
    for round_ in range(args.rounds):
        order = names[round_ % len(names):] + names[: round_ % len(names)]
        rates = {name: sides[name]() for name in order}
        pairs = [("envpool", "gymnasium")] + [(name, "sb3") for name in names if args.sb3 and name != "sb3"]
        line = ", ".join(f"{name} {rates[name]:.0f} steps/s" for name in names)
        for a, b in pairs:
            ratios.setdefault(f"{a} / {b}", []).append(rates[a] / rates[b])
        print(f"round {round_ + 1} (in the order {', '.join(order)}): {line}", flush=True)
    medians = ", ".join(f"{pair} {statistics.median(r):.2f}" for pair, r in ratios.items())
    print(f"median ratios: {medians} ({args.rounds} rounds, {args.task}, {args.envs} envs)")


if __name__ == "__main__":
    main()
