"""The benchmark table of docs/benchmarks.md: PPO and A2C on MuJoCo tasks and
MountainCarContinuous with rl-zoo's published settings, five seeds each, run resumably.

    python scripts/benchmarks.py --out runs/benchmarks --jobs 2     # run what is missing, write the page
    python scripts/benchmarks.py --out runs/benchmarks --tasks Hopper-v5 --algos ppo --seeds 0-4
    python scripts/benchmarks.py --out runs/benchmarks --report-only

Needs `pip install ./python "gymnasium[mujoco]" matplotlib`. Each run is
OUT/{task}/{algo}/seed{N}/: `model/` (the final agent: a run folder with its config and
scores.csv) and `result.json` (steps, wall time, steps/s, and the final policy's deterministic
returns over --eval-episodes episodes, seeded apart from training). A finished run is kept and
never trained again. A run that was stopped resumes from `partial/`, saved at the start of a
rollout every --save-every steps: the learner's weights, optimiser moments, observation and
reward statistics, step count and learning-rate schedule go on from there. A Gymnasium
environment's state cannot be saved, so a resume resets the environments (with the run's
seed) and loses the episodes in progress; the steps since the save are trained again. A resumed
run says so in its result (`resumed_at`).

Every finished run is also kept in --records (default docs/benchmark-runs.json, in the
repository): its result, its full config and its learning curve (the rolling mean at 200
points), so that the page can be written, and finished runs skipped, on a machine without the
run folders. A run counts only while its config (the seed aside) is the one its preset gives
now: a changed preset makes its records stale (they stay in the file, marked so, apart from the
table) and its run folders are moved aside (`seed{N}.stale`, numbered) before it is trained
afresh.

The page (--doc, default docs/benchmarks.md) has one table per task: each seed's evaluation, the
mean +- standard error over seeds, the published figures beside them, and what is missing; and
one PNG per task of the learning curves (training episodes' returns, mean and standard-error band
over seeds).
"""

import argparse
import json
import math
import os
import re
import subprocess
import sys
import time
import warnings
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

#: Evaluation episodes are seeded from here plus the run's seed, apart from training's seeds.
EVAL_SEED = 10_000


@dataclass(frozen=True)
class Task:
    """A row group of the table: the environment, each algorithm's preset and its budget."""

    env_id: str
    presets: "dict[str, str]"
    #: Training steps of each run (None: the preset's max_steps).
    steps: Optional[int] = None


TASKS = [
    Task("MountainCarContinuous-v0", {"ppo": "ppo-mountaincar", "a2c": "a2c-mountaincar"}),
    Task("HalfCheetah-v5", {"ppo": "ppo-halfcheetah", "a2c": "a2c-mujoco"}, 1_000_000),
    Task("Hopper-v5", {"ppo": "ppo-hopper", "a2c": "a2c-mujoco"}, 1_000_000),
    Task("Walker2d-v5", {"ppo": "ppo-walker2d", "a2c": "a2c-mujoco"}, 1_000_000),
    Task("Ant-v5", {"ppo": "ppo-ant", "a2c": "a2c-mujoco"}, 1_000_000),
    # rl-zoo trains Humanoid for 10M steps (PPO) and 2M (A2C); the budget here is 1M.
    Task("Humanoid-v5", {"ppo": "ppo-humanoid", "a2c": "a2c-mujoco"}, 1_000_000),
]

#: Published figures per (task, algorithm): (source, mean, spread or None). rl-zoo's are from
#: its benchmark.md (commit 22e3ff2): one run of the tuned settings on the v3 task, mean +- std
#: over its evaluation episodes; the others as their reports give them.
PUBLISHED = {
    ("HalfCheetah-v5", "ppo"): [
        ("rl-zoo, v3, one run (std over episodes)", 5819.1, 663.5),
        ("Tianshou, v3, 10 seeds, maximum over training", 5784.0, 1244.0),
        ("CleanRL, v4, 3 seeds", 1443.0, 46.0),
    ],
    ("Hopper-v5", "ppo"): [
        ("rl-zoo, v3, one run", 2410.4, 10.0),
        ("Tianshou, v3, 10 seeds, maximum over training", 2609.0, None),
        ("CleanRL, v4, 3 seeds", 2383.0, None),
    ],
    ("Walker2d-v5", "ppo"): [
        ("rl-zoo, v3, one run", 3478.8, 821.7),
        ("CleanRL, v4, 3 seeds", 2288.0, 572.0),
    ],
    ("Ant-v5", "ppo"): [("rl-zoo, v3, one run", 1327.2, 451.6)],
    ("MountainCarContinuous-v0", "ppo"): [("rl-zoo, one run", 88.3, 2.6)],
    ("HalfCheetah-v5", "a2c"): [("rl-zoo, v3, one run", 3041.2, 157.3)],
    ("Hopper-v5", "a2c"): [("rl-zoo, v3, one run", 733.5, 376.6)],
    ("Walker2d-v5", "a2c"): [("rl-zoo, v3, one run", 581.8, 127.6)],
    ("Ant-v5", "a2c"): [("rl-zoo, v3, one run", -44.0, 63.2)],
    ("Humanoid-v5", "a2c"): [("rl-zoo, v3, one run, 2M steps", 388.3, 92.7)],
    ("MountainCarContinuous-v0", "a2c"): [("rl-zoo, one run", 91.2, 0.3)],
}


def seeds_of(text: str) -> "list[int]":
    """`0-4` or `0,2,5` as a list of seeds."""
    seeds: "list[int]" = []
    for part in text.split(","):
        first, _, last = part.partition("-")
        seeds += range(int(first), int(last or first) + 1)
    return seeds


def run_folder(out: Path, task: str, algo: str, seed: int) -> Path:
    return out / task / algo / f"seed{seed}"


def settings_of(config: str) -> str:
    """A run's config without its comments and its seed: what must match the preset's for the
    run to count."""
    lines = config.splitlines()
    return "\n".join(line for line in lines if line.strip() and not line.startswith(("#", "seed = ")))


def preset_settings(task: Task, algo: str) -> str:
    """The settings (`settings_of`) of the config the task's preset gives now."""
    import a2c

    agent_class = a2c.PPO if algo == "ppo" else a2c.A2C
    return settings_of(agent_class(task.env_id, preset=task.presets[algo], seed=0, progress_bar=False).config)


def folder_config(folder: Path) -> Optional[str]:
    """The config of the run in `folder` (finished or partial), if it has one."""
    for config in (folder / "model" / "config.toml", folder / "partial" / "config.toml"):
        if config.exists():
            return config.read_text()
    return None


def set_aside_if_stale(folder: Path, settings: str) -> None:
    """Moves `folder` to `{folder}.stale` (numbered) when its run has settings other than
    `settings`, so that the cell is trained afresh."""
    config = folder_config(folder)
    if config is None or settings_of(config) == settings:
        return
    aside = folder.with_name(folder.name + ".stale")
    number = 1
    while aside.exists():
        number += 1
        aside = folder.with_name(f"{folder.name}.stale{number}")
    os.replace(folder, aside)
    print(f"{folder}: its preset has changed since it ran; moved to {aside.name}", flush=True)


def write_json(path: Path, value: dict) -> None:
    """Writes `value` to `path` atomically (a temporary file, then a rename)."""
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(json.dumps(value, indent=1) + "\n")
    os.replace(temporary, path)


def run_cell(out: Path, task: Task, algo: str, seed: int, save_every: int, eval_episodes: int) -> None:
    """Trains, evaluates and records one run, resuming from its partial save if it has one."""
    import a2c
    from a2c.common.callbacks import BaseCallback

    folder = run_folder(out, task.env_id, algo, seed)
    folder.mkdir(parents=True, exist_ok=True)
    if (folder / "result.json").exists():
        return
    agent_class = a2c.PPO if algo == "ppo" else a2c.A2C
    partial, progress_file = folder / "partial", folder / "progress.json"
    resumed_at = None
    if progress_file.exists():
        progress = json.loads(progress_file.read_text())
        model = agent_class.load(partial, env=task.env_id, progress_bar=False)
        wall_before, resumed_at = progress["wall_s"], model.num_timesteps
    else:
        model = agent_class(task.env_id, preset=task.presets[algo], seed=seed, progress_bar=False)
        wall_before = 0.0
    total = task.steps or int(re.search(r"^max_steps = (\d+)$", model.config, re.MULTILINE).group(1))
    started = time.perf_counter()

    class SaveProgress(BaseCallback):
        """Saves the agent to `partial/` at the start of a rollout every `save_every` steps."""

        def __init__(self) -> None:
            super().__init__()
            self.next_save = (model.num_timesteps // save_every + 1) * save_every

        def _on_rollout_start(self) -> None:
            if self.num_timesteps >= self.next_save:
                self.model.save(partial)
                wall = wall_before + time.perf_counter() - started
                write_json(progress_file, {"steps": self.num_timesteps, "wall_s": wall})
                self.next_save += save_every

        def _on_step(self) -> bool:
            return True

    model.learn(total - model.num_timesteps, callback=SaveProgress(), reset_num_timesteps=resumed_at is None)
    wall = wall_before + time.perf_counter() - started
    model.save(folder / "model")
    evaluation = a2c.evaluate(model, task.env_id, n_episodes=eval_episodes, seed=EVAL_SEED + seed)
    result = {
        "task": task.env_id,
        "algo": algo,
        "preset": task.presets[algo],
        "seed": seed,
        "steps": model.num_timesteps,
        "wall_s": wall,
        "steps_per_s": model.num_timesteps / wall,
        "eval_seed": EVAL_SEED + seed,
        "eval_returns": evaluation.returns,
        "eval_mean": evaluation.mean,
        "resumed_at": resumed_at,
    }
    write_json(folder / "result.json", result)
    progress_file.unlink(missing_ok=True)
    print(f"{task.env_id} {algo} seed {seed}: {evaluation} in {wall:.0f} s", flush=True)


def run_missing(
    out: Path, cells: "list[tuple[Task, str, int]]", done: "set[tuple[str, str, int]]", jobs: int, save_every: int, eval_episodes: int
) -> None:
    """Runs every cell not in `done` and without a result, `jobs` at a time, each in a process
    of its own on one thread, logging to its folder's `log.txt`."""
    missing = [
        c for c in cells
        if (c[0].env_id, c[1], c[2]) not in done and not (run_folder(out, c[0].env_id, c[1], c[2]) / "result.json").exists()
    ]
    print(f"{len(cells) - len(missing)} of {len(cells)} runs done; {len(missing)} to run, {jobs} at a time", flush=True)
    environment = dict(os.environ, RAYON_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    running: "list[tuple[subprocess.Popen, str, object]]" = []
    failed = []
    while missing or running:
        while missing and len(running) < jobs:
            task, algo, seed = missing.pop(0)
            folder = run_folder(out, task.env_id, algo, seed)
            folder.mkdir(parents=True, exist_ok=True)
            command = [sys.executable, __file__, "--out", str(out), "--cell", task.env_id, algo, str(seed),
                       "--save-every", str(save_every), "--eval-episodes", str(eval_episodes)]
            log = open(folder / "log.txt", "a")
            process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=environment)
            running.append((process, f"{task.env_id} {algo} seed {seed}", log))
        time.sleep(2)
        for entry in list(running):
            process, name, log = entry
            if process.poll() is not None:
                running.remove(entry)
                log.close()
                status = "done" if process.returncode == 0 else f"failed ({process.returncode})"
                print(f"{time.strftime('%H:%M:%S')} {name}: {status}", flush=True)
                if process.returncode != 0:
                    failed.append(name)
    if failed:
        print(f"failed: {', '.join(failed)} (see each run's log.txt)", flush=True)


#: Points of a record's learning curve.
CURVE_POINTS = 200


def record_of(folder: Path) -> dict:
    """The record of the finished run in `folder`: its result.json, its config, and its
    training-episode returns (the rolling mean of scores.csv) at CURVE_POINTS evenly spaced
    steps, linearly interpolated (None before the first episode)."""
    import numpy as np

    record = json.loads((folder / "result.json").read_text())
    record["config"] = (folder / "model" / "config.toml").read_text()
    rows = (folder / "model" / "scores.csv").read_text().splitlines()[1:]
    steps = np.array([float(r.split(",")[1]) for r in rows])
    rolling = np.array([float(r.split(",")[3]) for r in rows])
    grid = np.linspace(record["steps"] / CURVE_POINTS, record["steps"], CURVE_POINTS)
    values = np.interp(grid, steps, rolling, left=np.nan)
    record["curve"] = {
        "steps": [round(float(g)) for g in grid],
        "rolling_mean": [None if math.isnan(v) else round(float(v), 2) for v in values],
    }
    return record


def cell_key(record: dict) -> "tuple[str, str, int]":
    return record["task"], record["algo"], record["seed"]


def update_records(path: Path, out: Path, cells: "list[tuple[Task, str, int]]", settings: "dict[tuple[str, str], str]") -> "list[dict]":
    """Adds the finished runs of `cells` under `out` to the records file at `path`, marks each
    record current or stale against `settings` (per task and algorithm), writes the file back
    atomically and returns the records. A run replaces the record of its cell unless that
    record is current and the run is stale."""

    def mark(record: dict) -> dict:
        wanted = settings.get((record["task"], record["algo"]))
        if wanted is not None:
            record["stale"] = settings_of(record["config"]) != wanted
        return record

    kept = json.loads(path.read_text())["runs"] if path.exists() else []
    records = {cell_key(r): mark(r) for r in kept}
    for task, algo, seed in cells:
        folder = run_folder(out, task.env_id, algo, seed)
        if (folder / "result.json").exists() and (folder / "model" / "config.toml").exists():
            record = mark(record_of(folder))
            older = records.get(cell_key(record))
            if older is None or older.get("stale") or not record.get("stale"):
                records[cell_key(record)] = record
    ordered = sorted(records.values(), key=cell_key)
    # One line per run, so that a run's change is one line of the file's history.
    text = '{"runs": [\n' + ",\n".join(json.dumps(r) for r in ordered) + "\n]}\n"
    temporary = path.with_name(path.name + ".tmp")
    temporary.write_text(text)
    os.replace(temporary, path)
    return ordered


def plot_task(task: Task, results: "dict[str, list[dict]]", image: Path) -> None:
    """The learning curves of a task: mean and standard-error band over seeds, per algorithm."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    figure, axes = plt.subplots(figsize=(7, 4))
    for algo, runs in results.items():
        if not runs:
            continue
        top = max(r["steps"] for r in runs)
        grid = list(np.linspace(top / CURVE_POINTS, top, CURVE_POINTS))
        curves = np.array([
            np.interp(grid, r["curve"]["steps"], [np.nan if v is None else v for v in r["curve"]["rolling_mean"]], left=np.nan)
            for r in runs
        ])
        # Points before every run's first episode are NaN and stay so.
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            mean = np.nanmean(curves, axis=0)
            count = np.sum(~np.isnan(curves), axis=0)
            spread = np.nanstd(curves, axis=0, ddof=1) / np.sqrt(count) if len(runs) > 1 else np.zeros_like(mean)
        seeds = f"{len(runs)} seed{'s' if len(runs) > 1 else ''}"
        axes.plot(grid, mean, label=f"{algo} ({task.presets[algo]}), {seeds}")
        axes.fill_between(grid, mean - spread, mean + spread, alpha=0.25)
    axes.set_xlabel("environment steps")
    axes.set_ylabel("training episode return (rolling mean of 10)")
    axes.set_title(f"{task.env_id}: mean and standard error over seeds")
    axes.legend(loc="lower right")
    figure.tight_layout()
    figure.savefig(image, dpi=100)
    plt.close(figure)


def mean_and_error(values: "list[float]") -> str:
    mean = sum(values) / len(values)
    if len(values) < 2:
        return f"{mean:,.1f}"
    variance = sum((v - mean) ** 2 for v in values) / (len(values) - 1)
    return f"{mean:,.1f} +- {math.sqrt(variance / len(values)):,.1f}"


def write_report(records: "list[dict]", cells: "list[tuple[Task, str, int]]", doc: Path, eval_episodes: int) -> None:
    """docs/benchmarks.md's tables and images from the current `records`."""
    current = {cell_key(r): r for r in records if not r.get("stale")}
    lines = [
        "# Benchmarks: PPO and A2C with rl-zoo's settings",
        "",
        "Written by `python scripts/benchmarks.py --out runs/benchmarks` from the runs it keeps in",
        "[`benchmark-runs.json`](benchmark-runs.json) (each run's result, config and learning curve);",
        "the script's documentation says how a run is trained, saved and resumed. Each run trains one",
        "seed of the task's preset (written from rl-zoo's `hyperparams/ppo.yml` and `a2c.yml` before",
        f"any run, each line citing its source), then plays its final policy deterministically for",
        f"{eval_episodes} episodes seeded {EVAL_SEED} + seed, apart from training's; a seed's score is the",
        "mean of those episodes, and a row's figure the mean +- standard error over its seeds. Wall",
        "times are each run's training alone, one thread a run, two runs at a time on a 2-core",
        "machine (at times beside a test build); steps/s includes Gymnasium's MuJoCo stepping",
        "through the Python bridge. The published figures are not all measured alike (one run or",
        "several, the final policy or the best over training, v3 or v4 of a task); each says which.",
        "What was tried on the way, and why `weight_init` matters here, is in",
        "[`tuning.md`](tuning.md) (\"The rl-zoo presets on MuJoCo\").",
        "",
    ]
    for task in [t for t in TASKS if any(c[0] is t for c in cells)]:
        algos = list(dict.fromkeys(c[1] for c in cells if c[0] is task))
        results: "dict[str, list[dict]]" = {}
        lines += [f"## {task.env_id}", ""]
        lines += ["| algorithm (preset) | seeds | final policy, each seed | mean +- s.e. over seeds | steps | wall time, mean | steps/s, mean | published (source) |",
                  "|---|---|---|---:|---:|---:|---:|---|"]
        missing_notes = []
        for algo in algos:
            seeds = [c[2] for c in cells if c[0] is task and c[1] == algo]
            runs = [current[(task.env_id, algo, seed)] for seed in seeds if (task.env_id, algo, seed) in current]
            results[algo] = runs
            missing = [s for s in seeds if s not in {r["seed"] for r in runs}]
            if missing:
                missing_notes.append(f"{algo}: seeds {', '.join(map(str, missing))} not run with the preset as it is now")
            stale = [r["seed"] for r in records if r.get("stale") and (r["task"], r["algo"]) == (task.env_id, algo)]
            if stale:
                missing_notes.append(
                    f"{algo}: the runs of seeds {', '.join(map(str, stale))} with an earlier version of the preset are kept "
                    "apart in the records, not counted"
                )
            published = "; ".join(
                f"{mean:,.1f}{f' +- {spread:,.1f}' if spread is not None else ''} ({source})"
                for source, mean, spread in PUBLISHED.get((task.env_id, algo), [])
            ) or "-"
            if not runs:
                lines.append(f"| {algo} (`{task.presets[algo]}`) | none yet | | | | | | {published} |")
                continue
            each = ", ".join(f"{r['eval_mean']:,.1f}" for r in runs)
            resumed = [r["seed"] for r in runs if r.get("resumed_at") is not None]
            seed_list = ", ".join(str(r["seed"]) for r in runs) + (f" (resumed: {', '.join(map(str, resumed))})" if resumed else "")
            wall = sum(r["wall_s"] for r in runs) / len(runs)
            rate = sum(r["steps_per_s"] for r in runs) / len(runs)
            steps = max(r["steps"] for r in runs)
            lines.append(
                f"| {algo} (`{task.presets[algo]}`) | {seed_list} | {each} | **{mean_and_error([r['eval_mean'] for r in runs])}** "
                f"| {steps:,} | {wall:,.0f} s | {rate:,.0f} | {published} |"
            )
        lines.append("")
        if missing_notes:
            lines += [f"Missing: {'; '.join(missing_notes)}.", ""]
        if any(results.values()):
            image = doc.parent / f"benchmarks-{task.env_id.lower()}.png"
            plot_task(task, results, image)
            lines += [f"![{task.env_id}: learning curves]({image.name})", ""]
    temporary = doc.with_name(doc.name + ".tmp")
    temporary.write_text("\n".join(lines))
    os.replace(temporary, doc)
    print(f"wrote {doc}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], formatter_class=argparse.RawDescriptionHelpFormatter, epilog=__doc__)
    parser.add_argument("--out", type=Path, required=True, help="the folder of the runs")
    parser.add_argument("--tasks", default=",".join(t.env_id for t in TASKS), help="comma-separated task ids")
    parser.add_argument("--algos", default="ppo,a2c", help="comma-separated: ppo, a2c")
    parser.add_argument("--seeds", default="0-4", help="e.g. 0-4 or 0,2")
    parser.add_argument("--jobs", type=int, default=2, help="runs at a time")
    parser.add_argument("--save-every", type=int, default=100_000, help="steps between partial saves")
    parser.add_argument("--eval-episodes", type=int, default=20)
    parser.add_argument("--doc", type=Path, default=Path(__file__).resolve().parent.parent / "docs" / "benchmarks.md")
    parser.add_argument("--records", type=Path, default=Path(__file__).resolve().parent.parent / "docs" / "benchmark-runs.json",
                        help="the file that keeps every finished run (result, config, learning curve)")
    parser.add_argument("--report-only", action="store_true", help="write the page from the records and the runs found")
    parser.add_argument("--cell", nargs=3, metavar=("TASK", "ALGO", "SEED"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    by_id = {t.env_id: t for t in TASKS}
    if args.cell:
        task_id, algo, seed = args.cell
        run_cell(args.out, by_id[task_id], algo, int(seed), args.save_every, args.eval_episodes)
        return
    unknown = [t for t in args.tasks.split(",") if t not in by_id]
    if unknown:
        parser.error(f"unknown task {unknown[0]}; the tasks are {', '.join(by_id)}")
    algos = args.algos.split(",")
    if not set(algos) <= {"ppo", "a2c"}:
        parser.error(f"--algos {args.algos}: expected ppo, a2c or both")
    cells = [(by_id[t], a, s) for t in args.tasks.split(",") for a in algos for s in seeds_of(args.seeds)]
    settings = {}
    for task, algo, _ in cells:
        if (task.env_id, algo) not in settings:
            settings[(task.env_id, algo)] = preset_settings(task, algo)
    records = update_records(args.records, args.out, cells, settings)
    if not args.report_only:
        for task, algo, seed in cells:
            folder = run_folder(args.out, task.env_id, algo, seed)
            if folder.exists():
                set_aside_if_stale(folder, settings[(task.env_id, algo)])
        done = {cell_key(r) for r in records if not r.get("stale")}
        run_missing(args.out, cells, done, args.jobs, args.save_every, args.eval_episodes)
        records = update_records(args.records, args.out, cells, settings)
    write_report(records, cells, args.doc, args.eval_episodes)


if __name__ == "__main__":
    main()
