"""Steps per second of PPO on Gymnasium's Pendulum-v1, this library (through the Python
package's Gymnasium bridge) against Stable-Baselines3, measured in one run, alternating:
`python scripts/bridge_vs_sb3.py --steps 20000 --rounds 3`.

Both use rl-zoo's Pendulum-v1 PPO settings (4 environments of 1024 steps, 10 epochs of
minibatches of 64, gSDE resampled every 4 steps, normalised observations and rewards): our
`ppo` preset with its minibatches and gSDE period set to those, and SB3 with the same values. Both step Gymnasium's own Pendulum-v1 in this
process (our SyncVectorEnv, SB3's DummyVecEnv) on one thread. Needs
`pip install ./python stable-baselines3` (CPU torch).
"""

import argparse
import statistics
import time

import gymnasium as gym
from interleaved import sb3_ppo_rate


def ours(steps: int, seed: int) -> float:
    import a2c

    model = a2c.PPO("Pendulum-v1", seed=seed, progress_bar=False, minibatch_size=64, sde_sample_freq=4)
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def sb3(steps: int, seed: int) -> float:
    return sb3_ppo_rate(
        "Pendulum-v1", 4, 0.9, steps, seed, n_steps=1024, gae_lambda=0.95, n_epochs=10, ent_coef=0.0,
        learning_rate=1e-3, clip_range=0.2, use_sde=True, sde_sample_freq=4, batch_size=64,
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000)
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    gym.make("Pendulum-v1")
    rates = {"a2c (bridge)": [], "SB3": []}
    for round in range(args.rounds):
        rates["a2c (bridge)"].append(ours(args.steps, round))
        rates["SB3"].append(sb3(args.steps, round))
        print(f"round {round}: a2c {rates['a2c (bridge)'][-1]:.0f} steps/s, SB3 {rates['SB3'][-1]:.0f} steps/s", flush=True)
    ratios = [a / b for a, b in zip(rates["a2c (bridge)"], rates["SB3"])]
    for name, values in rates.items():
        print(f"{name:>13}: median {statistics.median(values):.0f} steps/s over {len(values)} runs of {args.steps} steps")
    print(f"ratio (same round): median {statistics.median(ratios):.1f}x, range {min(ratios):.1f}-{max(ratios):.1f}x")


if __name__ == "__main__":
    main()
