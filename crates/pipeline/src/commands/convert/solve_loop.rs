//! The second pass: every input message read and copied to the writer thread, every marker
//! frame solved by each arm's pipeline and its solved frame handed over, then the metadata.

use super::*;

/// What the solve loop did beside the arms' own totals.
pub(super) struct Solved {
    pub(super) carried: SideCopied,
    pub(super) done: u64,
    pub(super) copied_messages: u64,
    pub(super) own_topics_skipped: bool,
    pub(super) joint_states_skipped: bool,
}

/// Whether an input channel on `topic` is an earlier conversion's own output, written afresh
/// rather than copied: a converted file converted again.
fn is_own_topic(topic: &str) -> bool {
    topics::SHARED.contains(&topic)
        || [None, Some("right"), Some("left")].iter().any(|side| {
            topics::PER_ARM
                .iter()
                .any(|t| topics::of_arm(t, *side) == topic)
        })
}

/// The second pass: every input message copied (in a batch to the writer thread), every
/// marker frame solved by each arm, the solved frames handed to the writer; then the metadata.
#[allow(clippy::too_many_arguments)]
pub(super) fn solve_loop(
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
        calibrated: vec![false; arms.len()],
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
    /// Per arm: whether its calibrated model has gone to the writer.
    calibrated: Vec<bool>,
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
        each_arm(arms, st, out, |p, emit| {
            p.push(f.log_time, f.time, f.points, emit)
        })
        .map_err(fail)?;
    }
    each_arm(arms, st, out, |p, emit| p.finish(emit)).map_err(fail)
}

/// Where an arm's pipeline puts the frames it finishes.
type Emit<'a> = &'a mut dyn FnMut(&ArmOutput) -> Result<(), String>;

/// Runs `step` (a frame pushed, or the input finished) on every arm's pipeline in turn, its
/// frames handed over (`hand_over`).
fn each_arm(
    arms: &mut [ArmRun],
    st: &mut LoopState,
    out: &mut ToWriter,
    mut step: impl FnMut(&mut ArmPipeline, Emit) -> Result<(), String>,
) -> Result<(), String> {
    for (k, arm) in arms.iter_mut().enumerate() {
        let calibrated = &mut st.calibrated[k];
        hand_over(
            k,
            &mut arm.pipeline,
            calibrated,
            out,
            &st.frame_id,
            &mut step,
        )?;
    }
    Ok(())
}

/// Runs `step` on arm `k`'s pipeline and hands the frames it emits to the writer. The frames
/// of the step that emits first wait for it to return, so that the arm's calibrated model
/// (`Cmd::Calibrated`) is queued ahead of them: the solver calibrates on its first frame.
fn hand_over(
    k: usize,
    pipeline: &mut ArmPipeline,
    calibrated: &mut bool,
    out: &mut ToWriter,
    frame_id: &Arc<str>,
    step: impl FnOnce(&mut ArmPipeline, Emit) -> Result<(), String>,
) -> Result<(), String> {
    if *calibrated {
        let mut emit = |o: &ArmOutput| out.push(Cmd::Frame(k, o.clone(), Arc::clone(frame_id)));
        return step(pipeline, &mut emit);
    }
    let mut first = Vec::new();
    step(pipeline, &mut |o| {
        first.push(o.clone());
        Ok(())
    })?;
    if first.is_empty() {
        return Ok(());
    }
    out.push(Cmd::Calibrated(k, pipeline.solver().calibrated_model()))?;
    *calibrated = true;
    for o in first {
        out.push(Cmd::Frame(k, o, Arc::clone(frame_id)))?;
    }
    Ok(())
}
