//! `armcomfort convert`: marker channels of an MCAP in, joint angles, torques and comfort out,
//! every input message copied unchanged. Two streaming passes over the input: the first
//! measures segment lengths, the rate and the heading; the second solves and writes, each arm
//! the map gives (one, or both into one file: `arms.rs`) from the same frames. Memory
//! is bounded by the stages' delays, not by the input's length, and copied messages beyond a
//! few MiB wait for their solved frames in a temporary file (`CopyQueue`).

mod arms;
mod copy_queue;
mod first_pass;
mod handover;
mod metadata;
mod output;
mod solve_loop;
mod summary;

pub(crate) use arms::arm_options;
pub use first_pass::first_pass_bytes;
pub(crate) use first_pass::{FirstPass, first_pass, resolve_map};
pub(crate) use summary::static_line;
pub use summary::{ConvertSummary, LongGaps, MarkerErrorSummary};

use crate::error::PipelineError;
use crate::input::channel::{file_name, marker_channel, marker_channel_in};
use crate::input::marker_frames::{Clock, FrameDecoder, MarkerFrames};
use crate::output::side_records::{Keep, SideCopied, copy_side_records};
use crate::setup::landmarks::{MarkerMap, ResolvedMap, resolve};
use crate::setup::presets::Preset;
use crate::setup::stats::RecordingStats;
use crate::setup::{Prepared, SetupOptions, prepare};
use crate::stages::arm::{ArmOutput, ArmPipeline};
use armcomfort_names::topics;
use armcomfort_reader::MessageReader;
use armcomfort_reader::mcap_input::{ChannelInfo, ReadOptions};
use armcomfort_writer::viz::{VizFrame, VizWriter};
use armcomfort_writer::{ArmFrame, ChannelId, OutputWriter, WriteOptions};
use arms::{ArmChoice, choose_arms};
use copy_queue::{CopyQueue, spill_error};
use handover::{BATCH, Batch, Cmd, SPARE_MAX, ToWriter};
use metadata::file_metadata;
use output::{ArmWriterSetup, WriterSetup, write_output};
use solve_loop::{Solved, solve_loop};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use summary::{marker_error_summary, summarize};

#[derive(Clone, Debug)]
/// Everything a conversion (and an evaluation) runs with; built from a user's choices by
/// [`crate::setup::options::SetupRequest::options`].
pub struct ConvertOptions {
    /// Landmark map; `None` detects a preset from the marker names.
    pub map: Option<MarkerMap>,
    /// A map naming both arms (`MarkerMap::parse_arms`), one per side; `map` is then the
    /// `setup.side` arm's.
    pub arm_maps: Vec<(crate::setup::landmarks::Side, MarkerMap)>,
    /// Solve only `setup.side`'s arm where both are mapped (`--side` given).
    pub only_side: bool,
    /// The static trial's file (`setup.static_pose` is `setup.side`'s arm read from it): read
    /// again for the other arm of a two-armed conversion.
    pub static_trial: Option<std::path::PathBuf>,
    /// Without `map`: the built-in preset the names must follow (`None` detects one).
    pub preset: Option<Preset>,
    /// The subject, model, solver and marker processing.
    pub setup: SetupOptions,
    /// The marker channel's topic when the input has several.
    pub channel: Option<String>,
    /// How the output MCAP is written (compression, overwriting).
    pub write: WriteOptions,
    /// Skip corrupted input chunks with a warning instead of failing.
    pub skip_corrupt_chunks: bool,
    /// Viewer channels (`/tf`, `/tf_static`, `/robot_description`, `/markers/points`, `/arm/scene`,
    /// `/arm/joint_states`): `None` = none, `Some(0.0)` = every frame, `Some(hz)` = at most
    /// that rate (the data channels always carry every frame).
    pub viz_rate_hz: Option<f64>,
    /// Where the subject and strength profile came from, for the metadata.
    pub subject_source: String,
    /// Where the strength profile came from, for the metadata.
    pub profile_source: String,
    /// Set to a signal number (by the binary's signal handler) to stop: the conversion
    /// ends with [`PipelineError::Interrupted`] and leaves no output behind.
    pub interrupt: Option<Arc<AtomicUsize>>,
}

/// The signal that asked the conversion to stop, if one did.
fn interrupted(opts: &ConvertOptions) -> Option<usize> {
    opts.interrupt
        .as_ref()
        .map(|f| f.load(Ordering::Relaxed))
        .filter(|&s| s != 0)
}

/// The marker frames of `input`, read whole (not sampled), in the marker order `names`.
pub(crate) fn marker_frames(
    input: &Path,
    name: &str,
    channel: &Arc<ChannelInfo>,
    names: &[String],
    opts: &ConvertOptions,
) -> Result<MarkerFrames, PipelineError> {
    let ro = ReadOptions {
        skip_corrupt_chunks: opts.skip_corrupt_chunks,
        ..ReadOptions::default()
    };
    let decoder = FrameDecoder::new(name, channel, Some(names), opts.setup.units_m)?;
    MarkerFrames::open(input, ro, decoder)
}

/// E.g. "up +Z (the trunk markers ...), forward -X (the trunk markers (back to front) ...)".
pub fn frame_line(p: &crate::setup::Prepared) -> String {
    format!(
        "up {} ({}), forward {} ({})",
        crate::setup::frame::axis_name(p.up),
        p.up_source,
        crate::setup::frame::axis_name(p.forward),
        p.heading_source
    )
}

/// Converts one file: an MCAP recording, or a C3D or TRC file (by its extension), imported
/// first. `progress(0, total)` is called once the first pass (a sample of the file for lengths,
/// rate and heading) is done and the solve starts, then `progress(done, total)` every few
/// thousand messages.
pub fn convert(
    input: &Path,
    output: &Path,
    opts: &ConvertOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ConvertSummary, PipelineError> {
    if !is_marker_file(input) {
        return convert_mcap(input, output, opts, progress);
    }
    // A C3D or TRC recording: imported first, as `armcomfort import` writes it, into a
    // temporary MCAP under the input's own file name (so messages and metadata name the
    // recording); the output then carries that /markers channel.
    armcomfort_writer::check_output_path(output, &[input], opts.write.force)?;
    let name = file_name(input);
    let dir = tempfile::tempdir()
        .map_err(|e| PipelineError::file(&name, format!("cannot make a temporary folder: {e}")))?;
    let imported = dir.path().join(&name);
    crate::commands::import::import_file(
        input,
        &imported,
        &crate::commands::import::ImportOptions::default(),
    )?;
    let mut summary = convert_mcap(&imported, output, opts, progress)?;
    summary.input = input.display().to_string();
    Ok(summary)
}

/// Whether `path` names a C3D or TRC file (by its extension), which `convert` imports first.
pub(crate) fn is_marker_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("c3d") || e.eq_ignore_ascii_case("trc"))
}

/// One arm being solved: which, its options, its set-up and its streaming pipeline.
pub(super) struct ArmRun {
    choice: ArmChoice,
    opts: ConvertOptions,
    prepared: Prepared,
    pipeline: ArmPipeline,
}

impl ArmRun {
    /// "left arm: " in a file with both arms, for its warnings; "" for the one arm.
    fn tag(&self) -> String {
        self.choice
            .side
            .map(|s| format!("{} arm: ", crate::setup::landmarks::side_name(s)))
            .unwrap_or_default()
    }
}

/// Each arm of the first pass set up for solving, and their warnings.
fn set_up_arms(
    first: &FirstPass,
    opts: &ConvertOptions,
) -> Result<(Vec<ArmRun>, Vec<String>), PipelineError> {
    let name = &first.name;
    let mut runs = Vec::new();
    let mut warnings = Vec::new();
    for a in &first.arms {
        let o = arm_options(opts, &a.choice)?;
        let prepared = prepare(&a.stats, &o.setup).map_err(|e| PipelineError::file(name, e))?;
        let pipeline = ArmPipeline::new(
            a.resolved.clone(),
            first.names.len(),
            prepared.setup.clone(),
        )
        .map_err(|e| PipelineError::file(name, e))?;
        let run = ArmRun {
            choice: a.choice.clone(),
            opts: o,
            prepared,
            pipeline,
        };
        let tag = run.tag();
        let static_warnings = run
            .prepared
            .setup
            .static_pose
            .iter()
            .flat_map(|p| &p.warnings);
        // A static trial that was not still: its median pose calibrated the arm.
        for w in a
            .resolved
            .warnings
            .iter()
            .chain(&run.prepared.warnings)
            .chain(static_warnings)
        {
            warnings.push(format!("{tag}{w}"));
        }
        runs.push(run);
    }
    let ups: Vec<(&str, [f64; 3])> = runs
        .iter()
        .map(|r| {
            let side = r
                .choice
                .side
                .map_or("one", crate::setup::landmarks::side_name);
            (side, r.prepared.up)
        })
        .collect();
    warnings.extend(arms::up_disagreement(&ups));
    warnings.extend(first.notes.iter().cloned());
    Ok((runs, warnings))
}

/// The shoulder, elbow, wrist and hand landmarks of `model`, by index.
fn landmark_indices(
    model: &armcomfort_solver::Model,
    name: &str,
) -> Result<Vec<usize>, PipelineError> {
    let idx: Vec<usize> = LANDMARK_NAMES
        .iter()
        .filter_map(|n| model.landmark(n))
        .collect();
    if idx.len() != LANDMARK_NAMES.len() {
        return Err(PipelineError::file(
            name,
            "the model lacks one of the shoulder, elbow, wrist, hand landmarks",
        ));
    }
    Ok(idx)
}

/// The landmarks every arm's frames carry, in their order.
pub(super) const LANDMARK_NAMES: [&str; 4] = ["shoulder", "elbow", "wrist", "hand"];

fn convert_mcap(
    input: &Path,
    output: &Path,
    opts: &ConvertOptions,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<ConvertSummary, PipelineError> {
    let started = Instant::now();
    let name = file_name(input);
    let channel = marker_channel(input, &name, opts.channel.as_deref())?;
    // Fail before any work on an output that cannot be written.
    armcomfort_writer::check_output_path(output, &[input], opts.write.force)?;
    let first = first_pass(input, &name, &channel, opts)?;
    let (mut arms, mut warnings) = set_up_arms(&first, opts)?;
    progress(0, first.messages);
    let writer = OutputWriter::create(output, &[input], &opts.write)?;
    for (p, bytes) in writer.removed_partials() {
        warnings.push(format!(
            "removed {} ({:.1} MB), a partial output left by an earlier run that was killed",
            p.display(),
            *bytes as f64 / 1e6
        ));
    }
    let mut frames = marker_frames(input, &name, &channel, &first.names, opts)?;
    let setup = WriterSetup {
        arms: arms
            .iter()
            .map(|a| {
                let model = &a.prepared.setup.model;
                Ok(ArmWriterSetup {
                    side: a
                        .choice
                        .side
                        .map(|s| crate::setup::landmarks::side_name(s).to_string()),
                    joint_names: model.joint_names(),
                    landmark_idx: landmark_indices(model, &name)?,
                    up: a.prepared.up,
                })
            })
            .collect::<Result<_, PipelineError>>()?,
        marker_names: first.names.clone(),
        rate_hz: opts.viz_rate_hz,
    };
    let solved = solve_loop(
        input,
        &name,
        opts,
        first.messages,
        &mut arms,
        &mut frames,
        writer,
        setup,
        progress,
    )?;
    let mut summary = summarize(input, output, &first, &arms, &frames, &solved);
    summary.warnings.splice(0..0, warnings);
    summary.elapsed_s = started.elapsed().as_secs_f64();
    progress(solved.done, solved.done);
    Ok(summary)
}
