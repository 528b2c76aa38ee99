#!/usr/bin/env bash
# Runs a fixed set of seeded runs with two builds and compares their files byte for byte, the
# check behind a refactor that must not change behaviour. Needs python3 (standard library).
# Usage: scripts/same_results.sh OLD_A2C_BINARY NEW_A2C_BINARY [WORK_DIR]
# Runs: book (20 episodes), a2c (40k steps) and its resume to 60k, a3c with one worker (no
# evaluations: they are not reproducible), the trading game with the book learner and with
# A2C, two seeds of each game with --seeds, a 50-episode eval and a backtest. Compared:
# every file, with wall_seconds columns removed from CSVs, elapsed seconds from resume files,
# run ids from JSON and safetensors headers and TensorBoard event names from the manifests;
# images and seeds.md (seeds.csv's table with its wall times) are left out. A config (a
# `config.toml`, or the `config` of a JSON file or resume state) is compared by its values on
# the keys the new build writes, without `game`: a build whose configs name their game holds
# only its game's keys, where earlier builds wrote every key of both games.
set -euo pipefail
old=${1:?usage: scripts/same_results.sh OLD NEW [WORK_DIR]}
new=${2:?usage: scripts/same_results.sh OLD NEW [WORK_DIR]}
work=${3:-$(mktemp -d)}
runs() { # BIN OUT
  local bin=$1 out=$2
  rm -rf "$out"; mkdir -p "$out"
  "$bin" train pendulum --preset book --seed 3 --episodes 20 --out "$out/book" >/dev/null
  "$bin" train pendulum --preset a2c --seed 1 --max-steps 40000 --out "$out/a2c" >/dev/null
  # One A3C worker trains reproducibly; its evaluations do not (each evaluates the shared
  # weights whenever the main thread gets to it), so the run has none.
  "$bin" train pendulum --preset a3c --seed 2 --max-steps 20000 --set workers=1 \
    --set eval_every_steps=0 --out "$out/a3c" >/dev/null
  "$bin" train trade --preset book --episodes 1 --from 2014-01-01 --to 2014-06-30 --universe 5 --out "$out/tbook" >/dev/null
  "$bin" train trade --preset a2c --episodes 2 --from 2014-01-01 --to 2014-12-31 --universe 5 --out "$out/ta2c" >/dev/null
  "$bin" train pendulum --preset a2c --seeds 0-1 --max-steps 4000 --out "$out/seeds" >/dev/null
  "$bin" train trade --preset a2c --seeds 0-1 --episodes 1 --from 2014-01-01 --to 2014-06-30 \
    --universe 5 --out "$out/tseeds" >/dev/null
  cp -r "$out/a2c" "$out/a2c-resumed"
  "$bin" resume "$out/a2c-resumed" --max-steps 60000 >/dev/null
  "$bin" eval "$out/a2c" --episodes 50 --json > "$out/a2c-eval.json"
  "$bin" backtest "$out/tbook" --from 2014-07-01 --to 2014-12-31 | tail -n +4 > "$out/tbook-backtest.txt"
  find "$out" \( -name '*.png' -o -name '*.gif' -o -name seeds.md \) -delete
}
runs "$old" "$work/old"
runs "$new" "$work/new"
python3 - "$work/old" "$work/new" <<'PY'
import csv, io, json, os, struct, sys, tomllib
old, new = sys.argv[1], sys.argv[2]

# The keys of the configs of the new build's file being compared, which its twin's are read on.
keys = set()

def same_keys(config, of_new):
    if of_new:
        keys.update(config)
    return {k: v for k, v in config.items() if k in keys and k != "game"}

def scrub(o, of_new):
    if isinstance(o, dict):
        # Times, and the run id that every run draws afresh, differ between equal runs.
        return {k: same_keys(v, of_new) if k == "config" and isinstance(v, dict) else scrub(v, of_new)
                for k, v in o.items()
                if "wall" not in k and "elapsed" not in k and k != "run_id"}
    if isinstance(o, list):
        return [scrub(x, of_new) for x in o]
    return o

LIST = ".a2c-files.json"  # the manifest of what a2c wrote in a folder

def content(path, of_new):
    # Files that name their folder (a seed's result) name it under old/ or new/.
    data = open(path, "rb").read().replace(old.encode(), b"ROOT").replace(new.encode(), b"ROOT")
    if path.endswith(".csv"):
        rows = list(csv.reader(io.StringIO(data.decode())))
        if rows and "wall_seconds" in rows[0]:
            i = rows[0].index("wall_seconds")
            rows = [r[:i] + r[i + 1:] for r in rows]
        return rows
    if os.path.basename(path) == "config.toml":
        return same_keys(tomllib.loads(data.decode()), of_new)
    if path.endswith(".json") and os.path.basename(path) != LIST:
        return scrub(json.loads(data), of_new)
    if os.path.basename(path) == LIST:
        # The TensorBoard events' names carry the wall time.
        listed = json.loads(data)
        listed["files"] = [f for f in listed["files"] if not f.startswith("tb/events.out.tfevents.")]
        return listed
    if path.endswith(".safetensors"):
        n = struct.unpack("<Q", data[:8])[0]
        header, body = json.loads(data[8:8 + n]), data[8 + n:]
        tensors = {}
        for k, v in header.items():
            if k == "__metadata__":
                # The run id, drawn afresh by every run.
                tensors[k] = {m: x for m, x in v.items() if m != "a2c_run_id"}
                continue
            s, e = v["data_offsets"]
            chunk = body[s:e]
            tensors[k] = scrub(json.loads(chunk), of_new) if k == "resume_state" else chunk
        return tensors
    return data

different = []
LOCK = ".a2c.lock"  # holds the writer's process id
for root, _, files in os.walk(old):
    for f in files:
        # The lock holds a process id; TensorBoard events carry wall times.
        if f == LOCK or f.startswith("events.out.tfevents."):
            continue
        a = os.path.join(root, f)
        b = os.path.join(new, os.path.relpath(a, old))
        keys.clear()
        if not os.path.exists(b) or content(b, True) != content(a, False):
            different.append(os.path.relpath(a, old))
for root, _, files in os.walk(new):
    for f in files:
        if f != LOCK and not f.startswith("events.out.tfevents.") and not os.path.exists(os.path.join(old, os.path.relpath(os.path.join(root, f), new))):
            different.append(os.path.relpath(os.path.join(root, f), new) + " (new only)")
if different:
    sys.exit("different: " + ", ".join(sorted(different)))
print("all files the same")
PY
