//! The trading agent end to end through the binary: `a2c train trade` writes a run folder that
//! `a2c backtest` judges, the same seed gives the same run, and bad input is explained.

use crate::common::{a2c, scores_without_wall_time, text, weights_without_run_id};
use std::path::Path;

/// A small network and a short period keep the runs to seconds; the code paths are the
/// book's.
const SMALL: [&str; 8] = [
    "--set",
    "lstm_units=[6, 5]",
    "--set",
    "actor_hidden_units=7",
    "--set",
    "critic_hidden_units=4",
    "--to",
    "2006-06-30",
];

fn train(preset: &str, dir: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec![
        "train",
        "trade",
        "--preset",
        preset,
        "--out",
        dir.to_str().unwrap(),
    ];
    args.extend(SMALL);
    args.extend(extra);
    a2c(&args)
}

#[test]
fn a_book_run_writes_its_folder_and_is_backtested_out_of_sample() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let out = train("book", &dir, &["--max-steps", "40", "--universe", "5"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(stdout.contains("shared trunk"), "{stdout}");
    assert!(stdout.contains("40 steps"), "{stdout}");
    // The backtest it suggests starts after its training dates (SMALL's `--to 2006-06-30`).
    assert!(
        stdout.contains(&format!(
            "backtest it out of sample, on the dates after training: `a2c backtest {} --from 2006-07-01 --cost-bps 10`",
            dir.display()
        )),
        "{stdout}"
    );
    for file in [
        "config.toml",
        "scores.csv",
        "checkpoint.json",
        "checkpoint.safetensors",
        "learning_curve.png",
    ] {
        assert!(dir.join(file).is_file(), "{file} missing");
    }
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
    assert_eq!(meta["format"], "a2c-trade-checkpoint");
    assert_eq!(meta["tickers"].as_array().unwrap().len(), 5);
    assert_eq!(meta["progress"]["steps"], 40);

    // Out of sample: no warning; the agent's row comes first, with the baselines after it.
    let dir_arg = dir.to_str().unwrap();
    let out = a2c(&[
        "backtest",
        dir_arg,
        "--from",
        "2007-01-01",
        "--to",
        "2007-12-31",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["results"][0]["policy"], "agent-book");
    assert_eq!(report["results"][0]["stocks"], 5);
    assert_eq!(report["results"][1]["policy"], "equal-weight");
    let notes: Vec<&str> = report["notes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| n.as_str().unwrap())
        .collect();
    assert!(notes[0].starts_with("agent: "), "{notes:?}");
    assert!(
        notes[1].contains("5 stocks drawn at random from 20"),
        "{notes:?}"
    );
    assert!(!notes.iter().any(|n| n.contains("in-sample")), "{notes:?}");
    // Every result says how far it is from one fixed portfolio: the agent's R² and
    // saturated days are shares, it has a weight spread for each of its 5 stocks; equal
    // weight is a fixed portfolio (R² = 1, labelled static) without an action.
    let share = |v: &serde_json::Value| {
        let x = v.as_f64().unwrap_or_else(|| panic!("{v} is not a number"));
        assert!((0.0..=1.0).contains(&x), "{x} outside [0, 1]");
        x
    };
    let agent = &report["results"][0]["activity"];
    share(&agent["static_r2"]);
    share(&agent["saturated_share"]);
    assert_eq!(agent["static"], agent["static_r2"].as_f64().unwrap() > 0.99);
    let spread = agent["weight_sd"].as_object().unwrap();
    assert_eq!(spread.len(), 5, "{agent}");
    assert!(
        spread.values().all(|sd| sd.as_f64().unwrap() >= 0.0),
        "{agent}"
    );
    let largest = agent["max_weight_sd"].as_f64().unwrap();
    assert!(
        largest >= agent["mean_weight_sd"].as_f64().unwrap(),
        "{agent}"
    );
    let equal = &report["results"][1]["activity"];
    assert!((share(&equal["static_r2"]) - 1.0).abs() < 1e-12, "{equal}");
    assert_eq!(equal["static"], true);
    assert!(equal["saturated_share"].is_null(), "{equal}");

    // In sample: said so.
    let out = a2c(&[
        "backtest",
        dir_arg,
        "--from",
        "2006-01-01",
        "--to",
        "2007-06-30",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let table = text(&out.stdout);
    assert!(table.contains("in-sample results"));
    // The table's activity rows: the agent first, then equal weight, buy and hold, the
    // volatility-managed equal weight and cash.
    let row = |label: &str| -> Vec<String> {
        let line = table
            .lines()
            .find(|l| l.starts_with(label))
            .unwrap_or_else(|| panic!("no row {label}: {table}"));
        line[label.len()..]
            .split_whitespace()
            .map(String::from)
            .collect()
    };
    let r2 = row("static R^2");
    assert_eq!(r2.len(), 5, "{table}");
    let agent_r2: f64 = r2[0].parse().unwrap();
    assert!((0.0..=1.0).contains(&agent_r2), "{table}");
    assert_eq!(
        [r2[1].as_str(), r2[4].as_str()],
        ["1.00000", "n/a"],
        "{table}"
    );
    let marked = table.lines().find(|l| l.starts_with("static  ")).unwrap();
    assert!(marked.contains("static"), "{table}");
    let saturated = row("saturated days");
    assert_eq!(&saturated[1..], ["-", "-", "-", "-"], "{table}");
    let agent_share: f64 = saturated[0].trim_end_matches('%').parse().unwrap();
    assert!((0.0..=100.0).contains(&agent_share), "{table}");
    assert!(table.contains("static: holds what is, to R^2 > 0.99, one fixed portfolio rebalanced daily; its returns are those of that portfolio"), "{table}");

    // Pendulum's commands refuse it, naming the one that plays it.
    let out = a2c(&["eval", dir_arg]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("`a2c backtest` plays it"),
        "{}",
        text(&out.stderr)
    );
    // Resume continues trading runs; this one has reached its limit.
    let out = a2c(&["resume", dir_arg]);
    assert_eq!(out.status.code(), Some(0));
    assert!(
        text(&out.stdout).contains("already stopped"),
        "{}",
        text(&out.stdout)
    );

    // A folder that is not a trading run is refused with the reason.
    std::fs::write(
        dir.join("checkpoint.json"),
        r#"{"format": "a2c-checkpoint"}"#,
    )
    .unwrap();
    let out = a2c(&["backtest", dir_arg]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("Pendulum checkpoint"),
        "{}",
        text(&out.stderr)
    );
}

/// Two runs of the small LSTM agent with the same seed and `extra` settings: the same scores
/// and weights.
fn check_same_seed_same_run(extra: &[&str]) {
    let tmp = tempfile::tempdir().unwrap();
    let run = |name: &str| {
        let dir = tmp.path().join(name);
        let mut args = vec![
            "--max-steps",
            "96",
            "--set",
            "n_envs=4",
            "--set",
            "max_episode_steps=20",
        ];
        args.extend(extra);
        let out = train("a2c", &dir, &args);
        assert!(out.status.success(), "{}", text(&out.stderr));
        dir
    };
    let (a, b) = (run("a"), run("b"));
    let scores = scores_without_wall_time(&a);
    assert!(scores.len() > 2, "{scores:?}");
    assert_eq!(scores, scores_without_wall_time(&b));
    assert_eq!(
        weights_without_run_id(&a, "checkpoint.safetensors"),
        weights_without_run_id(&b, "checkpoint.safetensors")
    );
}

#[test]
fn the_same_seed_gives_the_same_a2c_run() {
    check_same_seed_same_run(&[]);
}

#[test]
fn ppo_trains_the_lstm_agent_reproducibly() {
    // Rollouts of 4 x 8 days, two epochs of 16-day minibatches.
    check_same_seed_same_run(&[
        "--set",
        "algorithm=ppo",
        "--set",
        "n_steps=8",
        "--set",
        "minibatch_size=16",
        "--set",
        "ppo_epochs=2",
    ]);
}

#[test]
fn a3c_trains_the_trading_agent_on_worker_threads_and_is_backtested() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let out = train("a3c", &dir, &["--max-steps", "256", "--universe", "4"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let meta: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("checkpoint.json")).unwrap()).unwrap();
    assert_eq!(meta["config"]["algorithm"], "a3c");
    assert_eq!(meta["config"]["workers"], 2);
    assert!(meta["progress"]["steps"].as_u64().unwrap() >= 256);
    // Its updates are not reproducible, so it keeps no resume point, and says so.
    assert!(!dir.join("resume.safetensors").exists());
    let out = a2c(&["resume", dir.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("A3C"), "{}", text(&out.stderr));
    let out = a2c(&["backtest", dir.to_str().unwrap(), "--from", "2007-01-01"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("agent"), "{}", text(&out.stdout));
}

#[test]
fn a_managed_residual_agent_at_a_zero_action_is_the_volatility_managed_baseline() {
    // The managed preset with a mean head started (and kept, by a learning rate of 1e-12)
    // within 1e-12 of zero: its allocation is the baseline's on every day. Without features,
    // so that export has only the allocation to refuse.
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let still = [
        "--max-steps",
        "128",
        "--set",
        "mean_init_scale=1e-12",
        "--set",
        "actor_lr=1e-12",
        "--set",
        "features=[]",
    ];
    let out = train("managed", &dir, &still);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let out = a2c(&[
        "backtest",
        dir.to_str().unwrap(),
        "--from",
        "2007-01-01",
        "--to",
        "2008-12-31",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let (agent, managed) = (&report["results"][0], &report["results"][3]);
    assert_eq!(managed["policy"], "volatility-managed");
    for key in [
        "annualised_return",
        "annualised_volatility",
        "max_drawdown",
        "sharpe",
    ] {
        let (a, m) = (
            agent["metrics"][key].as_f64().unwrap(),
            managed["metrics"][key].as_f64().unwrap(),
        );
        assert!((a - m).abs() < 1e-8, "{key}: agent {a}, baseline {m}");
    }
    // 2008 moved the managed exposure well away from 1.
    let sd = agent["activity"]["exposure_sd"].as_f64().unwrap();
    assert!(sd > 0.1, "{agent}");
    // The ONNX graph does not compute the managed exposure, and export says so.
    let onnx = tmp.path().join("agent.onnx");
    let out = a2c(&[
        "export",
        dir.to_str().unwrap(),
        "--onnx",
        onnx.to_str().unwrap(),
    ]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("managed_residual"),
        "{}",
        text(&out.stderr)
    );
    assert!(!onnx.exists());
}

#[test]
fn an_agent_with_features_and_an_exposure_action_trains_backtests_and_acts() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let features = [
        "--max-steps",
        "128",
        "--universe",
        "4",
        "--set",
        r#"features=["volatility", "market"]"#,
        "--set",
        "exposure_action=true",
    ];
    let out = train("a2c", &dir, &features);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // The trunk reads 4 returns, 4 volatilities and the market's 2 numbers a day; the heads
    // give 4 tilts or weights and the exposure.
    let summary = text(&out.stdout) + &text(&out.stderr);
    assert!(summary.contains("(batch, 100, 10)"), "{summary}");
    assert!(summary.contains("(batch, 5)"), "{summary}");
    let run = dir.to_str().unwrap();
    let out = a2c(&[
        "backtest",
        run,
        "--from",
        "2007-01-01",
        "--to",
        "2007-12-31",
        "--json",
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let agent = &report["results"][0];
    assert!(
        agent["policy"].as_str().unwrap().starts_with("agent"),
        "{agent}"
    );
    assert!(agent["activity"]["static_r2"].is_number(), "{agent}");
    // Every policy plays under the agent's gross-exposure limit of 1, the volatility-managed
    // baseline too (it would lever up to 2 in calm spells), and the notes say so.
    let exposure_mean = |i: usize| report["results"][i]["activity"]["exposure_mean"].as_f64();
    assert!(exposure_mean(0).unwrap() <= 1.0 + 1e-9, "{agent}");
    assert_eq!(report["results"][3]["policy"], "volatility-managed");
    let managed = exposure_mean(3).unwrap();
    assert!(managed <= 1.0 + 1e-9 && managed > 0.5, "{managed}");
    assert!(
        report["notes"]
            .as_array()
            .unwrap()
            .iter()
            .any(|n| n == "every policy at gross exposure <= 1, the agent's limit"),
        "{}",
        report["notes"]
    );
    // `a2c act` gives the day's four weights for a window of 100 days of 4 returns, within
    // the preset's gross-exposure limit of 1.
    let windows = tmp.path().join("windows.txt");
    let window: Vec<String> = (0..400)
        .map(|k| format!("{}", 0.001 * (k % 7) as f64 - 0.003))
        .collect();
    std::fs::write(&windows, window.join(" ") + "\n").unwrap();
    let out = a2c(&["act", run, "--observations", windows.to_str().unwrap()]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let weights: Vec<f64> = text(&out.stdout)
        .split_whitespace()
        .map(|w| w.parse().unwrap())
        .collect();
    assert_eq!(weights.len(), 4, "{weights:?}");
    assert!(
        weights.iter().map(|w| w.abs()).sum::<f64>() <= 1.0 + 1e-9,
        "{weights:?}"
    );
    // The ONNX graph holds neither, and export says so.
    let onnx = tmp.path().join("agent.onnx");
    let out = a2c(&["export", run, "--onnx", onnx.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("exposure_action"),
        "{}",
        text(&out.stderr)
    );
    assert!(!onnx.exists());
}

#[test]
fn bad_trading_input_is_explained() {
    let tmp = tempfile::tempdir().unwrap();
    let out = a2c(&["train", "pendulum", "--universe", "5"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(text(&out.stderr).contains("--universe applies to `a2c train trade` only"));
    let cases: [(&[&str], &str); 4] = [
        (&["--universe", "21"], "expected 1 to 20"),
        (&["--from", "2005-13-01"], "`data_from`"),
        (&["--cost-bps=-3"], "`cost_bps`"),
        (
            &["--set", "policy_spread=state_dependent"],
            "state_dependent",
        ),
    ];
    for (i, (args, expected)) in cases.into_iter().enumerate() {
        let dir = tmp.path().join(i.to_string());
        let out = train("book", &dir, args);
        assert_eq!(out.status.code(), Some(2), "{args:?}");
        let stderr = text(&out.stderr);
        assert!(stderr.contains(expected), "{args:?}: {stderr}");
        assert!(!dir.exists(), "{args:?}: a run folder was made");
    }
}

#[test]
fn bench_names_its_rows_when_none_matches() {
    let out = a2c(&["bench", "--only", "zzz"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(stderr.contains("lstm_*"), "{stderr}");
}

#[test]
fn many_trading_seeds_write_one_folder_each_and_an_in_sample_summary() {
    let tmp = tempfile::tempdir().unwrap();
    let root = tmp.path().join("seeds");
    let mut args = vec![
        "train",
        "trade",
        "--preset",
        "a2c",
        "--seeds",
        "0-1",
        "--universe",
        "3",
        "--max-steps",
        "128",
        "--set",
        "max_episode_steps=16",
        "--out",
        root.to_str().unwrap(),
    ];
    args.extend(SMALL);
    let out = a2c(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    for file in ["seeds.csv", "seeds.md", "seeds.png", "seed0", "seed1"] {
        assert!(root.join(file).exists(), "{file}");
    }
    let csv = std::fs::read_to_string(root.join("seeds.csv")).unwrap();
    let rows: Vec<Vec<String>> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').map(String::from).collect())
        .collect();
    assert_eq!(rows.len(), 2);
    // The in-sample figures are what `a2c backtest` says of the same folder over its dates,
    // with the preset's costs.
    let backtest = a2c(&[
        "backtest",
        root.join("seed1").to_str().unwrap(),
        "--to",
        "2006-06-30",
        "--cost-bps",
        "10",
        "--json",
    ]);
    assert!(backtest.status.success(), "{}", text(&backtest.stderr));
    let json: serde_json::Value = serde_json::from_str(&text(&backtest.stdout)).unwrap();
    let total: f64 = rows[1][6].parse().unwrap();
    let reported = json.to_string();
    assert!(
        reported.contains(&format!("{total}")),
        "{total} not in {reported}"
    );
    let stdout = text(&out.stdout);
    assert!(stdout.contains("--from 2006-07-01"), "{stdout}");
}

#[test]
fn sigterm_stops_a_trading_run_with_a_resume_point_and_says_how_to_continue() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("run");
    let mut args = vec![
        "train".to_string(),
        "trade".into(),
        "--preset".into(),
        "a2c".into(),
        "--universe".into(),
        "3".into(),
        "--max-steps".into(),
        "100000000".into(),
        "--out".into(),
        dir.to_str().unwrap().into(),
    ];
    args.extend(SMALL.iter().map(|s| s.to_string()));
    let child = std::process::Command::new(env!("CARGO_BIN_EXE_a2c"))
        .args(&args)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    while !dir.join("config.toml").exists() {
        assert!(start.elapsed().as_secs() < 60, "the run did not start");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    std::thread::sleep(std::time::Duration::from_millis(500));
    let pid = child.id().to_string();
    std::process::Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert_eq!(out.status.code(), Some(143));
    assert!(dir.join("checkpoint.safetensors").exists());
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains(&format!("`a2c resume {}` continues", dir.display())),
        "{stdout}"
    );
    assert!(stdout.contains("resume.safetensors"), "{stdout}");
}

#[test]
fn the_bundled_data_needs_no_source_folder() {
    // The binary run from an empty folder elsewhere: the data it backtests and trains on is
    // compiled in, and nothing it prints names the folder it was built in.
    let tmp = tempfile::tempdir().unwrap();
    let manifest = env!("CARGO_MANIFEST_DIR");
    let run = |args: &[&str]| {
        let out = std::process::Command::new(env!("CARGO_BIN_EXE_a2c"))
            .args(args)
            .current_dir(tmp.path())
            .output()
            .unwrap();
        assert!(out.status.success(), "{args:?}: {}", text(&out.stderr));
        let printed = format!("{}{}", text(&out.stdout), text(&out.stderr));
        assert!(
            !printed.contains(manifest),
            "{args:?} names {manifest}: {printed}"
        );
        printed
    };
    let table = run(&[
        "backtest",
        "equal-weight",
        "--from",
        "2017-01-01",
        "--cost-bps",
        "10",
    ]);
    assert!(
        table.contains("bundled:sp500") && table.contains("148.11%"),
        "{table}"
    );
    run(&["backtest", "--help"]);
    run(&["train", "--help"]);
    let mut args = vec![
        "train",
        "trade",
        "--preset",
        "book",
        "--max-steps",
        "20",
        "--out",
        "run",
    ];
    args.extend(SMALL);
    run(&args);
    let metadata = std::fs::read_to_string(tmp.path().join("run/checkpoint.json")).unwrap();
    assert!(
        metadata.contains("\"data_dir\": \"bundled:sp500\""),
        "{metadata}"
    );
    run(&["backtest", "run", "--from", "2017-01-01"]);
}

#[test]
fn a_walk_forward_selects_on_validation_reports_the_test_year_and_reuses_its_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let out_dir = tmp.path().join("wf");
    let out_arg = out_dir.to_str().unwrap();
    let mut args = vec![
        "walk-forward",
        "--preset",
        "a2c",
        "--preset",
        "a2c+residual",
        "--seeds",
        "0-1",
        "--first-test",
        "2022",
        "--last-test",
        "2022",
        "--train-years",
        "1",
        "--candidates",
        "2",
    ];
    // SMALL's network (its `--to` does not apply: the folds set the dates).
    args.extend(&SMALL[..6]);
    args.extend([
        "--set",
        "universe_size=5",
        "--set",
        "max_steps=128",
        "--out",
        out_arg,
    ]);
    let mut swept = args.clone();
    swept.push("--cost-sweep");
    let out = a2c(&swept);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let stdout = text(&out.stdout);
    assert!(
        stdout.contains("1 folds (test 2022 to 2022) x 2 seeds = 4 runs"),
        "{stdout}"
    );
    assert!(stdout.contains("| 1 | 2020 | 2021 | 2022 |"), "{stdout}");
    // The agent is traded only where it beat equal weight on validation: the fold line says
    // which of the two was.
    let fold_line = stdout
        .lines()
        .find(|l| l.starts_with("| 1 | 2020 | 2021 | 2022 |"))
        .unwrap();
    assert!(
        fold_line.ends_with(" ensemble |")
            || fold_line.contains("| equal weight (validation Sharpe "),
        "{fold_line}"
    );
    for row in [
        "| selected on validation |",
        "| selected or 1/N on validation |",
        "| a2c ensemble |",
        "| a2c+residual ensemble |",
        "| equal-weight |",
        "| buy-and-hold |",
        "| volatility-managed |",
    ] {
        assert!(stdout.contains(row), "{row} missing: {stdout}");
    }
    for file in [
        "walk_forward.md",
        "walk_forward.csv",
        "folds.csv",
        "walk_forward.png",
    ] {
        assert!(out_dir.join(file).is_file(), "{file} missing");
    }
    // The stitched table gives each row's p-values against equal weight and its deflated
    // Sharpe ratio, all probabilities; a line under it the probability of overfitting.
    let stitched =
        &stdout[stdout.find("Stitched").unwrap()..stdout.find("Each seed alone").unwrap()];
    assert!(
        stitched.contains("| p vs 1/N | p vs 1/N, bootstrap | deflated Sharpe |"),
        "{stitched}"
    );
    let probability = |cell: &str| -> f64 {
        let p: f64 = cell
            .trim()
            .parse()
            .unwrap_or_else(|_| panic!("`{cell}` is not a number: {stitched}"));
        assert!((0.0..=1.0).contains(&p), "{p} outside [0, 1]: {stitched}");
        p
    };
    // The strategies against the volatility-managed baseline: a difference and two
    // probabilities each, the baselines left out.
    let managed = &stitched[stitched
        .find("Against the volatility-managed baseline")
        .unwrap()..];
    let managed_rows: Vec<&str> = managed
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| |"))
        .collect();
    assert_eq!(managed_rows.len(), 4, "{managed}");
    for line in &managed_rows {
        let cells: Vec<&str> = line.split('|').collect();
        assert!(!line.starts_with("| equal-weight |"), "{managed}");
        let difference: f64 = cells[2].trim().parse().unwrap();
        assert!(difference.abs() < 10.0, "{line}");
        probability(cells[3]);
        probability(cells[4]);
    }
    let table_rows: Vec<&str> = stitched[..stitched.find("\nstatic: holds").unwrap()]
        .lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| |"))
        .collect();
    assert_eq!(table_rows.len(), 7, "{stitched}");
    let percentage = |cell: &str| -> f64 {
        let x: f64 = cell.trim().trim_end_matches('%').parse().unwrap();
        assert!(
            (0.0..=100.0).contains(&x),
            "{x}% outside [0, 100]: {stitched}"
        );
        x
    };
    // One fold: the row that trades the agent only where it beat 1/N on validation is the
    // selected row or equal weight's, whichever the fold line names.
    let figures_of = |name: &str| -> Vec<&str> {
        let line = table_rows.iter().find(|l| l.starts_with(name)).unwrap();
        line.split('|').skip(2).take(6).collect()
    };
    let traded = match fold_line.ends_with(" ensemble |") {
        true => "| selected on validation |",
        false => "| equal-weight |",
    };
    assert_eq!(
        figures_of("| selected or 1/N on validation |"),
        figures_of(traded),
        "{stitched}"
    );
    for line in &table_rows {
        let cells: Vec<&str> = line.split('|').collect();
        // `| name | 6 figures | p | p | deflated | null | R^2 | static | s.d. mean |
        // s.d. largest | exposure mean | exposure s.d. | saturated |` splits into 20 pieces.
        assert_eq!(cells.len(), 20, "{line}");
        if line.starts_with("| selected or 1/N") {
            continue;
        }
        probability(cells[10]);
        probability(cells[11]);
        let baseline = [
            "| equal-weight |",
            "| buy-and-hold |",
            "| volatility-managed |",
        ]
        .iter()
        .any(|name| line.starts_with(name));
        if line.starts_with("| equal-weight |") {
            assert_eq!([cells[8].trim(), cells[9].trim()], ["-", "-"], "{line}");
            // One fixed portfolio: R² 1, labelled static.
            assert_eq!(
                [cells[12].trim(), cells[13].trim()],
                ["1.00000", "static"],
                "{line}"
            );
            // Fully invested every day.
            assert_eq!(
                [cells[16].trim(), cells[17].trim()],
                ["100.00%", "0.00%"],
                "{line}"
            );
        } else {
            probability(cells[8]);
            probability(cells[9]);
        }
        let r2 = probability(cells[12]);
        assert_eq!(cells[13].trim() == "static", r2 > 0.99, "{line}");
        assert!(percentage(cells[15]) >= percentage(cells[14]), "{line}");
        percentage(cells[16]);
        percentage(cells[17]);
        match baseline {
            true => assert_eq!(cells[18].trim(), "-", "{line}"),
            false => _ = percentage(cells[18]),
        }
    }
    assert!(
        stitched.contains("static null: the share of 200 random static portfolios"),
        "{stitched}"
    );
    // The cost sweep: at the report's own 10 bps it gives the table's Sharpe ratios again.
    let sweep = &stitched[stitched
        .find("Sharpe ratio of the stitched test periods at other costs")
        .unwrap_or_else(|| panic!("no cost sweep: {stitched}"))..];
    assert!(
        sweep.contains("| | 0 bps | 10 bps | 25 bps | 50 bps |"),
        "{sweep}"
    );
    let swept_rows: Vec<&str> = sweep
        .lines()
        .skip_while(|l| !l.starts_with("| |"))
        .take_while(|l| !l.is_empty())
        .filter(|l| l.starts_with("| ") && !l.starts_with("| |"))
        .collect();
    assert_eq!(swept_rows.len(), 6, "{sweep}");
    for line in swept_rows {
        let cells: Vec<&str> = line.split('|').map(str::trim).collect();
        let main = table_rows
            .iter()
            .find(|l| l.split('|').nth(1).map(str::trim) == Some(cells[1]))
            .unwrap_or_else(|| panic!("{line} is no row of the table"));
        assert_eq!(cells[3], main.split('|').nth(2).unwrap().trim(), "{line}");
        // Costs only take away, but for a policy that never trades.
        let sharpe = |i: usize| cells[i].parse::<f64>().unwrap();
        assert!(sharpe(2) >= sharpe(5) - 1e-9, "{line}");
    }
    assert!(
        stitched.contains(
            "| static R^2 | static | weight s.d., mean | weight s.d., largest | exposure, mean | \
             exposure, s.d. | saturated days |"
        ),
        "{stitched}"
    );
    assert!(
        stitched.contains("static: holds what is, to R^2 > 0.99"),
        "{stitched}"
    );
    assert!(
        stdout.contains("| static R^2 | seed 0 | seed 1 |"),
        "{stdout}"
    );
    assert!(stitched.contains("N = 4 trials"), "{stitched}");
    let pbo_line = stitched
        .lines()
        .find(|l| l.starts_with("Probability of backtest overfitting over the 2 variants"))
        .unwrap_or_else(|| panic!("no PBO line: {stitched}"));
    let pbo = pbo_line
        .split(": ")
        .nth(1)
        .unwrap()
        .split(". ")
        .next()
        .unwrap();
    probability(pbo);
    assert!(pbo_line.contains("S = 16 blocks"), "{pbo_line}");
    let csv = std::fs::read_to_string(out_dir.join("walk_forward.csv")).unwrap();
    assert!(
        csv.lines().next().unwrap().ends_with(
            ",p_vs_equal_weight,p_vs_equal_weight_bootstrap,deflated_sharpe,\
                 p_vs_volatility_managed,p_vs_volatility_managed_bootstrap,\
                 static_null_percentile,static_r2,static,mean_weight_sd,max_weight_sd,\
                 exposure_mean,exposure_sd,saturated_share"
        ),
        "{csv}"
    );
    for line in csv.lines().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(fields.len(), 21, "{line}");
        // Equal weight has no test against itself, nor has a row that is equal weight in
        // every fold; the volatility-managed baseline none against itself; nor has a row
        // without an action a saturated share.
        let may_be_empty = ["equal-weight", "selected or 1/N on validation"].contains(&fields[0]);
        let managed = fields[0] == "volatility-managed";
        for (i, field) in fields.iter().enumerate().take(14).skip(8) {
            if managed && (i == 11 || i == 12) {
                assert_eq!(*field, "", "{line}");
            } else if !may_be_empty || !field.is_empty() {
                probability(field);
            }
        }
        let r2 = probability(fields[14]);
        assert_eq!(fields[15], (r2 > 0.99).to_string(), "{line}");
        for field in &fields[16..20] {
            assert!(field.parse::<f64>().unwrap() >= 0.0, "{line}");
        }
        match fields[0] {
            "equal-weight" => assert_eq!(fields[15], "true", "{line}"),
            "buy-and-hold" | "volatility-managed" => assert_eq!(fields[20], "", "{line}"),
            _ if may_be_empty && fields[20].is_empty() => {}
            _ => _ = probability(fields[20]),
        }
    }
    // Every run kept its checkpoints and chose one of them on 2021 alone.
    let folds = std::fs::read_to_string(out_dir.join("folds.csv")).unwrap();
    assert_eq!(folds.lines().count(), 5, "{folds}");
    for line in folds.lines().skip(1) {
        let fields: Vec<&str> = line.split(',').collect();
        assert_eq!(&fields[1..4], ["2020", "2021", "2022"]);
        // The chosen checkpoint's activity on the test year: an R² and a saturated share.
        probability(fields[14]);
        assert_eq!(
            fields[15],
            (fields[14].parse::<f64>().unwrap() > 0.99).to_string()
        );
        probability(fields[20]);
        let run = Path::new(fields[21]);
        let kept = run
            .join("checkpoints")
            .join(format!("step-{:08}", fields[7].parse::<u64>().unwrap()));
        assert!(kept.join("checkpoint.json").is_file(), "{line}");
        let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
        assert!(config.contains("data_to = \"2020-12-31\""), "{config}");
    }
    let residual_config =
        std::fs::read_to_string(out_dir.join("fold-2022/a2c+residual/seed0/config.toml")).unwrap();
    assert!(
        residual_config.contains("max_tilt = 1.0"),
        "{residual_config}"
    );
    assert!(
        residual_config.contains("excess_log_return"),
        "{residual_config}"
    );

    // Each run chose its best checkpoint on 2021 alone, and the fold chose the variant whose
    // ensemble did best on 2021.
    for variant in ["a2c", "a2c+residual"] {
        for seed in 0..2 {
            let record = out_dir.join(format!("fold-2022/{variant}/seed{seed}/walk_forward.json"));
            let record: serde_json::Value =
                serde_json::from_slice(&std::fs::read(record).unwrap()).unwrap();
            let result = &record["result"];
            let sharpe = |c: &serde_json::Value| c["validation"]["sharpe"].as_f64().unwrap();
            let candidates = result["candidates"].as_array().unwrap();
            let best = candidates
                .iter()
                .map(sharpe)
                .fold(f64::NEG_INFINITY, f64::max);
            let chosen = result["chosen"].as_u64().unwrap() as usize;
            assert_eq!(sharpe(&candidates[chosen]), best, "{variant} seed {seed}");
            for (period, year) in [("validation", "2021"), ("test", "2022")] {
                let days = result[period]["days"].as_array().unwrap();
                assert!(days
                    .iter()
                    .all(|d| d["date"].as_str().unwrap().starts_with(year)));
            }
        }
    }
    let validation_sharpe = |row: &str| -> f64 {
        // In the fold's own table, whose first figure is the validation Sharpe ratio.
        let fold = &stdout[stdout.find("Fold 1: test 2022").unwrap()..];
        let line = fold.lines().find(|l| l.starts_with(row)).unwrap();
        line.split('|').nth(2).unwrap().trim().parse().unwrap()
    };
    let (plain, residual) = (
        validation_sharpe("| a2c ensemble |"),
        validation_sharpe("| a2c+residual ensemble |"),
    );
    let chosen = if plain >= residual {
        "a2c ensemble"
    } else {
        "a2c+residual ensemble"
    };
    assert!(
        stdout.contains(&format!("| 2022 | {chosen} (validation Sharpe")),
        "{stdout}"
    );

    // The same command again reuses every run, and reports the same table.
    let again = a2c(&swept);
    assert!(again.status.success(), "{}", text(&again.stderr));
    let second = text(&again.stdout);
    assert_eq!(second.matches(", reused)").count(), 4, "{second}");
    let table = |s: &str| s[s.find("Stitched").unwrap()..s.find("wrote").unwrap()].to_string();
    assert_eq!(table(&second), table(&stdout));

    // One variant of the two reuses its runs; other costs score them again without training.
    let scores = out_dir.join("fold-2022/a2c+residual/seed0/scores.csv");
    let trained = std::fs::metadata(&scores).unwrap().modified().unwrap();
    let mut narrower = args.clone();
    narrower.drain(1..3);
    let out = a2c(&narrower);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(
        text(&out.stdout).matches(", reused)").count(),
        2,
        "{}",
        text(&out.stdout)
    );
    narrower.extend(["--cost-bps", "20"]);
    let out = a2c(&narrower);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let rescored = text(&out.stdout);
    assert!(
        !rescored.contains("reused") && rescored.contains("costs 20 bps"),
        "{rescored}"
    );
    assert_eq!(
        std::fs::metadata(&scores).unwrap().modified().unwrap(),
        trained
    );
    // Test years the data does not hold are refused before any training.
    let mut beyond = args.clone();
    beyond[10] = "2023";
    let out = a2c(&beyond);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("fold 2023, test period: the data has no trading day"),
        "{stderr}"
    );
    assert!(!out_dir.join("fold-2023").exists());

    // The seeds of one variant as an ensemble backtest; several folders need --ensemble.
    let seeds = out_dir.join("fold-2022/a2c");
    let seeds_arg = seeds.to_str().unwrap();
    let out = a2c(&["backtest", seeds_arg, "--ensemble", "--from", "2021-06-01"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(
        text(&out.stdout).contains("ensemble of 2 agents"),
        "{}",
        text(&out.stdout)
    );
    let (one, two) = (seeds.join("seed0"), seeds.join("seed1"));
    let out = a2c(&["backtest", one.to_str().unwrap(), two.to_str().unwrap()]);
    assert!(!out.status.success());
    assert!(
        text(&out.stderr).contains("give --ensemble"),
        "{}",
        text(&out.stderr)
    );

    // Folds whose periods overlap are refused, naming the file.
    let file = tmp.path().join("folds.csv");
    std::fs::write(
        &file,
        "train_from,train_to,validation_from,validation_to,test_from,test_to\n\
         2019-01-01,2021-03-31,2021-01-01,2021-12-31,2022-01-01,2022-12-31\n",
    )
    .unwrap();
    let out = a2c(&[
        "walk-forward",
        "--folds",
        file.to_str().unwrap(),
        "--out",
        out_arg,
    ]);
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(
        stderr.contains("folds.csv") && stderr.contains("must end before"),
        "{stderr}"
    );
}
