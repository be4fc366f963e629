//! The writer thread: copies the input's messages in log-time order, writes the solved
//! frames and the viewer channels, carries the attachments and metadata, and finishes the
//! file only after the metadata arrives.

use super::*;

/// What the writer thread needs to know of the arms and the viewer channels.
pub(super) struct WriterSetup {
    /// The arms, in the order of `Cmd::Frame`'s index.
    pub(super) arms: Vec<ArmWriterSetup>,
    /// The recording's marker names (for the point cloud).
    pub(super) marker_names: Vec<String>,
    /// The viewer channels' rate (`ConvertOptions::viz_rate_hz`).
    pub(super) rate_hz: Option<f64>,
}

/// One arm for the writer thread.
pub(super) struct ArmWriterSetup {
    /// Its side in a file with both arms: its topics are `/arm/<side>/...`, its URDF names
    /// `<side>_...`.
    pub(super) side: Option<String>,
    pub(super) joint_names: Vec<String>,
    /// The model's shoulder, elbow, wrist and hand landmarks.
    pub(super) landmark_idx: Vec<usize>,
    pub(super) up: [f64; 3],
}

/// A solved frame waiting for the viewer channels, with its solved shoulder, elbow, wrist and
/// hand.
type Drawn = (ArmOutput, [[f64; 3]; 4]);

/// One arm's channels and buffers on the writer thread.
struct ArmOut {
    setup: ArmWriterSetup,
    /// [`LANDMARK_NAMES`], the measured and the solved landmarks' names.
    landmark_names: Vec<String>,
    /// The solved landmarks of the frame being written.
    landmarks: Vec<[f64; 3]>,
    /// Solved frames waiting for the other arms' frames of the same time (the viewer channels
    /// draw every arm in one message); with one arm, written at once.
    pending: VecDeque<Drawn>,
    /// The model with its landmarks where the solver calibrated them (`Cmd::Calibrated`,
    /// ahead of the arm's first frame), for the URDF: its landmark links then sit where
    /// `/arm/landmarks` puts the landmarks (the hand marker's offset from the hand's axis).
    calibrated: Option<armcomfort_solver::Model>,
}

/// The writer thread's state.
struct Output<'a> {
    w: OutputWriter,
    input: &'a Path,
    ros2: bool,
    arms: Vec<ArmOut>,
    channels: HashMap<u16, ChannelId>,
    // Copied messages wait until the solved frames catch up, so the output stays in log-time
    // order; their number is bounded by the pipeline's delay, their bytes by `CopyQueue`.
    queue: CopyQueue<ChannelId>,
    markers: VecDeque<(u64, Vec<Option<[f64; 3]>>)>,
    marker_names: Vec<String>,
    viz: Option<VizWriter>,
    last_viz: Option<u64>,
    viz_period_ns: Option<u64>,
    meta: Option<Vec<(String, BTreeMap<String, String>)>>,
    schema_warnings: Vec<String>,
    // Buffers finished with, returned to the reading side with the next empty batch.
    free_bytes: Vec<Vec<u8>>,
    free_points: Vec<Vec<Option<[f64; 3]>>>,
}

/// The writer thread: copies input messages, writes the solved frames, and finishes the file
/// only after the metadata arrives (otherwise the temporary file is dropped).
pub(super) fn write_output(
    w: OutputWriter,
    rx: std::sync::mpsc::Receiver<Batch>,
    back: std::sync::mpsc::SyncSender<Batch>,
    setup: WriterSetup,
    input: &Path,
) -> Result<SideCopied, PipelineError> {
    let mut out = Output::new(w, setup, input)?;
    for mut batch in rx {
        for cmd in batch.cmds.drain(..) {
            match cmd {
                Cmd::Copy {
                    channel,
                    sequence,
                    log_time,
                    publish_time,
                    data,
                } => out.copy(&channel, sequence, log_time, publish_time, data)?,
                Cmd::Calibrated(k, model) => {
                    if let Some(a) = out.arms.get_mut(k) {
                        a.calibrated = Some(model);
                    }
                }
                Cmd::Frame(k, o, frame_id) => out.frame(k, o, &frame_id)?,
                Cmd::Markers(t, p) => out.markers.push_back((t, p)),
                Cmd::Metadata(m) => out.meta = Some(m),
            }
        }
        batch.spare_bytes.append(&mut out.free_bytes);
        batch.spare_points.append(&mut out.free_points);
        // A full return queue only loses the reuse.
        let _ = back.try_send(batch);
    }
    out.finish()
}

impl<'a> Output<'a> {
    fn new(
        mut w: OutputWriter,
        setup: WriterSetup,
        input: &'a Path,
    ) -> Result<Self, PipelineError> {
        // The ROS 2 profile is all ros2msg/CDR: no marker errors (no ROS type yet), and only
        // the input's own ROS 2 channels copied.
        let ros2 = w.profile() == armcomfort_writer::Profile::Ros2;
        let landmark_names: Vec<String> = LANDMARK_NAMES.map(String::from).to_vec();
        let mut arms = Vec::with_capacity(setup.arms.len());
        for a in setup.arms {
            // The measured channels first, before any copied channel, as they always were.
            w.register_measured_landmarks_of(a.side.as_deref())?;
            arms.push(ArmOut {
                setup: a,
                landmark_names: landmark_names.clone(),
                landmarks: vec![[0.0; 3]; landmark_names.len()],
                pending: VecDeque::new(),
                calibrated: None,
            });
        }
        Ok(Output {
            w,
            input,
            ros2,
            arms,
            channels: HashMap::new(),
            queue: CopyQueue::default(),
            markers: VecDeque::new(),
            marker_names: setup.marker_names,
            viz: None,
            last_viz: None,
            viz_period_ns: match setup.rate_hz {
                Some(hz) if hz > 0.0 => Some((1e9 / hz) as u64),
                Some(_) => Some(0),
                None => None,
            },
            meta: None,
            schema_warnings: Vec::new(),
            free_bytes: Vec::new(),
            free_points: Vec::new(),
        })
    }

    /// Keeps `data`'s buffer for the reading side when it is small and few are kept.
    fn recycle(&mut self, data: Vec<u8>) {
        if self.free_bytes.len() < 4096 && data.capacity() <= SPARE_MAX {
            self.free_bytes.push(data);
        }
    }

    /// Queues one input message for copying (its channel registered on first sight).
    fn copy(
        &mut self,
        c: &ChannelInfo,
        sequence: u32,
        log_time: u64,
        publish_time: u64,
        data: Vec<u8>,
    ) -> Result<(), PipelineError> {
        if self.ros2 && (c.message_encoding != "cdr" || c.schema_encoding != "ros2msg") {
            return Ok(());
        }
        let id = match self.channels.get(&c.id) {
            Some(id) => *id,
            None => {
                let (schema, warning) = checked_schema(c, self.input);
                self.schema_warnings.extend(warning);
                let id = self.w.copy_channel(
                    &c.topic,
                    &c.schema_name,
                    &c.schema_encoding,
                    &schema,
                    &c.message_encoding,
                    &c.metadata,
                )?;
                self.channels.insert(c.id, id);
                id
            }
        };
        let input = self.input;
        if let Some(data) = self
            .queue
            .push(id, sequence, log_time, publish_time, data)
            .map_err(|e| spill_error(input, &e))?
        {
            self.recycle(data);
        }
        Ok(())
    }

    /// Writes the copied messages up to `t`.
    fn copy_until(&mut self, t: u64) -> Result<(), PipelineError> {
        let input = self.input;
        while self.queue.front_time().is_some_and(|f| f <= t) {
            let Some(m) = self.queue.pop().map_err(|e| spill_error(input, &e))? else {
                break;
            };
            self.w
                .copy_message(m.channel, m.sequence, m.log_time, m.publish_time, &m.data)?;
            self.recycle(m.data);
        }
        Ok(())
    }

    /// One solved frame of arm `k`: its measured landmarks, its `/arm/*` messages, its marker
    /// errors; then the viewer channels once every arm has a frame of that time.
    fn frame(&mut self, k: usize, o: ArmOutput, frame_id: &str) -> Result<(), PipelineError> {
        self.copy_until(o.log_time_ns)?;
        self.measured(k, &o, frame_id)?;
        let arm = &mut self.arms[k];
        let side = arm.setup.side.as_deref();
        let s = &o.state;
        let n = s.n;
        for (j, &li) in arm.setup.landmark_idx.iter().enumerate() {
            arm.landmarks[j] = s.landmarks[li].into();
        }
        self.w.write_arm_frame_of(
            side,
            &ArmFrame {
                log_time_ns: o.log_time_ns,
                joint_names: &arm.setup.joint_names,
                q: &s.q[..n],
                qd: &s.qd[..n],
                qdd: &s.qdd[..n],
                tau: &s.tau[..n],
                tau_max: &s.comfort.tau_max[..n],
                comfort: &s.comfort.cl[..n],
                arm_discomfort: s.comfort.dcl_star,
                limiting_joint: s.comfort.limiting,
                flags: s.flags,
                landmark_names: &arm.landmark_names,
                landmarks: &arm.landmarks,
                frame_id,
            },
        )?;
        // The ros2 profile has no marker-error message: the writer writes nothing there.
        self.w.write_marker_errors_of(
            side,
            o.log_time_ns,
            &arm.landmark_names,
            &o.marker_errors,
            &o.tracked,
        )?;
        if self.viz_period_ns.is_none() {
            return Ok(());
        }
        let predicted = [0, 1, 2, 3].map(|j| arm.landmarks[j]);
        arm.pending.push_back((o, predicted));
        while self.arms.iter().all(|a| !a.pending.is_empty()) {
            self.viz_frame(frame_id)?;
        }
        Ok(())
    }

    /// The measured landmarks of arm `k`'s frame, on its measured-landmarks channel.
    fn measured(&mut self, k: usize, o: &ArmOutput, frame_id: &str) -> Result<(), PipelineError> {
        let arm = &self.arms[k];
        self.w.write_measured_landmarks_of(
            arm.setup.side.as_deref(),
            o.log_time_ns,
            frame_id,
            &arm.landmark_names,
            &o.measured,
        )?;
        Ok(())
    }

    /// The viewer channels of the oldest frame every arm has, when due at `--viz-rate`.
    fn viz_frame(&mut self, frame_id: &str) -> Result<(), PipelineError> {
        // At most two arms: a fixed array, so drawing a frame allocates nothing.
        let mut popped: [Option<Drawn>; 2] = [None, None];
        for (slot, a) in popped.iter_mut().zip(self.arms.iter_mut()) {
            *slot = a.pending.pop_front();
        }
        let Some(t) = popped[0].as_ref().map(|f| f.0.log_time_ns) else {
            return Ok(());
        };
        while self.markers.front().is_some_and(|m| m.0 < t) {
            if let Some((_, p)) = self.markers.pop_front()
                && self.free_points.len() < 256
            {
                self.free_points.push(p);
            }
        }
        let due = match self.viz_period_ns {
            None => false,
            Some(p) => self.last_viz.is_none_or(|l| t >= l.saturating_add(p)),
        };
        if !due {
            return Ok(());
        }
        self.last_viz = Some(t);
        if self.viz.is_none() {
            self.viz = Some(self.start_viz(frame_id)?);
        }
        let raw = self
            .markers
            .front()
            .filter(|m| m.0 == t)
            .map(|m| m.1.as_slice())
            .unwrap_or(&[]);
        let raw_names: &[String] = if raw.is_empty() {
            &[]
        } else {
            &self.marker_names
        };
        let up = |k: usize| self.arms.get(k).map_or([0.0; 3], |a| a.setup.up);
        let (Some(v), [Some((o, p)), second]) = (self.viz.as_mut(), &popped) else {
            return Ok(());
        };
        let first = viz_frame_of(o, p, up(0), raw_names, raw);
        match second {
            None => v.write_frames(&mut self.w, &[first])?,
            Some((o2, p2)) => {
                let other = viz_frame_of(o2, p2, up(1), &[], &[]);
                v.write_frames(&mut self.w, &[first, other])?
            }
        }
        Ok(())
    }

    /// The viewer channels' writer, with each arm's calibrated model, so the URDF arm meets
    /// `/arm/landmarks`.
    fn start_viz(&mut self, frame_id: &str) -> Result<VizWriter, PipelineError> {
        let mut models: Vec<armcomfort_solver::Model> = Vec::with_capacity(self.arms.len());
        for (k, a) in self.arms.iter().enumerate() {
            // The reading side sends it ahead of the arm's first frame.
            let m = a.calibrated.clone().ok_or_else(|| {
                PipelineError::file(
                    file_name(self.input),
                    format!("internal error: arm {k}'s calibration did not reach the writer"),
                )
            })?;
            models.push(m);
        }
        let prefixes: Vec<String> = self
            .arms
            .iter()
            .map(|a| {
                a.setup
                    .side
                    .as_ref()
                    .map(|s| format!("{s}_"))
                    .unwrap_or_default()
            })
            .collect();
        let arms: Vec<(&str, &armcomfort_solver::Model)> =
            prefixes.iter().map(String::as_str).zip(&models).collect();
        let robot = match models.as_slice() {
            [m] => m.name.clone(),
            _ => "arms".to_string(),
        };
        let urdf = armcomfort_writer::urdf::arms_urdf(&arms, &robot);
        Ok(VizWriter::new_arms(&mut self.w, &arms, &urdf, frame_id)?)
    }

    /// The rest of the copied messages, the side records and the metadata; the file finished.
    /// Without the metadata (a failed conversion) nothing is kept.
    fn finish(mut self) -> Result<SideCopied, PipelineError> {
        let Some(meta) = self.meta.take() else {
            // The conversion failed; dropping `w` removes the temporary file.
            return Ok(SideCopied::default());
        };
        self.copy_until(u64::MAX)?;
        let mut carried = carry_side_records(&mut self.w, self.input)?;
        carried
            .warnings
            .splice(0..0, std::mem::take(&mut self.schema_warnings));
        for (name, m) in meta {
            self.w.write_metadata(&name, m)?;
        }
        self.w.finish()?;
        Ok(carried)
    }
}

/// One arm's frame for the viewer channels.
fn viz_frame_of<'a>(
    o: &'a ArmOutput,
    predicted: &[[f64; 3]; 4],
    up: [f64; 3],
    marker_names: &'a [String],
    markers: &'a [Option<[f64; 3]>],
) -> VizFrame<'a> {
    let s = &o.state;
    let n = s.n;
    let r = o.base_rotation;
    VizFrame {
        log_time_ns: o.log_time_ns,
        q: &s.q[..n],
        qd: &s.qd[..n],
        qdd: &s.qdd[..n],
        tau: &s.tau[..n],
        comfort: &s.comfort.cl[..n],
        limiting_joint: s.comfort.limiting,
        arm_discomfort: s.comfort.dcl_star,
        shoulder: predicted[0],
        base_rotation: [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ],
        up,
        predicted: predicted.map(Some),
        measured: o.measured,
        marker_names,
        markers,
    }
}

/// The schema data to copy a channel with, and a warning when the input's cannot decode its
/// messages: a marker channel gets armcomfort's own MarkerFrame schema (its messages were
/// decoded with it), any other channel is copied as it is.
fn checked_schema(c: &ChannelInfo, input: &Path) -> (Vec<u8>, Option<String>) {
    let Some(problem) =
        armcomfort_schemas::schema_problem(&c.schema_name, &c.schema_encoding, &c.schema_data)
    else {
        return (c.schema_data.to_vec(), None);
    };
    let name = file_name(input);
    let marker = armcomfort_schemas::names::MARKER_FRAME;
    if c.schema_name == marker
        && c.schema_encoding == "protobuf"
        && let Some(ours) = armcomfort_schemas::schema_data(marker)
    {
        return (
            ours,
            Some(format!(
                "{name}: marker channel {}: {problem}; the output's copy carries armcomfort's \
                 own {marker} schema, so viewers decode it",
                c.topic
            )),
        );
    }
    (
        c.schema_data.to_vec(),
        Some(format!(
            "{name}: channel {} ({}): {problem}; copied as it is, so viewers will not decode \
             its messages",
            c.topic, c.schema_name
        )),
    )
}

/// Copies the input's attachments (in 1 MiB pieces) and metadata records into the output. An
/// earlier conversion's own records (its URDF attachment, its `armcomfort` and
/// `armcomfort/<side>` metadata) are left out: this conversion writes its own.
fn carry_side_records(w: &mut OutputWriter, input: &Path) -> Result<SideCopied, PipelineError> {
    let name = file_name(input);
    let file = std::fs::File::open(input)
        .map_err(|e| PipelineError::file(&name, format!("cannot open: {e}")))?;
    let keep = Keep {
        attachment: |n: &str| n != armcomfort_writer::viz::URDF_ATTACHMENT,
        metadata: |n: &str| n != "armcomfort" && !n.starts_with("armcomfort/"),
    };
    copy_side_records(w, std::io::BufReader::new(file), &name, 1 << 20, keep, "")
}
