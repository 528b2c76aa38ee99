//! The command line end to end: a short training run and everything that reads its folder,
//! `replay` against hand-computed steps, reproducibility, and bad input of every kind.

use crate::common::{a2c, scores_without_wall_time, text, weights_without_run_id};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn stdout(o: &Output) -> String {
    text(&o.stdout)
}

fn stderr(o: &Output) -> String {
    text(&o.stderr)
}

/// Asserts the command failed as bad input: status 2, one line on stderr mentioning `needle`,
/// and no panic.
fn assert_bad_input(o: &Output, needle: &str) {
    let err = stderr(o);
    assert_eq!(o.status.code(), Some(2), "stderr: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert_eq!(
        err.trim_end().lines().count(),
        1,
        "one line expected: {err}"
    );
    assert!(err.contains(needle), "expected `{needle}` in: {err}");
}

/// A three-episode book run, trained once for all tests.
fn trained_run() -> &'static Path {
    static RUN: OnceLock<(tempfile::TempDir, PathBuf)> = OnceLock::new();
    let (_, dir) = RUN.get_or_init(|| {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("run");
        let out = a2c(&[
            "train",
            "pendulum",
            "--episodes",
            "3",
            "--seed",
            "7",
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        (tmp, dir)
    });
    dir
}

#[test]
fn train_writes_a_complete_run_folder() {
    let dir = trained_run();
    for file in [
        "config.toml",
        "scores.csv",
        "checkpoint.safetensors",
        "checkpoint.json",
        "learning_curve.png",
    ] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let scores = std::fs::read_to_string(dir.join("scores.csv")).unwrap();
    let lines: Vec<&str> = scores.lines().collect();
    assert_eq!(lines[0], "episode,steps,score,rolling_mean,wall_seconds");
    assert_eq!(lines.len(), 4);
    let steps: Vec<&str> = lines[1..]
        .iter()
        .map(|l| l.split(',').nth(1).unwrap())
        .collect();
    assert_eq!(steps, ["200", "400", "600"]);
    // The rolling mean of the first episode is its score.
    let first: Vec<&str> = lines[1].split(',').collect();
    assert_eq!(first[2], first[3]);
    let config = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(config.contains("seed = 7") && config.contains("max_episodes = 3"));
    // No temporary file is left behind; the hidden files left are the folder's lock and the
    // list of the files a2c wrote.
    let mut hidden: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.starts_with('.'))
        .collect();
    hidden.sort();
    assert_eq!(hidden, [".a2c-files.json", ".a2c.lock"]);
}

#[test]
fn train_reads_a_config_file_and_reports_where_it_wrote() {
    let tmp = tempfile::tempdir().unwrap();
    let cfg = tmp.path().join("my.toml");
    std::fs::write(&cfg, "max_episodes = 1\nlog_density = \"exact\"\n").unwrap();
    let dir = tmp.path().join("run");
    let out = a2c(&[
        "train",
        "pendulum",
        "--config",
        cfg.to_str().unwrap(),
        "--set",
        "time_limit_is_terminal=false",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    assert!(text.contains("Total params: 182") && text.contains(dir.to_str().unwrap()));
    let written = std::fs::read_to_string(dir.join("config.toml")).unwrap();
    assert!(
        written.contains("log_density = \"exact\"")
            && written.contains("time_limit_is_terminal = false")
    );
}

#[test]
fn the_help_names_every_learner() {
    let out = a2c(&["--help"]);
    assert!(out.status.success(), "{}", stderr(&out));
    let help = stdout(&out);
    let summary = help.lines().next().unwrap();
    for learner in ["A2C", "A3C", "PPO"] {
        assert!(
            summary.contains(learner),
            "{learner} missing from: {summary}"
        );
    }
}

#[test]
fn scaled_scores_are_also_printed_in_pendulums_units_and_unscaled_ones_alone() {
    let tmp = tempfile::tempdir().unwrap();
    let train = |name: &str, args: &[&str]| {
        let dir = tmp.path().join(name);
        let mut all = vec!["train", "pendulum", "--out", dir.to_str().unwrap()];
        all.extend_from_slice(args);
        let out = a2c(&all);
        assert!(out.status.success(), "{}", stderr(&out));
        (dir, stdout(&out))
    };
    // The book preset scales rewards by 0.1: its scores are a tenth of Pendulum's returns.
    let (dir, text) = train("book", &["--episodes", "2"]);
    let scores = std::fs::read_to_string(dir.join("scores.csv")).unwrap();
    let last: Vec<f64> = scores
        .lines()
        .last()
        .unwrap()
        .split(',')
        .collect::<Vec<_>>()[2..4]
        .iter()
        .map(|v| v.parse().unwrap())
        .collect();
    let (score, mean) = (last[0], last[1]);
    let line = format!(
        "last episode 2: score {score:.2}, rolling mean {mean:.2} (x0.1 reward scale; {:.1} and \
         {:.1} in Pendulum's units)",
        score / 0.1,
        mean / 0.1
    );
    assert!(text.contains(&line), "expected `{line}` in:\n{text}");
    // The a2c preset's rewards are unscaled: its scores are returns, said once.
    let (_, text) = train(
        "a2c",
        &[
            "--preset",
            "a2c",
            "--max-steps",
            "4096",
            "--set",
            "eval_every_steps=0",
        ],
    );
    assert!(
        text.contains("last episode") && !text.contains("reward scale"),
        "{text}"
    );
}

#[test]
fn same_seed_gives_identical_results_and_another_seed_differs() {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str, seed: &str| {
        let dir = tmp.path().join(name);
        let out = a2c(&[
            "train",
            "pendulum",
            "--episodes",
            "2",
            "--seed",
            seed,
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(out.status.success(), "{}", stderr(&out));
        dir
    };
    let (a, b, c) = (run("a", "3"), run("b", "3"), run("c", "4"));
    assert_eq!(scores_without_wall_time(&a), scores_without_wall_time(&b));
    let weights = |d: &Path| weights_without_run_id(d, "checkpoint.safetensors");
    assert_eq!(weights(&a), weights(&b));
    assert_ne!(scores_without_wall_time(&a), scores_without_wall_time(&c));
    assert_ne!(weights(&a), weights(&c));
}

#[test]
fn eval_prints_json_and_is_deterministic_by_default() {
    let dir = trained_run();
    let run = |extra: &[&str]| {
        let mut args = vec!["eval", dir.to_str().unwrap(), "--episodes", "3", "--json"];
        args.extend_from_slice(extra);
        let out = a2c(&args);
        assert!(out.status.success(), "{}", stderr(&out));
        serde_json::from_str::<serde_json::Value>(&stdout(&out)).unwrap()
    };
    let first = run(&[]);
    assert_eq!(first["episodes"], 3);
    assert!(first["mean_return"].as_f64().unwrap() < 0.0);
    assert!(first["std_return"].as_f64().unwrap() >= 0.0);
    assert_eq!(first, run(&[]));
    let weights = dir.join("checkpoint.safetensors");
    let via_weights = a2c(&[
        "eval",
        weights.to_str().unwrap(),
        "--episodes",
        "3",
        "--json",
    ]);
    assert_eq!(
        serde_json::from_str::<serde_json::Value>(&stdout(&via_weights)).unwrap(),
        first
    );
    assert_ne!(first, run(&["--stochastic"]));
}

#[test]
fn render_writes_a_gif_from_a_checkpoint_and_from_a_random_policy() {
    let dir = trained_run();
    let tmp = tempfile::tempdir().unwrap();
    let gif = tmp.path().join("p.gif");
    let out = a2c(&[
        "render",
        dir.to_str().unwrap(),
        "--out",
        gif.to_str().unwrap(),
        "--steps",
        "10",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert_eq!(&std::fs::read(&gif).unwrap()[..6], b"GIF89a");
    let random = tmp.path().join("r.gif");
    let out = a2c(&[
        "render",
        "--random",
        "--out",
        random.to_str().unwrap(),
        "--steps",
        "5",
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    assert!(random.is_file());
}

#[test]
fn replay_prints_hand_computed_steps_in_full_precision() {
    let tmp = tempfile::tempdir().unwrap();
    let actions = tmp.path().join("actions.txt");
    std::fs::write(&actions, "1.5\n\n3.0\n").unwrap();
    let out = a2c(&[
        "replay",
        "pendulum",
        "--init-state",
        "-4.0,0.5",
        "--actions",
        actions.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    let text = stdout(&out);
    let rows: Vec<Vec<String>> = text
        .lines()
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(
        rows[0].join(","),
        "step,action,cos_theta,sin_theta,theta_dot,reward,terminated,truncated"
    );
    assert_eq!(rows.len(), 3);
    // Step 1 by hand, from theta = -4, theta_dot = 0.5, u = 1.5.
    let thdot: f64 = 0.5 + (15.0 * (-4.0f64).sin() + 3.0 * 1.5) * 0.05;
    let theta = -4.0 + thdot * 0.05;
    let wrapped = -4.0 + 2.0 * std::f64::consts::PI;
    let reward = -(wrapped * wrapped + 0.1 * 0.25 + 0.001 * 2.25);
    let parse = |s: &str| s.parse::<f64>().unwrap();
    assert_eq!(parse(&rows[1][2]), theta.cos());
    assert_eq!(parse(&rows[1][3]), theta.sin());
    assert_eq!(parse(&rows[1][4]), thdot);
    assert!((parse(&rows[1][5]) - reward).abs() < 1e-12);
    assert_eq!(&rows[1][6..], ["false", "false"]);
    // The second action, 3.0, is clipped to 2 in the cost: 0.001 * 4.
    assert_eq!(rows[2][1], "3");
}

#[test]
fn bad_arguments_and_files_give_one_line_and_status_2() {
    let tmp = tempfile::tempdir().unwrap();
    let actions = tmp.path().join("actions.txt");
    std::fs::write(&actions, "0.5\nfast\n").unwrap();
    let a = actions.to_str().unwrap();
    assert_bad_input(
        &a2c(&["replay", "pendulum", "--init-state", "1,2", "--actions", a]),
        "line 2",
    );
    assert_bad_input(
        &a2c(&["replay", "pendulum", "--init-state", "1", "--actions", a]),
        "THETA,THETA_DOT",
    );
    assert_bad_input(
        &a2c(&[
            "replay",
            "pendulum",
            "--init-state",
            "1,2",
            "--actions",
            "/nonexistent",
        ]),
        "/nonexistent",
    );
    assert_bad_input(
        &a2c(&["train", "pendulum", "--set", "gamma=2", "--episodes", "1"]),
        "gamma",
    );
    assert_bad_input(
        &a2c(&["train", "pendulum", "--set", "gama=0.5"]),
        "did you mean `gamma`",
    );
    assert_bad_input(
        &a2c(&["train", "pendulum", "--preset", "nope"]),
        "unknown preset",
    );
    let cfg = tmp.path().join("bad.toml");
    std::fs::write(&cfg, "seed = 1\nactor_lr = -1\n").unwrap();
    assert_bad_input(
        &a2c(&["train", "pendulum", "--config", cfg.to_str().unwrap()]),
        "bad.toml, line 2",
    );
    assert_bad_input(
        &a2c(&["eval", tmp.path().to_str().unwrap()]),
        "checkpoint.json",
    );
    assert_bad_input(
        &a2c(&["eval", trained_run().to_str().unwrap(), "--episodes", "0"]),
        "--episodes",
    );
    // clap's own errors also exit with 2.
    assert_eq!(a2c(&["train", "cartpole"]).status.code(), Some(2));
    let occupied = a2c(&[
        "train",
        "pendulum",
        "--episodes",
        "1",
        "--out",
        trained_run().to_str().unwrap(),
    ]);
    assert_bad_input(&occupied, "holds another run");
}

/// Copies the trained run into a fresh folder, lets `damage` change it, and returns the
/// outcome of `eval` on it.
fn eval_damaged(damage: impl FnOnce(&Path)) -> Output {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("copy");
    std::fs::create_dir(&dir).unwrap();
    for entry in std::fs::read_dir(trained_run()).unwrap() {
        let entry = entry.unwrap();
        // The files; not the tb/ folder, which eval does not read.
        if entry.path().is_file() {
            std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
        }
    }
    damage(&dir);
    a2c(&["eval", dir.to_str().unwrap(), "--episodes", "1"])
}

fn edit_json(dir: &Path, edit: impl FnOnce(&mut serde_json::Value)) {
    let path = dir.join("checkpoint.json");
    let mut meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    edit(&mut meta);
    std::fs::write(&path, serde_json::to_vec(&meta).unwrap()).unwrap();
}

#[test]
fn corrupt_truncated_or_mismatched_checkpoints_are_refused_clearly() {
    let truncated = eval_damaged(|d| {
        let w = d.join("checkpoint.safetensors");
        let bytes = std::fs::read(&w).unwrap();
        std::fs::write(&w, &bytes[..bytes.len() / 2]).unwrap();
    });
    assert_bad_input(
        &truncated,
        "checkpoint.safetensors: not a valid safetensors file",
    );
    let garbage =
        eval_damaged(|d| std::fs::write(d.join("checkpoint.safetensors"), b"hello").unwrap());
    assert_bad_input(&garbage, "not a valid safetensors file");
    let missing = eval_damaged(|d| std::fs::remove_file(d.join("checkpoint.safetensors")).unwrap());
    assert_bad_input(&missing, "cannot read the weights");
    let version = eval_damaged(|d| edit_json(d, |m| m["format_version"] = 99.into()));
    assert_bad_input(&version, "format version 99");
    let shapes = eval_damaged(|d| {
        edit_json(d, |m| {
            m["config"]["hidden_layers"] = serde_json::json!([31])
        })
    });
    assert_bad_input(
        &shapes,
        "shape [3, 30], but the metadata's network needs [3, 31]",
    );
    let sizes = eval_damaged(|d| edit_json(d, |m| m["observation_size"] = 4.into()));
    assert_bad_input(&sizes, "observation/action sizes");
    // The setting that differs, by its config key, with its two values.
    let gravity = eval_damaged(|d| edit_json(d, |m| m["env"]["settings"]["g"] = 9.8.into()));
    assert_bad_input(
        &gravity,
        "checkpoint.json: its environment differs from its config's (pendulum_g: 9.8 in the checkpoint, 10 in its config)",
    );
    let bad_config = eval_damaged(|d| edit_json(d, |m| m["config"]["gamma"] = 7.into()));
    assert_bad_input(&bad_config, "gamma");
    let not_json = eval_damaged(|d| std::fs::write(d.join("checkpoint.json"), b"{").unwrap());
    assert_bad_input(&not_json, "not a valid checkpoint metadata file");
    let nan = eval_damaged(|d| {
        // Overwrite the first weight of the file's data section with a NaN (f32, little endian).
        let w = d.join("checkpoint.safetensors");
        let mut bytes = std::fs::read(&w).unwrap();
        let header = u64::from_le_bytes(bytes[..8].try_into().unwrap()) as usize;
        bytes[8 + header..8 + header + 4].copy_from_slice(&f32::NAN.to_le_bytes());
        std::fs::write(&w, bytes).unwrap();
    });
    assert_bad_input(&nan, "non-finite");
}

/// Trains in a fresh folder with `RAYON_NUM_THREADS=threads` and returns the folder.
fn train_with_threads(root: &Path, name: &str, threads: &str, args: &[&str]) -> PathBuf {
    let dir = root.join(name);
    let out = Command::new(env!("CARGO_BIN_EXE_a2c"))
        .env("RAYON_NUM_THREADS", threads)
        .args(["train", "pendulum"])
        .args(args)
        .args(["--out", dir.to_str().unwrap()])
        .output()
        .unwrap();
    assert!(out.status.success(), "{}", stderr(&out));
    dir
}

#[test]
fn book_a2c_and_ppo_runs_are_bit_identical_whatever_the_thread_count() {
    let tmp = tempfile::tempdir().unwrap();
    let cases: [(&str, &[&str]); 3] = [
        ("book", &["--preset", "book", "--episodes", "2"]),
        (
            "ppo",
            &[
                "--preset",
                "ppo",
                "--max-steps",
                "2048",
                "--set",
                "n_steps=256",
                "--set",
                "ppo_epochs=2",
            ],
        ),
        (
            "a2c",
            &[
                "--preset",
                "a2c",
                "--max-steps",
                "3000",
                "--set",
                "eval_every_steps=1000",
            ],
        ),
    ];
    for (name, args) in cases {
        let one = train_with_threads(tmp.path(), &format!("{name}-1"), "1", args);
        let two = train_with_threads(tmp.path(), &format!("{name}-2"), "2", args);
        assert_eq!(
            scores_without_wall_time(&one),
            scores_without_wall_time(&two),
            "{name}"
        );
        let weights = |d: &Path| weights_without_run_id(d, "checkpoint.safetensors");
        assert_eq!(weights(&one), weights(&two), "{name}");
        if name == "a2c" {
            let evals = |d: &Path| {
                let text = std::fs::read_to_string(d.join("evals.csv")).unwrap();
                text.lines()
                    .map(|l| l.rsplit_once(',').unwrap().0.to_string())
                    .collect::<Vec<_>>()
            };
            assert_eq!(evals(&one).len(), 4);
            assert_eq!(evals(&one), evals(&two));
        }
    }
}

#[test]
fn observation_statistics_are_saved_with_the_model_and_used_by_eval() {
    let tmp = tempfile::tempdir().unwrap();
    let args = [
        "--preset",
        "a2c",
        "--max-steps",
        "2000",
        "--set",
        "normalize_observations=true",
    ];
    let dir = train_with_threads(tmp.path(), "norm", "1", &args);
    let weights = std::fs::read(dir.join("checkpoint.safetensors")).unwrap();
    let header_len = u64::from_le_bytes(weights[..8].try_into().unwrap()) as usize;
    let header = String::from_utf8_lossy(&weights[8..8 + header_len]).into_owned();
    assert!(header.contains("observation_normalizer.mean"), "{header}");
    let out = a2c(&["eval", dir.to_str().unwrap(), "--episodes", "2", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
    // Without its statistics the checkpoint is refused.
    std::fs::write(dir.join("checkpoint.json"), {
        let mut meta: serde_json::Value =
            serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
        meta["config"]["normalize_observations"] = false.into();
        serde_json::to_vec(&meta).unwrap()
    })
    .unwrap();
    assert_bad_input(
        &a2c(&["eval", dir.to_str().unwrap()]),
        "unexpected tensor `observation_normalizer",
    );
}

#[test]
fn a3c_trains_with_two_workers_and_stops_at_the_step_limit() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = train_with_threads(
        tmp.path(),
        "a3c",
        "1",
        &["--preset", "a3c", "--max-steps", "4000"],
    );
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
    let steps = meta["progress"]["steps"].as_u64().unwrap();
    // Each update adds n_envs * n_steps = 64 steps; a worker may finish the update it started.
    assert!((4000..4000 + 2 * 128).contains(&steps), "{steps}");
    let out = a2c(&["eval", dir.to_str().unwrap(), "--episodes", "2", "--json"]);
    assert!(out.status.success(), "{}", stderr(&out));
}

#[test]
fn many_seeds_write_one_folder_each_and_a_summary_that_eval_confirms() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("seeds");
    let out = a2c(&[
        "train",
        "pendulum",
        "--preset",
        "a2c",
        "--seeds",
        "3,5",
        "--max-steps",
        "4096",
        "--set",
        "eval_every_steps=2048",
        "--set",
        "eval_episodes=5",
        "--out",
        root.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", stderr(&out));
    for file in ["seeds.csv", "seeds.md", "seeds.png", "seed3", "seed5"] {
        assert!(root.join(file).exists(), "{file}");
    }
    let csv = std::fs::read_to_string(root.join("seeds.csv")).unwrap();
    let rows: Vec<Vec<&str>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect())
        .collect();
    assert_eq!(rows.len(), 2);
    assert_eq!((rows[0][0], rows[1][0]), ("3", "5"));
    // The summary's figure for seed 5 is what `a2c eval` says of its folder.
    let eval = a2c(&["eval", root.join("seed5").to_str().unwrap(), "--json"]);
    assert!(eval.status.success(), "{}", stderr(&eval));
    let eval: serde_json::Value = serde_json::from_str(&stdout(&eval)).unwrap();
    let summarised: f64 = rows[1][4].parse().unwrap();
    assert_eq!(eval["mean_return"].as_f64().unwrap(), summarised);
    assert!(stdout(&out).contains("worst seed"), "{}", stdout(&out));
}

#[test]
fn every_failed_seed_is_reported_and_counted_in_the_exit_status() {
    // Files where seeds 0 to 6 must make their folders (in the folder of an earlier
    // --seeds run, so that --overwrite takes it, and keeps files a2c did not write): those
    // seeds fail, seed 7 trains.
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("seeds");
    let earlier = a2c(&[
        "train",
        "pendulum",
        "--preset",
        "a2c",
        "--seeds",
        "9",
        "--max-steps",
        "64",
        "--out",
        root.to_str().unwrap(),
    ]);
    assert!(earlier.status.success(), "{}", stderr(&earlier));
    for seed in 0..7 {
        std::fs::write(root.join(format!("seed{seed}")), "not a folder").unwrap();
    }
    let out = a2c(&[
        "train",
        "pendulum",
        "--preset",
        "a2c",
        "--seeds",
        "0-7",
        "--max-steps",
        "64",
        "--out",
        root.to_str().unwrap(),
        "--overwrite",
    ]);
    let err = stderr(&out);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let seed0 = root.join("seed0");
    assert!(
        err.contains(&format!(
            "seed 0 failed: {}: is a file, where the run folder of seed 0 must go; move it away or choose another --out\n",
            seed0.display()
        )),
        "{err}"
    );
    // Five failures in full, then a count; the last line counts them all.
    assert_eq!(err.matches(" failed: ").count(), 5, "{err}");
    assert!(
        err.contains("... and 2 more seeds failed (seeds 5-6)\n"),
        "{err}"
    );
    assert!(
        err.trim_end().ends_with(&format!(
            "error: {}: 7 of the 8 seeds failed (the first 5 errors are above)",
            root.display()
        )),
        "{err}"
    );
    // The seed that trained is summarised.
    let csv = std::fs::read_to_string(root.join("seeds.csv")).unwrap();
    assert_eq!(csv.lines().count(), 2, "{csv}");
    assert!(csv.lines().nth(1).unwrap().starts_with("7,"), "{csv}");
}

#[test]
fn the_first_ctrl_c_ends_a_long_eval_at_once() {
    let dir = trained_run();
    let mut child = Command::new(env!("CARGO_BIN_EXE_a2c"))
        .args(["eval", dir.to_str().unwrap(), "--episodes", "1000000"])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    let sent = std::time::Instant::now();
    Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    // Nothing is training, so nothing waits for a checkpoint.
    assert_eq!(child.wait().unwrap().code(), Some(130));
    assert!(sent.elapsed() < std::time::Duration::from_secs(5));
}

#[test]
fn backtest_outputs_are_checked_before_the_work() {
    for (args, needle) in [
        (
            ["--plot", "equity.jpg"],
            "--plot equity.jpg: expected a file name ending in .png",
        ),
        (
            ["--daily", "no-such-folder/d.csv"],
            "the folder no-such-folder does not exist",
        ),
        (["--plot", "."], "ending in .png"),
    ] {
        let mut line = vec!["backtest", "equal-weight"];
        line.extend(args);
        assert_bad_input(&a2c(&line), needle);
    }
}

#[test]
fn argument_errors_suggest_what_was_meant_and_say_what_is_accepted() {
    let tmp = tempfile::tempdir().unwrap();
    let out = |name: &str| tmp.path().join(name).to_str().unwrap().to_string();
    for (args, needle) in [
        (
            vec!["train", "pendullum"],
            "(did you mean 'pendulum'? values: pendulum, trade)",
        ),
        (vec!["trian"], "(did you mean 'train'?"),
        (
            vec!["train", "pendulum", "--episode", "3"],
            "did you mean '--episodes'?",
        ),
        (
            vec!["train", "pendulum", "--preset", "a2cc"],
            "did you mean `a2c`?",
        ),
        (
            vec!["train", "pendulum", "--preset", "trade-a2c"],
            "is the trading game's (`a2c train trade --preset a2c`)",
        ),
        (
            vec!["train", "trade", "--preset", "ppo-mujoco"],
            "is Pendulum's only",
        ),
        (
            vec!["train", "pendulum", "--set", "cost_bps=10"],
            "`cost_bps` is the trading game's setting",
        ),
        (
            vec!["train", "trade", "--set", "pendulum_g=3"],
            "`pendulum_g` is Pendulum's setting",
        ),
        (
            vec!["train", "pendulum", "--seed", "-1"],
            "expected a whole number from 0 to",
        ),
        (vec!["train", "pendulum", "--episodes", "-2"], "from 1 to"),
        (
            vec!["train", "pendulum", "--seeds", "-1"],
            "'--seeds <SEEDS>': `-1`: seeds are whole numbers from 0 to 9223372036854775807 (2^63-1), given as `3`, `0-4` or `0,2,5`",
        ),
        (
            vec!["resume", "runs/x", "--max-steps", "0"],
            "'--max-steps <N>': expected the new total of environment steps, a whole number from 1 to",
        ),
        (
            vec!["resume", "runs/x", "--episodes", "0"],
            "'--episodes <N>': expected a whole number from 1 to",
        ),
        (
            vec!["backtest", "equal-weight", "--from", "2030-01-01"],
            "error: --from 2030-01-01: the bundled data ends on 2022-12-28",
        ),
        (
            vec!["backtest", "equal-weight", "--from", "1980-01-01", "--to", "1985-06-30"],
            "error: --to 1985-06-30: the bundled data starts on 1990-01-02",
        ),
        (
            vec!["train", "trade", "--from", "2030-01-01"],
            "error: --from (data_from) 2030-01-01: the bundled data ends on 2022-12-28",
        ),
        (
            vec!["train", "trade", "--target", "10"],
            "error: --target 10 (target_eval_return): the trading game has no target score (its evaluation return is a sum of rewards in the reward's own units); a trading run stops at --max-steps or --episodes and is judged by `a2c backtest`, so leave the target out",
        ),
        (
            vec!["train", "trade", "--set", "target_eval_return=10"],
            "`target_eval_return` is Pendulum's setting (`a2c train pendulum`); it means nothing for the trading game",
        ),
        (vec!["replay", "trade"], "(values: pendulum)"),
        (vec!["backtest"], "not provided: <POLICY>"),
    ] {
        assert_bad_input(&a2c(&args), needle);
    }
    // A trading config file with a target names the file and the key.
    let target = tmp.path().join("target.toml");
    std::fs::write(&target, "target_eval_return = 10.0\n").unwrap();
    let file = target.to_str().unwrap();
    assert_bad_input(
        &a2c(&["train", "trade", "--config", file]),
        &format!(
            "error: {file}, line 1: `target_eval_return` is Pendulum's setting (`a2c train \
             pendulum`); it means nothing for the trading game"
        ),
    );
    // Presets in any case.
    let upper = a2c(&[
        "train",
        "pendulum",
        "--preset",
        "A2C",
        "--max-steps",
        "64",
        "--out",
        &out("a"),
    ]);
    assert!(upper.status.success(), "{}", stderr(&upper));
    assert!(std::fs::read_to_string(tmp.path().join("a/config.toml"))
        .unwrap()
        .contains("algorithm = \"a2c\""));
}
