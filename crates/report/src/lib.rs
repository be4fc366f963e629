//! `armcomfort report`: plots of an armcomfort output MCAP as one HTML page or one SVG.
//!
//! [`decode`] turns the bytes of a file written by `armcomfort convert` (either profile: the
//! ros2 profile's `armcomfort_msgs` read as their protobuf twins,
//! `armcomfort_reader::ros2::converted`) into time series
//! ([`ReportData`]); [`render()`] draws one panel per plotted quantity (every joint's angle,
//! torque and discomfort; dcl* shaded by the limiting joint, with a strip of the flagged frames;
//! predicted against measured elbow and wrist per axis with R^2 and mean absolute error);
//! [`write_report`] does both for a file
//! and writes the result atomically. Every panel carries `data-plot="…"` and summary
//! attributes of what it plots, and the report embeds the same as JSON
//! (`<script type="application/json" id="armcomfort-report-data">`), so the numbers can be
//! checked against the file.
//!
//! # Files with both arms
//!
//! A conversion of both arms writes each arm's channels as `/arm/<side>/...` and lists the
//! arms in its `armcomfort` metadata record (`arms` = `right,left`); [`file_arms`] reads
//! that. [`decode_arm`] decodes one arm (`None`: the first), [`decode_arms`] every arm, and
//! [`render_arms`] / [`write_report`] put them on one page:
//!
//! - after the file's header (input, and links to the arms), each arm is a
//!   `<section class="arm" id="arm-<side>" data-arm="<side>">` (in the SVG a
//!   `<g id="arm-<side>" data-arm="<side>">`) headed "Right arm" / "Left arm", with that
//!   arm's facts (duration, frames, rate, joints, flagged frames, notes) and its sections,
//!   whose ids are `<side>-angles`, `<side>-torques`, `<side>-comfort`, `<side>-dcl_star`
//!   and `<side>-landmarks`, and whose intros name the arm's own channels;
//! - every panel carries `data-arm="<side>"` before its `data-plot`, whose ids are a one-arm
//!   report's (`angle:elbow_flexion`: joint names are unprefixed), so `(data-arm, data-plot)`
//!   names a panel;
//! - the JSON is `{"generator", "file", "sides": ["right", "left"], "arms": {"right": {...},
//!   "left": {...}}}`, each arm's object holding `side` and exactly the fields a one-arm
//!   report's JSON has besides `generator` and `file` (`frames`, `duration_s`, `rate_hz`,
//!   `joints`, `flags`, `notes`, `panels`), so an arm's object equals the one-arm report of
//!   that side's conversion in those fields.
//!
//! [`write_arm_report`] with a side (`armcomfort report --side left`) writes the same page
//! with that arm alone; a side the file does not hold is [`ReportError::NoSuchArm`], naming
//! the arms it holds. A file with one arm gives the one-arm page, unchanged.

#![warn(missing_docs)]

use armcomfort_writer::{AtomicFile, WriteError};
use std::fs;
use std::io::{self, Write as _};
use std::path::{Path, PathBuf};

mod data;
mod plot;
mod render;
mod stats;

pub use data::{
    AXES, COMPARED_LANDMARKS, FLAG_NAMES, FileArms, FlagCount, JointSeries, LandmarkAxis,
    ReportData, Series, TorqueSeries, decode, decode_arm, decode_arms, file_arms,
};
pub use plot::PanelMeta;
pub use render::{DATA_ID, Format, Rendered, render, render_arms};
pub use stats::{Fit, Summary, fit};

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error(
        "{}: unknown report format; name the output .html, .htm or .svg",
        .path.display()
    )]
    /// The output's extension names no report format.
    UnknownFormat {
        /// The output.
        path: PathBuf,
    },
    #[error("output file {} already exists; pass --force to overwrite it", .path.display())]
    /// The output exists and `force` was not given.
    OutputExists {
        /// The output.
        path: PathBuf,
    },
    #[error("output directory {} does not exist", .dir.display())]
    /// The output's directory does not exist.
    OutputDirMissing {
        /// The directory.
        dir: PathBuf,
    },
    #[error("output path {} is a directory, not a file", .path.display())]
    /// The output is a directory.
    OutputIsDirectory {
        /// The output.
        path: PathBuf,
    },
    #[error("refusing to overwrite the input {} with the report", .path.display())]
    /// The output is the input.
    OutputIsInput {
        /// The input.
        path: PathBuf,
    },
    #[error("cannot read {}: {error}", .path.display())]
    /// The input could not be read.
    Read {
        /// The input.
        path: PathBuf,
        /// Why.
        error: io::Error,
    },
    #[error(
        "{file}: not an MCAP file: {reason}; check that this is a file written by `armcomfort convert`"
    )]
    /// The input is not an MCAP file.
    NotMcap {
        /// The input's name.
        file: String,
        /// What gives it away.
        reason: String,
    },
    #[error("{file}: cannot read the MCAP: {message}")]
    /// The input is an MCAP file that cannot be read whole.
    Mcap {
        /// The input's name.
        file: String,
        /// What is wrong.
        message: String,
    },
    /// The reader's refusal (a corrupt chunk, a damaged record); its message names the file.
    #[error(transparent)]
    Input(#[from] armcomfort_reader::McapInputError),
    #[error("no {topic} messages in {file}: is this a file written by `armcomfort convert`?")]
    /// A channel every converted file has is missing.
    MissingChannel {
        /// The input's name.
        file: String,
        /// The channel's topic (`/arm/<side>/...` for an arm of a two-arm file).
        topic: String,
    },
    #[error("{file} has no {side} arm: {held}")]
    /// The side asked for is not an arm of the file.
    NoSuchArm {
        /// The input's name.
        file: String,
        /// The side asked for.
        side: String,
        /// The arms the file holds, and what to ask for instead.
        held: String,
    },
    #[error(
        "{topic} in {file} holds {found} messages, not protobuf {expected} or ros2msg {ros2}: is this a file written by `armcomfort convert`?"
    )]
    /// A channel holds other messages than convert writes on it.
    WrongSchema {
        /// The input's name.
        file: String,
        /// The channel's topic.
        topic: String,
        /// Its schema and encoding.
        found: String,
        /// The schema convert writes.
        expected: &'static str,
        /// Its twin in the ros2 profile.
        ros2: &'static str,
    },
    #[error("{file}: message {index} on {topic} is not a valid {expected}: {message}")]
    /// A message does not decode.
    Decode {
        /// The input's name.
        file: String,
        /// The channel's topic.
        topic: String,
        /// The message's index on the channel.
        index: usize,
        /// The schema it should have.
        expected: &'static str,
        /// The decoder's complaint.
        message: String,
    },
    #[error("drawing the {plot} plot failed: {message}")]
    /// A plot could not be drawn.
    Draw {
        /// The plot's id.
        plot: String,
        /// The plotting library's complaint.
        message: String,
    },
    #[error("{0}")]
    /// Any other refusal of the output.
    Output(String),
    #[error("{context} {}: {error}", .path.display())]
    /// The report could not be written.
    Write {
        /// What was being done.
        context: &'static str,
        /// The file.
        path: PathBuf,
        /// Why it failed.
        error: io::Error,
    },
}

impl Format {
    /// The format named by `path`'s extension: .html / .htm or .svg (any case).
    pub fn from_path(path: &Path) -> Result<Format, ReportError> {
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase);
        match ext.as_deref() {
            Some("html" | "htm") => Ok(Format::Html),
            Some("svg") => Ok(Format::Svg),
            _ => Err(ReportError::UnknownFormat {
                path: path.to_path_buf(),
            }),
        }
    }
}

/// What [`write_report`] wrote.
#[derive(Debug, Clone)]
pub struct Written {
    /// The report written.
    pub path: PathBuf,
    /// HTML or SVG.
    pub format: Format,
    /// Its size.
    pub bytes: u64,
    /// Plots drawn.
    pub panels: usize,
    /// Arm frames plotted (of the first arm reported).
    pub frames: usize,
    /// Their span (s).
    pub duration_s: f64,
    /// The arms reported of a file with both arms, in page order; empty for a one-arm file.
    pub arms: Vec<String>,
}

/// Refuses outputs that cannot or must not be written, before any work is done: the writer's
/// checks, which [`AtomicFile::create`] repeats when the report is written.
fn check_output(input: &Path, output: &Path, force: bool) -> Result<(), ReportError> {
    armcomfort_writer::check_output_path(output, &[input], force).map_err(output_error)
}

/// The writer's refusals as this crate's errors (their messages are the same kind).
fn output_error(e: WriteError) -> ReportError {
    match e {
        WriteError::OutputExists { path } => ReportError::OutputExists { path },
        WriteError::OutputDirMissing { dir } => ReportError::OutputDirMissing { dir },
        WriteError::OutputIsDirectory { path } => ReportError::OutputIsDirectory { path },
        WriteError::OutputIsInput { path } => ReportError::OutputIsInput { path },
        WriteError::Io {
            context,
            path,
            error,
        } => ReportError::Write {
            context,
            path,
            error,
        },
        other => ReportError::Output(other.to_string()),
    }
}

/// Reads the armcomfort output MCAP `input` and writes its report to `output` (HTML or SVG by
/// the extension), every arm of a file with both. The report is written to a hidden
/// temporary file beside `output` and renamed into place when complete, so a failed run
/// leaves nothing that looks like a report. An existing `output` is replaced only with `force`.
pub fn write_report(input: &Path, output: &Path, force: bool) -> Result<Written, ReportError> {
    write_arm_report(input, output, force, None)
}

/// [`write_report`] of one arm: `side` `Some` reports only that arm of a file with both (on
/// the page layout of a two-arm report, with that arm alone); on a one-arm file it must name
/// the file's own arm ([`ReportError::NoSuchArm`] otherwise). `None` reports every arm.
pub fn write_arm_report(
    input: &Path,
    output: &Path,
    force: bool,
    side: Option<&str>,
) -> Result<Written, ReportError> {
    let format = Format::from_path(output)?;
    check_output(input, output, force)?;
    let bytes = fs::read(input).map_err(|error| ReportError::Read {
        path: input.to_path_buf(),
        error,
    })?;
    let name = input.file_name().map_or_else(
        || input.display().to_string(),
        |n| n.to_string_lossy().into_owned(),
    );
    let arms = match side {
        Some(s) => vec![decode_arm(&bytes, &name, Some(s))?],
        None => decode_arms(&bytes, &name)?,
    };
    let rendered = render_arms(&arms, format)?;

    let mut out = AtomicFile::create(output, &[input], force).map_err(output_error)?;
    out.file()
        .write_all(rendered.text.as_bytes())
        .map_err(|error| ReportError::Write {
            context: "cannot write",
            path: out.path().to_path_buf(),
            error,
        })?;
    out.finish().map_err(output_error)?;
    Ok(Written {
        path: output.to_path_buf(),
        format,
        bytes: rendered.text.len() as u64,
        panels: rendered.panels,
        frames: arms.first().map_or(0, |a| a.frames),
        duration_s: arms.first().map_or(0.0, |a| a.duration_s),
        arms: arms.iter().filter_map(|a| a.arm.clone()).collect(),
    })
}

#[cfg(test)]
mod tests;
