//! `armcomfort convert`: marker channels of an MCAP in, joint angles, torques and comfort out,
//! every input message copied unchanged. Two streaming passes over the input: the first
//! measures segment lengths, the rate and the heading; the second solves and writes. Memory
//! is bounded by the stages' delays, not by the input's length, and copied messages beyond a
//! few MiB wait for their solved frames in a temporary file (`CopyQueue`).

mod copy_queue;
mod first_pass;
mod handover;
mod metadata;
mod output;
mod summary;

pub use first_pass::first_pass_bytes;
pub(crate) use first_pass::{FirstPass, first_pass, resolve_map};
pub(crate) use summary::static_line;
pub use summary::{ConvertSummary, LongGaps, MarkerErrorSummary};

use crate::arm::{ArmOutput, ArmPipeline};
use crate::channel::{file_name, marker_channel, marker_channel_in};
use crate::error::PipelineError;
use crate::landmarks::{LandmarkMap, ResolvedMap, resolve};
use crate::marker_frames::{Clock, FrameDecoder, MarkerFrames};
use crate::presets::Preset;
use crate::setup::{Prepared, SetupOptions, prepare};
use crate::stats::RecordingStats;
use armcomfort_names::topics;
use armcomfort_reader::MessageReader;
use armcomfort_reader::mcap_input::{ChannelInfo, ReadOptions};
use armcomfort_writer::viz::{VizFrame, VizWriter};
use armcomfort_writer::{ArmFrame, ChannelId, OutputWriter, WriteOptions};
use copy_queue::{CopyQueue, spill_error};
use handover::{BATCH, Batch, Cmd, SPARE_MAX, ToWriter};
use metadata::metadata;
use output::{Carried, VizSetup, write_output};
use std::collections::{BTreeMap, HashMap, VecDeque};
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;
use summary::marker_error_summary;

#[derive(Clone, Debug)]
/// Everything a conversion (and an evaluation) runs with; built from a user's choices by
/// [`crate::options::SetupRequest::options`].
pub struct ConvertOptions {
    /// Landmark map; `None` detects a preset from the marker names.
    pub map: Option<LandmarkMap>,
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

/// The measured landmarks the solver was given (after gap filling and filtering).
pub const MEASURED_TOPIC: &str = topics::MEASURED_LANDMARKS;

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
        crate::frame::axis_name(p.up),
        p.up_source,
        crate::frame::axis_name(p.forward),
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
    crate::import::import_file(input, &imported, &crate::import::ImportOptions::default())?;
    let mut summary = convert_mcap(&imported, output, opts, progress)?;
    summary.input = input.display().to_string();
    Ok(summary)
}

/// Whether `path` names a C3D or TRC file (by its extension), which `convert` imports first.
fn is_marker_file(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| e.eq_ignore_ascii_case("c3d") || e.eq_ignore_ascii_case("trc"))
}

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
    let FirstPass {
        resolved,
        names,
        stats,
        map_label,
        messages: total,
        ..
    } = first_pass(input, &name, &channel, opts)?;
    let prepared = prepare(&stats, &opts.setup).map_err(|e| PipelineError::file(&name, e))?;
    progress(0, total);
    let mut summary = ConvertSummary {
        input: input.display().to_string(),
        output: output.display().to_string(),
        map: map_label.clone(),
        warnings: resolved.warnings.clone(),
        ..ConvertSummary::default()
    };
    summary.warnings.extend(prepared.warnings.iter().cloned());
    if let Some(p) = &prepared.setup.static_pose {
        // A static trial that was not still: its median pose calibrated the arm.
        summary.warnings.extend(p.warnings.iter().cloned());
    }
    let model = prepared.setup.model.clone();
    let joint_names = model.joint_names();
    let landmark_names: Vec<String> = ["shoulder", "elbow", "wrist", "hand"]
        .iter()
        .map(|s| s.to_string())
        .collect();
    let landmark_idx: Vec<usize> = landmark_names
        .iter()
        .filter_map(|n| model.landmark(n))
        .collect();
    if landmark_idx.len() != landmark_names.len() {
        return Err(PipelineError::file(
            &name,
            "the model lacks one of the shoulder, elbow, wrist, hand landmarks",
        ));
    }
    let mut pipeline = ArmPipeline::new(resolved, names.len(), prepared.setup.clone())
        .map_err(|e| PipelineError::file(&name, e))?;

    let writer = OutputWriter::create(output, &[input], &opts.write)?;
    for (p, bytes) in writer.removed_partials() {
        summary.warnings.push(format!(
            "removed {} ({:.1} MB), a partial output left by an earlier run that was killed",
            p.display(),
            *bytes as f64 / 1e6
        ));
    }
    let mut frames = marker_frames(input, &name, &channel, &names, opts)?;
    let mut seen: HashMap<u16, bool> = HashMap::new();
    let mut frame_id: Arc<str> = Arc::from("lab");
    let mut done = 0u64;
    let mut own_topics_skipped = false;
    let mut joint_states_skipped = false;
    let ros2_out = opts.write.profile == armcomfort_writer::Profile::Ros2;

    // Encoding, compression and writing run on a second thread, so they overlap with
    // reading and solving; the bounded channel keeps memory flat.
    let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(2048 / BATCH);
    let (back_tx, back) = std::sync::mpsc::sync_channel::<Batch>(2048 / BATCH + 2);
    let mut out = ToWriter::new(tx, back);
    let names_for_writer = (
        joint_names.clone(),
        landmark_names.clone(),
        landmark_idx.clone(),
    );
    let viz_setup = VizSetup {
        model: model.clone(),
        up: prepared.up,
        marker_names: names.clone(),
        rate_hz: opts.viz_rate_hz,
    };
    let result: Result<Carried, PipelineError> = std::thread::scope(|scope| {
        let handle = scope
            .spawn(move || write_output(writer, rx, back_tx, names_for_writer, viz_setup, input));
        let mut run = || -> Result<(), PipelineError> {
            while let Some((msg, frame)) = frames.next_message()? {
                done += 1;
                if let Some(signal) = interrupted(opts) {
                    return Err(PipelineError::Interrupted {
                        file: name.clone(),
                        signal,
                    });
                }
                if done.is_multiple_of(4096) {
                    progress(done, total);
                }
                let c = &msg.channel;
                let copy = *seen.entry(c.id).or_insert_with(|| {
                    use armcomfort_names::topics as viz;
                    // A converted file converted again: its outputs and viewer channels are
                    // written afresh, not copied beside the new ones.
                    let ours = [
                        topics::JOINT_ANGLES,
                        topics::JOINT_TORQUES,
                        topics::COMFORT,
                        topics::LANDMARKS,
                        MEASURED_TOPIC,
                        topics::MARKER_ERRORS,
                        topics::PLOT_ANGLE,
                        topics::PLOT_CAPACITY,
                        topics::PLOT_COMFORT,
                        topics::PLOT_DISCOMFORT,
                        viz::ROBOT_DESCRIPTION,
                        viz::TF,
                        viz::TF_STATIC,
                        viz::MARKER_POINTS,
                        viz::ARM_SCENE,
                        viz::JOINT_STATES,
                    ]
                    .contains(&c.topic.as_str());
                    own_topics_skipped |= ours;
                    // The ros2 profile writes `/joint_states` itself: a second publisher there
                    // (a ros2 output converted again) would drive robot_state_publisher twice.
                    let replaced = ros2_out && c.topic == viz::ROS2_JOINT_STATES;
                    joint_states_skipped |= replaced;
                    !ours && !replaced
                });
                if copy {
                    let data = out.bytes_of(&msg.data);
                    out.push(Cmd::Copy {
                        channel: Arc::clone(&msg.channel),
                        sequence: msg.sequence,
                        log_time: msg.log_time,
                        publish_time: msg.publish_time,
                        data,
                    })
                    .map_err(|e| PipelineError::file(&name, e))?;
                    summary.copied_messages += 1;
                }
                let Some(f) = frame else {
                    continue;
                };
                if !f.frame_id.is_empty() && *f.frame_id != *frame_id {
                    frame_id = Arc::from(f.frame_id);
                }
                if opts.viz_rate_hz.is_some() {
                    let p = out.points_of(f.points);
                    out.push(Cmd::Markers(f.log_time, p))
                        .map_err(|e| PipelineError::file(&name, e))?;
                }
                let fid = Arc::clone(&frame_id);
                let mut emit = |o: &ArmOutput| out.push(Cmd::Frame(o.clone(), Arc::clone(&fid)));
                pipeline
                    .push(f.log_time, f.time, f.points, &mut emit)
                    .map_err(|e| PipelineError::file(&name, e))?;
            }
            let fid = Arc::clone(&frame_id);
            let mut emit = |o: &ArmOutput| out.push(Cmd::Frame(o.clone(), Arc::clone(&fid)));
            pipeline
                .finish(&mut emit)
                .map_err(|e| PipelineError::file(&name, e))?;
            Ok(())
        };
        let r = run();
        let meta = r.is_ok().then(|| {
            metadata(
                &name,
                &prepared,
                opts,
                &pipeline,
                &summary,
                frames.decoder(),
            )
        });
        if let Some(m) = meta {
            let _ = out.push(Cmd::Metadata(m));
        }
        let _ = out.flush();
        drop(out);
        let written = handle
            .join()
            .map_err(|_| PipelineError::file(&name, "the output writer panicked"))?;
        // The writer fails only on its own errors (a failed read just closes its queue), and
        // then the reading side's error is merely that the writer stopped: report the cause.
        match (r, written) {
            (_, Err(e)) => Err(e),
            (Err(e), Ok(_)) => Err(e),
            (Ok(()), Ok(c)) => Ok(c),
        }
    });
    let carried = result?;
    summary.copied_attachments = carried.attachments;
    summary.copied_metadata = carried.metadata;
    summary.warnings.extend(carried.warnings);
    summary
        .warnings
        .extend(frames.reader().warnings().iter().cloned());
    summary.skipped_duplicates = frames.decoder().skipped_duplicates();
    let clock = frames.decoder().clock().unwrap_or(Clock::LogTime);
    summary.clock = clock.describe().to_string();
    let unstamped = frames.decoder().unstamped();
    if unstamped > 0 {
        summary.warnings.push(format!(
            "{name}: {unstamped} marker frames had no time stamp where the others had one \
             (timed by {}); they were skipped and filled as gaps",
            clock.describe()
        ));
    }
    if own_topics_skipped {
        summary.warnings.push(format!(
            "{name}: already had armcomfort output channels; they were replaced, not copied"
        ));
    }
    if joint_states_skipped {
        summary.warnings.push(format!(
            "{name}: its /joint_states was not copied: the ros2 profile writes the arm's own \
             there (convert with --profile protobuf to keep it)"
        ));
    }
    let zeros = frames.decoder().zeros();
    if zeros > 0 {
        summary.warnings.push(format!(
            "{name}: {} marker samples sat exactly at (0, 0, 0) without an occluded flag; they \
             were taken as occluded (the usual exporter convention for a lost marker)",
            zeros
        ));
    }
    if summary.skipped_duplicates > 0 {
        summary.warnings.push(format!(
            "{name}: {} marker frames repeated an earlier time stamp and were skipped",
            summary.skipped_duplicates
        ));
    }
    let t = &pipeline.totals;
    summary.frames = t.frames;
    summary.duration_s = match (stats.first_time, stats.last_time_s) {
        (Some(a), Some(b)) => b - a,
        _ => 0.0,
    };
    summary.hand_error_mean = if t.tracked > 0 {
        t.hand_error_sum / t.tracked as f64
    } else {
        0.0
    };
    summary.hand_error_max = t.hand_error_max;
    summary.peak_dcl = t.peak_dcl;
    summary.peak_joint = joint_names.get(t.peak_joint).cloned().unwrap_or_default();
    summary.peak_time_s = (t.peak_time_ns as f64 * 1e-9) - stats.first_time.unwrap_or(0.0);
    summary.filled_samples = pipeline.filled_samples().iter().map(|(_, n)| n).sum();
    summary.filled_frames = t.filled_frames;
    summary.filled_from_recording_frames = t.from_recording_frames;
    let fills = pipeline.fills_from_recording();
    summary.long_gaps = LongGaps {
        filled: fills.map(|f| f.gaps),
        too_long: fills.map(|f| f.too_long),
        unfillable: fills.map(|f| f.unfillable),
        partly_seen: fills.map(|f| f.partly_seen),
    };
    summary.held_frames = t.held;
    summary.beyond_capacity_frames = t.beyond_capacity;
    summary.outside_strength_frames = t.outside_strength;
    summary.out_of_reach_frames = t.out_of_reach;
    summary.hand_off_frames = t.hand_off;
    summary.hand_tolerance_m = pipeline.solver().hand_tolerance();
    summary.lengths = prepared.lengths.clone();
    summary.frame = frame_line(&prepared);
    (summary.up, summary.forward) = (prepared.up, prepared.forward);
    summary.task = pipeline.task().to_string();
    summary.track = prepared.setup.settings.track.as_str().to_string();
    summary.marker_errors = marker_error_summary(&landmark_names, &pipeline.totals);
    summary.joint_limits = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n.clone(), t.at_lower[j], t.at_upper[j]))
        .collect();
    summary.limiting_frames = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n.clone(), t.limiting[j]))
        .collect();
    let t0 = t.first_log_time_ns;
    summary.largest_steps = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let (d, at) = t.largest_step[j];
            (n.clone(), d, at.saturating_sub(t0) as f64 * 1e-9)
        })
        .collect();
    summary.step_marker_motion = t
        .step_marker_motion
        .iter()
        .take(joint_names.len())
        .copied()
        .collect();
    summary.static_trial = static_line(&prepared, pipeline.solver());
    summary.elapsed_s = started.elapsed().as_secs_f64();
    progress(done, done);
    Ok(summary)
}
