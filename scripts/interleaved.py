"""What the timing scripts share: one whole `a2c train pendulum --preset ppo` timed in a process
of its own, one Stable-Baselines3 PPO training timed in this process, and rounds that alternate
which of two sides goes first, so that the machine's drifts reach both alike."""

import os
import statistics
import subprocess
import tempfile
import time
from typing import Callable


def train_ppo(a2c: str, seed: int, extra: "list[str]" = ()) -> float:
    """Seconds of `a2c train pendulum --preset ppo --seed SEED [EXTRA]` into a fresh folder
    (its files and evaluations included)."""
    with tempfile.TemporaryDirectory() as out:
        command = [a2c, "train", "pendulum", "--preset", "ppo", "--seed", str(seed)]
        command += ["--out", os.path.join(out, "run"), *extra]
        start = time.perf_counter()
        subprocess.run(command, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        return time.perf_counter() - start


def sb3_ppo_rate(task: str, envs: int, gamma: float, steps: int, seed: int, **settings) -> float:
    """Environment steps per second of one Stable-Baselines3 PPO training of `steps` steps on
    `envs` environments of `task` (SB3's `DummyVecEnv`, observations and rewards normalised by
    `VecNormalize` at `gamma`), with torch on one thread and SB3's PPO keyword `settings`."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    torch.set_num_threads(1)
    vec_env = VecNormalize(make_vec_env(task, n_envs=envs, seed=seed), gamma=gamma)
    model = PPO("MlpPolicy", vec_env, gamma=gamma, seed=seed, device="cpu", **settings)
    start = time.perf_counter()
    model.learn(steps)
    return model.num_timesteps / (time.perf_counter() - start)


def rounds(
    count: int, first: "tuple[str, Callable[[int], float]]", second: "tuple[str, Callable[[int], float]]"
) -> "tuple[float, float, float]":
    """Times `first` and `second` (each a name and a function of the round's seed) in `count`
    rounds, alternating which goes first; prints each round and the medians, and returns the
    medians and the median ratio first / second."""
    (a_name, a_run), (b_name, b_run) = first, second
    rows = []
    for k in range(count):
        if k % 2 == 0:
            a, b = a_run(k), b_run(k)
        else:
            b, a = b_run(k), a_run(k)
        rows.append((a, b))
        print(f"round {k + 1}: {a_name} {a:.2f} s, {b_name} {b:.2f} s, ratio {a / b:.3f}", flush=True)
    ratios = [a / b for a, b in rows]
    a_median = statistics.median(a for a, _ in rows)
    b_median = statistics.median(b for _, b in rows)
    ratio = statistics.median(ratios)
    print(
        f"median: {a_name} {a_median:.2f} s, {b_name} {b_median:.2f} s, ratio {a_name} / {b_name} "
        f"{ratio:.3f} (from {min(ratios):.3f} to {max(ratios):.3f}; {count} rounds)",
        end="",
    )
    return a_median, b_median, ratio
