//! Crash safety: a training process killed at a random moment (SIGKILL) or stopped with Ctrl-C
//! (SIGINT), SIGTERM or SIGHUP leaves a run folder whose every file is readable and complete,
//! and `a2c resume` then finishes the run with exactly the scores and weights of an
//! uninterrupted run. A run folder has one writer, and resume refuses a resume file that is
//! not the folder's own. Also the numerical guard: a NaN stops training with a message naming
//! the step and the quantity, and the last checkpoint stays intact.

use crate::common::{a2c, scores_without_wall_time, text, weights_without_run_id};
use a2c::config::Config;
use a2c::env::{BoxSpace, Env, Pendulum, PendulumSettings, Step, TimeLimit};
use a2c::run::{self, drive, pendulum};
use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// `a2c train` with `run` (the game, then its options) into `dir`.
fn train_args<'a>(dir: &'a Path, run: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["train"];
    args.extend_from_slice(run);
    args.extend(["--out", dir.to_str().unwrap()]);
    args
}

/// Every file of the run folder is readable and complete, and, unless `killed` (a process
/// killed while writing leaves its temporary behind, for the next writer to remove), no
/// temporary file is left.
fn assert_folder_complete(dir: &Path, killed: bool) {
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    toml::from_str::<Config>(&config).unwrap();
    let scores = std::fs::read_to_string(dir.join("scores.csv")).unwrap();
    let mut lines = scores.lines();
    assert_eq!(
        lines.next(),
        Some("episode,steps,score,rolling_mean,wall_seconds")
    );
    for line in lines {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), 5, "incomplete line {line:?}");
        assert!(fields.iter().all(|f| f.parse::<f64>().is_ok()), "{line:?}");
    }
    match run::trading::is_trading_checkpoint(dir) {
        true => drop(run::trading::load(dir).unwrap()),
        false => drop(pendulum::load(dir).unwrap()),
    }
    run::resume::load(&dir.join(run::resume::RESUME_FILE)).unwrap();
    for entry in std::fs::read_dir(dir).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        let temporary = name.starts_with('.')
            && name != run::folder::LOCK_FILE
            && name != a2c::files::manifest::MANIFEST_FILE;
        assert!(killed || !temporary, "temporary file {name} left behind");
    }
}

/// Starts a training run with `extra` into `dir` and returns it once its first resume point
/// exists (it must not end before).
fn start_until_checkpoint(dir: &Path, extra: &[&str]) -> std::process::Child {
    let mut child = Command::new(env!("CARGO_BIN_EXE_a2c"))
        .args(train_args(dir, extra))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !dir.join(run::resume::RESUME_FILE).exists() {
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no checkpoint appeared"
        );
        if child.try_wait().unwrap().is_some() {
            panic!("the run ended before it could be interrupted");
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

/// Starts a run, waits until its first checkpoint exists plus a random delay, sends
/// `signal`, and waits for the process to end.
fn interrupt(dir: &Path, extra: &[&str], signal: &str, seed: u64) -> std::process::ExitStatus {
    let mut child = start_until_checkpoint(dir, extra);
    let delay = rand_chacha::ChaCha8Rng::seed_from_u64(seed).random_range(0..300);
    std::thread::sleep(Duration::from_millis(delay));
    let pid = child.id().to_string();
    let sent = Command::new("kill").args([signal, &pid]).status().unwrap();
    assert!(sent.success());
    child.wait().unwrap()
}

/// An a2c run of 60,000 steps with a checkpoint every 4,000.
const A2C_RUN: [&str; 7] = [
    "pendulum",
    "--preset",
    "a2c",
    "--max-steps",
    "60000",
    "--set",
    "checkpoint_every_steps=4000",
];

/// A PPO run of rollouts of 4 x 256 transitions, two epochs of 64-transition minibatches and
/// a checkpoint every second rollout: the minibatch order of every update must come back
/// after an interruption.
const PPO_RUN: [&str; 11] = [
    "pendulum",
    "--preset",
    "ppo",
    "--max-steps",
    "16384",
    "--set",
    "n_steps=256",
    "--set",
    "ppo_epochs=2",
    "--set",
    "checkpoint_every_steps=2048",
];

/// A book run of 60 episodes with a checkpoint every 1,000 steps.
const BOOK_RUN: [&str; 7] = [
    "pendulum",
    "--preset",
    "book",
    "--episodes",
    "60",
    "--set",
    "checkpoint_every_steps=1000",
];

fn check_resume_matches(name: &str, extra: &[&str], signal: &str) {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join(format!("{name}-full"));
    let out = a2c(&train_args(&full, extra));
    assert!(out.status.success(), "{}", text(&out.stderr));

    let cut = tmp.path().join(format!("{name}-cut"));
    let status = interrupt(&cut, extra, signal, name.len() as u64);
    // A clean stop: checkpoint written, exit status 128 + the signal's number.
    let clean_stop = match signal {
        "-INT" => Some(130),
        "-TERM" => Some(143),
        "-HUP" => Some(129),
        _ => None,
    };
    match clean_stop {
        Some(code) => assert_eq!(status.code(), Some(code), "{name}"),
        // The run finished before the signal arrived; nothing to resume.
        None if status.success() => return,
        None => {}
    }
    assert_folder_complete(&cut, clean_stop.is_none());
    // A killed writer may leave a half-written temporary; the next writer removes it.
    std::fs::write(cut.join(".checkpoint.tmp-4194305.json"), "{\"half\": ").unwrap();
    let out = a2c(&["resume", cut.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_folder_complete(&cut, false);
    assert_eq!(
        scores_without_wall_time(&full),
        scores_without_wall_time(&cut),
        "{name}"
    );
    let weights = |d: &PathBuf| weights_without_run_id(d, "checkpoint.safetensors");
    assert_eq!(weights(&full), weights(&cut), "{name}");
}

#[test]
fn a2c_killed_at_a_random_moment_resumes_to_the_uninterrupted_result() {
    check_resume_matches("a2c-kill", &A2C_RUN, "-KILL");
}

#[test]
fn a_run_killed_as_its_first_resume_point_appears_leaves_every_file() {
    // The resume file is a checkpoint's last write: once it exists, the rest of the folder
    // does too, however soon the process is killed after.
    let tmp = tempfile::tempdir().unwrap();
    let mut child = start_until_checkpoint(tmp.path(), &A2C_RUN);
    child.kill().unwrap();
    child.wait().unwrap();
    assert_folder_complete(tmp.path(), true);
}

#[test]
fn gsde_killed_at_a_random_moment_resumes_to_the_uninterrupted_result() {
    // Exploration matrices drawn every 5 steps in rollouts of 8: a checkpoint falls inside a
    // matrix's span, so the draws must come back from the resume file.
    let extra = [
        "pendulum",
        "--preset",
        "a2c",
        "--max-steps",
        "60000",
        "--set",
        "policy_spread=state_dependent",
        "--set",
        "sde_sample_freq=5",
        "--set",
        "checkpoint_every_steps=4000",
    ];
    check_resume_matches("gsde-kill", &extra, "-KILL");
}

#[test]
fn ppo_killed_at_a_random_moment_resumes_to_the_uninterrupted_result() {
    check_resume_matches("ppo-kill", &PPO_RUN, "-KILL");
}

#[test]
fn book_killed_at_a_random_moment_resumes_to_the_uninterrupted_result() {
    check_resume_matches("book-kill", &BOOK_RUN, "-KILL");
}

/// A small trading agent (the book's code paths) on universes of 5 of the 20 stocks, drawn at
/// every reset, over 18 months (episodes of 276 days), with a checkpoint every 50 steps, so
/// that signals and checkpoints fall inside episodes and the replay deque spans several
/// universes.
const SMALL_TRADER: [&str; 13] = [
    "--universe",
    "5",
    "--to",
    "2006-06-30",
    "--set",
    "lstm_units=[6, 5]",
    "--set",
    "actor_hidden_units=7",
    "--set",
    "critic_hidden_units=4",
    "--set",
    "checkpoint_every_steps=50",
    "--seed=3",
];

/// The trading book learner, 6 episodes of one update per day, or trading A2C, 6,000 steps of
/// 8 environments of 252-day episodes at random starts.
fn trading_run(preset: &'static str) -> Vec<&'static str> {
    let limit = match preset {
        "book" => ["--episodes", "6"],
        _ => ["--max-steps", "6000"],
    };
    let mut run = vec!["trade", "--preset", preset];
    run.extend(limit);
    run.extend(SMALL_TRADER);
    run
}

#[test]
fn trading_book_killed_at_a_random_moment_resumes_to_the_uninterrupted_result() {
    check_resume_matches("trade-book-kill", &trading_run("book"), "-KILL");
}

#[test]
fn trading_a2c_killed_at_a_random_moment_resumes_to_the_uninterrupted_result() {
    check_resume_matches("trade-a2c-kill", &trading_run("a2c"), "-KILL");
}

#[test]
fn trading_runs_stop_on_ctrl_c_and_sigterm_inside_an_episode_and_resume_exactly() {
    check_resume_matches("trade-book-term", &trading_run("book"), "-TERM");
    check_resume_matches("trade-a2c-int", &trading_run("a2c"), "-INT");
}

#[test]
fn ctrl_c_stops_cleanly_with_a_checkpoint_and_resume_finishes_the_run() {
    check_resume_matches("a2c-int", &A2C_RUN, "-INT");
}

#[test]
fn sigterm_stops_cleanly_with_a_checkpoint_and_resume_finishes_the_run() {
    check_resume_matches("ppo-term", &PPO_RUN, "-TERM");
}

#[test]
fn sighup_stops_cleanly_with_a_checkpoint_and_resume_finishes_the_run() {
    check_resume_matches("book-hup", &BOOK_RUN, "-HUP");
}

#[test]
fn a_run_folder_has_one_writer() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let mut child = start_until_checkpoint(
        &dir,
        &["pendulum", "--preset", "a2c", "--max-steps", "100000000"],
    );
    let pid = child.id().to_string();
    let second = a2c(&train_args(
        &dir,
        &["pendulum", "--preset", "a2c", "--max-steps", "2000"],
    ));
    let resumed = a2c(&["resume", dir.to_str().unwrap(), "--max-steps", "200000000"]);
    let overwriting = a2c(&train_args(
        &dir,
        &["pendulum", "--overwrite", "--max-steps", "2000"],
    ));
    Command::new("kill").args(["-TERM", &pid]).status().unwrap();
    assert_eq!(child.wait().unwrap().code(), Some(143));
    for out in [second, resumed, overwriting] {
        assert_eq!(out.status.code(), Some(2));
        let err = text(&out.stderr);
        assert!(err.contains(&format!("in use by process {pid}")), "{err}");
    }
    // Once the writer is gone (however it ended), the folder is free again: this resume gets
    // past the lock to say that a limit of one step is already passed.
    let out = a2c(&["resume", dir.to_str().unwrap(), "--max-steps", "1"]);
    assert_eq!(out.status.code(), Some(2), "{}", text(&out.stderr));
    assert!(text(&out.stderr).contains("--max-steps 1: the run has already taken"));
}

#[test]
fn resume_refuses_a_foreign_resume_file_and_an_edited_config() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    for (dir, seed) in [(&a, "1"), (&b, "2")] {
        let args = train_args(
            dir,
            &[
                "pendulum",
                "--preset",
                "a2c",
                "--max-steps",
                "4096",
                "--seed",
                seed,
            ],
        );
        assert!(a2c(&args).status.success());
    }
    let resume = |dir: &Path| a2c(&["resume", dir.to_str().unwrap(), "--max-steps", "8192"]);
    // A finished run resumed without a new limit has nothing to do, and says so.
    let done = a2c(&["resume", a.to_str().unwrap()]);
    assert_eq!(done.status.code(), Some(0));
    assert!(text(&done.stdout).contains("already stopped"));
    // config.toml edited since the run started.
    let config = std::fs::read_to_string(a.join("config.toml")).unwrap();
    std::fs::write(
        a.join("config.toml"),
        config.replace("gamma = 0.92", "gamma = 0.95"),
    )
    .unwrap();
    let out = resume(&a);
    assert_eq!(out.status.code(), Some(2));
    let err = text(&out.stderr);
    assert!(
        err.contains("config.toml") && err.contains("gamma: 0.92 in the run, 0.95 in the file"),
        "{err}"
    );
    std::fs::write(a.join("config.toml"), &config).unwrap();
    // A resume file copied from another run.
    let own = std::fs::read(a.join(run::resume::RESUME_FILE)).unwrap();
    std::fs::copy(
        b.join(run::resume::RESUME_FILE),
        a.join(run::resume::RESUME_FILE),
    )
    .unwrap();
    let out = resume(&a);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("belongs to run"),
        "{}",
        text(&out.stderr)
    );
    // Its own file back, and a new limit: the run continues and config.toml says so. A key
    // the file lacks (a config.toml written before the key existed) takes its default.
    std::fs::write(a.join(run::resume::RESUME_FILE), own).unwrap();
    let older = config.replace("sde_sample_freq = 0\n", "");
    assert_ne!(older, config);
    std::fs::write(a.join("config.toml"), older).unwrap();
    let out = resume(&a);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let config = std::fs::read_to_string(a.join("config.toml")).unwrap();
    assert!(config.contains("max_steps = 8192"), "{config}");
}

#[test]
fn resume_refuses_a_folder_without_a_resume_file_and_a3c_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out = a2c(&["resume", tmp.path().to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("resume.safetensors"));
    let dir = tmp.path().join("a3c");
    let args = train_args(
        &dir,
        &["pendulum", "--preset", "a3c", "--max-steps", "2000"],
    );
    assert!(a2c(&args).status.success());
    // A3C writes weights but no resume point.
    assert!(!dir.join(run::resume::RESUME_FILE).exists());
}

/// Pendulum whose reward becomes NaN at a given step of the run.
struct PoisonedPendulum {
    inner: TimeLimit<Pendulum>,
    steps: usize,
    poison_at: usize,
}

impl Env for PoisonedPendulum {
    fn id(&self) -> &str {
        "PoisonedPendulum"
    }
    fn observation_space(&self) -> BoxSpace {
        self.inner.observation_space()
    }
    fn action_space(&self) -> BoxSpace {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: Option<u64>) -> Vec<f64> {
        self.inner.reset(seed)
    }
    fn step(&mut self, action: &[f64]) -> Step {
        self.steps += 1;
        let mut step = self.inner.step(action);
        if self.steps >= self.poison_at {
            step.reward = f64::NAN;
        }
        step
    }
    fn snapshot(&self) -> Option<serde_json::Value> {
        self.inner.snapshot()
    }
}

#[test]
fn a_nan_stops_training_naming_the_step_and_keeps_the_last_checkpoint() {
    let config = Config::preset("book")
        .unwrap()
        .apply_override("checkpoint_every_steps=400")
        .unwrap();
    let make_env = || PoisonedPendulum {
        inner: TimeLimit::new(Pendulum::new(PendulumSettings::default()), 200),
        steps: 0,
        poison_at: 1_000,
    };
    let model = run::new_model(&make_env(), &config).unwrap();
    let tmp = tempfile::tempdir().unwrap();
    let mut saved_steps = vec![];
    let mut saver = |s: &drive::Snapshot<'_>| -> a2c::Result<()> {
        saved_steps.push(s.steps);
        run::resume::save(
            &tmp.path().join("resume.safetensors"),
            s.model,
            s.resume.as_ref().unwrap(),
        )
    };
    let result = drive::BookRun::new(make_env, model, &config).run(&mut |_| Ok(()), &mut saver);
    let err = result.expect_err("training must stop");
    let text = err.to_string();
    match err {
        a2c::Error::NonFinite {
            step,
            quantity,
            last_checkpoint_step,
            ..
        } => {
            // The poisoned transition is used once the replay draws it: at step 1000 or later.
            assert!(step >= 1000, "{text}");
            assert!(quantity.contains("critic loss"), "{text}");
            let last = last_checkpoint_step.unwrap();
            assert_eq!(saved_steps.last(), Some(&last));
            assert!(
                last < step && last % 400 == 0 && step - last <= 600,
                "{text}"
            );
            assert!(
                text.contains(&format!("step {step}")) && text.contains(&format!("step {last}"))
            );
        }
        other => panic!("expected a non-finite error, got {other}"),
    }
    // The checkpoint written before the NaN is intact and holds finite weights.
    let (weights, state) = run::resume::load(&tmp.path().join("resume.safetensors")).unwrap();
    assert_eq!(Some(&state.steps), saved_steps.last());
    for (name, t) in weights {
        let values: Vec<f32> = t.flatten_all().unwrap().to_vec1().unwrap();
        assert!(values.iter().all(|v| v.is_finite()), "{name}");
    }
}

/// Four Pendulum seeds of 8,192 steps each, evaluated every 2,048 steps, with a checkpoint
/// every 1,024.
const PENDULUM_SEEDS: [&str; 13] = [
    "pendulum",
    "--preset",
    "a2c",
    "--seeds",
    "0-3",
    "--max-steps",
    "8192",
    "--set",
    "eval_every_steps=2048",
    "--set",
    "eval_episodes=5",
    "--set",
    "checkpoint_every_steps=1024",
];

/// `seeds.csv` without its `wall_seconds` column, the one that differs between identical
/// runs.
fn seeds_csv_without_wall_time(root: &Path) -> Vec<String> {
    let csv = std::fs::read_to_string(root.join("seeds.csv")).unwrap();
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let wall = header.iter().position(|&h| h == "wall_seconds").unwrap();
    csv.lines()
        .map(|line| {
            let mut fields: Vec<&str> = line.split(',').collect();
            fields.remove(wall);
            fields.join(",")
        })
        .collect()
}

/// The `--seeds` folder `cut` holds what the uninterrupted `full` does: every seed's scores
/// and weights, and the summary.
fn assert_same_seeds(full: &Path, cut: &Path, seeds: &[u64]) {
    for seed in seeds {
        let (a, b) = (
            full.join(format!("seed{seed}")),
            cut.join(format!("seed{seed}")),
        );
        assert_eq!(
            scores_without_wall_time(&a),
            scores_without_wall_time(&b),
            "seed {seed}"
        );
        let weights = |d: &Path| weights_without_run_id(d, "checkpoint.safetensors");
        assert_eq!(weights(&a), weights(&b), "seed {seed}");
    }
    assert_eq!(
        seeds_csv_without_wall_time(full),
        seeds_csv_without_wall_time(cut)
    );
    for file in ["seeds.md", "seeds.png"] {
        assert!(cut.join(file).is_file(), "{file}");
    }
}

#[test]
fn a_killed_seeds_folder_resumes_to_the_uninterrupted_result() {
    let tmp = tempfile::tempdir().unwrap();
    let full = tmp.path().join("full");
    let out = a2c(&train_args(&full, &PENDULUM_SEEDS));
    assert!(out.status.success(), "{}", text(&out.stderr));

    // Killed soon after seed 2's first checkpoint: on two cores seeds 0 and 1 are finished
    // (or being scored), seed 2 is half-way and seed 3 just started, if it has.
    let cut = tmp.path().join("cut");
    let mut child = Command::new(env!("CARGO_BIN_EXE_a2c"))
        .args(train_args(&cut, &PENDULUM_SEEDS))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !cut.join("seed2").join(run::resume::RESUME_FILE).exists() {
        assert!(child.try_wait().unwrap().is_none(), "ended before seed 2");
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "seed 2 never started"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    std::thread::sleep(Duration::from_millis(100));
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(!cut.join("seeds.csv").exists(), "the summary was written");

    let out = a2c(&["resume", cut.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_same_seeds(&full, &cut, &[0, 1, 2, 3]);
    // Once summarised, there is nothing left to do.
    let again = a2c(&["resume", cut.to_str().unwrap()]);
    assert!(again.status.success(), "{}", text(&again.stderr));
    assert!(
        text(&again.stdout).contains("every seed of this --seeds folder is finished"),
        "{}",
        text(&again.stdout)
    );
    // A seeds folder's seeds keep the limits of their command.
    let limited = a2c(&["resume", cut.to_str().unwrap(), "--max-steps", "9000"]);
    assert_eq!(limited.status.code(), Some(2));
    assert!(
        text(&limited.stderr).contains("--max-steps: "),
        "{}",
        text(&limited.stderr)
    );
}

#[test]
fn a_trading_seeds_folder_resumes_its_unscored_and_unstarted_seeds() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |dir: &Path| {
        let mut args = vec!["train", "trade", "--preset", "a2c", "--seeds", "0-2"];
        args.extend([
            "--universe",
            "3",
            "--max-steps",
            "128",
            "--set",
            "max_episode_steps=16",
            "--set",
            "lstm_units=[6, 5]",
            "--set",
            "actor_hidden_units=7",
            "--set",
            "critic_hidden_units=4",
            "--to",
            "2006-06-30",
            "--out",
            dir.to_str().unwrap(),
        ]);
        let out = a2c(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
    };
    let (full, cut) = (tmp.path().join("full"), tmp.path().join("cut"));
    run(&full);
    run(&cut);
    // As a command stopped while it backtested seed 1 and before seed 2 started leaves it.
    for file in ["seeds.csv", "seeds.md", "seeds.png", "seed1/seed.json"] {
        std::fs::remove_file(cut.join(file)).unwrap();
    }
    std::fs::remove_dir_all(cut.join("seed2")).unwrap();
    let out = a2c(&["resume", cut.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_same_seeds(&full, &cut, &[0, 1, 2]);
}

/// Run folders written before configs named their game (their `config.toml`, checkpoint and
/// resume file hold every key of both games, and no `game`; `tests/data/legacy/`, written by
/// `a2c train pendulum --preset a2c --set max_steps=512 --set 'hidden_layers=[8]'` and `a2c
/// train trade --preset a2c --universe 3 --from 2015-01-01 --to 2015-12-31 --set
/// max_steps=64` with a small LSTM) are evaluated, backtested and resumed as they were, and
/// the resumed folder's config names its game and holds only its keys.
#[test]
fn run_folders_of_the_flat_config_of_earlier_versions_still_evaluate_backtest_and_resume() {
    let legacy = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/legacy");
    let tmp = tempfile::tempdir().unwrap();
    for (name, other_key, steps) in [
        ("pendulum", "data_from", "1024"),
        ("trade", "pendulum_g", "128"),
    ] {
        let dir = tmp.path().join(name);
        std::fs::create_dir(&dir).unwrap();
        for file in std::fs::read_dir(legacy.join(name)).unwrap() {
            let file = file.unwrap().path();
            std::fs::copy(&file, dir.join(file.file_name().unwrap())).unwrap();
        }
        let before = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        assert!(
            before.contains(other_key) && !before.contains("game ="),
            "{before}"
        );
        let folder = dir.to_str().unwrap();
        let used = match name {
            "pendulum" => a2c(&["eval", folder, "--episodes", "2"]),
            _ => a2c(&[
                "backtest",
                folder,
                "--from",
                "2016-01-01",
                "--to",
                "2016-12-31",
            ]),
        };
        assert!(used.status.success(), "{}", text(&used.stderr));
        let resumed = a2c(&["resume", folder, "--max-steps", steps]);
        assert!(resumed.status.success(), "{}", text(&resumed.stderr));
        let after = std::fs::read_to_string(dir.join("config.toml")).unwrap();
        let game = match name {
            "pendulum" => "game = \"control\"",
            _ => "game = \"trading\"",
        };
        assert!(
            after.contains(game) && !after.contains(other_key),
            "{after}"
        );
        let config: Config = toml::from_str(&after).unwrap();
        assert_eq!(config.run.max_steps.to_string(), steps);
    }
}
