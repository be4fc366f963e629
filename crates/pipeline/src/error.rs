use thiserror::Error;

/// Errors of the import, convert and inspect commands. Every message names the file.
#[derive(Debug, Error)]
pub enum PipelineError {
    #[error(transparent)]
    Import(#[from] armcomfort_reader::ImportError),
    #[error(transparent)]
    Input(#[from] armcomfort_reader::McapInputError),
    #[error(transparent)]
    Write(#[from] armcomfort_writer::WriteError),
    /// A signal asked the command to stop; what it was writing has been removed.
    #[error("{file}: interrupted by {}; the partial output was removed", signal_name(*.signal))]
    Interrupted { file: String, signal: usize },
    /// Anything else about one file, already worded for the user.
    #[error("{file}: {message}")]
    File { file: String, message: String },
}

impl PipelineError {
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
