//! `armcomfort convert`: marker channels of an MCAP in, joint angles, torques and comfort out,
//! every input message copied unchanged. Two streaming passes over the input: the first
//! measures segment lengths, the rate and the heading; the second solves and writes. Memory
//! is bounded by the stages' delays, not by the input's length, and copied messages beyond a
//! few MiB wait for their solved frames in a temporary file (`CopyQueue`).

mod arms;
mod copy_queue;
mod first_pass;
mod handover;
mod metadata;
mod output;
mod summary;

pub(crate) use arms::arm_options;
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
use arms::{ArmChoice, choose_arms};
use copy_queue::{CopyQueue, spill_error};
use handover::{BATCH, Batch, Cmd, SPARE_MAX, ToWriter};
use metadata::metadata;
use output::{ArmWriterSetup, Carried, WriterSetup, write_output};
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
    /// A map naming both arms (`LandmarkMap::parse_arms`), one per side; `map` is then the
    /// `setup.side` arm's.
    pub arm_maps: Vec<(crate::landmarks::Side, LandmarkMap)>,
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
            .map(|s| format!("{} arm: ", crate::landmarks::side_name(s)))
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
                let model = a.prepared.setup.model.clone();
                Ok(ArmWriterSetup {
                    side: a
                        .choice
                        .side
                        .map(|s| crate::landmarks::side_name(s).to_string()),
                    joint_names: model.joint_names(),
                    landmark_idx: landmark_indices(&model, &name)?,
                    model,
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

/// What the solve loop did beside the arms' own totals.
pub(super) struct Solved {
    carried: Carried,
    done: u64,
    copied_messages: u64,
    own_topics_skipped: bool,
    joint_states_skipped: bool,
}

/// Whether an input channel on `topic` is an earlier conversion's own output, written afresh
/// rather than copied: a converted file converted again.
fn is_own_topic(topic: &str) -> bool {
    const SHARED: [&str; 6] = [
        topics::ROBOT_DESCRIPTION,
        topics::TF,
        topics::TF_STATIC,
        topics::MARKER_POINTS,
        topics::ARM_SCENE,
        topics::JOINT_STATES,
    ];
    SHARED.contains(&topic)
        || [None, Some("right"), Some("left")].iter().any(|side| {
            topics::PER_ARM
                .iter()
                .any(|t| topics::of_arm(t, *side) == topic)
        })
}

/// The second pass: every input message copied (in a batch to the writer thread), every
/// marker frame solved by each arm, the solved frames handed to the writer; then the metadata.
#[allow(clippy::too_many_arguments)]
fn solve_loop(
    input: &Path,
    name: &str,
    opts: &ConvertOptions,
    total: u64,
    arms: &mut [ArmRun],
    frames: &mut MarkerFrames,
    writer: OutputWriter,
    setup: WriterSetup,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<Solved, PipelineError> {
    // Encoding, compression and writing run on a second thread, so they overlap with
    // reading and solving; the bounded channel keeps memory flat.
    let (tx, rx) = std::sync::mpsc::sync_channel::<Batch>(2048 / BATCH);
    let (back_tx, back) = std::sync::mpsc::sync_channel::<Batch>(2048 / BATCH + 2);
    let mut out = ToWriter::new(tx, back);
    let mut state = LoopState {
        seen: HashMap::new(),
        frame_id: Arc::from("lab"),
        done: 0,
        copied: 0,
        own_topics_skipped: false,
        joint_states_skipped: false,
    };
    std::thread::scope(|scope| {
        let handle = scope.spawn(move || write_output(writer, rx, back_tx, setup, input));
        let r = read_and_solve(
            name, opts, total, arms, frames, &mut out, &mut state, progress,
        );
        if r.is_ok() {
            let meta = file_metadata(name, arms, frames.decoder());
            let _ = out.push(Cmd::Metadata(meta));
        }
        let _ = out.flush();
        drop(out);
        let written = handle
            .join()
            .map_err(|_| PipelineError::file(name, "the output writer panicked"))?;
        // The writer fails only on its own errors (a failed read just closes its queue), and
        // then the reading side's error is merely that the writer stopped: report the cause.
        match (r, written) {
            (_, Err(e)) => Err(e),
            (Err(e), Ok(_)) => Err(e),
            (Ok(()), Ok(carried)) => Ok(Solved {
                carried,
                done: state.done,
                copied_messages: state.copied,
                own_topics_skipped: state.own_topics_skipped,
                joint_states_skipped: state.joint_states_skipped,
            }),
        }
    })
}

/// The reading side's running state.
struct LoopState {
    /// Per input channel: whether it is copied.
    seen: HashMap<u16, bool>,
    frame_id: Arc<str>,
    done: u64,
    copied: u64,
    own_topics_skipped: bool,
    joint_states_skipped: bool,
}

#[allow(clippy::too_many_arguments)]
fn read_and_solve(
    name: &str,
    opts: &ConvertOptions,
    total: u64,
    arms: &mut [ArmRun],
    frames: &mut MarkerFrames,
    out: &mut ToWriter,
    st: &mut LoopState,
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<(), PipelineError> {
    let ros2_out = opts.write.profile == armcomfort_writer::Profile::Ros2;
    let fail = |e: String| PipelineError::file(name, e);
    while let Some((msg, frame)) = frames.next_message()? {
        st.done += 1;
        if let Some(signal) = interrupted(opts) {
            return Err(PipelineError::Interrupted {
                file: name.to_string(),
                signal,
            });
        }
        if st.done.is_multiple_of(4096) {
            progress(st.done, total);
        }
        let c = &msg.channel;
        let copy = *st.seen.entry(c.id).or_insert_with(|| {
            let ours = is_own_topic(&c.topic);
            st.own_topics_skipped |= ours;
            // The ros2 profile writes `/joint_states` itself: a second publisher there
            // (a ros2 output converted again) would drive robot_state_publisher twice.
            let replaced = ros2_out && c.topic == topics::ROS2_JOINT_STATES;
            st.joint_states_skipped |= replaced;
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
            .map_err(fail)?;
            st.copied += 1;
        }
        let Some(f) = frame else {
            continue;
        };
        if !f.frame_id.is_empty() && *f.frame_id != *st.frame_id {
            st.frame_id = Arc::from(f.frame_id);
        }
        if opts.viz_rate_hz.is_some() {
            let p = out.points_of(f.points);
            out.push(Cmd::Markers(f.log_time, p)).map_err(fail)?;
        }
        for (k, arm) in arms.iter_mut().enumerate() {
            let fid = Arc::clone(&st.frame_id);
            let mut emit = |o: &ArmOutput| out.push(Cmd::Frame(k, o.clone(), Arc::clone(&fid)));
            arm.pipeline
                .push(f.log_time, f.time, f.points, &mut emit)
                .map_err(fail)?;
        }
    }
    for (k, arm) in arms.iter_mut().enumerate() {
        let fid = Arc::clone(&st.frame_id);
        let mut emit = |o: &ArmOutput| out.push(Cmd::Frame(k, o.clone(), Arc::clone(&fid)));
        arm.pipeline.finish(&mut emit).map_err(fail)?;
    }
    Ok(())
}

/// The metadata records: `armcomfort` (the first arm's, with `arms` naming both in a file with
/// two), and in a file with two arms one `armcomfort/<side>` record per arm.
fn file_metadata(
    name: &str,
    arms: &[ArmRun],
    decoder: &FrameDecoder,
) -> Vec<(String, BTreeMap<String, String>)> {
    let per_arm: Vec<(Option<&'static str>, BTreeMap<String, String>)> = arms
        .iter()
        .map(|a| {
            let side = a.choice.side.map(crate::landmarks::side_name);
            let m = metadata(
                name,
                &a.prepared,
                &a.opts,
                &a.pipeline,
                &a.choice.label,
                decoder,
            );
            (side, m)
        })
        .collect();
    let sides: Vec<&str> = per_arm.iter().filter_map(|(s, _)| *s).collect();
    let mut out = Vec::new();
    if let Some((_, m)) = per_arm.first() {
        let mut m = m.clone();
        if !sides.is_empty() {
            m.insert("arms".into(), sides.join(","));
        }
        out.push(("armcomfort".to_string(), m));
    }
    for (side, m) in per_arm {
        if let Some(s) = side {
            out.push((format!("armcomfort/{s}"), m));
        }
    }
    out
}

/// The file's summary: the first arm's figures at the top, every arm's in `arms` when there
/// are two, and what the conversion did to the file.
fn summarize(
    input: &Path,
    output: &Path,
    first: &FirstPass,
    arms: &[ArmRun],
    frames: &MarkerFrames,
    solved: &Solved,
) -> ConvertSummary {
    let name = &first.name;
    let mut per_arm: Vec<ConvertSummary> = arms
        .iter()
        .zip(&first.arms)
        .map(|(a, p)| arm_summary(a, &p.stats))
        .collect();
    for (s, a) in per_arm.iter_mut().zip(&first.arms) {
        s.duration_s = match (a.stats.first_time, a.stats.last_time_s) {
            (Some(x), Some(y)) => y - x,
            _ => 0.0,
        };
    }
    let mut summary = per_arm.first().cloned().unwrap_or_default();
    summary.input = input.display().to_string();
    summary.output = output.display().to_string();
    summary.copied_messages = solved.copied_messages;
    summary.copied_attachments = solved.carried.attachments;
    summary.copied_metadata = solved.carried.metadata;
    summary.warnings = solved.carried.warnings.clone();
    summary
        .warnings
        .extend(frames.reader().warnings().iter().cloned());
    let decoder = frames.decoder();
    summary.skipped_duplicates = decoder.skipped_duplicates();
    let clock = decoder.clock().unwrap_or(Clock::LogTime);
    summary.clock = clock.describe().to_string();
    summary
        .warnings
        .extend(input_warnings(name, decoder, solved, clock));
    if per_arm.len() > 1 {
        for s in per_arm.iter_mut() {
            s.input = summary.input.clone();
            s.output = summary.output.clone();
            s.clock = summary.clock.clone();
        }
        summary.arms = per_arm;
    }
    summary
}

/// What the input's frames and channels needed, a sentence each.
fn input_warnings(
    name: &str,
    decoder: &FrameDecoder,
    solved: &Solved,
    clock: Clock,
) -> Vec<String> {
    let mut w = Vec::new();
    let unstamped = decoder.unstamped();
    if unstamped > 0 {
        w.push(format!(
            "{name}: {unstamped} marker frames had no time stamp where the others had one \
             (timed by {}); they were skipped and filled as gaps",
            clock.describe()
        ));
    }
    if solved.own_topics_skipped {
        w.push(format!(
            "{name}: already had armcomfort output channels; they were replaced, not copied"
        ));
    }
    if solved.joint_states_skipped {
        w.push(format!(
            "{name}: its /joint_states was not copied: the ros2 profile writes the arm's own \
             there (convert with --profile protobuf to keep it)"
        ));
    }
    let zeros = decoder.zeros();
    if zeros > 0 {
        w.push(format!(
            "{name}: {zeros} marker samples sat exactly at (0, 0, 0) without an occluded flag; \
             they were taken as occluded (the usual exporter convention for a lost marker)"
        ));
    }
    if decoder.skipped_duplicates() > 0 {
        w.push(format!(
            "{name}: {} marker frames repeated an earlier time stamp and were skipped",
            decoder.skipped_duplicates()
        ));
    }
    w
}

/// One arm's figures for the summary.
fn arm_summary(a: &ArmRun, stats: &RecordingStats) -> ConvertSummary {
    let (pipeline, prepared) = (&a.pipeline, &a.prepared);
    let joint_names = prepared.setup.model.joint_names();
    let t = &pipeline.totals;
    let mut s = ConvertSummary {
        side: a
            .choice
            .side
            .map(|s| crate::landmarks::side_name(s).to_string()),
        map: a.choice.label.clone(),
        frames: t.frames,
        hand_error_mean: if t.tracked > 0 {
            t.hand_error_sum / t.tracked as f64
        } else {
            0.0
        },
        hand_error_max: t.hand_error_max,
        peak_dcl: t.peak_dcl,
        peak_joint: joint_names.get(t.peak_joint).cloned().unwrap_or_default(),
        peak_time_s: (t.peak_time_ns as f64 * 1e-9) - stats.first_time.unwrap_or(0.0),
        filled_samples: pipeline.filled_samples().iter().map(|(_, n)| n).sum(),
        filled_frames: t.filled_frames,
        filled_from_recording_frames: t.from_recording_frames,
        held_frames: t.held,
        beyond_capacity_frames: t.beyond_capacity,
        outside_strength_frames: t.outside_strength,
        out_of_reach_frames: t.out_of_reach,
        hand_off_frames: t.hand_off,
        hand_tolerance_m: pipeline.solver().hand_tolerance(),
        lengths: prepared.lengths.clone(),
        frame: frame_line(prepared),
        up: prepared.up,
        forward: prepared.forward,
        task: pipeline.task().to_string(),
        track: prepared.setup.settings.track.as_str().to_string(),
        static_trial: static_line(prepared, pipeline.solver()),
        ..ConvertSummary::default()
    };
    let fills = pipeline.fills_from_recording();
    s.long_gaps = LongGaps {
        filled: fills.map(|f| f.gaps),
        too_long: fills.map(|f| f.too_long),
        unfillable: fills.map(|f| f.unfillable),
        partly_seen: fills.map(|f| f.partly_seen),
    };
    let names = LANDMARK_NAMES.map(String::from);
    s.marker_errors = marker_error_summary(&names, t);
    s.joint_limits = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n.clone(), t.at_lower[j], t.at_upper[j]))
        .collect();
    s.limiting_frames = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| (n.clone(), t.limiting[j]))
        .collect();
    let t0 = t.first_log_time_ns;
    s.largest_steps = joint_names
        .iter()
        .enumerate()
        .map(|(j, n)| {
            let (d, at) = t.largest_step[j];
            (n.clone(), d, at.saturating_sub(t0) as f64 * 1e-9)
        })
        .collect();
    s.step_marker_motion = t
        .step_marker_motion
        .iter()
        .take(joint_names.len())
        .copied()
        .collect();
    s
}
