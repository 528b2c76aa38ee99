"""Our PPO against a jit-compiled JAX PPO on the same work, both pinned to one core.

The peer is rejax 0.1.3's PPO on gymnax 0.0.9's Pendulum-v1, shaped like our `ppo` preset:
4 environments x 1024 steps per rollout, 10 epochs of 16 minibatches (of 256), gamma 0.9,
GAE lambda 0.95, clip 0.2, learning rate 1e-3, gradient norm 0.5, no entropy bonus, relu
layers of 64 and 64, observation and reward normalisation, 102,400 steps. rejax's training is
compiled once (`jax.jit(...).lower(...).compile()`, not timed); each round then times one
whole `a2c train pendulum --preset ppo` (a process of its own, its evaluations and files
included) and one call of the compiled training with a fresh seed, in alternating order, so
that the machine's drifts reach both alike. Printed: each round's times and ratio, and the
medians.

Evaluations: ours evaluates every 10,000 steps on 100 deterministic episodes (10 evaluations,
1,000 episodes); rejax evaluates on 128 episodes before training and every `--eval-freq`
steps (20,480 by default: 5 more, 768 episodes in all). `--no-eval` leaves them out of both
(ours `eval_every_steps = 0`; rejax keeps one final evaluation, which it cannot skip).

Usage (scripts/jax_ppo_peer.sh installs the peer): python scripts/jax_ppo_peer.py
    [--a2c target/release/a2c] [--rounds 5] [--core 0] [--no-eval]
"""

import argparse
import os
import time

import jax
from interleaved import rounds, train_ppo
from rejax import PPO

TOTAL_STEPS = 102_400


def rejax_train(eval_freq: int, skip_initial: bool):
    """rejax's PPO of our preset's shape, compiled: a function of a PRNG key."""
    algo = PPO.create(
        env="Pendulum-v1",
        num_envs=4,
        num_steps=1024,
        num_minibatches=16,
        num_epochs=10,
        gamma=0.9,
        gae_lambda=0.95,
        clip_eps=0.2,
        learning_rate=1e-3,
        max_grad_norm=0.5,
        ent_coef=0.0,
        vf_coef=0.5,
        total_timesteps=TOTAL_STEPS,
        eval_freq=eval_freq,
        skip_initial_evaluation=skip_initial,
        normalize_observations=True,
        normalize_rewards=True,
        agent_kwargs={"activation": "relu", "hidden_layer_sizes": (64, 64)},
    )
    key = jax.random.PRNGKey(0)
    compiled = jax.jit(algo.train).lower(key).compile()

    def run(seed: int) -> float:
        start = time.perf_counter()
        jax.block_until_ready(compiled(jax.random.PRNGKey(seed)))
        return time.perf_counter() - start

    return run


def ours(a2c: str, no_eval: bool):
    """One whole `a2c train pendulum --preset ppo`, timed: a function of a seed."""
    extra = ["--set", "eval_every_steps=0"] if no_eval else []
    return lambda seed: train_ppo(a2c, seed, extra)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--a2c", default="target/release/a2c", help="the a2c binary")
    parser.add_argument("--rounds", type=int, default=5, help="interleaved rounds")
    parser.add_argument("--core", type=int, default=0, help="the one core both run on")
    parser.add_argument("--eval-freq", type=int, default=20_480, help="rejax's evaluation interval")
    parser.add_argument("--no-eval", action="store_true", help="no evaluations during training")
    args = parser.parse_args()
    # Both sides on one core: this process (XLA's threads) and the a2c processes it starts.
    os.sched_setaffinity(0, {args.core})
    eval_freq = TOTAL_STEPS if args.no_eval else args.eval_freq
    peer = rejax_train(eval_freq, skip_initial=args.no_eval)
    mine = ours(args.a2c, args.no_eval)
    rounds(args.rounds, ("a2c", mine), ("rejax", peer))
    print(f"; one core, {'no evaluations' if args.no_eval else 'evaluations included'}")


if __name__ == "__main__":
    main()
