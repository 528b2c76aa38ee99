#!/usr/bin/env python3
"""Stable-Baselines3 reference runs (PPO or A2C), for comparing the `a2c` crate's learners against.

Usage:
    python scripts/sb3_reference.py ENV_ID [--algo ppo|a2c] --seed S --steps N --out RESULT.csv [--eval-episodes 10]

Trains SB3's PPO or A2C on ENV_ID with the rl-baselines3-zoo hyperparameters for that
algorithm and environment (see HYPERPARAMS), writes the learning curve -- one row per finished
training episode: `steps,episode_return` (steps = total env steps so far, over
all parallel envs; return = undiscounted, unnormalised, from the Monitor
wrapper) -- to RESULT.csv, then evaluates the deterministic policy for
--eval-episodes episodes and prints one summary line:

    RESULT env=... seed=... steps=... wall_s=... steps_per_s=... eval_mean=... eval_se=... last10_train_mean=...

where eval_se is the standard error (sample std / sqrt(n)). With
`normalize: true` the eval env is a VecNormalize in eval mode (training=False,
norm_reward=False) that uses the observation statistics of the training env,
as rl-zoo's enjoy.py does.

Requires: stable-baselines3, gymnasium[mujoco], torch (CPU is fine). Threads
are pinned to 1 (torch and OMP) so runs are cheap and comparable on a shared
machine; run long jobs under `nice -n 19`.
"""

import os

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import argparse
import csv
import math
import time

import gymnasium as gym
import numpy as np
import torch
import torch.nn as nn
from stable_baselines3 import A2C, PPO
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.evaluation import evaluate_policy
from stable_baselines3.common.vec_env import VecNormalize

# Hyperparameters copied from rl-baselines3-zoo, hyperparams/ppo.yml and a2c.yml
# (github.com/DLR-RM/rl-baselines3-zoo, commit 22e3ff2450fd92033f7f032915e1f64894a09584):
# ppo.yml's entries `Pendulum-v1`, `HalfCheetah-v4` and `Hopper-v4` ("Tuned"), and a2c.yml's
# `HalfCheetah-v4` (&mujoco-defaults, also Hopper-v4 and Walker2d-v4: SB3's A2C defaults with
# `normalize: true`). The files have no -v5 entries; the -v4 values are used for the -v5 envs. Keys not listed are
# SB3 PPO defaults (e.g. batch_size=64 for Pendulum, clip_range=0.2, vf_coef=0.5).
# `normalize: true` -> VecNormalize(norm_obs=True, norm_reward=True, gamma=<algo gamma>),
# which is what rl-zoo's ExperimentManager does (it copies the algorithm's gamma).
# rl-zoo uses DummyVecEnv + Monitor via make_vec_env(seed=seed), as here.
_MUJOCO_POLICY_KWARGS = dict(
    log_std_init=-2,
    ortho_init=False,
    activation_fn=nn.ReLU,
    net_arch=dict(pi=[256, 256], vf=[256, 256]),
)
PPO_HYPERPARAMS = {
    "Pendulum-v1": dict(
        normalize=False,
        n_envs=4,
        n_timesteps=100_000,
        policy="MlpPolicy",
        n_steps=1024,
        gae_lambda=0.95,
        gamma=0.9,
        n_epochs=10,
        ent_coef=0.0,
        learning_rate=1e-3,
        clip_range=0.2,
        use_sde=True,
        sde_sample_freq=4,
    ),
    "HalfCheetah-v4": dict(
        normalize=True,
        n_envs=1,
        policy="MlpPolicy",
        n_timesteps=1_000_000,
        batch_size=64,
        n_steps=512,
        gamma=0.98,
        learning_rate=2.0633e-05,
        ent_coef=0.000401762,
        clip_range=0.1,
        n_epochs=20,
        gae_lambda=0.92,
        max_grad_norm=0.8,
        vf_coef=0.58096,
        policy_kwargs=_MUJOCO_POLICY_KWARGS,
    ),
    "Hopper-v4": dict(
        normalize=True,
        n_envs=1,
        policy="MlpPolicy",
        n_timesteps=1_000_000,
        batch_size=32,
        n_steps=512,
        gamma=0.999,
        learning_rate=9.80828e-05,
        ent_coef=0.00229519,
        clip_range=0.2,
        n_epochs=5,
        gae_lambda=0.99,
        max_grad_norm=0.7,
        vf_coef=0.835671,
        policy_kwargs=_MUJOCO_POLICY_KWARGS,
    ),
}
PPO_HYPERPARAMS["HalfCheetah-v5"] = PPO_HYPERPARAMS["HalfCheetah-v4"]
PPO_HYPERPARAMS["Hopper-v5"] = PPO_HYPERPARAMS["Hopper-v4"]
_A2C_MUJOCO_DEFAULTS = dict(normalize=True, n_envs=1, policy="MlpPolicy", n_timesteps=1_000_000)
A2C_HYPERPARAMS = {
    f"{task}-v{version}": _A2C_MUJOCO_DEFAULTS
    for task in ("HalfCheetah", "Hopper", "Walker2d")
    for version in (4, 5)
}
HYPERPARAMS = {"ppo": (PPO, PPO_HYPERPARAMS), "a2c": (A2C, A2C_HYPERPARAMS)}


class EpisodeLogger(BaseCallback):
    """Records (total steps, return) for every finished training episode.

    Rows are appended to the CSV as they come (so a killed run leaves its partial
    curve), and a progress line (steps, steps/s, mean of last 10 returns) is
    printed after each rollout.
    """

    def __init__(self, path):
        super().__init__()
        self.rows = []
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        self.file = open(path, "w", newline="")
        self.csv = csv.writer(self.file)
        self.csv.writerow(["steps", "episode_return"])
        self.t0 = time.perf_counter()

    def _on_step(self) -> bool:
        for info in self.locals["infos"]:
            ep = info.get("episode")
            if ep is not None:
                row = (self.num_timesteps, float(ep["r"]))
                self.rows.append(row)
                self.csv.writerow(row)
        return True

    def _on_rollout_end(self) -> None:
        self.file.flush()
        last10 = np.mean([r for _, r in self.rows[-10:]]) if self.rows else float("nan")
        dt = time.perf_counter() - self.t0
        print(f"progress steps={self.num_timesteps} wall_s={dt:.0f} "
              f"steps_per_s={self.num_timesteps / dt:.1f} last10_train_mean={last10:.2f}", flush=True)

    def _on_training_end(self) -> None:
        self.file.close()


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("env_id", choices=sorted(set(PPO_HYPERPARAMS) | set(A2C_HYPERPARAMS)))
    p.add_argument("--algo", choices=sorted(HYPERPARAMS), default="ppo")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=None, help="default: rl-zoo's n_timesteps")
    p.add_argument("--out", required=True, help="learning-curve CSV (steps,episode_return)")
    p.add_argument("--eval-episodes", type=int, default=10)
    args = p.parse_args()

    torch.set_num_threads(1)
    algorithm, table = HYPERPARAMS[args.algo]
    if args.env_id not in table:
        p.error(f"{args.env_id} has no {args.algo} entry here; those with one: {', '.join(sorted(table))}")
    hp = dict(table[args.env_id])
    normalize = hp.pop("normalize")
    n_envs = hp.pop("n_envs")
    n_timesteps = hp.pop("n_timesteps")
    policy = hp.pop("policy")
    steps = args.steps if args.steps is not None else n_timesteps

    gamma = hp.get("gamma", 0.99)  # SB3's default where the entry leaves it
    env = make_vec_env(args.env_id, n_envs=n_envs, seed=args.seed)
    if normalize:
        env = VecNormalize(env, gamma=gamma)

    model = algorithm(policy, env, seed=args.seed, device="cpu", verbose=0, **hp)
    logger = EpisodeLogger(args.out)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps, callback=logger)
    wall = time.perf_counter() - t0
    done_steps = model.num_timesteps  # the last rollout is finished, which may exceed --steps

    # Deterministic evaluation on a fresh env (seed offset so it differs from training);
    # Monitor inside the VecNormalize reports raw, unnormalised returns.
    eval_env = make_vec_env(args.env_id, n_envs=1, seed=args.seed + 10_000)
    if normalize:
        eval_env = VecNormalize(eval_env, training=False, norm_reward=False, gamma=gamma)
        eval_env.obs_rms = env.obs_rms.copy()
    returns, _ = evaluate_policy(
        model, eval_env, n_eval_episodes=args.eval_episodes, deterministic=True, return_episode_rewards=True
    )
    returns = np.asarray(returns, dtype=np.float64)
    mean = returns.mean()
    se = returns.std(ddof=1) / math.sqrt(len(returns)) if len(returns) > 1 else float("nan")
    last10 = np.mean([r for _, r in logger.rows[-10:]]) if logger.rows else float("nan")
    print(
        f"RESULT algo={args.algo} env={args.env_id} seed={args.seed} steps={done_steps} wall_s={wall:.1f} "
        f"steps_per_s={done_steps / wall:.1f} eval_mean={mean:.2f} eval_se={se:.2f} "
        f"(n={len(returns)}) last10_train_mean={last10:.2f} train_episodes={len(logger.rows)}",
        flush=True,
    )


if __name__ == "__main__":
    main()
