//! The pipeline's errors: every one names the file it is about.

use thiserror::Error;

/// Errors of the import, convert and inspect commands. Every message names the file.
#[derive(Debug, Error)]
pub enum PipelineError {
    /// A recording could not be imported.
    #[error(transparent)]
    Import(#[from] armcomfort_reader::ImportError),
    /// An MCAP input could not be read.
    #[error(transparent)]
    Input(#[from] armcomfort_reader::McapInputError),
    /// An output could not be written.
    #[error(transparent)]
    Write(#[from] armcomfort_writer::WriteError),
    /// A signal asked the command to stop; what it was writing has been removed.
    #[error("{file}: interrupted by {}; the partial output was removed", signal_name(*.signal))]
    Interrupted {
        /// The file being converted.
        file: String,
        /// The signal's number.
        signal: usize,
    },
    /// Anything else about one file, already worded for the user.
    #[error("{file}: {message}")]
    File {
        /// The file's name.
        file: String,
        /// What is wrong, and what to do.
        message: String,
    },
}

impl PipelineError {
    /// An error about `file`, worded by `message`.
    pub fn file(file: impl Into<String>, message: impl Into<String>) -> Self {
        PipelineError::File {
            file: file.into(),
            message: message.into(),
        }
    }
}

/// SIGINT and friends by name, for messages.
pub fn signal_name(signal: usize) -> String {
    match signal {
        1 => "SIGHUP".into(),
        2 => "SIGINT (Ctrl-C)".into(),
        15 => "SIGTERM".into(),
        n => format!("signal {n}"),
    }
}
