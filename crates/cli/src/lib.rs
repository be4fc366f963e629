//! The `armcomfort` command as a library function ([`run`]), so that the Python package's
//! console script runs the same command-line code as the binary: parses the command line
//! (`flags`), checks it once into library options (`hiargs`) and dispatches to one module per
//! command (`commands`), each a library call in `armcomfort-pipeline`; errors are reported
//! here, with the exit code.

use armcomfort_pipeline::error::PipelineError;
use clap::Parser;
use std::ffi::OsString;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// `println!` that does not panic when stdout is closed (`armcomfort inspect f | head`): the
/// rest of the output is dropped, as `cat` would.
macro_rules! say {
    ($($t:tt)*) => {{
        use std::io::Write as _;
        let _ = writeln!(std::io::stdout(), $($t)*);
    }};
}

mod commands;
mod flags;
mod hiargs;

use flags::{Cli, Command};

/// Runs the command line `args` (the program's name first) as the `armcomfort` binary does
/// and returns its exit status. A malformed command line prints clap's message and exits
/// the process, as the binary does.
pub fn run<I, T>(args: I) -> u8
where
    I: IntoIterator<Item = T>,
    T: Into<OsString> + Clone,
{
    let cli = Cli::parse_from(args);
    // Past a file-size limit (`ulimit -f`) the kernel kills the writer with SIGXFSZ, leaving
    // its partial file and no message; handled, the write fails with EFBIG and is reported.
    let _ = signal_hook::flag::register(
        signal_hook::consts::SIGXFSZ,
        Arc::new(AtomicBool::new(false)),
    );
    let result = match cli.command {
        Command::Import(a) => commands::import::run_import(a),
        Command::Convert(a) => commands::convert::run_convert(*a),
        Command::Inspect(a) => commands::inspect::run_inspect(a),
        Command::Model(a) => commands::model::run_model(a),
        Command::View(a) => commands::view::run_view(a),
        Command::Evaluate(a) => commands::evaluate::run_evaluate(*a),
        Command::Report(a) => commands::report::run_report(a),
    };
    match result {
        // The commands end with success or failure only.
        Ok(code) => u8::from(code != ExitCode::SUCCESS),
        Err(e) => {
            eprintln!("error: {e:#}");
            // Interrupted: the shell's convention, 128 + the signal.
            let signal = e.chain().find_map(|c| match c.downcast_ref() {
                Some(PipelineError::Interrupted { signal, .. }) => Some(*signal),
                _ => None,
            });
            signal.and_then(|s| u8::try_from(128 + s).ok()).unwrap_or(1)
        }
    }
}
