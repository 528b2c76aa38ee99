#!/usr/bin/env bash
# Trains the book preset on Pendulum for seeds 0..4 and prints, per seed, the episode at which
# the solve criterion was met (or that it was not within max_episodes), the steps and seconds
# taken, and the final deterministic eval return over 100 episodes.
# Usage: scripts/book-seeds.sh [OUT_ROOT]   (default: runs/book-seeds)
set -euo pipefail
root=${1:-runs/book-seeds}
cargo build --release --quiet
bin=target/release/a2c
mkdir -p "$root"
echo "| seed | solved at episode | episodes run | steps | wall s | eval mean return (100 ep.) | eval std |"
echo "|---:|---:|---:|---:|---:|---:|---:|"
for seed in 0 1 2 3 4; do
  dir="$root/seed$seed"
  rm -rf "$dir"
  "$bin" train pendulum --preset book --seed "$seed" --out "$dir" > "$dir.log"
  solved=$(python3 -c "import json;p=json.load(open('$dir/checkpoint.json'))['progress'];print(p['solved_at_episode'] or 'not solved')")
  last=$(tail -n 1 "$dir/scores.csv")
  IFS=, read -r episodes steps _score _mean wall <<< "$last"
  eval=$("$bin" eval "$dir" --episodes 100 --json)
  mean=$(echo "$eval" | python3 -c "import json,sys;print('%.1f' % json.load(sys.stdin)['mean_return'])")
  std=$(echo "$eval" | python3 -c "import json,sys;print('%.1f' % json.load(sys.stdin)['std_return'])")
  echo "| $seed | $solved | $episodes | $steps | $wall | $mean | $std |"
done
