#!/usr/bin/env bash
# Trains a preset on Pendulum for seeds 0..4 (or the seeds in $SEEDS) and prints a Markdown
# table: per seed, the episode at which the book's solve criterion was met (if the preset has
# one), the episodes, steps and seconds of the run, and the final deterministic eval return
# over 100 episodes (eval seed 1000, the `a2c eval` default).
# Usage: scripts/seeds.sh PRESET [OUT_ROOT] [-- extra `a2c train` arguments]
# Needs python3 (it reads each run's JSON metadata).
set -euo pipefail
command -v python3 >/dev/null || { echo "scripts/seeds.sh needs python3 (it reads the runs' JSON)" >&2; exit 1; }
preset=${1:?usage: scripts/seeds.sh PRESET [OUT_ROOT] [-- ARGS]}
root=${2:-runs/seeds-$preset}
shift $(( $# >= 2 ? 2 : 1 ))
[ "${1:-}" = "--" ] && shift
cargo build --release --quiet
bin="${CARGO_TARGET_DIR:-target}/release/a2c"
mkdir -p "$root"
field() { python3 -c "import json,sys;v=json.load(sys.stdin)$1;print('-' if v is None else (('%.1f' % v) if isinstance(v, float) else v))"; }
echo "| seed | solved at episode | episodes | steps | wall s | eval mean return (100 ep.) | eval std |"
echo "|---:|---:|---:|---:|---:|---:|---:|"
for seed in ${SEEDS:-0 1 2 3 4}; do
  dir="$root/seed$seed"
  rm -rf "$dir"
  "$bin" train pendulum --preset "$preset" --seed "$seed" --out "$dir" "$@" > "$dir.log"
  meta=$(cat "$dir/checkpoint.json")
  solved=$(echo "$meta" | field "['progress']['solved_at_episode']")
  episodes=$(echo "$meta" | field "['progress']['episodes']")
  steps=$(echo "$meta" | field "['progress']['steps']")
  wall=$(tail -n 1 "$dir/scores.csv" | cut -d, -f5)
  eval=$("$bin" eval "$dir" --episodes 100 --json)
  echo "| $seed | $solved | $episodes | $steps | $wall | $(echo "$eval" | field "['mean_return']") | $(echo "$eval" | field "['std_return']") |"
done
