//! The `armcomfort` binary: parses the command line (`flags`), checks it once into library
//! options (`hiargs`) and dispatches to one module per command (`commands`), each a library
//! call in `armcomfort-pipeline`; errors are reported here, with the exit code.

use armcomfort_pipeline::error::PipelineError;
use clap::Parser;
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

fn main() -> ExitCode {
    let cli = Cli::parse();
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
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            // Interrupted: the shell's convention, 128 + the signal.
            let signal = e.chain().find_map(|c| match c.downcast_ref() {
                Some(PipelineError::Interrupted { signal, .. }) => Some(*signal),
                _ => None,
            });
            match signal.and_then(|s| u8::try_from(128 + s).ok()) {
                Some(code) => ExitCode::from(code),
                None => ExitCode::FAILURE,
            }
        }
    }
}
