use thiserror::Error;

/// Errors from loading or validating a model, subject or strength profile.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum ModelError {
    /// A file could not be parsed; `what` names it, `message` is the parser's, with line and field.
    #[error("{what}: {message}")]
    Parse {
        /// The file.
        what: String,
        /// The parser's message.
        message: String,
    },
    /// A parsed value is wrong; `field` names where (e.g. `joints[3].axis`).
    #[error("{what}: {field}: {message}")]
    Invalid {
        /// The file or value checked.
        what: String,
        /// Where in it.
        field: String,
        /// What is wrong.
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
    /// A value of the frame at `time` is NaN or infinite; `what` names it.
    #[error("frame at t = {time} s: {what} is not finite (NaN or infinite)")]
    NonFinite {
        /// The frame's time stamp (s).
        time: f64,
        /// Which value.
        what: &'static str,
    },
    /// Time stamps that do not increase.
    #[error(
        "frame at t = {time} s is not after the previous frame at t = {previous} s; time stamps must increase"
    )]
    NonIncreasingTime {
        /// The frame's time stamp (s).
        time: f64,
        /// The previous frame's (s).
        previous: f64,
    },
    /// The first frame has no hand target.
    #[error(
        "the first frame at t = {time} s has no hand target; the initial posture needs at least the hand"
    )]
    NoInitialTarget {
        /// The frame's time stamp (s).
        time: f64,
    },
    /// A hand orientation that the first frame did not have.
    #[error(
        "the hand orientation was given at t = {time} s but not in the first frame; the orientation task must be on from the start"
    )]
    OrientationNotCalibrated {
        /// The frame's time stamp (s).
        time: f64,
    },
    /// A static calibration given after the recording's first frame was solved.
    #[error(
        "the static calibration must come before the first frame; the frame at t = {time} s was already solved"
    )]
    CalibrationAfterStart {
        /// The last solved frame's time stamp (s).
        time: f64,
    },
    /// A static pose without the landmarks its calibration needs.
    #[error("the static pose has no {what}; the calibration needs it")]
    StaticPoseIncomplete {
        /// What is missing.
        what: &'static str,
    },
    /// The joint-angle filter rejected its settings or input.
    #[error("joint-angle filter: {0}")]
    AngleFilter(#[from] armcomfort_filter::FilterError),
}

/// A slice or workspace handed to a kinematics or dynamics algorithm that does not fit the
/// model (the `checked_*` algorithms return it; the plain ones panic on it in debug builds).
#[derive(Debug, Error, Clone, PartialEq)]
pub enum DimensionError {
    /// `what` (q, qd, qdd) has `got` entries where the model has `expected` joints.
    #[error("{what} has {got} entries; the model has {expected} joints")]
    Length {
        /// The slice's name.
        what: &'static str,
        /// Its length.
        got: usize,
        /// The model's joint count.
        expected: usize,
    },
    /// The `Data` workspace was made for a model with `got` joints.
    #[error("the Data workspace was made for {got} joints; the model has {expected}")]
    Workspace {
        /// Its joint count.
        got: usize,
        /// The model's.
        expected: usize,
    },
    /// The `Data` workspace holds the kinematics of another posture than the q given.
    #[error(
        "the Data workspace holds the kinematics of another posture; run forward_kinematics first"
    )]
    StalePosture,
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
