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
            eprintln!("{}", text.lines().next().unwrap_or("error: bad arguments"));
            return ExitCode::from(2);
        }
    };
    // The first Ctrl-C lets training finish its update and write a checkpoint; a second one
    // ends the process at once.
    let _ = ctrlc::set_handler(|| {
        if a2c::run::stop_requested() {
            std::process::exit(130);
        }
        eprintln!("\nstopping after the current update (Ctrl-C again to quit at once) ...");
        a2c::run::request_stop();
    });
    match a2c::cli::run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(a2c::Error::Interrupted) => ExitCode::from(130),
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(if e.is_bad_input() { 2 } else { 1 })
        }
    }
}
