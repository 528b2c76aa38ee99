#!/usr/bin/env python3
"""Reads a run's TensorBoard event files with TensorBoard's own reader and compares every
episode's logged score with the run's scores.csv (the Rust tests read the files with a reader
of their own; this is the check against the real thing).

Needs: python3 with tensorboard (`pip install tensorboard`).

Usage: scripts/tensorboard_readback.py RUN_FOLDER
"""

import csv
import sys
from pathlib import Path

try:
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator
except ImportError as e:
    sys.exit(f"this script needs tensorboard: pip install tensorboard ({e})")


def main():
    if len(sys.argv) != 2:
        sys.exit(__doc__.strip().splitlines()[-1])
    run = Path(sys.argv[1])
    events = EventAccumulator(str(run / "tb"))
    events.Reload()
    tags = sorted(events.Tags()["scalars"])
    print(f"tags: {', '.join(tags)}")
    scores = [float(r["score"]) for r in csv.DictReader((run / "scores.csv").open())]
    logged = [e.value for e in events.Scalars("episode/score")] if "episode/score" in tags else []
    if len(scores) != len(logged):
        sys.exit(f"{len(logged)} logged episodes, {len(scores)} in scores.csv")
    worst = max((abs(a - b) / max(1.0, abs(a)) for a, b in zip(scores, logged)), default=0.0)
    print(f"episodes: {len(scores)}, largest relative difference {worst:.2g} (float32)")
    if worst > 1e-6:
        sys.exit("the logged scores differ from scores.csv")


if __name__ == "__main__":
    main()
