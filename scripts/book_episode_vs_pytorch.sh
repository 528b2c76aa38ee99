#!/usr/bin/env bash
# Times one full book-preset training episode of the trading agent on the bundled data
# (`a2c train trade --preset book --episodes 1`), bracketed by PyTorch's training step of the
# same network (scripts/pytorch_lstm_step.py, N = 100, one thread), and prints the episode
# time in units of that step.
#
# Issue #5's target is an episode under 60 s on a machine where PyTorch's step took 4.2 ms:
# 60 s / 4.2 ms = 14,286 PyTorch steps. This machine's speed varies from day to day (the same
# step has measured 4.2 to 16.8 ms), so the episode is compared with a baseline measured in
# the same run rather than with a fixed number of seconds. That is an approximation: our step
# and PyTorch's do not slow down by exactly the same factor (their ratio has measured 0.71 to
# 0.89 at N = 100).
#
# Needs the release binary (`cargo build --release`) and PyTorch (`pip install torch`).
#
# Usage: scripts/book_episode_vs_pytorch.sh [SEED]
set -euo pipefail
cd "$(dirname "$0")/.."
seed="${1:-0}"
binary=target/release/a2c
[ -x "$binary" ] || { echo "error: $binary is missing: run cargo build --release" >&2; exit 1; }
python3 -c "import torch" 2>/dev/null || { echo "error: PyTorch is missing: pip install torch" >&2; exit 1; }

pytorch_us() {
  local us
  us="$(python3 scripts/pytorch_lstm_step.py --stocks 100 | sed -n 's/.*"median_us": \([0-9.]*\).*/\1/p' | tail -1)"
  [ -n "$us" ] || { echo "error: scripts/pytorch_lstm_step.py printed no median_us" >&2; exit 1; }
  echo "$us"
}

out="$(mktemp -d)"
trap 'rm -rf "$out"' EXIT
before="$(pytorch_us)"
start="$(python3 -c 'import time; print(time.time())')"
if ! "$binary" train trade --preset book --episodes 1 --seed "$seed" --out "$out/run" >"$out/log" 2>&1; then
  cat "$out/log" >&2
  echo "error: the training episode failed (its output is above)" >&2
  exit 1
fi
end="$(python3 -c 'import time; print(time.time())')"
after="$(pytorch_us)"
# The run's last lines say "N steps in X s; wrote ...".
days="$(sed -n 's/^\([0-9]*\) steps in .*/\1/p' "$out/log" | tail -1)"

python3 - "$before" "$after" "$start" "$end" "${days:-?}" <<'EOF'
import sys
before, after, start, end = map(float, sys.argv[1:5])
days = sys.argv[5]
step_us = (before + after) / 2
episode_s = end - start
in_steps = episode_s / (step_us * 1e-6)
target = 60.0 / 4.2e-3
print(f"PyTorch step (N=100, 1 thread): {before:.0f} us before, {after:.0f} us after")
print(f"book episode ({days} days): {episode_s:.1f} s = {in_steps:,.0f} PyTorch steps")
print(f"target: 60 s at 4.2 ms per PyTorch step = {target:,.0f} PyTorch steps: "
      f"{'met' if in_steps < target else 'NOT met'} ({in_steps / target:.2f} of it)")
print(f"scaled to the issue's 4.2 ms per step (an extrapolation): {in_steps * 4.2e-3:.1f} s")
EOF
