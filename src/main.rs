//! The `a2c` command line. See `a2c --help`.

use clap::Parser;
use std::io::IsTerminal;
use std::process::ExitCode;

fn main() -> ExitCode {
    // candle runs its CPU kernels on as many threads as RAYON_NUM_THREADS says (all cores by
    // default); for the small networks here that is several times slower than one thread.
    // Respect the user's choice if they made one. Done first, before any thread exists.
    if std::env::var_os("RAYON_NUM_THREADS").is_none() {
        std::env::set_var("RAYON_NUM_THREADS", "1");
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn".into()),
        )
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal())
        .init();
    let cli = match a2c::cli::Cli::try_parse() {
        Ok(cli) => cli,
        // --help and --version print in full; a parse error prints its first line only (the
        // usage and the hint that follow it repeat what --help says).
        Err(e) if !e.use_stderr() => e.exit(),
        Err(e) => {
            let text = e.render().to_string();
            let first = text.lines().next().unwrap_or("error: bad arguments");
            // clap quotes the argument whole; a huge one is cut.
            eprintln!("{}", a2c::text::clip(first, 300));
            return ExitCode::from(2);
        }
    };
    handle_signals();
    match a2c::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(a2c::Error::Interrupted) => {
            ExitCode::from((128 + a2c::run::stop_signal().unwrap_or(SIGINT)) as u8)
        }
        Err(a2c::Error::NothingToDo(message)) => {
            println!("{message}");
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_bad_input() { 2 } else { 1 })
        }
    }
}

/// Ctrl-C's signal number, and its exit status less 128.
const SIGINT: i32 = 2;

/// What a signal does. While training runs, the first lets it finish its update and write a
/// checkpoint (the command then exits with 128 + the signal's number: 130 for Ctrl-C, 143 for
/// SIGTERM, 129 for SIGHUP); a second one, or one when nothing is training, ends the process
/// at once, with the files being written removed.
fn on_signal(signal: i32) {
    use std::io::Write;
    if a2c::run::stop_requested() || !a2c::run::training_in_progress() {
        a2c::files::remove_temporaries_in_flight();
        std::process::exit(128 + signal);
    }
    let name = match signal {
        1 => "SIGHUP",
        15 => "SIGTERM",
        _ => "Ctrl-C",
    };
    // Not eprintln!: after SIGHUP the terminal may be gone, and a failed write must not panic.
    let _ = writeln!(
        std::io::stderr(),
        "\n{name}: stopping after the current update and its checkpoint ({name} again quits at once) ..."
    );
    a2c::run::request_stop(signal);
}

/// Sends Ctrl-C, SIGTERM and SIGHUP to [`on_signal`], from a thread of their own.
#[cfg(unix)]
fn handle_signals() {
    use signal_hook::consts::signal::{SIGHUP, SIGINT, SIGTERM};
    match signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) {
        Ok(mut signals) => {
            std::thread::spawn(move || signals.forever().for_each(on_signal));
        }
        Err(e) => tracing::warn!("signals will end the process at once: {e}"),
    }
}

/// Sends Ctrl-C to [`on_signal`].
#[cfg(not(unix))]
fn handle_signals() {
    if let Err(e) = ctrlc::set_handler(|| on_signal(SIGINT)) {
        tracing::warn!("Ctrl-C will end the process at once: {e}");
    }
}
