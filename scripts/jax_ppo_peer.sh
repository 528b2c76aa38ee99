#!/usr/bin/env bash
# Sets up the JAX peer from the package registry (rejax 0.1.3, which needs gymnax 0.0.9, and
# JAX for the CPU, in a virtual environment of its own) and runs scripts/jax_ppo_peer.py: our
# `a2c train pendulum --preset ppo` against rejax's compiled PPO on the same work, both on one
# core, in interleaved rounds.
# Usage: scripts/jax_ppo_peer.sh [VENV_DIR] [-- options of jax_ppo_peer.py]
set -euo pipefail
venv=${1:-.venv-jax}
shift || true
[ "${1:-}" = "--" ] && shift
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
  "$venv/bin/pip" install -q "rejax==0.1.3" "gymnax==0.0.9"
fi
cargo build --release --locked -q
"$venv/bin/python" "$(dirname "$0")/jax_ppo_peer.py" "$@"
