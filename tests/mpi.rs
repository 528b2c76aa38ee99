//! Data-parallel training over MPI (`--features mpi`; needs OpenMPI's `mpirun`): two ranks of
//! 8 environments compute the update of one process of 16, train and resume to the very
//! bits of an uninterrupted two-rank run, run from a hostfile as a second host would and on
//! two hosts made of network namespaces (the same bits as on one host), refuse what they
//! cannot do, and end the job naming a rank that dies and saying where the run stands.
//!
//! Each test launches `mpirun -np 2` itself, on this test binary (for the library-level
//! check, whose ranks run the test `mpi::rank_*` marked `#[ignore]`, which only `mpirun`
//! starts) or on the `a2c` binary.

use crate::common::{scores_without_wall_time, text, weights_without_run_id};
use a2c::algo::compute_gradients_across;
use a2c::cluster::Cluster;
use a2c::config::Config;
use a2c::env::VecEnv;
use a2c::nn::RunningMeanStd;
use a2c::run::drive::RolloutCollector;
use a2c::run::{self, EnvSpec};
use rand::SeedableRng;
use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

/// `mpirun -np 2` (more ranks than cores allowed, as root too: CI runs as root) with `args`.
fn mpirun(args: &[&str]) -> Command {
    let mut command = Command::new("mpirun");
    command
        .args(["--oversubscribe", "-np", "2"])
        .args(args)
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
    command
}

/// `mpirun -np 2 a2c ARGS`, waited for.
fn a2c_on_two_ranks(args: &[&str]) -> Output {
    let mut full = vec![env!("CARGO_BIN_EXE_a2c")];
    full.extend(args);
    mpirun(&full).output().expect("mpirun runs")
}

/// The largest relative difference between two gradient lists (each entry over the norm of
/// the larger of the two tensors).
fn max_relative_difference(
    a: &[Option<candle_core::Tensor>],
    b: &[Option<candle_core::Tensor>],
) -> f64 {
    let values = |t: &Option<candle_core::Tensor>| -> Vec<f64> {
        let t = t.as_ref().expect("every weight has a gradient");
        let t = t
            .flatten_all()
            .unwrap()
            .to_dtype(candle_core::DType::F64)
            .unwrap();
        t.to_vec1().unwrap()
    };
    a.iter()
        .zip(b)
        .map(|(a, b)| {
            let (a, b) = (values(a), values(b));
            let norm = |x: &[f64]| x.iter().map(|v| v * v).sum::<f64>().sqrt();
            let scale = norm(&a).max(norm(&b)).max(1e-30);
            let diff: Vec<f64> = a.iter().zip(&b).map(|(x, y)| x - y).collect();
            norm(&diff) / scale
        })
        .fold(0.0, f64::max)
}

/// Run by each rank of `first_update_on_two_ranks_of_8_envs_equals_one_process_of_16`: both
/// ranks collect the same 16-environment rollout on one process, compute its gradient alone,
/// then each takes its 8 environments and the two compute the update together.
#[test]
#[ignore = "a rank of the two-rank test below; only mpirun starts it"]
fn rank_of_the_gradient_equivalence_check() {
    let Some((cluster, _universe)) = a2c::cluster::mpi::init() else {
        panic!("run by mpirun only");
    };
    assert_eq!(cluster.size(), 2);
    let config = Config::preset("a2c")
        .unwrap()
        .apply_override("n_envs=16")
        .unwrap();
    let spec = EnvSpec::pendulum_from(&config).unwrap();
    let mut model = run::new_model(&spec.make(), &config).unwrap();
    let settings = config.a2c_settings();
    let envs = VecEnv::new((0..16).map(|_| spec.make()).collect());
    let rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
    let mut collector = RolloutCollector::new(envs, 11, rng, settings);
    let (rollout, _) = collector.collect(&mut model).unwrap();
    let alone = Cluster::single();
    let (whole, _) = compute_gradients_across(&model, &rollout, &settings, &alone).unwrap();

    let mine = rollout.environments(8 * cluster.rank()..8 * cluster.rank() + 8);
    let (averaged, _) = compute_gradients_across(&model, &mine, &settings, &cluster).unwrap();
    let difference = max_relative_difference(&whole.actor, &averaged.actor)
        .max(max_relative_difference(&whole.critic, &averaged.critic));
    assert!(difference < 1e-6, "relative difference {difference}");
    println!(
        "rank {}: largest relative difference {difference:.2e}",
        cluster.rank()
    );

    // The observation statistics: each rank's half of the rows, merged across the ranks,
    // are the statistics of all rows.
    let rows = &rollout.raw_observations;
    let half = rows.len() / 2;
    let mut whole_stats = RunningMeanStd::new(3);
    whole_stats.update(rows);
    let mut shared = RunningMeanStd::new(3);
    let own = &rows[half * cluster.rank()..half * (cluster.rank() + 1)];
    shared.update_across(own, &cluster);
    for (a, b) in whole_stats
        .mean
        .iter()
        .chain(&whole_stats.var)
        .zip(shared.mean.iter().chain(&shared.var))
    {
        assert!((a - b).abs() <= 1e-12 * a.abs().max(1.0), "{a} vs {b}");
    }
}

#[test]
fn first_update_on_two_ranks_of_8_envs_equals_one_process_of_16() {
    let out = mpirun(&[
        std::env::current_exe().unwrap().to_str().unwrap(),
        "--exact",
        "mpi::rank_of_the_gradient_equivalence_check",
        "--ignored",
        "--nocapture",
        "--test-threads=1",
    ])
    .output()
    .unwrap();
    let stdout = text(&out.stdout);
    assert!(out.status.success(), "{stdout}{}", text(&out.stderr));
    assert_eq!(
        stdout.matches("largest relative difference").count(),
        2,
        "{stdout}"
    );
}

/// A two-rank A2C run of 8 environments per rank, `steps` steps in all (rounded up to whole
/// rollouts of both ranks: 128 steps), a checkpoint every 4,000.
fn two_rank_run(dir: &Path, steps: &str) -> Vec<String> {
    let mut args: Vec<String> = ["train", "pendulum", "--preset", "a2c", "--set", "n_envs=8"]
        .map(String::from)
        .to_vec();
    args.extend(["--max-steps", steps, "--set", "checkpoint_every_steps=4000"].map(String::from));
    args.extend(["--out".into(), dir.to_str().unwrap().into()]);
    args
}

/// Starts `mpirun -np 2 a2c ARGS` and returns it once `dir` holds a resume file.
fn start_until_checkpoint(args: &[String], dir: &Path) -> std::process::Child {
    let mut full = vec![env!("CARGO_BIN_EXE_a2c")];
    full.extend(args.iter().map(String::as_str));
    spawn_until_checkpoint(mpirun(&full), dir)
}

/// Starts `command` (an `mpirun` of a training run into `dir`) and returns it once `dir`
/// holds a resume file.
fn spawn_until_checkpoint(mut command: Command, dir: &Path) -> std::process::Child {
    let mut child = command
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !dir.join(run::resume::RESUME_FILE).exists() {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no checkpoint appeared"
        );
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its checkpoint"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child
}

/// SIGTERM goes to the ranks themselves, as a Slurm time limit or `scancel` sends it to every
/// process of the job. (SIGTERM to `mpirun` alone is OpenMPI's to forward: it sends SIGCONT,
/// waits `odls_base_sigkill_timeout` seconds, forwards SIGTERM and sends SIGKILL as long
/// after; with its default of 1 s whether the ranks' last checkpoint and report come first is
/// a race on a loaded machine. docs/mpi.md says how to give them more.)
#[test]
fn sigterm_to_the_ranks_stops_both_and_resume_on_two_ranks_ends_exactly_as_an_uninterrupted_run() {
    let tmp = tempfile::tempdir().unwrap();
    let (full, cut) = (tmp.path().join("full"), tmp.path().join("cut"));
    let args = two_rank_run(&full, "120000");
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = a2c_on_two_ranks(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    // Rank 0 alone prints and writes.
    let stdout = text(&out.stdout);
    assert_eq!(stdout.matches("120064 steps in").count(), 1, "{stdout}");

    let child = start_until_checkpoint(&two_rank_run(&cut, "120000"), &cut);
    std::thread::sleep(Duration::from_millis(200));
    // The ranks are mpirun's children.
    Command::new("pkill")
        .args(["-TERM", "-P", &child.id().to_string()])
        .status()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(143), "{}", text(&out.stderr));
    assert!(
        stdout.contains("interrupted after"),
        "{stdout}{}",
        text(&out.stderr)
    );
    // One process cannot continue a two-rank run; two can.
    let resume = |dir: &Path| vec!["resume".to_string(), dir.to_str().unwrap().to_string()];
    let out = crate::common::a2c(&["resume", cut.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("mpirun -np 2"),
        "{}",
        text(&out.stderr)
    );
    let args = resume(&cut);
    let args: Vec<&str> = args.iter().map(String::as_str).collect();
    let out = a2c_on_two_ranks(&args);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert_eq!(
        scores_without_wall_time(&full),
        scores_without_wall_time(&cut)
    );
    let weights = |d: &Path| weights_without_run_id(d, "checkpoint.safetensors");
    assert_eq!(weights(&full), weights(&cut));
}

#[test]
fn a_hostfile_of_two_localhost_entries_runs_the_ranks_as_for_two_hosts() {
    let tmp = tempfile::tempdir().unwrap();
    let hostfile = tmp.path().join("hosts");
    // One line per slot, as for two hosts of one slot each.
    std::fs::write(&hostfile, "localhost\nlocalhost\n").unwrap();
    let dir = tmp.path().join("run");
    // TCP between the ranks (not shared memory), as between two machines.
    let mut args = vec![
        "--hostfile",
        hostfile.to_str().unwrap(),
        "--mca",
        "btl",
        "tcp,self",
        env!("CARGO_BIN_EXE_a2c"),
    ];
    let run = two_rank_run(&dir, "8192");
    args.extend(run.iter().map(String::as_str));
    let out = mpirun(&args).output().unwrap();
    assert!(out.status.success(), "{}", text(&out.stderr));
    let checkpoint = run::pendulum::load(&dir).unwrap();
    assert_eq!(checkpoint.metadata.progress.steps, 8192);
}

#[test]
fn two_ranks_refuse_the_book_learner_and_a3c_and_end_the_job_if_a_rank_dies() {
    let tmp = tempfile::tempdir().unwrap();
    for preset in ["book", "a3c"] {
        let dir = tmp.path().join(preset);
        let out = a2c_on_two_ranks(&[
            "train",
            "pendulum",
            "--preset",
            preset,
            "--out",
            dir.to_str().unwrap(),
        ]);
        assert!(!out.status.success());
        let stderr = text(&out.stderr);
        assert!(
            stderr.contains("data-parallel runs are for a2c and ppo"),
            "{stderr}"
        );
    }

    // Rank 1 killed mid-run: mpirun ends the job, names the rank, and the last checkpoint
    // stays whole.
    let dir = tmp.path().join("killed");
    let child = start_until_checkpoint(&two_rank_run(&dir, "100000000"), &dir);
    let stderr = kill_rank_1(child, &dir);
    assert!(stderr.contains("rank 1"), "{stderr}");
    run::pendulum::load(&dir).unwrap();
    run::resume::load(&dir.join(run::resume::RESUME_FILE)).unwrap();
}

/// `seeds.csv` without its `wall_seconds` column (the third).
fn seeds_without_wall_time(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("seeds.csv"))
        .unwrap()
        .lines()
        .map(|line| {
            let mut fields: Vec<&str> = line.split(',').collect();
            fields.remove(2);
            fields.join(",")
        })
        .collect()
}

#[test]
fn seeds_spread_over_two_ranks_give_the_summary_of_one_process() {
    let tmp = tempfile::tempdir().unwrap();
    let (alone, spread) = (tmp.path().join("alone"), tmp.path().join("spread"));
    let args = |dir: &Path| -> Vec<String> {
        [
            "train",
            "pendulum",
            "--preset",
            "a2c",
            "--seeds",
            "0-2",
            "--max-steps",
            "4096",
        ]
        .map(String::from)
        .into_iter()
        .chain(["--out".to_string(), dir.to_str().unwrap().to_string()])
        .collect()
    };
    let one: Vec<String> = args(&alone);
    let one: Vec<&str> = one.iter().map(String::as_str).collect();
    let out = crate::common::a2c(&one);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let two = args(&spread);
    let two: Vec<&str> = two.iter().map(String::as_str).collect();
    let out = a2c_on_two_ranks(&two);
    assert!(out.status.success(), "{}", text(&out.stderr));
    assert!(text(&out.stdout).contains("on each of 2 MPI processes"));
    assert_eq!(
        seeds_without_wall_time(&alone),
        seeds_without_wall_time(&spread)
    );
    for seed in 0..3 {
        assert!(spread.join(format!("seed{seed}/checkpoint.json")).exists());
    }
}

#[test]
fn two_ranks_train_the_trading_agent_and_rank_0_writes_a_run_that_backtests() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("trade");
    let out = a2c_on_two_ranks(&[
        "train",
        "trade",
        "--preset",
        "a2c",
        "--universe",
        "4",
        "--to",
        "2006-06-30",
        "--set",
        "lstm_units=[6, 5]",
        "--set",
        "n_envs=4",
        "--max-steps",
        "1024",
        "--out",
        dir.to_str().unwrap(),
    ]);
    assert!(out.status.success(), "{}", text(&out.stderr));
    let checkpoint = run::trading::load(&dir).unwrap();
    assert_eq!(checkpoint.metadata.progress.steps, 1024);
    let out = crate::common::a2c(&["backtest", dir.to_str().unwrap(), "--from", "2007-01-01"]);
    assert!(out.status.success(), "{}", text(&out.stderr));
}

/// Two "hosts" on this machine: network namespaces joined by a veth pair, with the addresses
/// 10.200.0.1 and 10.200.0.2 inside them only (no traffic leaves them), and a launcher for
/// `mpirun` (`plm_rsh_agent`) that starts a host's processes with `ip netns exec`, as ssh
/// would on a cluster. Every namespace and interface it made is removed when it is dropped,
/// whatever happened.
struct TwoHosts {
    /// The namespaces of hosts 10.200.0.1 and 10.200.0.2.
    namespaces: [String; 2],
    /// The veth pair's end made first (removed with its namespace, or alone if the pair
    /// never got there).
    veth: String,
    /// The folder of the launcher script.
    dir: tempfile::TempDir,
}

/// The addresses of the two test hosts.
const TEST_HOSTS: [&str; 2] = ["10.200.0.1", "10.200.0.2"];

impl TwoHosts {
    /// The two hosts, or why this machine cannot make them (not root, no `ip`, no network
    /// namespaces).
    fn make() -> Result<TwoHosts, String> {
        let id = std::process::id();
        let hosts = TwoHosts {
            namespaces: [format!("a2c-{id}-h1"), format!("a2c-{id}-h2")],
            veth: format!("a2c{id}a"),
            dir: tempfile::tempdir().map_err(|e| e.to_string())?,
        };
        let peer = format!("a2c{id}b");
        let [h1, h2] = [&hosts.namespaces[0], &hosts.namespaces[1]];
        let steps: Vec<Vec<&str>> = vec![
            vec!["netns", "add", h1],
            vec!["netns", "add", h2],
            vec![
                "link",
                "add",
                &hosts.veth,
                "type",
                "veth",
                "peer",
                "name",
                &peer,
            ],
            vec!["link", "set", &hosts.veth, "netns", h1],
            vec!["link", "set", &peer, "netns", h2],
            vec!["-n", h1, "addr", "add", "10.200.0.1/24", "dev", &hosts.veth],
            vec!["-n", h2, "addr", "add", "10.200.0.2/24", "dev", &peer],
            vec!["-n", h1, "link", "set", "lo", "up"],
            vec!["-n", h2, "link", "set", "lo", "up"],
            vec!["-n", h1, "link", "set", &hosts.veth, "up"],
            vec!["-n", h2, "link", "set", &peer, "up"],
        ];
        for step in steps {
            let out = Command::new("ip")
                .args(&step)
                .output()
                .map_err(|e| format!("`ip` does not run here ({e})"))?;
            if !out.status.success() {
                return Err(format!(
                    "`ip {}` failed ({}): network namespaces need root",
                    step.join(" "),
                    text(&out.stderr).trim()
                ));
            }
        }
        let script = format!(
            "#!/bin/sh\n# mpirun's launcher for the test hosts: AGENT HOST COMMAND...\nhost=\"$1\"; shift\ncase \"$host\" in\n  {}) ns={h1} ;;\n  {}) ns={h2} ;;\n  *) echo \"no test host $host\" >&2; exit 1 ;;\nesac\nexec ip netns exec \"$ns\" sh -c \"$*\"\n",
            TEST_HOSTS[0], TEST_HOSTS[1]
        );
        let agent = hosts.agent();
        std::fs::write(&agent, script).map_err(|e| e.to_string())?;
        use std::os::unix::fs::PermissionsExt;
        std::fs::set_permissions(&agent, std::fs::Permissions::from_mode(0o755))
            .map_err(|e| e.to_string())?;
        Ok(hosts)
    }

    /// The launcher script.
    fn agent(&self) -> std::path::PathBuf {
        self.dir.path().join("agent.sh")
    }

    /// `mpirun` started on the first host with one rank on each, over TCP between the
    /// hosts' addresses only, running `a2c ARGS`.
    fn a2c(&self, args: &[String]) -> Command {
        let agent = self.agent();
        let mut command = Command::new("ip");
        command
            .args(["netns", "exec", &self.namespaces[0], "mpirun"])
            .args([
                "--host",
                &format!("{}:1,{}:1", TEST_HOSTS[0], TEST_HOSTS[1]),
            ])
            .args([
                "-np",
                "2",
                "--mca",
                "plm_rsh_agent",
                agent.to_str().unwrap(),
            ])
            .args(["--mca", "btl", "tcp,self"])
            .args(["--mca", "btl_tcp_if_include", "10.200.0.0/24"])
            .args(["--mca", "oob_tcp_if_include", "10.200.0.0/24"])
            .arg(env!("CARGO_BIN_EXE_a2c"))
            .args(args)
            .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
            .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1");
        command
    }
}

impl Drop for TwoHosts {
    fn drop(&mut self) {
        for namespace in &self.namespaces {
            let _ = Command::new("ip")
                .args(["netns", "delete", namespace])
                .output();
        }
        // Where the pair never reached its namespace.
        let _ = Command::new("ip")
            .args(["link", "delete", &self.veth])
            .output();
    }
}

/// A short trading run of two ranks (four games each) into `dir`, and its resume to 1,024
/// steps: the command lines, in order.
fn trading_run_and_resume(dir: &Path) -> [Vec<String>; 2] {
    let dir = dir.to_str().unwrap().to_string();
    let train = [
        "train",
        "trade",
        "--preset",
        "a2c",
        "--universe",
        "4",
        "--to",
        "2006-06-30",
        "--set",
        "lstm_units=[6, 5]",
        "--set",
        "n_envs=4",
        "--max-steps",
        "512",
        "--set",
        "checkpoint_every_steps=256",
        "--out",
        &dir,
    ];
    let resume = ["resume", &dir, "--max-steps", "1024"];
    [
        train.map(String::from).to_vec(),
        resume.map(String::from).to_vec(),
    ]
}

#[test]
fn a_trading_run_and_its_resume_across_two_hosts_give_the_bits_of_one_host() {
    let hosts = match TwoHosts::make() {
        Ok(hosts) => hosts,
        Err(why) => {
            // Past the test harness's capture, so that the log says why.
            use std::io::Write;
            let _ = writeln!(
                std::io::stderr(),
                "mpi::a_trading_run_and_its_resume_across_two_hosts_give_the_bits_of_one_host skipped: {why}"
            );
            return;
        }
    };
    let tmp = tempfile::tempdir().unwrap();
    let (one, two) = (tmp.path().join("one-host"), tmp.path().join("two-hosts"));
    for args in trading_run_and_resume(&one) {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let out = a2c_on_two_ranks(&args);
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    for args in trading_run_and_resume(&two) {
        let out = hosts.a2c(&args).output().unwrap();
        assert!(out.status.success(), "{}", text(&out.stderr));
    }
    assert_eq!(
        run::trading::load(&two).unwrap().metadata.progress.steps,
        1024
    );
    assert_eq!(
        scores_without_wall_time(&one),
        scores_without_wall_time(&two)
    );
    assert_eq!(
        weights_without_run_id(&one, "checkpoint.safetensors"),
        weights_without_run_id(&two, "checkpoint.safetensors")
    );

    // The rank on the second host killed mid-run: the job ends, rank 0 says where the run
    // stands, its lock file names no dead process, and the last checkpoint resumes.
    let killed = tmp.path().join("killed");
    let mut args = trading_run_and_resume(&killed)[0].clone();
    let limit = args.iter().position(|a| a == "512").unwrap();
    args[limit] = "100000000".into();
    let child = spawn_until_checkpoint(hosts.a2c(&args), &killed);
    kill_rank_1(child, &killed);
    run::trading::load(&killed).unwrap();
    run::resume::load(&killed.join(run::resume::RESUME_FILE)).unwrap();
}

/// Kills rank 1 of the two-rank job `child` training into `dir` (SIGKILL), waits for the job
/// to end, checks that it failed, that rank 0 said where the run stands and that no lock file
/// names a dead process, and returns what the job printed on standard error.
fn kill_rank_1(child: std::process::Child, dir: &Path) -> String {
    let rank_1 = process_of_rank(1, dir.to_str().unwrap()).expect("rank 1 runs");
    Command::new("kill")
        .args(["-KILL", &rank_1])
        .status()
        .unwrap();
    let out = child.wait_with_output().unwrap();
    assert!(!out.status.success());
    let stderr = text(&out.stderr);
    assert!(stderr.contains("the last checkpoint, step"), "{stderr}");
    assert!(stderr.contains("mpirun -np 2 a2c resume"), "{stderr}");
    let lock = std::fs::read_to_string(dir.join(run::folder::LOCK_FILE)).unwrap();
    assert_eq!(lock, "", "the lock file names a dead process");
    stderr
}

/// The process id of rank `rank` of the `a2c` job whose command line names `dir` (mpirun
/// tells each process its rank in its environment).
fn process_of_rank(rank: usize, dir: &str) -> Option<String> {
    let wanted = format!("OMPI_COMM_WORLD_RANK={rank}");
    std::fs::read_dir("/proc").ok()?.find_map(|entry| {
        let pid = entry.ok()?.file_name().to_string_lossy().into_owned();
        let cmdline = std::fs::read(format!("/proc/{pid}/cmdline")).ok()?;
        let cmdline = String::from_utf8_lossy(&cmdline);
        let environ = std::fs::read(format!("/proc/{pid}/environ")).ok()?;
        let is_rank = environ.split(|b| *b == 0).any(|v| v == wanted.as_bytes());
        (is_rank && cmdline.contains(dir) && cmdline.contains("a2c")).then_some(pid)
    })
}
