use thiserror::Error;

/// Errors from loading or validating a model, subject or strength profile.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A file could not be parsed; `what` names it, `message` is the parser's, with line and field.
    #[error("{what}: {message}")]
    Parse { what: String, message: String },
    /// A parsed value is wrong; `field` names where (e.g. `joints[3].axis`).
    #[error("{what}: {field}: {message}")]
    Invalid {
        what: String,
        field: String,
        message: String,
    },
}

impl ModelError {
    pub(crate) fn invalid(
        what: &str,
        field: impl Into<String>,
        message: impl Into<String>,
    ) -> Self {
        ModelError::Invalid {
            what: what.to_string(),
            field: field.into(),
            message: message.into(),
        }
    }
}

/// Errors from feeding the streaming solver.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SolveError {
    #[error("frame at t = {time} s: {what} is not finite (NaN or infinite)")]
    NonFinite { time: f64, what: &'static str },
    #[error(
        "frame at t = {time} s is not after the previous frame at t = {previous} s; time stamps must increase"
    )]
    NonIncreasingTime { time: f64, previous: f64 },
    #[error(
        "the first frame at t = {time} s has no hand target; the initial posture needs at least the hand"
    )]
    NoInitialTarget { time: f64 },
    #[error(
        "the hand orientation was given at t = {time} s but not in the first frame; the orientation task must be on from the start"
    )]
    OrientationNotCalibrated { time: f64 },
    #[error("joint-angle filter: {0}")]
    AngleFilter(#[from] armcomfort_filter::FilterError),
}

/// A TOML parse error on one line: "line L, column C: message".
pub(crate) fn toml_error(text: &str, what: &str, e: &toml::de::Error) -> ModelError {
    let message = match e.span() {
        Some(span) => {
            let before = &text[..span.start.min(text.len())];
            let line = before.matches('\n').count() + 1;
            let column = before.len() - before.rfind('\n').map_or(0, |i| i + 1) + 1;
            format!("line {line}, column {column}: {}", e.message().trim())
        }
        None => e.message().trim().to_string(),
    };
    ModelError::Parse {
        what: what.to_string(),
        message: message.replace('\n', " "),
    }
}
