//! The `armcomfort` binary: the command line of [`armcomfort_cli::run`].

use std::process::ExitCode;

fn main() -> ExitCode {
    ExitCode::from(armcomfort_cli::run(std::env::args_os()))
}
