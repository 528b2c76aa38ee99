#!/usr/bin/env bash
# Steps per second of data-parallel training at 1 and 2 MPI ranks, for the trading agent
# (trade-a2c) and for Pendulum (a2c), the variants alternating so that the machine's noise
# falls on all of them alike. Needs a build with the `mpi` feature:
#   cargo build --release --features mpi && scripts/mpi_scaling.sh [ROUNDS]
# "strong": the same environments in all (split over the ranks); "weak": each rank the
# preset's own number. No evaluations during training; steps/s is over the whole command.
# Prints one line per run, then the median steps/s of each variant.
set -euo pipefail
cd "$(dirname "$0")/.."
A2C=${A2C:-target/release/a2c}
ROUNDS=${1:-3}
export OMPI_ALLOW_RUN_AS_ROOT=1 OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
# game preset steps envs_per_rank_at_1 strong_envs_per_rank_at_2 weak_envs_per_rank_at_2
variants=(
  "trade a2c 8192 8 4 8"
  "pendulum a2c 1000000 16 8 16"
)
run() { # ranks game preset steps envs label
  local dir="$out/$6-$RANDOM"
  local start end steps
  start=$(date +%s%N)
  steps=$(mpirun --oversubscribe -np "$1" "$A2C" train "$2" --preset "$3" --max-steps "$4" \
    --set "n_envs=$5" --set tensorboard=false --set eval_every_steps=0 --out "$dir" |
    grep -E '^[0-9]+ steps in' | awk '{print $1}')
  end=$(date +%s%N)
  # The whole command's wall time: MPI's start (a few tenths of a second) included.
  echo "$6 $(awk -v s="$steps" -v t="$((end - start))" 'BEGIN { printf "%.0f", s / (t / 1e9) }')"
}
results="$out/results"
for round in $(seq "$ROUNDS"); do
  for v in "${variants[@]}"; do
    read -r game preset steps one strong weak <<<"$v"
    run 1 "$game" "$preset" "$steps" "$one" "$game/1-rank-$one-envs" | tee -a "$results"
    run 2 "$game" "$preset" "$steps" "$strong" "$game/2-ranks-$strong-envs-each(strong)" | tee -a "$results"
    run 2 "$game" "$preset" "$steps" "$weak" "$game/2-ranks-$weak-envs-each(weak)" | tee -a "$results"
  done
done
echo
echo "median steps/s over $ROUNDS rounds:"
sort "$results" | awk '{ v[$1] = v[$1] " " $2 } END { for (k in v) print k, v[k] }' | sort |
  while read -r name values; do
    median=$(echo "$values" | tr ' ' '\n' | sort -n | awk '{ a[NR] = $1 } END { print a[int((NR + 1) / 2)] }')
    printf "%-45s %8s   (%s)\n" "$name" "$median" "$values"
  done
